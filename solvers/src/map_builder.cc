// The offline solver: its options, summary and BuildMap (the rounds that set
// aside what does not fit, and the heading drift's choice). The builder that
// one round runs is map_builder_internal.h and map_builder_{problem,solve,
// results}.cc.

#include "iloc/solvers/map_builder.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <unordered_map>
#include <unordered_set>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>

#include "iloc/factors/odometry_factor.h"
#include "iloc/factors/position_prior_factor.h"
#include "iloc/factors/prior_factors.h"
#include "iloc/factors/range_factor.h"
#include "iloc/factors/rssi_factor.h"
#include "iloc/factors/walkable_factor.h"
#include "iloc/core/angles.h"
#include "iloc/filters/landmark_init.h"
#include "iloc/solvers/refine.h"
#include "iloc/solvers/solver_options.h"
#include "iloc/radio/path_loss.h"
#include "map_builder_internal.h"
#include "piecewise_path.h"

namespace iloc {

// ---------------------------------------------------------------- small API

AnchorPolicy AnchorPolicy::Parse(const std::string& text) {
  AnchorPolicy p;
  if (text == "none") {
    p.kind = kNone;
  } else if (text == "all") {
    p.kind = kAll;
  } else if (text == "first") {
    p.kind = kFirst;
  } else if (text == "first-last") {
    p.kind = kFirstLast;
  } else if (text.rfind("every:", 0) == 0) {
    p.kind = kEvery;
    try {
      std::size_t used = 0;
      p.every = std::stoi(text.substr(6), &used);
      if (used != text.size() - 6 || p.every < 1) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw std::invalid_argument("anchors: '" + text + "': K in every:K must be an integer >= 1");
    }
  } else {
    throw std::invalid_argument("anchors: '" + text +
                                "' is not one of none|all|first|first-last|every:K");
  }
  return p;
}

MapBuilderOptions BuildMapDefaults() {
  MapBuilderOptions o;
  o.choose_heading_drift = true;
  o.choose_refine_rssi_sigma = true;
  return o;
}

std::string AnchorPolicy::ToString() const {
  switch (kind) {
    case kNone:
      return "none";
    case kAll:
      return "all";
    case kFirst:
      return "first";
    case kFirstLast:
      return "first-last";
    case kEvery:
      return "every:" + std::to_string(every);
  }
  return "all";
}

bool AnchorPolicy::IsAnchor(std::size_t i, std::size_t n) const {
  switch (kind) {
    case kNone:
      return false;
    case kAll:
      return true;
    case kFirst:
      return i == 0;
    case kFirstLast:
      return i == 0 || i + 1 == n;
    case kEvery:
      return i % static_cast<std::size_t>(every) == 0;
  }
  return false;
}

bool PriorMap::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = "PriorMap: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(covariance_scale)) return fail("covariance_scale must be finite and > 0");
  if (!positive(loss_scale)) return fail("loss_scale must be finite and > 0");
  if (!(max_ap_sigma_m > 0)) return fail("max_ap_sigma_m must be > 0");
  if (!(std::isfinite(release_min_move_m) && release_min_move_m >= 0)) {
    return fail("release_min_move_m must be finite and >= 0");
  }
  if (!positive(release_mahalanobis2)) return fail("release_mahalanobis2 must be finite and > 0");
  return true;
}

bool MapBuilderOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = "MapBuilderOptions: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  // The map file's bounds for refine_rssi_sigma_db: 1000 dB is the WiFi
  // ignored already, and no receiver reports to a tenth of a dB.
  if (!(rssi_sigma_db >= 0.1 && rssi_sigma_db <= 1000)) {
    return fail("rssi_sigma_db must be within [0.1, 1000] dB");
  }
  if (!IsRefineStartName(refine_start_from)) {
    return fail(
        "refine_start_from must be empty, 'particles+plan' or 'particles+plan+wifi', "
        "either optionally followed by '" +
        std::string(kStartAsIs) + "', or '" + LandmarkMap::kRefineDeadReckoningAsIs + "'");
  }
  if (!positive(range_sigma_m)) return fail("range_sigma_m must be > 0");
  if (loss != Loss::kNone && !positive(loss_scale)) return fail("loss_scale must be > 0");
  if (!positive(path_loss_a_sigma_db)) return fail("path_loss_a_sigma_db must be > 0");
  if (!(gamma_min > 0 && gamma_min < gamma_max) || !std::isfinite(gamma_max)) {
    return fail("need 0 < gamma_min < gamma_max, finite");
  }
  if (!std::isfinite(initial_path_loss.a_dbm) || !std::isfinite(initial_path_loss.gamma)) {
    return fail("initial_path_loss must be finite");
  }
  if (!(initial_path_loss.gamma > 0)) {
    return fail("initial_path_loss.gamma must be > 0 (a path-loss exponent)");
  }
  if (!fixed_path_loss &&
      (initial_path_loss.gamma < gamma_min || initial_path_loss.gamma > gamma_max)) {
    std::ostringstream m;
    m << "initial_path_loss.gamma (" << initial_path_loss.gamma
      << ") must be within [gamma_min, gamma_max] = [" << gamma_min << ", " << gamma_max
      << "], where its prior keeps an estimated exponent (or fixed_path_loss)";
    return fail(m.str());
  }
  if (!positive(device_offset_sigma_db)) return fail("device_offset_sigma_db must be > 0");
  if (!positive(heading_bias_sigma_radians)) return fail("heading_bias_sigma_radians must be > 0");
  if (!(heading_drift_sigma_rad_per_sqrt_m >= 0) ||
      !std::isfinite(heading_drift_sigma_rad_per_sqrt_m)) {
    return fail("heading_drift_sigma_rad_per_sqrt_m must be finite and >= 0");
  }
  if (heading_drift_sigma_rad_per_sqrt_m > 0 && !estimate_heading_bias) {
    return fail(
        "heading_drift_sigma_rad_per_sqrt_m needs estimate_heading_bias (the drift turns the "
        "bias)");
  }
  if (!positive(step_scale_sigma)) return fail("step_scale_sigma must be > 0");
  if (reseed_rounds < -1) return fail("reseed_rounds must be >= 0, or -1 (auto)");
  if (!(reseed_min_gain >= 0) || !std::isfinite(reseed_min_gain)) {
    return fail("reseed_min_gain must be finite and >= 0");
  }
  if (!positive(range_scale_sigma) || !positive(range_offset_sigma_m)) {
    return fail("range_scale_sigma and range_offset_sigma_m must be > 0");
  }
  if (!positive(anchor_sigma_m)) return fail("anchor_sigma_m must be > 0");
  if (walkable != nullptr && !positive(walkable_sigma_m))
    return fail("walkable_sigma_m must be > 0");
  if (!positive(fix_loss_scale)) return fail("fix_loss_scale must be > 0");
  if (!positive(start_sigma_m)) return fail("start_sigma_m must be > 0");
  if (!positive(start_heading_sigma_radians))
    return fail("start_heading_sigma_radians must be > 0");
  if (!(min_spread_m >= 0)) return fail("min_spread_m must be >= 0");
  if (min_readings < 1) return fail("min_readings must be >= 1");
  if (coarse_to_fine && !(coarse_sigma_factor >= 1))
    return fail("coarse_sigma_factor must be >= 1");
  if (max_iterations < 1 || max_iterations > 100000) {
    return fail("max_iterations must be in [1, 100000]");
  }
  if (!(function_tolerance > 0 && function_tolerance < 1)) {
    return fail("function_tolerance must be in (0, 1)");
  }
  if (threads < 1) return fail("threads must be >= 1");
  if (!positive(max_prior_sigmas)) return fail("max_prior_sigmas must be > 0");
  if (!positive(max_ap_sigma_m)) return fail("max_ap_sigma_m must be > 0");
  if (!positive(max_median_residual_sigmas)) return fail("max_median_residual_sigmas must be > 0");
  if (max_set_aside_rounds < 0) return fail("max_set_aside_rounds must be >= 0");
  if (!(max_set_aside_fraction >= 0 && max_set_aside_fraction < 1)) {
    return fail("max_set_aside_fraction must be in [0, 1)");
  }
  if (!(refine_disagreement_factor >= 0 && std::isfinite(refine_disagreement_factor) &&
        refine_disagreement_margin_m >= 0 && std::isfinite(refine_disagreement_margin_m))) {
    return fail("refine_disagreement_factor and refine_disagreement_margin_m must be finite, >= 0");
  }
  if (!(min_plausible_step_scale > 0 && min_plausible_step_scale < 1 &&
        max_plausible_step_scale > 1 && std::isfinite(max_plausible_step_scale))) {
    return fail("need 0 < min_plausible_step_scale < 1 < max_plausible_step_scale, finite");
  }
  if (choose_heading_drift && !(std::isfinite(auto_heading_drift_sigma_rad_per_sqrt_m) &&
                                auto_heading_drift_sigma_rad_per_sqrt_m > 0)) {
    return fail("auto_heading_drift_sigma_rad_per_sqrt_m must be finite and > 0");
  }
  if (choose_path_loss && fixed_path_loss) {
    return fail("choose_path_loss and fixed_path_loss exclude each other");
  }
  if ((choose_heading_drift || choose_path_loss || choose_device_offsets) &&
      !(holdout_folds >= 2 && holdout_folds <= 100 && holdout_block_s >= 0.1 &&
        holdout_block_s <= 1e6)) {
    return fail("need holdout_folds in [2, 100] and holdout_block_s in [0.1, 1e6] s");
  }
  if (!(std::isfinite(loosen_prior_factor) && loosen_prior_factor >= 1)) {
    return fail("loosen_prior_factor must be finite and >= 1");
  }
  return true;
}

Eigen::Vector2d RefinedTrack::PositionAt(TimeNs t) const {
  if (!kept_path_t_ns.empty() && t >= kept_path_t_ns.front()) {
    return internal::PathAt(kept_path_t_ns, kept_path_xy_m, t);
  }
  if (node_t_ns.empty()) return Eigen::Vector2d::Zero();
  double w;
  const std::size_t j = internal::Bracket(node_t_ns, t, &w);
  if (j == 0) return node_xy_m.front();
  if (j >= node_t_ns.size()) return node_xy_m.back();
  // Between nodes i = j - 1 and j: the dead reckoning's shape, bent by the
  // correction that closes it onto both nodes.
  const std::size_t i = j - 1;
  const Eigen::Vector2d d0 = internal::PathAt(dr_t_ns, dr_path_xy_m, node_t_ns[i]);
  const Eigen::Vector2d d1 = internal::PathAt(dr_t_ns, dr_path_xy_m, node_t_ns[j]);
  const Eigen::Vector2d dt = internal::PathAt(dr_t_ns, dr_path_xy_m, t);
  const Eigen::Rotation2Dd R(heading_bias_radians);
  const Eigen::Vector2d shape = step_scale * (R * (dt - d0));
  const Eigen::Vector2d closure = node_xy_m[j] - node_xy_m[i] - step_scale * (R * (d1 - d0));
  return node_xy_m[i] + shape + w * closure;
}

Eigen::Vector2d RefinedTrack::DeadReckoningAt(TimeNs t) const {
  if (node_t_ns.empty() || dr_t_ns.empty()) return Eigen::Vector2d::Zero();
  const Eigen::Vector2d start = internal::PathAt(dr_t_ns, dr_path_xy_m, node_t_ns.front());
  return internal::PathAt(dr_t_ns, dr_path_xy_m, t) - start + dr_node_xy_m.front();
}

bool MapBuildSummary::IsSolutionUsable() const {
  return message.empty() && fine.IsSolutionUsable() && std::isfinite(final_cost);
}

std::size_t MapBuildSummary::iterations() const {
  if (start_kept_unsolved) return 0;
  std::size_t n = 0;
  for (const ceres::Solver::Summary* stage : {&coarse, &fine}) {
    if (!stage->iterations.empty()) n += stage->iterations.size() - 1;
  }
  return n;
}

std::string MapBuildSummary::BriefReport() const {
  std::ostringstream s;
  s << "iloc map build: " << sessions << " sessions, " << aps << " APs, " << poses << " poses, "
    << residuals << " residuals; cost " << initial_cost << " -> " << final_cost << " in "
    << iterations() << " iterations, " << solve_seconds << " s; gauge: " << gauge << "; "
    << (IsSolutionUsable() ? "usable" : "NOT usable: " + message);
  return s.str();
}

std::string MapBuildSummary::FullReport() const {
  std::ostringstream s;
  s << BriefReport() << "\n"
    << "residuals: " << rssi_residuals << " radio, " << odometry_residuals << " odometry, "
    << anchor_residuals << " anchors/priors; " << readings_dropped
    << " readings of dropped landmarks\n"
    << "covariance: " << covariance << " (" << covariance_seconds << " s)\n";
  if (map_readings > 0) s << "readings of the prior map's landmarks: " << map_readings << "\n";
  for (const std::string& w : warnings) s << "warning: " << w << "\n";
  if (!coarse.iterations.empty()) s << "--- coarse stage ---\n" << coarse.FullReport() << "\n";
  s << "--- fine stage ---\n" << fine.FullReport();
  return s.str();
}

// ---------------------------------------------------------------- solver

namespace {

using builder_internal::Builder;
using builder_internal::Holdout;
using builder_internal::kSessionPriorName;
using builder_internal::Outlier;
using builder_internal::SetAside;
using builder_internal::Vec2;

// One round's actions on what did not fit.
struct RoundActions {
  std::vector<std::size_t> loosen_now;  // indices into the outliers: priors to loosen
  std::vector<std::pair<std::string, std::string>> sessions_out;  // id, why
  std::vector<const Outlier*> aps_out;
};

RoundActions Triage(const std::vector<Outlier>& out, const SetAside& aside,
                    const std::vector<Track>& tracks) {
  // What to do with what does not fit: loosen priors the data contradicts
  // (once per prior), set aside every AP out, then the worst session out.
  RoundActions next;
  std::vector<std::size_t>& loosen_now = next.loosen_now;
  std::vector<const Outlier*>& aps_out = next.aps_out;
  std::vector<std::pair<std::string, std::string>>& sessions_out = next.sessions_out;
  const Outlier* worst_session = nullptr;
  const Outlier* worst_device = nullptr;
  std::vector<const Outlier*> implausible;
  // A session whose step scale is implausible goes whatever its priors:
  // loosening them would only cost a round.
  std::set<std::string> implausible_ids;
  for (const Outlier& o : out) {
    if (o.kind == Outlier::kSessionImplausible) implausible_ids.insert(o.id);
  }
  for (const Outlier& o : out) {
    switch (o.kind) {
      case Outlier::kSessionPrior:
        if (implausible_ids.count(o.id) > 0) break;
        if (aside.loosen.count(o.id) == 0 || aside.loosen.at(o.id)[o.prior] == 1.0) {
          loosen_now.push_back(static_cast<std::size_t>(&o - out.data()));
          break;
        }
        [[fallthrough]];
      case Outlier::kSessionFit:
        if (worst_session == nullptr || o.score > worst_session->score) worst_session = &o;
        break;
      case Outlier::kSessionImplausible:
        implausible.push_back(&o);
        break;
      case Outlier::kAp:
        aps_out.push_back(&o);
        break;
      case Outlier::kDevice:
        if (worst_device == nullptr || o.score > worst_device->score) worst_device = &o;
        break;
    }
  }
  // Sessions to set aside this round: the worst one, or a bad device's.
  // An absurd AP raises every session's residuals: sessions wait for the
  // APs to go.
  if (loosen_now.empty() && aps_out.empty() && !implausible.empty()) {
    for (const Outlier* o : implausible) sessions_out.push_back({o->id, o->reason});
  } else if (loosen_now.empty() && aps_out.empty() && worst_session != nullptr) {
    sessions_out.push_back({worst_session->id, worst_session->reason});
  } else if (loosen_now.empty() && aps_out.empty() && worst_device != nullptr) {
    for (const Track& t : tracks) {
      if (t.device == worst_device->id && aside.sessions.count(t.id) == 0) {
        sessions_out.push_back({t.id, "its device does not fit: " + worst_device->reason});
      }
    }
  }
  return next;
}

// What was set aside or loosened is said where a reader looks.
void WarnOfWhatWasSetAside(const std::vector<LoosenedPrior>& loosened,
                           const std::vector<ExcludedSession>& excluded_sessions,
                           const std::vector<DroppedLandmark>& excluded_aps,
                           std::vector<std::string>* warnings) {
  // What was set aside or loosened is said where a reader looks.
  for (const LoosenedPrior& lp : loosened) {
    std::ostringstream w;
    w << "session '" << lp.session << "': its " << lp.what << " prior was loosened (estimate "
      << lp.value << ", " << lp.sigmas << " sigma of the prior; sigma " << lp.sigma_from << " -> "
      << lp.sigma_to << ")";
    warnings->push_back(w.str());
  }
  if (!excluded_sessions.empty()) {
    warnings->push_back(std::to_string(excluded_sessions.size()) +
                        " session(s) set aside, not fitting (excluded_sessions); first: " +
                        excluded_sessions.front().reason);
  }
  if (!excluded_aps.empty()) {
    warnings->push_back(std::to_string(excluded_aps.size()) +
                        " AP(s) set aside, not fitting (excluded_aps); first '" +
                        excluded_aps.front().id + "': " + excluded_aps.front().reason);
  }
}

// Solves, setting aside what does not fit (MapBuilderOptions::
// set_aside_outliers); *final_aside (when given) gets what the returned
// result left out.
MapBuildResult SolveSettingAside(const std::vector<Track>& tracks, const MapBuilderOptions& options,
                                 const PriorMap& prior, SetAside* final_aside = nullptr) {
  SetAside aside, previous_aside;
  std::vector<ExcludedSession> excluded_sessions;
  std::vector<DroppedLandmark> excluded_aps;
  std::vector<LoosenedPrior> loosened;
  std::set<std::string> session_ids;
  for (const Track& t : tracks) session_ids.insert(t.id);
  std::size_t aps_in_first_solve = 0;
  MapBuildResult previous;  // the last round's result, with what it set aside
  for (int round = 0;; ++round) {
    Builder builder(tracks, options, prior, aside, nullptr);
    MapBuildResult r;
    if (round == 0) {
      r = builder.Run();
      aps_in_first_solve = r.summary.aps;
    } else {
      try {
        r = builder.Run();
      } catch (const std::invalid_argument& e) {
        // What is left cannot be solved (no gauge, nothing to solve): the
        // previous round's result, not usable, and why.
        MapBuildResult p = std::move(previous);
        if (final_aside != nullptr) *final_aside = previous_aside;
        p.summary.message += std::string(p.summary.message.empty() ? "" : " ") +
                             "(setting aside what did not fit would leave a problem that cannot "
                             "be solved: " +
                             e.what() + ")";
        p.summary.rounds = static_cast<std::size_t>(round);
        return p;
      }
    }
    const std::vector<Outlier>& out = builder.outliers();
    const RoundActions next = Triage(out, aside, tracks);
    const std::vector<std::size_t>& loosen_now = next.loosen_now;
    const std::vector<std::pair<std::string, std::string>>& sessions_out = next.sessions_out;
    const std::vector<const Outlier*>& aps_out = next.aps_out;
    const bool act = !loosen_now.empty() || !sessions_out.empty() || !aps_out.empty();
    std::string too_little, first;  // first: the first session's reason
    const double keep = 1.0 - options.max_set_aside_fraction;
    if (!sessions_out.empty() &&
        static_cast<double>(session_ids.size() - aside.sessions.size() - sessions_out.size()) <
            keep * static_cast<double>(session_ids.size())) {
      too_little = "setting aside " + std::to_string(aside.sessions.size() + sessions_out.size()) +
                   " of " + std::to_string(session_ids.size()) + " session(s) would leave too few";
      first = sessions_out.front().second;
    }
    if (too_little.empty() && !aps_out.empty() &&
        static_cast<double>(excluded_aps.size() + aps_out.size()) >
            options.max_set_aside_fraction * static_cast<double>(aps_in_first_solve)) {
      too_little = "setting aside " + std::to_string(excluded_aps.size() + aps_out.size()) +
                   " of " + std::to_string(aps_in_first_solve) + " AP(s) would leave too few";
    }
    const bool stop = !options.set_aside_outliers || !act ||
                      round >= options.max_set_aside_rounds || !r.summary.fine.IsSolutionUsable() ||
                      !too_little.empty();
    if (stop) {
      if (!too_little.empty() && !r.summary.message.empty()) {
        // The first's reason, unless the message says it already (one
        // session refined: the message is its reason).
        const bool said = first.empty() || r.summary.message.find(first) != std::string::npos;
        r.summary.message += " (" + too_little + (said ? "" : "; the first: " + first) +
                             ": nothing more is set aside)";
      } else if (act && round >= options.max_set_aside_rounds && !r.summary.message.empty()) {
        r.summary.message +=
            " (still, after " + std::to_string(round) + " round(s) of setting aside)";
      }
      WarnOfWhatWasSetAside(loosened, excluded_sessions, excluded_aps, &r.summary.warnings);
      r.excluded_sessions = std::move(excluded_sessions);
      r.excluded_aps = std::move(excluded_aps);
      r.loosened = std::move(loosened);
      r.summary.rounds = static_cast<std::size_t>(round) + 1;
      if (final_aside != nullptr) *final_aside = aside;
      return r;
    }
    previous = std::move(r);
    previous_aside = aside;
    previous.excluded_sessions = excluded_sessions;
    previous.excluded_aps = excluded_aps;
    previous.loosened = loosened;
    for (std::size_t k : loosen_now) {
      const Outlier& o = out[k];
      aside.loosen.emplace(o.id, Vec2{1.0, 1.0}).first->second[o.prior] =
          options.loosen_prior_factor;
      LoosenedPrior lp;
      lp.session = o.id;
      lp.what = kSessionPriorName[o.prior];
      lp.value = o.value;
      lp.sigmas = o.score;
      lp.sigma_from = o.prior_sigma;  // not loosened before: the prior's own sigma
      lp.sigma_to = o.prior_sigma * options.loosen_prior_factor;
      loosened.push_back(lp);
    }
    for (const auto& [id, why] : sessions_out) {
      aside.sessions.insert(id);
      excluded_sessions.push_back({id, why});
    }
    for (const Outlier* o : aps_out) {
      aside.aps.insert(o->id);
      excluded_aps.push_back({o->id, o->readings, o->reason, "path_loss_does_not_fit"});
    }
  }
}

}  // namespace

namespace {

// Two models of the same data, each solved holdout_folds times with
// alternate blocks of every walk's radio readings left out; the held-out
// readings' robust cost at each solution, paired per block.
struct HeldOutComparison {
  bool usable[2] = {true, true};
  double cost_per_reading[2] = {0, 0};  // over the blocks both scored
  std::size_t blocks = 0, readings = 0;
  double z = 0;  // mean (simpler − richer) per block over its standard error
  bool scored = false;
  int solves = 0, unconverged = 0;  // held-out solves, and those stopped at their cap
};

// A model is scored at its solution: the held-out solves get this many times
// the full solve's iteration cap (Ceres stops at convergence, so a solve that
// converges costs no more), since a comparison of two solves stopped part way
// compares where each happened to stop.
constexpr int kHeldOutIterationFactor = 10;
int HeldOutIterations(const MapBuilderOptions& o) {
  return std::min(100000, kHeldOutIterationFactor * o.max_iterations);
}

HeldOutComparison CompareByHeldOutReadings(const std::vector<Track>& tracks, const PriorMap& prior,
                                           const SetAside& aside, const MapBuilderOptions& simpler,
                                           const MapBuilderOptions& richer) {
  HeldOutComparison cmp;
  Builder::BlockCosts blocks[2];
  const MapBuilderOptions* models[2] = {&simpler, &richer};
  for (int c = 0; c < 2; ++c) {
    MapBuilderOptions o = *models[c];
    o.compute_covariance = false;
    o.record_convergence = false;
    o.max_iterations = HeldOutIterations(o);
    for (int fold = 0; fold < o.holdout_folds && cmp.usable[c]; ++fold) {
      const Holdout h{static_cast<TimeNs>(o.holdout_block_s * 1e9), o.holdout_folds, fold};
      try {
        Builder b(tracks, o, prior, aside, &h);
        const MapBuildResult fit = b.Run();
        cmp.usable[c] = fit.summary.fine.IsSolutionUsable();
        ++cmp.solves;
        // Stopped at the cap (a failed solve is not usable, said apart).
        if (cmp.usable[c] && !fit.summary.converged) ++cmp.unconverged;
        blocks[c].insert(b.held_out_blocks().begin(), b.held_out_blocks().end());
      } catch (const std::invalid_argument&) {
        cmp.usable[c] = false;
      }
    }
  }
  std::vector<double> d;
  double sum[2] = {0, 0};
  for (const auto& [key, v] : blocks[0]) {
    const auto it = blocks[1].find(key);
    if (it == blocks[1].end()) continue;
    d.push_back(v.second - it->second.second);
    sum[0] += v.second;
    sum[1] += it->second.second;
    cmp.readings += v.first;
  }
  cmp.blocks = d.size();
  double mean = 0, se = 0;
  for (double x : d) mean += x / static_cast<double>(d.size());
  if (d.size() >= 2) {
    double var = 0;
    for (double x : d) var += (x - mean) * (x - mean) / static_cast<double>(d.size() - 1);
    se = std::sqrt(var / static_cast<double>(d.size()));
  }
  cmp.scored = cmp.usable[0] && cmp.usable[1] && d.size() >= 2;
  cmp.z = cmp.scored && se > 0 ? mean / se : 0.0;
  const double per = cmp.readings > 0 ? 1.0 / static_cast<double>(cmp.readings) : 0.0;
  for (int c = 0; c < 2; ++c) {
    cmp.cost_per_reading[c] =
        cmp.usable[c] ? sum[c] * per : std::numeric_limits<double>::infinity();
  }
  return cmp;
}

// One model choice by held-out readings between a simpler and a richer
// model (the same data, the same set-aside readings): the richer is kept
// only when its held-out cost is lower by more than two standard errors of
// the paired per-block difference (the simpler model unless the data ask
// for more). `*r` was solved with candidate `solved` (0 simpler, 1 richer)
// and `*aside` is what that solve set aside; when the other is chosen it is
// solved again with every reading, and on success *r, *aside and *options
// become its. What the choice warns goes to `warnings`, not into *r, which a
// later choice may replace.
struct Candidate {
  std::string name;
  MapBuilderOptions options;
  std::string detail = "";  // said after its name in the criterion
};

ModelChoice ChooseByHeldOutReadings(const std::vector<Track>& tracks, const PriorMap& prior,
                                    const std::string& model, const std::string& what,
                                    const Candidate& simpler, const Candidate& richer, int solved,
                                    MapBuilderOptions* options, SetAside* aside, MapBuildResult* r,
                                    std::vector<std::string>* warnings) {
  const Candidate* cand[2] = {&simpler, &richer};
  const HeldOutComparison cmp =
      CompareByHeldOutReadings(tracks, prior, *aside, simpler.options, richer.options);
  int chosen = cmp.scored ? (cmp.z > 2.0 ? 1 : 0) : solved;
  ModelChoice m;
  m.model = model;
  std::ostringstream criterion;
  criterion << "held-out readings: alternate blocks of " << simpler.options.holdout_block_s
            << " s of each walk left out (" << simpler.options.holdout_folds
            << " folds), each model scored by their robust cost at its solution (solved with "
            << kHeldOutIterationFactor << " times the iteration cap, to convergence); "
            << richer.name << richer.detail << " only when lower than " << simpler.name
            << " by more than 2 standard errors of the paired per-block difference";
  m.criterion = criterion.str();
  m.evidence = {{simpler.name, cmp.cost_per_reading[0]},
                {richer.name, cmp.cost_per_reading[1]},
                {"blocks", static_cast<double>(cmp.blocks)},
                {"readings", static_cast<double>(cmp.readings)},
                {"z", cmp.z},
                {"held_out_solves", static_cast<double>(cmp.solves)},
                {"held_out_solves_unconverged", static_cast<double>(cmp.unconverged)}};
  if (cmp.unconverged > 0) {
    std::ostringstream cap;
    cap << what << ": " << cmp.unconverged << " of " << cmp.solves
        << " held-out solves stopped at their iteration cap (" << HeldOutIterations(simpler.options)
        << ") before converging: the choice compares unfinished solves (--max-iterations)";
    warnings->push_back(cap.str());
  }
  if (!cmp.scored) {
    std::ostringstream shortest;  // "20", not std::to_string's "20.000000"
    shortest << 2 * simpler.options.holdout_block_s;
    warnings->push_back(
        what +
        ": no choice could be made (a candidate's held-out solve was not usable, or fewer than "
        "two blocks were scored by both: walks shorter than " +
        shortest.str() + " s?); " + cand[solved]->name + " kept");
  } else if (chosen != solved) {
    SetAside other_aside;
    MapBuildResult other;
    std::string failed;
    bool threw = false, usable = false;
    try {
      other = SolveSettingAside(tracks, cand[chosen]->options, prior, &other_aside);
      usable = other.summary.IsSolutionUsable();
      if (!usable) failed = other.summary.message;
    } catch (const std::invalid_argument& e) {
      failed = e.what();
      threw = true;
    }
    // Taken when usable, or when the one it would replace is not either.
    if (!threw && (usable || !r->summary.IsSolutionUsable())) {
      *r = std::move(other);
      *aside = std::move(other_aside);
      *options = cand[chosen]->options;
    } else {
      warnings->push_back(what + ": " + cand[chosen]->name + " predicted the held-out readings " +
                          (chosen == 1 ? "better" : "as well") +
                          ", but its solve with every reading was not usable (" + failed + "); " +
                          cand[solved]->name + " kept");
      chosen = solved;
    }
  }
  m.chosen = cand[chosen]->name;
  return m;
}

// BuildMap without the refine weight's choice: the path-loss model, the
// device offsets, then the heading drift, each chosen by held-out readings
// when asked, each on the models chosen before it. First the data with the
// most flexible path loss and offsets and drift off, setting aside what
// does not fit: that also fixes what the candidates leave out, so they are
// scored on the same readings. `*chosen` gets the options the map was
// solved with.
MapBuildResult BuildMapChoosingModels(const std::vector<Track>& tracks,
                                      const MapBuilderOptions& options, const PriorMap& prior,
                                      MapBuilderOptions* chosen) {
  const bool rssi = !tracks.empty() && tracks.front().kind == MeasurementKind::kRssi;
  // Against a held map (refine) per-AP holds the map's pairs: it is then
  // not the richer model, and neither are the offsets of the devices it
  // knows, so neither is chosen there.
  const bool path_loss =
      options.choose_path_loss && rssi && !options.fixed_path_loss && !prior.hold;
  const bool offsets_asked =
      options.choose_device_offsets && rssi && options.estimate_device_offsets && !prior.hold;
  const bool drift = options.choose_heading_drift && options.estimate_heading_bias;
  *chosen = options;
  if (!path_loss && !offsets_asked && !drift) return SolveSettingAside(tracks, options, prior);
  MapBuilderOptions base = options;
  if (path_loss) base.per_ap_path_loss = true;
  if (drift) base.heading_drift_sigma_rad_per_sqrt_m = 0.0;
  SetAside aside;
  MapBuildResult r = SolveSettingAside(tracks, base, prior, &aside);
  // The devices of the sessions the solve kept and placed. One device: its
  // offset and the APs' common level are one unknown, which only the
  // priors divide; nothing held out can tell the models apart, and models
  // says so.
  std::set<std::string> left_out(r.unplaced_sessions.begin(), r.unplaced_sessions.end());
  for (const ExcludedSession& e : r.excluded_sessions) left_out.insert(e.id);
  std::set<std::string> devices;
  for (const Track& t : tracks) {
    if (!left_out.count(t.id)) devices.insert(t.device);
  }
  const bool offsets = offsets_asked && devices.size() >= 2;
  std::optional<ModelChoice> one_device;
  if (offsets_asked && !offsets) {
    std::ostringstream why;
    why << "not chosen: one device, whose offset and the APs' common level are one unknown "
        << "(only the priors divide them: the offset 0 +- " << options.device_offset_sigma_db
        << " dB, each A " << options.initial_path_loss.a_dbm << " +- "
        << options.path_loss_a_sigma_db << " dB)";
    one_device = ModelChoice{
        "device_offsets", "on", why.str(), {{"devices", static_cast<double>(devices.size())}}};
  }
  std::vector<ModelChoice> models;
  std::vector<std::string> warnings;
  if (path_loss) {
    Candidate shared{"shared", base};
    shared.options.per_ap_path_loss = false;
    models.push_back(ChooseByHeldOutReadings(tracks, prior, "path_loss", "path loss", shared,
                                             {"per-ap", base}, 1, &base, &aside, &r, &warnings));
  }
  if (offsets) {
    Candidate none{"off", base};
    none.options.estimate_device_offsets = false;
    models.push_back(ChooseByHeldOutReadings(tracks, prior, "device_offsets", "device offsets",
                                             none, {"on", base}, 1, &base, &aside, &r, &warnings));
  } else if (one_device) {
    models.push_back(*one_device);
  }
  if (drift) {
    Candidate on{"on", base};
    on.options.heading_drift_sigma_rad_per_sqrt_m = base.auto_heading_drift_sigma_rad_per_sqrt_m;
    std::ostringstream size;
    size << " (" << on.options.heading_drift_sigma_rad_per_sqrt_m * 180.0 / kPi
         << " deg per sqrt(m))";
    on.detail = size.str();
    models.push_back(ChooseByHeldOutReadings(tracks, prior, "heading_drift", "heading drift",
                                             {"off", base}, on, 0, &base, &aside, &r, &warnings));
  }
  r.summary.models.insert(r.summary.models.begin(), models.begin(), models.end());
  r.summary.warnings.insert(r.summary.warnings.end(), warnings.begin(), warnings.end());
  *chosen = base;
  return r;
}

}  // namespace

MapBuildResult BuildMap(const std::vector<Track>& tracks, const MapBuilderOptions& options,
                        const PriorMap& prior) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  MapBuilderOptions chosen_models;
  MapBuildResult r = BuildMapChoosingModels(tracks, options, prior, &chosen_models);
  // How much the map's WiFi weighs in a refinement against it: chosen by
  // held-out marks on these sessions (solvers/refine.h), recorded in the map.
  const bool rssi = !tracks.empty() && tracks.front().kind == MeasurementKind::kRssi;
  if (options.choose_refine_rssi_sigma && rssi && !prior.hold && r.summary.IsSolutionUsable()) {
    // The fold maps as the map was solved: the models chosen above.
    const MapBuilderOptions& build = chosen_models;
    std::vector<std::string> aside;
    for (const ExcludedSession& e : r.excluded_sessions) aside.push_back(e.id);
    for (const std::string& id : r.unplaced_sessions) aside.push_back(id);
    std::vector<ModelChoice> choices;
    RefineChoice chosen;
    try {
      chosen = ChooseRefineSettings(tracks, build, prior, aside, {}, &choices, &r.fold_maps);
    } catch (const std::exception& e) {
      // An optional step: the map stands without it.
      r.fold_maps.clear();
      choices = {{"refine_rssi_sigma_db", std::string("none: ") + e.what(), "", {}}};
      choices.push_back({"refine_start", choices.front().chosen, "", {}});
      if (options.estimate_heading_bias &&
          !RefineWeightOptions().heading_drift_candidates_deg.empty()) {
        choices.push_back({"refine_heading_drift", choices.front().chosen, "", {}});
      }
    }
    // Too few marked sessions is not a fault (a note in models); a choice
    // that failed on enough of them is.
    const bool failed =
        chosen.rssi_sigma_db <= 0 &&
        choices.front().chosen.find("session(s) with two marks or more") == std::string::npos;
    if (failed) {
      r.summary.warnings.push_back("refine settings: no choice could be made (" +
                                   choices.front().chosen + ")");
    }
    if (chosen.rssi_sigma_db > 0) {
      r.map.refine_rssi_sigma_db = chosen.rssi_sigma_db;
      r.map.refine_start = chosen.start;
      r.map.refine_heading_drift_rad_per_sqrt_m = chosen.heading_drift_rad_per_sqrt_m;
    } else if (prior.map != nullptr && prior.map->refine_rssi_sigma_db > 0) {
      // A night that could not choose keeps what the previous map measured
      // (and whether it was measured with a floor plan: refine_start).
      r.map.refine_rssi_sigma_db = prior.map->refine_rssi_sigma_db;
      r.map.refine_start = prior.map->refine_start;
      r.map.refine_heading_drift_rad_per_sqrt_m = prior.map->refine_heading_drift_rad_per_sqrt_m;
      for (ModelChoice& m : choices) m.chosen += "; the prior map's settings are kept";
    }
    r.summary.models.insert(r.summary.models.end(), choices.begin(), choices.end());
  }
  return r;
}

}  // namespace iloc
