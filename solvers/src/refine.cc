// Refinement against a held map, and the RSSI sigma it uses chosen by
// held-out marks (solvers/refine.h).

#include "iloc/solvers/refine.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

namespace iloc {

MapBuilderOptions RefineSolverDefaults() {
  MapBuilderOptions o;
  o.anchors.kind = AnchorPolicy::kFirst;
  o.per_ap_path_loss = false;
  return o;
}

bool RefineOptions::IsValid(std::string* error) const {
  if (!solver.IsValid(error)) return false;
  if (!(max_ap_sigma_m > 0)) {
    if (error != nullptr) *error = "max_ap_sigma_m must be > 0";
    return false;
  }
  return true;
}

double RefineRssiSigmaDb(const LandmarkMap& map, const RefineOptions& options) {
  return options.use_map_rssi_sigma && map.refine_rssi_sigma_db > 0 ? map.refine_rssi_sigma_db
                                                                    : options.solver.rssi_sigma_db;
}

MapBuildResult RefineTrack(Track track, const LandmarkMap& map, const RefineOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  if (map.kind != track.kind) {
    throw std::invalid_argument("refine: the map's landmarks and the track's readings are of "
                                "different kinds (RSSI and ranges)");
  }
  MapBuilderOptions o = options.solver;
  o.rssi_sigma_db = RefineRssiSigmaDb(map, options);
  o.choose_refine_rssi_sigma = false;
  PriorMap prior;
  prior.map = &map;
  prior.hold = options.hold_map;
  prior.require_readings = true;
  prior.max_ap_sigma_m = options.max_ap_sigma_m;
  // Global, then local: the particles' paths as further starts.
  if (options.global_start && o.walkable != nullptr && options.hold_map && track.starts.empty()) {
    ParticleStartOptions ps = options.particles;
    ps.matcher.walkable_sigma_m = o.walkable_sigma_m;
    AddParticleStarts(*o.walkable, &map, ps, &track);
  }
  return BuildMap({track}, o, prior);
}

double ChooseRefineRssiSigma(const std::vector<Track>& tracks, const MapBuilderOptions& build,
                             const std::vector<std::string>& set_aside,
                             const RefineWeightOptions& options, ModelChoice* choice) {
  ModelChoice& m = *choice;
  m = {};
  m.model = "refine_rssi_sigma_db";
  std::ostringstream criterion;
  criterion << "held-out marks: the sessions with two marks or more in " << options.folds
            << " folds, each refined from its first mark against a map of the other sessions "
            << "with each candidate sigma"
            << (build.walkable != nullptr ? " (with the floor plan and particle starts)" : "")
            << ", scored by the mean error at its other marks over the sessions refined "
               "refined (a candidate that fails a walk scored by its dead reckoning); the smallest "
               "sigma within one standard error (paired over sessions) of the lowest mean is "
               "chosen";
  m.criterion = criterion.str();
  const std::set<std::string> aside(set_aside.begin(), set_aside.end());
  std::vector<std::size_t> held;  // indices of the tracks that can be scored
  for (std::size_t i = 0; i < tracks.size(); ++i) {
    if (tracks[i].kind == MeasurementKind::kRssi && tracks[i].marks.size() >= 2 &&
        !aside.count(tracks[i].id)) {
      held.push_back(i);
    }
  }
  std::sort(held.begin(), held.end(),
            [&](std::size_t a, std::size_t b) { return tracks[a].id < tracks[b].id; });
  if (held.size() < options.min_sessions || options.folds < 2 || options.candidates_db.empty()) {
    m.chosen = "none: " + std::to_string(held.size()) + " session(s) with two marks or more (" +
               std::to_string(options.min_sessions) + " needed)";
    return 0.0;
  }
  // The maps: as the build was run (its heading drift as chosen), without
  // the refine weight's own choice, progress or convergence record.
  MapBuilderOptions fold_build = build;
  fold_build.choose_refine_rssi_sigma = false;
  fold_build.choose_heading_drift = false;
  fold_build.callback = nullptr;
  fold_build.record_convergence = false;
  RefineOptions refine;
  refine.solver.walkable = build.walkable;
  refine.solver.walkable_sigma_m = build.walkable_sigma_m;
  refine.solver.threads = build.threads;
  refine.solver.callback = nullptr;
  refine.solver.record_convergence = false;
  refine.solver.compute_covariance = false;
  refine.use_map_rssi_sigma = false;
  const std::size_t nc = options.candidates_db.size();
  // Per session refined by a candidate at least: its mean error per
  // candidate (the dead reckoning's for a candidate that failed it).
  std::vector<std::vector<double>> per_session;
  std::vector<double> sum(nc, 0.0);
  double dr_sum = 0;
  std::size_t marks = 0, failed = 0, maps = 0;
  std::vector<std::size_t> candidate_failed(nc, 0);
  for (int fold = 0; fold < options.folds; ++fold) {
    std::set<std::size_t> test;
    for (std::size_t j = static_cast<std::size_t>(fold); j < held.size();
         j += static_cast<std::size_t>(options.folds)) {
      test.insert(held[j]);
    }
    std::vector<Track> train;
    for (std::size_t i = 0; i < tracks.size(); ++i) {
      if (!test.count(i) && !aside.count(tracks[i].id)) train.push_back(tracks[i]);
    }
    MapBuildResult fit;
    try {
      fit = BuildMap(train, fold_build);
    } catch (const std::invalid_argument&) {
      continue;
    }
    if (!fit.summary.IsSolutionUsable()) continue;
    ++maps;
    for (std::size_t i : test) {
      Track t = tracks[i];
      if (refine.global_start && refine.solver.walkable != nullptr) {
        ParticleStartOptions ps = refine.particles;
        ps.matcher.walkable_sigma_m = refine.solver.walkable_sigma_m;
        AddParticleStarts(*refine.solver.walkable, &fit.map, ps, &t);
      }
      // Its marks after the first anchor; the dead reckoning there.
      std::vector<std::size_t> scored;
      double dr_err = 0;
      const RefinedTrack* any = nullptr;
      std::vector<MapBuildResult> results(nc);
      std::vector<bool> ok(nc, false);
      for (std::size_t c = 0; c < nc; ++c) {
        refine.solver.rssi_sigma_db = options.candidates_db[c];
        try {
          results[c] = RefineTrack(t, fit.map, refine);
          ok[c] = results[c].summary.IsSolutionUsable() && results[c].tracks.size() == 1;
        } catch (const std::invalid_argument&) {
          ok[c] = false;
        }
        if (ok[c] && any == nullptr) any = &results[c].tracks.front();
      }
      if (any == nullptr) {
        ++failed;  // no candidate refined it: it says nothing about the weight
        continue;
      }
      for (std::size_t k = 0; k < t.marks.size(); ++k) {
        if (std::find(any->anchor_marks.begin(), any->anchor_marks.end(), k) ==
            any->anchor_marks.end()) {
          scored.push_back(k);
        }
      }
      if (scored.empty()) continue;
      // A candidate that did not refine the walk leaves its user the dead
      // reckoning: scored by it, so a weight that fails walks is not
      // flattered by leaving them out.
      std::vector<double> err(nc, 0.0);
      for (std::size_t k : scored) {
        const TimeNs tm = t.node_t_ns[static_cast<std::size_t>(t.marks[k].node)];
        const double dr = (any->DeadReckoningAt(tm) - t.marks[k].xy_m).norm();
        dr_err += dr;
        for (std::size_t c = 0; c < nc; ++c) {
          err[c] += ok[c] ? (results[c].tracks.front().PositionAt(tm) - t.marks[k].xy_m).norm() : dr;
        }
      }
      for (std::size_t c = 0; c < nc; ++c) {
        sum[c] += err[c];
        if (!ok[c]) ++candidate_failed[c];
      }
      for (double& e : err) e /= static_cast<double>(scored.size());
      per_session.push_back(err);
      dr_sum += dr_err;
      marks += scored.size();
    }
  }
  const std::size_t sessions = per_session.size();
  if (sessions < 2) {
    m.chosen = "none: " + std::to_string(sessions) +
               " held-out session(s) refined (2 needed; " +
               std::to_string(maps) + " fold map(s) usable, " + std::to_string(failed) +
               " session(s) refined by no candidate)";
    return 0.0;
  }
  // The lowest mean error over the marks; then the smallest sigma that is
  // not worse than it by more than one standard error of the paired
  // per-session difference (the one-standard-error rule: the readings' own
  // noise unless the marks show that their errors are shared).
  std::size_t best = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    if (sum[c] < sum[best]) best = c;
  }
  auto z_against_best = [&](std::size_t c) {
    const double ns = static_cast<double>(sessions);
    double mean = 0, var = 0;
    for (const auto& e : per_session) mean += (e[c] - e[best]) / ns;
    for (const auto& e : per_session) var += (e[c] - e[best] - mean) * (e[c] - e[best] - mean);
    const double se = std::sqrt(var / (ns - 1) / ns);
    return se > 0 ? mean / se : (mean > 0 ? std::numeric_limits<double>::infinity() : 0.0);
  };
  std::size_t chosen = best;
  for (std::size_t c = 0; c < nc; ++c) {
    if (options.candidates_db[c] < options.candidates_db[chosen] && z_against_best(c) <= 1.0) {
      chosen = c;
    }
  }
  for (std::size_t c = 0; c < nc; ++c) {
    std::ostringstream key;
    key << options.candidates_db[c];
    m.evidence.push_back({key.str(), sum[c] / static_cast<double>(marks)});
  }
  m.evidence.push_back({"dead_reckoning", dr_sum / static_cast<double>(marks)});
  for (std::size_t c = 0; c < nc; ++c) {
    std::ostringstream key;
    key << "failed_" << options.candidates_db[c];
    m.evidence.push_back({key.str(), static_cast<double>(candidate_failed[c])});
  }
  // Why not the smallest: how much worse it was than the lowest mean.
  m.evidence.push_back({"z_smallest_vs_lowest", z_against_best(0)});
  m.evidence.push_back({"sessions", static_cast<double>(sessions)});
  m.evidence.push_back({"marks", static_cast<double>(marks)});
  m.evidence.push_back({"sessions_not_refined", static_cast<double>(failed)});
  std::ostringstream text;
  text << options.candidates_db[chosen];
  m.chosen = text.str();
  return options.candidates_db[chosen];
}

}  // namespace iloc
