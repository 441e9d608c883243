// Refinement against a held map, and the RSSI sigma it uses chosen by
// held-out marks (solvers/refine.h).

#include "iloc/solvers/refine.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <set>
#include <sstream>
#include <stdexcept>

#include "iloc/core/angles.h"
#include "held_out_choice.h"
#include "parallel_for.h"

namespace iloc {

MapBuilderOptions RefineSolverDefaults() {
  MapBuilderOptions o;
  o.anchors.kind = AnchorPolicy::kFirst;
  o.per_ap_path_loss = false;
  // A refinement's starts are the walk's (MultiStartRefinement, with a
  // plan); with the map soft (its APs free) nothing measured the build's
  // two starts or re-seeding: off unless asked for.
  o.multi_start = MapBuilderOptions::MultiStart::kOff;
  o.reseed_rounds = 0;
  return o;
}

bool RefineOptions::IsValid(std::string* error) const {
  if (!solver.IsValid(error)) return false;
  // The particles' settings matter only where they run.
  if (global_start && solver.walkable != nullptr && !particles.IsValid(error)) return false;
  if (!(max_ap_sigma_m > 0)) {
    if (error != nullptr) *error = "max_ap_sigma_m must be > 0";
    return false;
  }
  return true;
}

bool RefineWeightOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "RefineWeightOptions: " + what;
    return false;
  };
  if (candidates_db.empty()) return fail("candidates_db must not be empty");
  for (double sigma : candidates_db) {
    // MapBuilderOptions::rssi_sigma_db's bounds, which each is solved at.
    if (!(sigma >= 0.1 && sigma <= 1000)) {
      return fail("candidates_db: every sigma must be within [0.1, 1000] dB");
    }
  }
  for (double drift : heading_drift_candidates_deg) {
    if (!(std::isfinite(drift) && drift > 0)) {
      return fail(
          "heading_drift_candidates_deg: every drift must be finite and > 0 (off is always "
          "tried)");
    }
  }
  if (no_harm_start != "particles+plan" && no_harm_start != "particles+plan+wifi") {
    return fail("no_harm_start must be particles+plan or particles+plan+wifi");
  }
  if (!(std::isfinite(no_harm_z) && no_harm_z >= 0)) {
    return fail("no_harm_z must be finite and >= 0");
  }
  if (folds < 2) return fail("folds must be at least 2");
  if (min_sessions < static_cast<std::size_t>(folds)) {
    return fail("min_sessions must be at least folds (a session per fold)");
  }
  return true;
}

bool MapSettingsApply(const LandmarkMap& map, const RefineOptions& options) {
  return map.refine_rssi_sigma_db > 0 &&
         map.RefineChosenWithPlan() == (options.solver.walkable != nullptr);
}

// Both fallbacks keep a start as it is, which needs the map held (a soft
// map's refinement is solved: KeepDeadReckoningAsIs, MultiStartRefinement).
bool MapSettingsForThePlanOnly(const LandmarkMap& map, const RefineOptions& options) {
  return options.hold_map && options.use_map_start && options.use_map_rssi_sigma &&
         map.refine_rssi_sigma_db > 0 && map.RefineChosenWithPlan() &&
         options.solver.walkable == nullptr;
}

bool MapSettingsWithoutThePlan(const LandmarkMap& map, const RefineOptions& options) {
  return options.hold_map && options.use_map_start && options.use_map_rssi_sigma &&
         map.refine_rssi_sigma_db > 0 && !map.RefineChosenWithPlan() &&
         options.solver.walkable != nullptr;
}

double RefineRssiSigmaDb(const LandmarkMap& map, const RefineOptions& options) {
  // A start kept as it is was scored at the largest sigma (no solve read
  // it): that sigma goes with that start only, not with a solve from
  // another start the caller asked for.
  if (IsKeptAsIs(map.refine_start) && !options.use_map_start) return options.solver.rssi_sigma_db;
  // The dead reckoning kept where the map's settings are the plan's
  // (RefineStartFrom): scored as a map that chose it records it, at the
  // largest sigma (the WiFi ignored), not tested against the default.
  if (MapSettingsForThePlanOnly(map, options) || MapSettingsWithoutThePlan(map, options)) {
    const std::vector<double> c = RefineWeightOptions().candidates_db;
    return *std::max_element(c.begin(), c.end());
  }
  return options.use_map_rssi_sigma && MapSettingsApply(map, options)
             ? map.refine_rssi_sigma_db
             : options.solver.rssi_sigma_db;
}

double RefineHeadingDrift(const LandmarkMap& map, const RefineOptions& options) {
  // The drift turns the heading bias: not without one.
  return options.use_map_heading_drift && MapSettingsApply(map, options) &&
                 map.refine_heading_drift_rad_per_sqrt_m >= 0 &&
                 options.solver.estimate_heading_bias
             ? map.refine_heading_drift_rad_per_sqrt_m
             : options.solver.heading_drift_sigma_rad_per_sqrt_m;
}

std::string RefineStartFrom(const LandmarkMap& map, const RefineOptions& options) {
  if (options.use_map_start && MapSettingsApply(map, options)) {
    if (map.refine_start == "lowest-cost") return std::string();
    // A path kept as it is reads no sigma: a caller who gives one
    // (use_map_rssi_sigma off) asks for a solve, from that start (the dead
    // reckoning's: the lowest cost).
    if (IsKeptAsIs(map.refine_start) && !options.use_map_rssi_sigma) {
      return map.refine_start == LandmarkMap::kRefineDeadReckoningAsIs
                 ? std::string()
                 : map.refine_start.substr(0, map.refine_start.size() - kStartAsIs.size());
    }
    return map.refine_start;
  }
  if (MapSettingsForThePlanOnly(map, options)) {
    return LandmarkMap::kRefineDeadReckoningAsIs;
  }
  if (MapSettingsWithoutThePlan(map, options)) return kPlanOnlyFallbackStart;
  return options.solver.refine_start_from;
}

namespace {

// The particle map matcher's paths as starts (RefineOptions::global_start),
// its walkable sigma the solver's.
void AddGlobalStarts(const RefineOptions& options, const LandmarkMap& map, Track* track) {
  ParticleStartOptions ps = options.particles;
  ps.matcher.walkable_sigma_m = options.solver.walkable_sigma_m;
  AddParticleStarts(*options.solver.walkable, &map, ps, track);
}

}  // namespace

MapBuildResult RefineTrack(Track track, const LandmarkMap& map, const RefineOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  if (map.kind != track.kind) {
    throw std::invalid_argument(
        "refine: the map's landmarks and the track's readings are of "
        "different kinds (RSSI and ranges)");
  }
  MapBuilderOptions o = options.solver;
  o.rssi_sigma_db = RefineRssiSigmaDb(map, options);
  o.refine_start_from = RefineStartFrom(map, options);
  o.heading_drift_sigma_rad_per_sqrt_m = RefineHeadingDrift(map, options);
  o.choose_refine_rssi_sigma = false;
  PriorMap prior;
  prior.map = &map;
  prior.hold = options.hold_map;
  prior.require_readings = true;
  prior.max_ap_sigma_m = options.max_ap_sigma_m;
  // Global, then local: the particles' paths as further starts.
  if (options.global_start && o.walkable != nullptr && options.hold_map && track.starts.empty()) {
    AddGlobalStarts(options, map, &track);
  }
  return BuildMap({track}, o, prior);
}

bool RefineSessionOptions::IsValid(std::string* error) const {
  if (!track.IsValid(error)) return false;
  RefineOptions r = refine;
  r.solver.walkable = floor_plan;
  if (!r.IsValid(error)) return false;
  if (floor_plan != nullptr && !(plan_node_every_s > 0 && std::isfinite(plan_node_every_s))) {
    if (error != nullptr) *error = "plan_node_every_s must be finite and > 0";
    return false;
  }
  return true;
}

MapBuildResult RefineSession(const Session& session, const LandmarkMap& map,
                             const RefineSessionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  TrackFromSessionOptions read = options.track;
  RefineOptions refine = options.refine;
  if (options.floor_plan != nullptr) {
    // The particles read the session as `iloc track --method particle`
    // does, and the plan holds the walk between scans too.
    read.keep_particle_input = true;
    read.node_every_s = options.plan_node_every_s;
    refine.solver.walkable = options.floor_plan;
  }
  return RefineTrack(TrackFromSession(session, read), map, refine);
}

namespace {

std::string Fmt6(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

struct Candidate {
  double sigma_db;
  std::string start;  // "" = lowest cost
  std::string key;
  double drift_rad_per_sqrt_m = 0.0;
};

// One held-out session refined with every candidate.
struct Scored {
  bool refined = false;     // by one candidate at least
  std::size_t marks = 0;    // scored (after the anchor)
  std::vector<double> err;  // mean mark error per candidate
  std::vector<bool> ok;     // the candidate's refinement was usable
  double dr_err = 0;        // the dead reckoning's mean mark error
};

Scored ScoreSession(Track t, const LandmarkMap& map, const std::vector<Candidate>& cand, bool plan,
                    RefineOptions refine) {
  const std::size_t nc = cand.size();
  Scored out;
  t.fixes.clear();  // iloc refine has fixes only when asked (--fixes)
  if (plan) {
    // Once for all candidates (RefineTrack adds none to a track that has them).
    try {
      AddGlobalStarts(refine, map, &t);
    } catch (const std::invalid_argument&) {
      // No particle starts (invalid matcher options): each candidate solves
      // from the dead reckoning's starts, without trying again.
      refine.global_start = false;
    }
  }
  std::vector<MapBuildResult> results(nc);
  out.ok.assign(nc, false);
  const RefinedTrack* any = nullptr;
  for (std::size_t c = 0; c < nc; ++c) {
    refine.solver.rssi_sigma_db = cand[c].sigma_db;
    refine.solver.refine_start_from = cand[c].start;
    refine.solver.heading_drift_sigma_rad_per_sqrt_m = cand[c].drift_rad_per_sqrt_m;
    try {
      results[c] = RefineTrack(t, map, refine);
      out.ok[c] = results[c].summary.IsSolutionUsable() && results[c].tracks.size() == 1;
    } catch (const std::invalid_argument&) {
      out.ok[c] = false;
    }
    if (out.ok[c] && any == nullptr) any = &results[c].tracks.front();
  }
  if (any == nullptr) return out;
  out.refined = true;
  // Its marks after the first (the anchor). A candidate that did not refine
  // the walk leaves its user the dead reckoning: scored by it, so a
  // candidate that fails walks is not flattered by leaving them out.
  out.err.assign(nc, 0.0);
  for (std::size_t k = 0; k < t.marks.size(); ++k) {
    if (std::find(any->anchor_marks.begin(), any->anchor_marks.end(), k) !=
        any->anchor_marks.end()) {
      continue;
    }
    const TimeNs tm = t.node_t_ns[static_cast<std::size_t>(t.marks[k].node)];
    const double dr = (any->DeadReckoningAt(tm) - t.marks[k].xy_m).norm();
    out.dr_err += dr;
    for (std::size_t c = 0; c < nc; ++c) {
      out.err[c] +=
          out.ok[c] ? (results[c].tracks.front().PositionAt(tm) - t.marks[k].xy_m).norm() : dr;
    }
    ++out.marks;
  }
  if (out.marks > 0) {
    for (double& e : out.err) e /= static_cast<double>(out.marks);
    out.dr_err /= static_cast<double>(out.marks);
  }
  return out;
}

// The candidates, simplest first: the smallest sigma, the lowest cost of
// all starts before the particles' start alone.
std::vector<Candidate> RefineCandidates(const RefineWeightOptions& options, bool plan) {
  std::vector<double> sigmas = options.candidates_db;
  std::sort(sigmas.begin(), sigmas.end());
  std::vector<Candidate> cand;
  for (double sigma : sigmas) {
    std::ostringstream key;
    key << sigma;
    cand.push_back({sigma, "", plan ? key.str() + " lowest-cost" : key.str()});
    if (plan && options.try_particle_start) {
      cand.push_back({sigma, "particles+plan", key.str() + " particles+plan"});
      cand.push_back({sigma, "particles+plan+wifi", key.str() + " particles+plan+wifi"});
    }
  }
  // The particles' paths kept as they are: a smoother that the held-out
  // marks find worse than the path it started from does not get to keep
  // its result. No local solve, so no sigma in their key; they run with the
  // largest (the dead reckoning's first solve and the fit test read it: at
  // a small sigma the test would veto a path whose readings no solve fitted).
  if (plan && options.try_particle_start && !sigmas.empty()) {
    for (const char* start : {"particles+plan", "particles+plan+wifi"}) {
      const std::string as_is = start + kStartAsIs;
      cand.push_back({sigmas.back(), as_is, as_is});
    }
  }
  // Without a plan, the dead reckoning through the first mark kept as it
  // is: what the walk's user has without the map (the no-harm reference).
  if (!plan && !sigmas.empty()) {
    cand.push_back({sigmas.back(), LandmarkMap::kRefineDeadReckoningAsIs,
                    LandmarkMap::kRefineDeadReckoningAsIs});
  }
  return cand;
}

// The heading drifts to try (degrees per sqrt(m)): only where the
// refinement estimates a heading bias (the drift turns it).
std::vector<double> DriftCandidates(const MapBuilderOptions& build,
                                    const RefineWeightOptions& options) {
  std::vector<double> drifts =
      build.estimate_heading_bias ? options.heading_drift_candidates_deg : std::vector<double>{};
  std::sort(drifts.begin(), drifts.end());
  drifts.erase(std::remove_if(drifts.begin(), drifts.end(), [](double d) { return !(d > 0); }),
               drifts.end());
  drifts.erase(std::unique(drifts.begin(), drifts.end()), drifts.end());
  return drifts;
}

// The choices this makes, each with its criterion and nothing chosen yet.
std::vector<ModelChoice> DescribeChoices(const RefineWeightOptions& options, bool plan,
                                         bool drifts) {
  std::ostringstream criterion;
  criterion << "held-out marks: the sessions with two marks or more in " << options.folds
            << " folds, each refined from its first mark against a map of the other sessions "
            << "with each candidate sigma"
            << (plan ? " and start (the lowest cost of all starts, or the particles' path "
                       "over the plan, or over the plan and the map's WiFi, refined alone; or "
                       "either path as it is, not refined; with the floor plan)"
                     : ", or the dead reckoning through the first mark kept as it is")
            << ", scored per session by the mean error at its other marks (a candidate that "
               "fails a walk scored by its dead reckoning) and averaged over the sessions; "
            << (plan ? "with the plan, the particles' path over the plan" +
                           std::string(options.no_harm_start == "particles+plan+wifi"
                                           ? " and the map's WiFi"
                                           : "") +
                           " kept as it is"
                     : "the dead reckoning kept as it is")
            << " unless another candidate's average is lower by " << options.no_harm_z
            << " standard errors of the paired differences (z_kept_as_is_vs_chosen >= "
            << options.no_harm_z << "): then the lowest of those (a tie: the smaller sigma"
            << (plan ? ", the lowest cost before the particles' start)" : ")");
  std::vector<ModelChoice> choices;
  choices.push_back({"refine_rssi_sigma_db", "", criterion.str(), {}});
  choices.push_back({"refine_start", "", criterion.str(), {}});
  if (drifts) {
    std::ostringstream dc;
    dc << "held-out marks: with the chosen sigma" << (plan ? " and start" : "")
       << ", each heading drift (degrees per sqrt(m) walked) refines the same held-out sessions "
          "against the same fold maps; scored as the sigma (a drift that fails a walk by its "
          "dead reckoning); off unless a drift's average is lower by "
       << options.no_harm_z
       << " standard errors of the paired differences (z_off_vs_chosen), then the lowest of "
          "those (a tie: the smaller drift)";
    choices.push_back({"refine_heading_drift", "", dc.str(), {}});
  }
  return choices;
}

// The refinements: the build's settings with refine's own (the first mark
// the only anchor, one shared path-loss pair, a constant heading bias), as
// `iloc refine` runs with the same flags.
RefineOptions HeldOutRefineOptions(const MapBuilderOptions& build) {
  RefineOptions refine;
  refine.solver = build;
  refine.solver.anchors.kind = AnchorPolicy::kFirst;
  refine.solver.per_ap_path_loss = false;
  refine.solver.heading_drift_sigma_rad_per_sqrt_m = 0.0;
  refine.solver.choose_heading_drift = false;
  refine.solver.choose_path_loss = false;
  refine.solver.choose_device_offsets = false;
  // Refine's own: each device's offset fitted (the map keeps none when the
  // build chose them off).
  refine.solver.estimate_device_offsets = true;
  refine.solver.choose_refine_rssi_sigma = false;
  refine.solver.callback = nullptr;
  refine.solver.record_convergence = false;
  refine.solver.compute_covariance = false;
  refine.use_map_rssi_sigma = false;
  refine.use_map_start = false;
  refine.use_map_heading_drift = false;
  // Each candidate is scored by where it places the held-out marks, as it
  // is: the check against the walk's independent estimates (which refuses a
  // refinement at use) is not part of what the build measures, so that the
  // map's choices are those made without it.
  refine.solver.refine_disagreement_margin_m = 0.0;
  return refine;
}

// The fold's sessions `order`, refined with every candidate by `threads`
// workers (each solve on one thread); gathered in order, so the result does
// not depend on them.
std::vector<Scored> ScoreFold(const std::vector<Track>& tracks, const LandmarkMap& map,
                              const std::vector<std::size_t>& order,
                              const std::vector<Candidate>& cands, bool plan,
                              const RefineOptions& refine, int threads) {
  std::vector<Scored> scored(order.size());
  RefineOptions one_thread = refine;
  one_thread.solver.threads = 1;
  solvers_internal::ParallelFor(order.size(), threads, [&](std::size_t j) {
    scored[j] = ScoreSession(tracks[order[j]], map, cands, plan, one_thread);
  });
  return scored;
}

// Per session refined by a candidate at least: its mean error per candidate
// (the dead reckoning's for a candidate that failed it), its dead
// reckoning's, and its fold.
struct FoldEvidence {
  std::vector<std::vector<double>> per_session;
  std::vector<double> per_session_dr;
  std::vector<LandmarkMap> fold_maps;
  std::vector<std::vector<std::size_t>> fold_scored;  // per fold map: the sessions scored
  std::vector<std::vector<std::size_t>> fold_held;    // per fold map: the sessions held out
  std::vector<std::size_t> candidate_failed;
  double dr_average_sum = 0;
  std::size_t marks = 0, failed = 0, maps = 0;
};

FoldEvidence ScoreFolds(const std::vector<Track>& tracks, const std::vector<std::size_t>& held,
                        const std::set<std::string>& aside, const MapBuilderOptions& build,
                        const PriorMap& prior, const RefineWeightOptions& options,
                        const std::vector<Candidate>& cand) {
  const bool plan = build.walkable != nullptr;
  // The maps: as the build was run (its heading drift as chosen, its prior
  // map), without this choice, convergence record or the joint
  // covariance (marginals are what a refinement reads).
  MapBuilderOptions fold_build = build;
  fold_build.choose_refine_rssi_sigma = false;
  fold_build.choose_heading_drift = false;
  fold_build.choose_path_loss = false;
  fold_build.choose_device_offsets = false;
  // The fold maps' solves report to the build's callback (progress; the
  // same thread); the refinements, on worker threads, do not.
  fold_build.record_convergence = false;
  fold_build.max_joint_covariance_aps = 0;
  const RefineOptions refine = HeldOutRefineOptions(build);
  FoldEvidence ev;
  ev.candidate_failed.assign(cand.size(), 0);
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
      fit = BuildMap(train, fold_build, prior);
    } catch (const std::invalid_argument&) {
      continue;
    }
    if (!fit.summary.IsSolutionUsable()) continue;
    ++ev.maps;
    const std::vector<std::size_t> order(test.begin(), test.end());
    const std::vector<Scored> scored_sessions =
        ScoreFold(tracks, fit.map, order, cand, plan, refine, build.threads);
    std::vector<std::size_t> kept;
    for (std::size_t j = 0; j < order.size(); ++j) {
      const Scored& sc = scored_sessions[j];
      if (!sc.refined) {
        ++ev.failed;  // no candidate refined it: it says nothing about the choice
        continue;
      }
      if (sc.marks == 0) continue;
      for (std::size_t c = 0; c < cand.size(); ++c) ev.candidate_failed[c] += sc.ok[c] ? 0 : 1;
      ev.per_session.push_back(sc.err);
      ev.per_session_dr.push_back(sc.dr_err);
      kept.push_back(order[j]);
      ev.dr_average_sum += sc.dr_err;
      ev.marks += sc.marks;
    }
    ev.fold_maps.push_back(std::move(fit.map));
    ev.fold_scored.push_back(std::move(kept));
    ev.fold_held.push_back(order);
  }
  return ev;
}

// Each candidate's average over the sessions of their mean mark error.
std::vector<double> Averages(const std::vector<std::vector<double>>& errs) {
  const double ns = static_cast<double>(errs.size());
  std::vector<double> average(errs.front().size(), 0.0);
  for (const auto& e : errs) {
    for (std::size_t c = 0; c < e.size(); ++c) average[c] += e[c] / ns;
  }
  return average;
}

// No harm: the reference candidate (without a plan the dead reckoning
// through the first mark kept as it is; with one the particles' path kept
// as it is, RefineWeightOptions::no_harm_start; off for the heading drift)
// is chosen unless another candidate's held-out average is lower by
// `min_z` standard errors of the paired per-session differences (the
// paired z of the reference's excess error over it), and then the lowest of
// those. A margin within the noise of ~20 walks is no reason to move a path
// from the one its user would otherwise have: on ILC F8 the lowest average
// without a plan, 1 % below the dead reckoning's on the fold's own walks,
// refined the held-out walks worse than dead reckoning. One walk that a
// candidate sends 30 m off makes the differences heavy-tailed and their
// standard error large: the rule then keeps the reference, which is the
// direction of no harm (a rule that kept the smallest sigma within one
// standard error of the lowest, tried before, kept the riskiest candidate
// instead). min_z 0: the lowest average (a tie with the reference: the reference).
// (solvers_internal::ChooseNoHarm, shared with the seeded EKF's choice.)
using solvers_internal::ChooseNoHarm;
using solvers_internal::Lowest;
using solvers_internal::PairedZ;

// The sigma's and start's evidence: every candidate's average, the dead
// reckoning's, the failures, and the paired z against the simplest and
// against the no-harm reference (the path kept as it is).
std::vector<std::pair<std::string, double>> CandidateEvidence(const std::vector<Candidate>& cand,
                                                              const FoldEvidence& ev,
                                                              const std::vector<double>& average,
                                                              std::size_t chosen,
                                                              std::size_t reference) {
  const std::size_t nc = cand.size();
  const std::vector<std::vector<double>>& per_session = ev.per_session;
  // How many sessions the chosen candidate placed better than the simplest.
  std::size_t better = 0;
  for (const auto& e : per_session) better += e[chosen] < e[0] ? 1 : 0;
  const double ns = static_cast<double>(per_session.size());
  std::vector<std::pair<std::string, double>> evidence;
  for (std::size_t c = 0; c < nc; ++c) evidence.push_back({cand[c].key, average[c]});
  evidence.push_back({"dead_reckoning", ev.dr_average_sum / ns});
  evidence.push_back({"fold_maps", static_cast<double>(ev.maps)});
  for (std::size_t c = 0; c < nc; ++c) {
    evidence.push_back({"failed " + cand[c].key, static_cast<double>(ev.candidate_failed[c])});
  }
  // Against the smallest sigma (the per-reading noise): the paired z of its
  // excess error over the choice's, and the sessions the choice placed better.
  evidence.push_back({"z_smallest_sigma_vs_chosen", PairedZ(per_session, average, 0, chosen)});
  if (reference < nc) {
    evidence.push_back(
        {"z_kept_as_is_vs_chosen", PairedZ(per_session, average, reference, chosen)});
    // Against the lowest average: how far the rule was from taking it.
    evidence.push_back(
        {"z_kept_as_is_vs_lowest", PairedZ(per_session, average, reference, Lowest(average))});
  }
  evidence.push_back({"sessions_better_than_smallest_sigma", static_cast<double>(better)});
  evidence.push_back({"sessions", static_cast<double>(per_session.size())});
  evidence.push_back({"marks", static_cast<double>(ev.marks)});
  evidence.push_back({"sessions_not_refined", static_cast<double>(ev.failed)});
  // Six significant digits: the fold maps' Ceres sums differ in the last
  // bits between runs on several threads, and a rerun writes the same file.
  for (auto& [key, v] : evidence) v = std::stod(Fmt6(v));
  return evidence;
}

// The heading drift, with the chosen sigma and start, on the same fold maps
// and sessions; off is the chosen candidate's error. Sets r's drift and the
// last choice's result and evidence; a failure leaves the sigma and start as
// chosen.
void ChooseDrift(const std::vector<Track>& tracks, const MapBuilderOptions& build,
                 const Candidate& chosen_cand, std::size_t chosen, const FoldEvidence& ev,
                 const std::vector<double>& drifts, double min_z, RefineChoice* r,
                 ModelChoice* choice) {
  const bool plan = build.walkable != nullptr;
  std::vector<Candidate> with_drift;
  for (double deg : drifts) {
    with_drift.push_back({chosen_cand.sigma_db, chosen_cand.start, Fmt6(deg), deg * kPi / 180.0});
  }
  const std::size_t nd = with_drift.size() + 1;
  std::vector<std::vector<double>> drift_errs;
  std::vector<std::size_t> drift_failed(nd, 0);  // [0], off: in the sigma's evidence
  std::vector<std::vector<Scored>> scored_folds;
  const RefineOptions refine = HeldOutRefineOptions(build);
  try {
    for (std::size_t f = 0; f < ev.fold_maps.size(); ++f) {
      scored_folds.push_back(ScoreFold(tracks, ev.fold_maps[f], ev.fold_scored[f], with_drift, plan,
                                       refine, build.threads));
    }
  } catch (const std::exception& e) {
    choice->chosen = std::string("none: ") + e.what();
    return;
  }
  std::size_t s = 0;
  for (const std::vector<Scored>& scored : scored_folds) {
    for (const Scored& sc : scored) {
      std::vector<double> e = {ev.per_session[s][chosen]};
      for (std::size_t d = 0; d + 1 < nd; ++d) {
        const bool ok = sc.refined && sc.marks > 0 && sc.ok[d];
        // A drift that fails the walk leaves its user the dead reckoning.
        e.push_back(ok ? sc.err[d] : ev.per_session_dr[s]);
        drift_failed[d + 1] += ok ? 0 : 1;
      }
      drift_errs.push_back(std::move(e));
      ++s;
    }
  }
  const std::vector<double> drift_average = Averages(drift_errs);
  // Off unless a drift is better by min_z standard errors (no harm).
  const std::size_t best = ChooseNoHarm(drift_errs, drift_average, 0, min_z);
  std::vector<std::pair<std::string, double>> drift_evidence = {{"off", drift_average[0]}};
  for (std::size_t d = 1; d < nd; ++d) {
    drift_evidence.push_back({with_drift[d - 1].key, drift_average[d]});
  }
  for (std::size_t d = 1; d < nd; ++d) {
    drift_evidence.push_back(
        {"failed " + with_drift[d - 1].key, static_cast<double>(drift_failed[d])});
  }
  drift_evidence.push_back({"z_off_vs_chosen", PairedZ(drift_errs, drift_average, 0, best)});
  std::size_t drift_better = 0;
  for (const auto& e : drift_errs) drift_better += e[best] < e[0] ? 1 : 0;
  drift_evidence.push_back({"sessions_better_than_off", static_cast<double>(drift_better)});
  drift_evidence.push_back({"sessions", static_cast<double>(ev.per_session.size())});
  for (auto& [key, v] : drift_evidence) v = std::stod(Fmt6(v));
  r->heading_drift_rad_per_sqrt_m = best == 0 ? 0.0 : with_drift[best - 1].drift_rad_per_sqrt_m;
  choice->chosen = best == 0 ? "off" : with_drift[best - 1].key;
  choice->evidence = drift_evidence;
}

}  // namespace

RefineChoice ChooseRefineSettings(const std::vector<Track>& tracks, const MapBuilderOptions& build,
                                  const PriorMap& prior, const std::vector<std::string>& set_aside,
                                  const RefineWeightOptions& options,
                                  std::vector<ModelChoice>* choices,
                                  std::vector<FoldMap>* fold_maps) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const bool plan = build.walkable != nullptr;
  const std::vector<Candidate> cand = RefineCandidates(options, plan);
  const std::size_t nc = cand.size();
  const std::vector<double> drifts = DriftCandidates(build, options);
  *choices = DescribeChoices(options, plan, !drifts.empty());
  auto none = [&](const std::string& why) {
    for (ModelChoice& m : *choices) m.chosen = "none: " + why;
    return RefineChoice{};
  };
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
  if (nc == 0) return none("no candidates");
  if (!build.compute_covariance) {
    return none(
        "AP covariances off: a refinement leaves out the map's APs whose sigma it "
        "cannot know");
  }
  if (held.size() < options.min_sessions) {
    return none(std::to_string(held.size()) + " session(s) with two marks or more (" +
                std::to_string(options.min_sessions) + " needed)");
  }
  const FoldEvidence ev = ScoreFolds(tracks, held, aside, build, prior, options, cand);
  if (fold_maps != nullptr) {
    for (std::size_t f = 0; f < ev.fold_maps.size(); ++f) {
      FoldMap fm{ev.fold_maps[f], {}};
      for (std::size_t i : ev.fold_held[f]) fm.held_out.push_back(tracks[i].id);
      fold_maps->push_back(std::move(fm));
    }
  }
  const std::size_t sessions = ev.per_session.size();
  if (sessions < options.min_sessions) {
    return none(std::to_string(sessions) + " held-out session(s) refined (" +
                std::to_string(options.min_sessions) + " needed; " + std::to_string(ev.maps) +
                " of " + std::to_string(options.folds) + " fold maps usable, " +
                std::to_string(ev.failed) + " session(s) refined by no candidate)");
  }
  const std::vector<double> average = Averages(ev.per_session);
  // The no-harm reference: with a plan the particles' path kept as it is,
  // without one the dead reckoning kept as it is (without either, as with
  // try_particle_start off, the lowest average).
  std::size_t reference = nc;
  for (std::size_t c = 0; c < nc; ++c) {
    if (cand[c].start == (plan ? options.no_harm_start + kStartAsIs
                               : std::string(LandmarkMap::kRefineDeadReckoningAsIs))) {
      reference = c;
    }
  }
  const std::size_t chosen = ChooseNoHarm(ev.per_session, average, reference, options.no_harm_z);
  RefineChoice r;
  r.rssi_sigma_db = cand[chosen].sigma_db;
  // Without a plan the map records a start only when it is the dead
  // reckoning (LandmarkMap::RefineChosenWithPlan).
  const std::string start = cand[chosen].start.empty() ? "lowest-cost" : cand[chosen].start;
  if (plan || IsKeptAsIs(start)) r.start = start;
  const auto evidence = CandidateEvidence(cand, ev, average, chosen, reference);
  for (ModelChoice& m : *choices) m.evidence = evidence;
  std::ostringstream text;
  text << r.rssi_sigma_db;
  (*choices)[0].chosen = text.str();
  (*choices)[1].chosen = start;
  if (!drifts.empty() && IsKeptAsIs(cand[chosen].start)) {
    r.heading_drift_rad_per_sqrt_m = 0.0;
    choices->back().chosen = "off: the start is kept as it is (no local solve to drift)";
  } else if (!drifts.empty()) {
    ChooseDrift(tracks, build, cand[chosen], chosen, ev, drifts, options.no_harm_z, &r,
                &choices->back());
  }
  return r;
}

}  // namespace iloc
