// The offline solver's solves: solver options, the multi-start refinement,
// the checks of the priors, and the run of one build (Builder::Run).

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>

#include "iloc/core/angles.h"
#include "iloc/factors/odometry_factor.h"
#include "iloc/factors/position_prior_factor.h"
#include "iloc/factors/prior_factors.h"
#include "iloc/factors/range_factor.h"
#include "iloc/factors/rssi_factor.h"
#include "iloc/factors/walkable_factor.h"
#include "iloc/filters/landmark_init.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/refine.h"
#include "iloc/solvers/solver_options.h"
#include "map_builder_internal.h"
#include "piecewise_path.h"

namespace iloc {
namespace builder_internal {

ceres::Solver::Options Builder::SolverOptions() const {
  ceres::Solver::Options so = DefaultSolverOptions();
  so.linear_solver_type = o_.linear_solver;
  so.max_num_iterations = o_.max_iterations;
  so.function_tolerance = o_.function_tolerance;
  so.num_threads = o_.threads;
  if (o_.callback != nullptr) so.callbacks.push_back(o_.callback);
  std::string error;
  if (!CheckSolverOptions(so, &error)) throw std::invalid_argument(error);
  return so;
}

const char* Builder::KeptAsIsDoesNotFit() const {
  return anchors_[0].size() > 1      ? "more marks than the first are anchors"
         : !tracks_[0].fixes.empty() ? "fingerprint fixes are given"
                                     : nullptr;
}

void Builder::KeepDeadReckoningAsIs(const std::vector<std::vector<double>>& start_state) {
  if (!res_.summary.fine.IsSolutionUsable()) return;  // reported as not usable
  // What the choice scored: one walk against a held map, placed through its
  // first mark alone (its dead reckoning is then in the map's frame), no
  // fingerprint fixes. Anything else is solved, and says so.
  const char* why = prior_.map == nullptr || !prior_.hold ? "the map is not held"
                    : tracks_.size() != 1                 ? "more than one walk"
                    : !placed_[0]                         ? "the walk was not placed"
                    : anchors_[0].empty() ? "the walk has no mark to place its dead reckoning"
                                          : KeptAsIsDoesNotFit();
  if (why != nullptr) {
    res_.summary.warnings.push_back(std::string("the start '") +
                                    LandmarkMap::kRefineDeadReckoningAsIs +
                                    "' does not apply here (" + why +
                                    "): the refinement is solved from the dead reckoning instead");
    return;
  }
  // The state before the first solve: the walk's nodes where its dead
  // reckoning through the first mark puts them, no heading bias, unit step
  // scale, no drift. Its cost under this model is recorded; the solve
  // summary stays the first solve's (usable, as checked above).
  SetState(start_state);
  const Track& t = tracks_[0];
  const std::vector<Eigen::Vector2d>& init = initial_nodes_[0];
  for (std::size_t k = 0; k < init.size(); ++k) nodes_[0][k] = {init[k].x(), init[k].y()};
  session_[0] = {0.0, 1.0};
  std::fill(drift_[0].begin(), drift_[0].end(), 0.0);
  double cost = 0;
  problem_->Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  res_.summary.final_cost = cost;
  res_.summary.starts_tried = 1;
  res_.summary.start_kept = 0;
  res_.summary.start_kept_how = LandmarkMap::kRefineDeadReckoningAsIs;
  res_.summary.start_kept_unsolved = true;
  // Reported along the dead-reckoned path itself, placed as the nodes are
  // (RefinedTrack::DeadReckoningAt): the refinement is the dead reckoning.
  if (!t.dr_t_ns.empty() && t.dr_path_xy_m.size() == t.dr_t_ns.size() && !init.empty() &&
      std::is_sorted(t.dr_t_ns.begin(), t.dr_t_ns.end())) {
    const Eigen::Vector2d shift =
        init.front() - internal::PathAt(t.dr_t_ns, t.dr_path_xy_m, t.node_t_ns.front());
    kept_path_t_ns_ = t.dr_t_ns;
    kept_path_xy_m_.clear();
    for (const Eigen::Vector2d& p : t.dr_path_xy_m) kept_path_xy_m_.push_back(p + shift);
  }
}

// One session against a held map with a floor plan: solve again from
// other heading biases and step scales (the walk turned and stretched about
// its first anchor) and keep the lowest cost. Returns the extra solve time.
double Builder::MultiStartRefinement(const ceres::Solver::Options& so,
                                     const std::vector<std::vector<double>>& start_state) {
  if (o_.walkable == nullptr || prior_.map == nullptr || !prior_.hold || tracks_.size() != 1 ||
      !placed_[0] || !o_.estimate_heading_bias || nodes_[0].size() < 2 ||
      !res_.summary.fine.IsSolutionUsable()) {
    return 0.0;
  }
  const Track& t = tracks_[0];
  const std::vector<Eigen::Vector2d>& init = initial_nodes_[0];
  const std::size_t pivot = anchors_[0].empty() ? 0 : t.marks[anchors_[0].front()].node;
  // Every start begins from the state before the first solve (the shared
  // path-loss pair, device offsets, ...), its walk turned and stretched; the
  // kept solution is restored in full.
  std::vector<std::vector<double>> best_state = State();
  ceres::Solver::Summary best = res_.summary.fine;
  std::size_t tried = 1, kept = 0;
  std::string kept_how = "dead reckoning";
  double seconds = 0;
  auto solve_from_here = [&](const std::string& how) {
    ceres::Solver::Summary sum;
    SolveProblem(so, problem_.get(), &sum);
    seconds += sum.total_time_in_seconds;
    ++tried;
    if (sum.IsSolutionUsable() && sum.final_cost < best.final_cost) {
      best = sum;
      best_state = State();
      kept = tried - 1;
      kept_how = how;
    }
  };
  // The state before the first solve, the walk placed on a global start.
  auto place_on = [&](const Track::Start& st) {
    SetState(start_state);
    for (std::size_t k = 0; k < init.size(); ++k)
      nodes_[0][k] = {st.node_xy_m[k].x(), st.node_xy_m[k].y()};
    session_[0] = {st.heading_bias_radians, scale_free_[0] ? st.step_scale : 1.0};
    std::fill(drift_[0].begin(), drift_[0].end(), 0.0);
  };
  // One global start named by the options: solved from it alone and kept
  // (the cost does not arbitrate between basins; see refine_start_from).
  if (!o_.refine_start_from.empty()) {
    const std::string& from = o_.refine_start_from;
    // A path kept as it is was scored placed through the first mark alone,
    // without fixes: anchored at more marks (or given fixes) it would miss
    // them, so it is refined from instead, and said.
    const char* not_as_is = KeptAsIsDoesNotFit();
    const bool as_is = IsKeptAsIs(from) && not_as_is == nullptr;
    const std::string name =
        IsKeptAsIs(from) ? from.substr(0, from.size() - kStartAsIs.size()) : from;
    if (IsKeptAsIs(from) && !as_is) {
      res_.summary.warnings.push_back("the start '" + from + "' does not apply here (" + not_as_is +
                                      "): the refinement is solved from it instead");
    }
    auto find = [&](const std::string& how) -> const Track::Start* {
      for (const Track::Start& st : t.starts) {
        if (st.how == how && st.node_xy_m.size() == init.size()) return &st;
      }
      return nullptr;
    };
    const Track::Start* found = find(name);
    // No start over the plan and the map's WiFi (the walk heard none of the
    // map's APs, no map, or no WiFi start asked for): the particles over the
    // plan are that path. start_kept_how says which start was used.
    if (found == nullptr && name == "particles+plan+wifi") found = find("particles+plan");
    if (found != nullptr) {
      const Track::Start& st = *found;
      place_on(st);
      if (as_is) {
        // The start kept as the particles left it (no local solve): the
        // held-out marks found it better than any refinement of it. Its
        // cost under this model is recorded; the solve summary stays the
        // dead reckoning's (usable, as checked above).
        double cost = 0;
        problem_->Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
        res_.summary.final_cost = cost;
        res_.summary.starts_tried = 2;
        res_.summary.start_kept = 1;
        res_.summary.start_kept_how = st.how + kStartAsIs;
        res_.summary.start_kept_unsolved = true;
        // Its own path, when it is one (as many poses as times, in time
        // order); else it is reported along its nodes.
        if (st.path_xy_m.size() == st.path_t_ns.size() &&
            std::is_sorted(st.path_t_ns.begin(), st.path_t_ns.end())) {
          kept_path_t_ns_ = st.path_t_ns;
          kept_path_xy_m_ = st.path_xy_m;
        }
        return seconds;
      }
      ceres::Solver::Summary sum;
      SolveProblem(so, problem_.get(), &sum);
      seconds += sum.total_time_in_seconds;
      res_.summary.starts_tried = 2;
      if (!sum.IsSolutionUsable()) {  // the dead reckoning's solve stays
        SetState(best_state);
        res_.summary.start_kept = 0;
        res_.summary.start_kept_how = "dead reckoning";
        res_.summary.warnings.push_back(
            "the refinement from the start '" + st.how +
            (st.how != name ? "' (for '" + name + "')" : std::string("'")) +
            " was not usable; the dead reckoning's solve is kept");
        return seconds;
      }
      res_.summary.fine = sum;
      res_.summary.final_cost = sum.final_cost;
      res_.summary.start_kept = 1;
      res_.summary.start_kept_how = st.how;
      return seconds;
    }
  }
  std::vector<double> biases = {0.0};
  biases.insert(biases.end(), o_.refine_start_biases_deg.begin(), o_.refine_start_biases_deg.end());
  const std::vector<double> scales =
      scale_free_[0] ? o_.refine_start_scales : std::vector<double>{1.0};
  for (double bias_deg : biases) {
    for (double scale : scales) {
      if (bias_deg == 0.0 && scale == 1.0) continue;  // the first solve
      SetState(start_state);
      const Eigen::Rotation2Dd R(bias_deg * kPi / 180.0);
      for (std::size_t k = 0; k < init.size(); ++k) {
        const Eigen::Vector2d p = init[pivot] + scale * (R * (init[k] - init[pivot]));
        nodes_[0][k] = {p.x(), p.y()};
      }
      session_[0] = {bias_deg * kPi / 180.0, scale};
      std::fill(drift_[0].begin(), drift_[0].end(), 0.0);
      std::ostringstream how;
      how << "dead reckoning turned by " << bias_deg << " deg, scaled by " << scale;
      solve_from_here(how.str());
    }
  }
  // Global starts (particles over the plan): each solved the same way.
  for (const Track::Start& st : t.starts) {
    if (st.node_xy_m.size() != init.size()) continue;
    place_on(st);
    solve_from_here(st.how);
  }
  SetState(best_state);
  res_.summary.fine = best;
  res_.summary.final_cost = best.final_cost;
  res_.summary.starts_tried = tried;
  res_.summary.start_kept = kept;
  res_.summary.start_kept_how = kept_how;
  return seconds;
}

std::vector<std::vector<double>> Builder::State() const {
  std::vector<double*> blocks;
  problem_->GetParameterBlocks(&blocks);
  std::vector<std::vector<double>> state;
  for (double* b : blocks) {
    state.emplace_back(b, b + problem_->ParameterBlockSize(b));
  }
  return state;
}

void Builder::SetState(const std::vector<std::vector<double>>& state) {
  std::vector<double*> blocks;
  problem_->GetParameterBlocks(&blocks);
  for (std::size_t i = 0; i < blocks.size() && i < state.size(); ++i) {
    std::copy(state[i].begin(), state[i].end(), blocks[i]);
  }
}

double Builder::SessionPriorSigma(std::size_t ti, int which) const {
  const Track& t = tracks_[ti];
  double sigma = which == 0 ? (t.known_start_heading ? o_.start_heading_sigma_radians
                                                     : o_.heading_bias_sigma_radians)
                            : o_.step_scale_sigma;
  const auto it = aside_.loosen.find(t.id);
  if (it != aside_.loosen.end()) sigma *= it->second[which];
  return sigma;
}

void Builder::CheckAgreement() {
  if (o_.walkable == nullptr || prior_.map == nullptr || !prior_.hold || tracks_.size() != 1 ||
      !placed_[0]) {
    return;
  }
  const Track& t = tracks_[0];
  const std::vector<Eigen::Vector2d>& dr = initial_nodes_[0];
  const Track::Start* particles = nullptr;
  for (const Track::Start& st : t.starts) {
    if (st.how == "particles+plan" && st.node_xy_m.size() == dr.size()) particles = &st;
  }
  if (particles == nullptr || dr.empty() || nodes_[0].size() != dr.size()) return;
  double to_dr = 0, to_particles = 0, between = 0;
  for (std::size_t k = 0; k < dr.size(); ++k) {
    const Eigen::Vector2d p(nodes_[0][k][0], nodes_[0][k][1]);
    to_dr += (p - dr[k]).norm();
    to_particles += (p - particles->node_xy_m[k]).norm();
    between += (dr[k] - particles->node_xy_m[k]).norm();
  }
  const double n = static_cast<double>(dr.size());
  to_dr /= n;
  to_particles /= n;
  between /= n;
  res_.summary.agreement_m = {{"dead_reckoning", to_dr},
                              {"particles+plan", to_particles},
                              {"dead_reckoning_to_particles", between}};
  if (o_.refine_disagreement_margin_m <= 0) return;
  const double bound = o_.refine_disagreement_factor * between + o_.refine_disagreement_margin_m;
  if (std::min(to_dr, to_particles) <= bound) return;
  std::ostringstream s;
  s.precision(3);
  s << "the refined path is far from both estimates of the walk that do not rest on the map's "
       "radio model: on average "
    << to_dr << " m from its dead reckoning and " << to_particles
    << " m from the particles over the plan, which are " << between
    << " m from each other (the bound: " << o_.refine_disagreement_factor << " x " << between
    << " + " << o_.refine_disagreement_margin_m << " m); kept start: '"
    << res_.summary.start_kept_how << "'";
  res_.summary.warnings.push_back(s.str());
  if (res_.summary.message.empty()) res_.summary.message = s.str();
}

void Builder::CheckPriors() {
  std::vector<std::string>& w = res_.summary.warnings;
  // Only what this check finds makes the solution unusable: warnings from
  // before it (a start that did not apply, ...) are not estimates.
  const std::size_t before = w.size();
  auto describe = [](const std::string& what, double value, double z, double mean) {
    std::ostringstream s;
    s << what << " " << value << " is " << z << " sigma from its prior " << mean;
    return s.str();
  };
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (!placed_[ti] || nodes_[ti].size() < 2) continue;
    const std::string who = "session '" + tracks_[ti].id + "': ";
    const auto loosen = aside_.loosen.find(tracks_[ti].id);
    auto check = [&](const std::string& what, double value, double mean, int which) {
      const double sigma = SessionPriorSigma(ti, which);
      const double z = std::abs(value - mean) / sigma;
      if (z <= o_.max_prior_sigmas) return;
      const bool loosened = loosen != aside_.loosen.end() && loosen->second[which] != 1.0;
      const std::string text =
          describe(who + what, value, z, mean) + (loosened ? " (its prior loosened)" : "");
      w.push_back(text);
      Outlier o{Outlier::kSessionPrior, tracks_[ti].id, z, text};
      o.prior = which;
      o.value = value;
      o.prior_sigma = sigma;
      outliers_.push_back(o);
    };
    if (scale_free_[ti]) check("step scale", session_[ti][1], 1.0, 1);
    const double scale = session_[ti][1];
    if (scale_free_[ti] &&
        !(scale >= o_.min_plausible_step_scale && scale <= o_.max_plausible_step_scale)) {
      std::ostringstream s;
      s << who << "step scale " << scale << " is implausible (outside ["
        << o_.min_plausible_step_scale << ", " << o_.max_plausible_step_scale
        << "]: more than a step counter that misses or doubles every step)";
      w.push_back(s.str());
      outliers_.push_back({Outlier::kSessionImplausible, tracks_[ti].id,
                           std::max(scale / o_.max_plausible_step_scale,
                                    o_.min_plausible_step_scale / std::max(scale, 1e-9)) *
                               o_.max_prior_sigmas,
                           s.str()});
    }
    if (o_.estimate_heading_bias) {
      check("heading bias (rad)", session_[ti][0], 0.0, 0);
    }
  }
  // Path loss: A against its prior, gamma against its bounds (the penalty's
  // sigma is 0.1); one warning per kind, naming the worst AP; each AP out
  // is an outlier.
  if (kind_ == MeasurementKind::kRssi && !o_.fixed_path_loss) {
    double worst_a = 0, worst_g = 0;
    std::string a_id, g_id;
    std::size_t n_a = 0, n_g = 0;
    for (const ApState& ap : aps_) {
      if (!problem_->HasParameterBlock(ap.xy.data())) continue;
      const Vec2& pl = o_.per_ap_path_loss ? ap.pl : shared_pl_;
      const double a_mean = !o_.per_ap_path_loss  ? shared_a_prior_
                            : ap.prior != nullptr ? ap.prior->path_loss.a_dbm
                                                  : o_.initial_path_loss.a_dbm;
      const double za = std::abs(pl[0] - a_mean) / o_.path_loss_a_sigma_db;
      const double zg =
          std::max({0.0, pl[1] - o_.gamma_max, o_.gamma_min - pl[1]}) / kGammaPenaltySigma;
      if (za > o_.max_prior_sigmas) ++n_a;
      if (zg > o_.max_prior_sigmas) ++n_g;
      if (za > worst_a) std::tie(worst_a, a_id) = std::make_pair(za, ap.id);
      if (zg > worst_g) std::tie(worst_g, g_id) = std::make_pair(zg, ap.id);
      // Only per-AP pairs single an AP out (a shared pair is everyone's).
      if (o_.per_ap_path_loss && std::max(za, zg) > o_.max_prior_sigmas) {
        std::ostringstream s;
        s << "path loss does not fit: A " << pl[0] << " dBm (" << za << " sigma from its prior "
          << a_mean << "), gamma " << pl[1] << " (bounds [" << o_.gamma_min << ", " << o_.gamma_max
          << "])";
        Outlier o{Outlier::kAp, ap.id, std::max(za, zg), s.str()};
        o.readings = ap.obs.size();
        outliers_.push_back(o);
      }
    }
    if (!o_.per_ap_path_loss) {
      // One pair for every AP: said once, as the pair's, not as each AP's.
      const std::size_t n = n_a > 0 ? n_a : n_g;
      if (n_a > 0) {
        std::ostringstream s;
        s << "the shared path-loss pair's A " << shared_pl_[0] << " dBm is " << worst_a
          << " sigma from its prior " << shared_a_prior_ << " (one pair for " << n << " AP(s))";
        w.push_back(s.str());
      }
      if (n_g > 0) {
        std::ostringstream s;
        const bool low = shared_pl_[1] < o_.gamma_min;
        s << "the shared path-loss pair's gamma " << shared_pl_[1] << " is outside ["
          << o_.gamma_min << ", " << o_.gamma_max << "] by " << worst_g * kGammaPenaltySigma
          << " (one pair for " << n << " AP(s)): the readings fall " << (low ? "less" : "more")
          << " steeply with the distance to the APs than a path-loss "
          << "model allows";
        w.push_back(s.str());
      }
    } else {
      if (n_a > 0) {
        std::ostringstream s;
        s << n_a << " AP(s) with A beyond " << o_.max_prior_sigmas << " sigma of its prior (worst '"
          << a_id << "', " << worst_a << " sigma)";
        w.push_back(s.str());
      }
      if (n_g > 0) {
        std::ostringstream s;
        s << n_g << " AP(s) with gamma outside [" << o_.gamma_min << ", " << o_.gamma_max
          << "] (worst '" << g_id << "', " << worst_g * kGammaPenaltySigma << " beyond)";
        w.push_back(s.str());
      }
    }
  }
  for (const std::string& dev : free_devices_) {
    const double mean = prior_.map != nullptr && prior_.map->device_offsets_db.count(dev)
                            ? prior_.map->device_offsets_db.at(dev)
                            : 0.0;
    const double z = std::abs(offsets_[dev] - mean) / o_.device_offset_sigma_db;
    if (z <= o_.max_prior_sigmas) continue;
    const std::string text =
        describe("device '" + dev + "': RSSI offset (dB)", offsets_[dev], z, mean);
    w.push_back(text);
    outliers_.push_back({Outlier::kDevice, dev, z, text});
  }
  // The fit: with a model that holds, the median |whitened radio residual|
  // is about 0.67; far above, the assumed sigma or level is wrong, and a
  // robust loss would quietly ignore the readings. Over all readings it
  // makes the solution not usable; over one session's, that session does
  // not fit.
  if (!radio_blocks_.empty()) {
    ceres::Problem::EvaluateOptions eo;
    eo.residual_blocks = radio_blocks_;
    eo.apply_loss_function = false;
    std::vector<double> r;
    problem_->Evaluate(eo, nullptr, &r, nullptr, nullptr);
    for (double& v : r) v = std::abs(v);
    std::vector<std::vector<double>> per_track(tracks_.size());
    for (std::size_t k = 0; k < r.size() && k < radio_block_track_.size(); ++k) {
      per_track[static_cast<std::size_t>(radio_block_track_[k])].push_back(r[k]);
    }
    session_fit_.assign(tracks_.size(), {0, 0.0});
    for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
      std::vector<double>& v = per_track[ti];
      if (v.empty()) continue;
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      session_fit_[ti] = {v.size(), v[v.size() / 2]};
      if (v.size() >= o_.min_session_fit_readings &&
          v[v.size() / 2] > o_.max_median_residual_sigmas) {
        std::ostringstream s;
        s << "session '" << tracks_[ti].id << "': its radio readings do not fit: median |residual| "
          << v[v.size() / 2] << " sigma over " << v.size()
          << " readings (a model that holds gives 0.67)";
        w.push_back(s.str());
        outliers_.push_back({Outlier::kSessionFit, tracks_[ti].id, v[v.size() / 2], s.str()});
      }
    }
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    res_.summary.median_radio_residual_sigmas = r[r.size() / 2];
    if (r[r.size() / 2] > o_.max_median_residual_sigmas) {
      std::ostringstream s;
      s << "the radio readings do not fit: median |residual| " << r[r.size() / 2]
        << " sigma (a model that holds gives 0.67)";
      w.push_back(s.str());
    }
  }
  if (w.size() > before && res_.summary.message.empty()) {
    res_.summary.message = std::to_string(w.size() - before) +
                           " check(s) found estimates far outside their priors or readings "
                           "that do not fit (the assumed RSSI level, path loss or odometry "
                           "does not fit the data): " +
                           w[before] + (w.size() - before > 1 ? "; ..." : "");
  }
}

void CheckTrack(const Track& t) {
  auto bad = [&](const std::string& what) {
    throw std::invalid_argument("track '" + t.id + "': " + what);
  };
  const std::size_t n = t.num_nodes();
  if (t.dr_xy_m.size() != n)
    bad("dr_xy_m has " + std::to_string(t.dr_xy_m.size()) + " entries for " + std::to_string(n) +
        " nodes");
  if (n > 0 && t.delta_covariance_m2.size() != n - 1)
    bad("delta_covariance_m2 needs nodes - 1 entries");
  for (std::size_t k = 1; k < n; ++k) {
    if (t.node_t_ns[k] <= t.node_t_ns[k - 1])
      bad("node times not increasing at node " + std::to_string(k));
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (!t.dr_xy_m[k].allFinite()) bad("dead reckoning not finite at node " + std::to_string(k));
  }
  for (const TrackReading& r : t.readings) {
    if (r.node < 0 || static_cast<std::size_t>(r.node) >= n)
      bad("a reading names node " + std::to_string(r.node));
    if (!std::isfinite(r.value)) bad("reading of '" + r.landmark + "' is not finite");
  }
  for (const TrackFix& f : t.fixes) {
    if (f.node < 0 || static_cast<std::size_t>(f.node) >= n)
      bad("a fix names node " + std::to_string(f.node));
    if (!f.xy_m.allFinite() || !(f.sigma_m > 0)) bad("a fix is not finite or its sigma not > 0");
  }
  for (const TrackMark& m : t.marks) {
    if (m.node < 0 || static_cast<std::size_t>(m.node) >= n)
      bad("a mark names node " + std::to_string(m.node));
    if (!m.xy_m.allFinite()) bad("a mark is not finite");
  }
}

// Which sessions the problem can place (placed_), and whose step scale is
// free (scale_free_).
void Builder::PlaceSessions() {
  // A session nothing places (no anchor, no known start, no mapped
  // landmark) would leave the problem singular: leave it out, report it.
  placed_.assign(tracks_.size(), true);
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    const Track& t = tracks_[ti];
    const bool held = !anchors_[ti].empty() || t.known_start_xy_m.has_value();
    const bool linked = std::any_of(
        t.readings.begin(), t.readings.end(),
        [&](const TrackReading& r) { return ap_index_.count(r.landmark) > 0 && !HeldOut(t, r); });
    if (aside_.sessions.count(t.id) > 0) {
      placed_[ti] = false;  // set aside by an earlier round (excluded_sessions)
      continue;
    }
    if (!held && !linked) {
      placed_[ti] = false;
      res_.unplaced_sessions.push_back(t.id);
    }
    if (t.num_nodes() == 0) placed_[ti] = false;
  }
  // The step-length scale: the map's global scale is fixed by two anchors,
  // a prior map, or ranges in metres; with RSSI alone only by the priors on
  // A and the device offsets (the scale and A trade through the log), which
  // the scale's own prior helps hold, while sessions sharing APs fix their
  // relative scales. Only an estimated range scale trades exactly with it:
  // then, without anchors or a map, the step scale stays 1.
  bool scale_fixed =
      prior_.map != nullptr || !(kind_ == MeasurementKind::kRange && o_.estimate_range_calibration);
  for (const auto& a : anchors_) scale_fixed = scale_fixed || a.size() >= 2;
  scale_free_.assign(tracks_.size(),
                     o_.estimate_step_scale && (scale_fixed || o_.force_step_scale));
  // Where every anchor (and known start) of the placed sessions is at one
  // place, with no prior map, the map turned about that place (each
  // session's heading bias turned with it) fits every reading and mark as
  // well, and with RSSI a map k times larger fits as well with A shifted by
  // 10 gamma log10 k.
  std::vector<Eigen::Vector2d> places;
  bool headings_known = false;  // a known start heading, a fix or a plan turns the map
  bool fixes = false;           // a fix or a plan also scales it
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (!placed_[ti]) continue;
    const Track& t = tracks_[ti];
    for (std::size_t k : anchors_[ti]) places.push_back(t.marks[k].xy_m);
    // A known start holds a session only without anchors (Assemble).
    if (t.known_start_xy_m && anchors_[ti].empty()) places.push_back(*t.known_start_xy_m);
    headings_known = headings_known || t.known_start_heading || !t.fixes.empty();
    fixes = fixes || !t.fixes.empty();
  }
  bool one_place = !places.empty() && prior_.map == nullptr;
  for (const Eigen::Vector2d& p : places)
    one_place = one_place && (p - places.front()).norm() < 1.0;
  // The turn is then a gauge: left free, the solver stops wherever its path
  // left it in that flat valley (thesis-sim seeds 4 and 6, one walk and one
  // mark: its heading bias at -2.4 and -3.0 degrees, the dead reckoning's
  // heading within 0.3 of the truth all along). It is held at its priors'
  // mode: the sessions' heading biases, weighted by their priors' information,
  // average 0 (Assemble); the covariance keeps the valley's width.
  hold_rotation_ =
      one_place && !headings_known && o_.walkable == nullptr && o_.estimate_heading_bias;
  if (hold_rotation_) {
    res_.summary.notes.push_back(
        "the map's turn about its one anchored place is held at the dead reckoning's headings "
        "(the sessions' heading biases, weighted by their priors, average 0): no reading or mark "
        "can see it; a second anchor "
        "elsewhere, a floor plan or --prior-map fixes it");
  }
  // Its scale rests on the step length's and A's priors alone (thesis-sim
  // seed 9: the PDR 20 % short, the map as short, every residual fine). It
  // is a gauge as the turn is: left free, the solve moved it by what A's
  // prior and the phones' offsets happened to favour (thesis-sim seeds
  // 10-49: its spread over the walks 0.082 against the dead reckoning's
  // 0.048, correlated -0.19 with the correction the walk needed). It is
  // held at the step scales' prior mode, 1: the dead reckoning's own
  // calibration. (force_step_scale, `--step-scale on`, leaves it to the
  // priors.)
  const bool scale_gauge =
      kind_ == MeasurementKind::kRssi && one_place && !fixes && o_.walkable == nullptr;
  hold_scale_ = scale_gauge && !o_.force_step_scale &&
                std::find(scale_free_.begin(), scale_free_.end(), true) != scale_free_.end();
  if (scale_gauge) {
    res_.summary.notes.push_back(
        "the map's scale rests on the priors alone: every anchor is within 1 m of one place and "
        "there is no prior map, and RSSI cannot fix a scale (a map k times larger fits as well "
        "with A shifted by 10 gamma log10 k), so " +
        std::string(hold_scale_ ? "it is held at the dead reckoning's (the step scales' mean at 1) "
                                  "and "
                                : "") +
        "distances carry the step length's error; a second anchor elsewhere or --prior-map fixes "
        "it");
  }
}

// After the solve: the placeholders of a build without covariances, an
// empty map, and a refinement that no reading of the map tied down.
void Builder::CheckWhatWasMapped() {
  // A held map (refine's) keeps its own covariances: nothing is a placeholder.
  const bool held = prior_.map != nullptr && prior_.hold;
  if (!o_.compute_covariance && !res_.map.aps.empty() && !held) {
    res_.summary.warnings.push_back(
        "AP covariances not computed: every landmark's cov_m2 is a 1e4 m^2 placeholder (refine "
        "and the EKF will not trust these positions) and the EKF seed has no joint covariance");
  }
  if (res_.map.aps.empty() && prior_.map == nullptr && res_.summary.message.empty()) {
    res_.summary.message = "no landmark was mapped (" + std::to_string(res_.dropped.size()) +
                           " left out: too few readings, too little spread or not placed)";
  }
  // Against a map, not one reading of its landmarks used: the answer is not
  // tied to the map (dead reckoning, or the session's own new APs).
  if (prior_.map != nullptr && res_.summary.map_readings == 0 && res_.summary.message.empty()) {
    // The landmarks left out are the map's (too uncertain to refine
    // against) and the session's own APs the map does not hold.
    std::set<std::string> in_map;
    for (const MapAp& ap : prior_.map->aps) in_map.insert(ap.id);
    std::size_t map_left_out = 0;
    for (const DroppedLandmark& d : res_.dropped) map_left_out += in_map.count(d.id);
    const std::string what =
        "no reading of the map's landmarks was used (" + std::to_string(prior_.map->aps.size()) +
        " in the map, " + std::to_string(map_left_out) + " of them left out, and " +
        std::to_string(res_.dropped.size() - map_left_out) +
        " of the session's own APs (not in the map) left out; an empty map, a session without "
        "scans or away from the map, or every landmark too uncertain)";
    // A floor plan or fingerprint fixes still tie the walk down: then it is
    // only a warning.
    if (prior_.require_readings && res_.summary.walkable_residuals == 0 &&
        res_.summary.fix_residuals == 0) {
      res_.summary.message = what + ": the trajectory is not refined against the map";
    } else {
      res_.summary.warnings.push_back(what + ": the result is not tied to the map");
    }
  }
}

bool Builder::TwoStarts() const {
  using M = MapBuilderOptions::MultiStart;
  if (o_.multi_start == M::kOff || holdout_ != nullptr || (prior_.map != nullptr && prior_.hold)) {
    return false;
  }
  if (o_.multi_start == M::kOn) return true;
  // Auto: a walk that no two of its marks hold.
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (placed_[ti] && anchors_[ti].size() < 2) return true;
  }
  return false;
}

void Builder::SolveFromStart(bool coarse_first, const ceres::Solver::Options& so,
                             const ceres::Solver::Options& fine_options,
                             ConvergenceRecorder* recorder,
                             std::vector<std::vector<double>>* after_coarse) {
  res_.summary.coarse = ceres::Solver::Summary();
  if (coarse_first) {
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem coarse(po);
    Assemble(&coarse, o_.coarse_sigma_factor, true);
    SolveProblem(so, &coarse, &res_.summary.coarse);
    res_.summary.solve_seconds += std::max(0.0, res_.summary.coarse.total_time_in_seconds);
  }
  if (after_coarse != nullptr) *after_coarse = State();
  SolveProblem(fine_options, problem_.get(), &res_.summary.fine);
  res_.summary.final_cost = res_.summary.fine.final_cost;
  res_.summary.solve_seconds += res_.summary.fine.total_time_in_seconds;
  ReseedAndSolve(fine_options, recorder);
}

void Builder::SolveFromTheOtherStart(const std::vector<std::vector<double>>& initial,
                                     const ceres::Solver::Options& so,
                                     const ceres::Solver::Options& fine_options,
                                     ConvergenceRecorder* recorder) {
  // The first start's solution, restored in full unless the other's cost
  // is lower.
  const std::vector<std::vector<double>> first = State();
  const ceres::Solver::Summary first_coarse = res_.summary.coarse;
  const ceres::Solver::Summary first_fine = res_.summary.fine;
  const double first_cost = res_.summary.final_cost;
  const std::size_t first_reseeded = res_.summary.aps_reseeded;
  const bool first_usable = first_fine.IsSolutionUsable() && std::isfinite(first_cost);
  // The trace is the kept start's own.
  std::vector<double> first_trace_cost;
  std::vector<std::vector<Eigen::Vector2d>> first_trace_xy;
  std::swap(first_trace_cost, res_.convergence.cost);
  std::swap(first_trace_xy, res_.convergence.ap_xy_m);
  const bool coarse_first = !o_.coarse_to_fine;
  SetState(initial);
  res_.summary.aps_reseeded = 0;
  SolveFromStart(coarse_first, so, fine_options, recorder, nullptr);
  const std::string names[2] = {"trilaterated", "coarse-to-fine"};
  res_.summary.starts_tried = 2;
  // Lower by more than the solves resolve (Ceres stops where a step gains
  // less than function_tolerance of the cost): else the same basin, and the
  // first is kept.
  const bool other =
      res_.summary.fine.IsSolutionUsable() && std::isfinite(res_.summary.final_cost) &&
      (!first_usable || res_.summary.final_cost < first_cost * (1.0 - o_.function_tolerance));
  if (other) {
    res_.summary.start_kept = 1;
    res_.summary.start_kept_how = names[coarse_first ? 1 : 0];
    return;
  }
  SetState(first);
  res_.summary.coarse = first_coarse;
  res_.summary.fine = first_fine;
  res_.summary.final_cost = first_cost;
  res_.summary.aps_reseeded = first_reseeded;
  std::swap(first_trace_cost, res_.convergence.cost);
  std::swap(first_trace_xy, res_.convergence.ap_xy_m);
  res_.summary.start_kept = 0;
  res_.summary.start_kept_how = names[coarse_first ? 0 : 1];
}

MapBuildResult Builder::Run() {
  std::string error;
  if (!o_.IsValid(&error)) throw std::invalid_argument(error);
  if (!prior_.IsValid(&error)) throw std::invalid_argument(error);
  if (tracks_.empty()) throw std::invalid_argument("BuildMap: no tracks");
  kind_ = tracks_.front().kind;
  for (const Track& t : tracks_) {
    CheckTrack(t);
    if (t.kind != kind_)
      throw std::invalid_argument("BuildMap: tracks mix RSSI and range readings");
  }
  SelectAnchorsAndGauge();
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    initial_nodes_.push_back(InitialNodes(tracks_[ti], anchors_[ti]));
    std::vector<Vec2> x;
    for (const auto& p : initial_nodes_.back()) x.push_back({p.x(), p.y()});
    nodes_.push_back(std::move(x));
    session_.push_back({0.0, 1.0});
    const std::size_t n = nodes_.back().size();
    drift_.emplace_back(o_.heading_drift_sigma_rad_per_sqrt_m > 0 && n >= 2 ? n - 1 : 0, 0.0);
  }
  CollectLandmarks();
  PlaceSessions();
  InitialiseLandmarks();
  SetUpDevices();
  res_.map.frame = "map";
  res_.summary.sessions =
      static_cast<std::size_t>(std::count(placed_.begin(), placed_.end(), true));
  losses_.emplace_back(new ceres::CauchyLoss(o_.fix_loss_scale));
  fix_loss_ = losses_.back().get();
  losses_.emplace_back(new ceres::CauchyLoss(prior_.loss_scale));
  prior_loss_ = losses_.back().get();
  const ceres::Solver::Options so = SolverOptions();
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_ = std::make_unique<ceres::Problem>(po);
  Assemble(problem_.get(), 1.0, o_.fixed_path_loss);
  if (problem_->NumResidualBlocks() == 0) {
    throw std::invalid_argument("BuildMap: nothing to solve (no usable readings or odometry)");
  }
  res_.summary.residuals = static_cast<std::size_t>(problem_->NumResiduals());
  res_.summary.aps = 0;
  for (const ApState& ap : aps_) res_.summary.aps += problem_->HasParameterBlock(ap.xy.data());
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (placed_[ti]) res_.summary.poses += nodes_[ti].size();
  }
  problem_->Evaluate(ceres::Problem::EvaluateOptions(), &res_.summary.initial_cost, nullptr,
                     nullptr, nullptr);
  // The state every start begins from (the other start's, with two).
  const bool two_starts = TwoStarts();
  reseed_rounds_ = o_.reseed_rounds >= 0 ? o_.reseed_rounds : two_starts ? kAutoReseedRounds : 0;
  std::vector<std::vector<double>> initial_state;
  if (two_starts) initial_state = State();
  ceres::Solver::Options fine_options = so;
  std::unique_ptr<ConvergenceRecorder> recorder;
  if (o_.record_convergence) {
    std::vector<const double*> blocks;
    for (const ApState& ap : aps_) {
      if (!problem_->HasParameterBlock(ap.xy.data())) continue;
      res_.convergence.ids.push_back(ap.id);
      blocks.push_back(ap.xy.data());
    }
    recorder = std::make_unique<ConvergenceRecorder>(std::move(blocks), &res_.convergence);
    fine_options.update_state_every_iteration = true;
    fine_options.callbacks.push_back(recorder.get());
  }
  const bool dead_reckoning_as_is = o_.refine_start_from == LandmarkMap::kRefineDeadReckoningAsIs;
  std::vector<std::vector<double>> start_state;  // after the coarse stage
  SolveFromStart(o_.coarse_to_fine, so, fine_options, recorder.get(),
                 o_.walkable != nullptr || dead_reckoning_as_is ? &start_state : nullptr);
  if (two_starts) SolveFromTheOtherStart(initial_state, so, fine_options, recorder.get());
  if (dead_reckoning_as_is) {
    KeepDeadReckoningAsIs(start_state);
  } else {
    res_.summary.solve_seconds += MultiStartRefinement(so, start_state);
  }
  if (!res_.summary.fine.IsSolutionUsable()) {
    res_.summary.message = "Ceres: " + res_.summary.fine.message;
  }
  if (prior_.map != nullptr && !prior_.hold && prior_.release_moved &&
      res_.summary.message.empty()) {
    if (ReleaseMovedLandmarks() > 0) {
      ceres::Solver::Summary again;
      if (recorder) recorder->Continue();
      SolveProblem(fine_options, problem_.get(), &again);
      res_.summary.final_cost = again.final_cost;
      res_.summary.solve_seconds += again.total_time_in_seconds;
      if (!again.IsSolutionUsable()) res_.summary.message = "Ceres: " + again.message;
      released_resolve_ = true;
      last_termination_ = again.termination_type;
      // One trace: the second solve's iteration 0 is the first's end.
      if (again.iterations.size() > 1) {
        res_.summary.fine.iterations.insert(res_.summary.fine.iterations.end(),
                                            again.iterations.begin() + 1, again.iterations.end());
      }
      res_.summary.residuals = static_cast<std::size_t>(problem_->NumResiduals());
    }
  }
  CheckPriors();
  CheckAgreement();
  if (holdout_ != nullptr) ScoreHeldOut();
  // The solve that ended the work stopped at the cap (a multi-start keeps
  // its best start's summary; a release's second solve is appended).
  {
    const ceres::TerminationType last =
        released_resolve_ ? last_termination_ : res_.summary.fine.termination_type;
    // A start kept as it is: no solve made the answer (the dead
    // reckoning's, replaced, does not count).
    const bool unsolved = res_.summary.start_kept_unsolved && !released_resolve_;
    const bool capped = !unsolved && last == ceres::NO_CONVERGENCE;
    res_.summary.converged = unsolved || last == ceres::CONVERGENCE;
    if (capped) {
      // How much it was still falling, so a user can judge whether a longer
      // solve (--max-iterations) is worth it: the best cost over the last
      // ten steps against the best before them.
      std::string falling;
      const std::vector<ceres::IterationSummary>& it = res_.summary.fine.iterations;
      if (it.size() >= 2) {
        const std::size_t from = it.size() > 11 ? it.size() - 11 : 0;
        double before = it[from].cost, best = before;
        for (std::size_t k = 0; k <= from; ++k) before = std::min(before, it[k].cost);
        for (std::size_t k = from; k < it.size(); ++k) best = std::min(best, it[k].cost);
        if (before > 0 && std::isfinite(before) && std::isfinite(best)) {
          std::ostringstream f;
          f.precision(2);
          f << "; over its last " << (it.size() - 1 - from) << " steps its lowest cost fell by "
            << std::fixed << 100.0 * (before - best) / before << " %";
          falling = f.str();
        }
      }
      res_.summary.warnings.push_back("the solve stopped at the iteration cap (" +
                                      std::to_string(o_.max_iterations) + ") before converging" +
                                      falling + " (--max-iterations for a longer solve)");
    }
  }
  if (o_.compute_covariance && res_.summary.message.empty()) {
    ComputeCovariance();
    if (!res_.summary.covariance_ok) {
      res_.summary.covariance = "failed";
      res_.summary.message =
          "the AP covariance could not be computed (the problem is rank deficient: some AP or "
          "pose is not constrained)";
    }
  }
  Collect();
  CheckWhatWasMapped();
  return std::move(res_);
}

}  // namespace builder_internal
}  // namespace iloc
