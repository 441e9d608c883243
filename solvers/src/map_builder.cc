// The offline solver: problem assembly, initialisation, solve, covariance.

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
  if (!positive(rssi_sigma_db)) return fail("rssi_sigma_db must be > 0");
  if (!IsRefineStartName(refine_start_from)) {
    return fail(
        "refine_start_from must be empty, 'particles+plan' or 'particles+plan+wifi', "
        "either optionally followed by '" +
        std::string(kStartAsIs) + "'");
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
  if (!fixed_path_loss &&
      (initial_path_loss.gamma < gamma_min || initial_path_loss.gamma > gamma_max)) {
    return fail(
        "initial_path_loss.gamma must be within [gamma_min, gamma_max] (or fixed_path_loss)");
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
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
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
  if (!(min_plausible_step_scale > 0 && min_plausible_step_scale < 1 &&
        max_plausible_step_scale > 1 && std::isfinite(max_plausible_step_scale))) {
    return fail("need 0 < min_plausible_step_scale < 1 < max_plausible_step_scale, finite");
  }
  if (choose_heading_drift && !(std::isfinite(auto_heading_drift_sigma_rad_per_sqrt_m) &&
                                auto_heading_drift_sigma_rad_per_sqrt_m > 0)) {
    return fail("auto_heading_drift_sigma_rad_per_sqrt_m must be finite and > 0");
  }
  if (choose_heading_drift && !(holdout_folds >= 2 && holdout_folds <= 100 &&
                                holdout_block_s >= 0.1 && holdout_block_s <= 1e6)) {
    return fail("need holdout_folds in [2, 100] and holdout_block_s in [0.1, 1e6] s");
  }
  if (!(std::isfinite(loosen_prior_factor) && loosen_prior_factor >= 1)) {
    return fail("loosen_prior_factor must be finite and >= 1");
  }
  return true;
}

Eigen::Vector2d RefinedTrack::PositionAt(TimeNs t) const {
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

std::string MapBuildSummary::BriefReport() const {
  std::ostringstream s;
  s << "iloc map build: " << sessions << " sessions, " << aps << " APs, " << poses << " poses, "
    << residuals << " residuals; cost " << initial_cost << " -> " << final_cost << " in "
    << (coarse.iterations.size() + fine.iterations.size()) << " iterations, " << solve_seconds
    << " s; gauge: " << gauge << "; " << (IsSolutionUsable() ? "usable" : "NOT usable: " + message);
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

using Vec2 = std::array<double, 2>;

// Sigma of the one-sided penalty keeping gamma inside its bounds.
constexpr double kGammaPenaltySigma = 0.1;

struct ApState {
  std::string id;
  Vec2 xy{};
  Vec2 pl{};                             // A, gamma (per AP; unused when shared)
  std::vector<std::pair<int, int>> obs;  // (track, reading index)
  std::set<std::string> sessions;
  const MapAp* prior = nullptr;
};

double SmallerSpread(const std::vector<Eigen::Vector2d>& p) {
  if (p.size() < 2) return 0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (const auto& q : p) m += q / p.size();
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  for (const auto& q : p) S += (q - m) * (q - m).transpose() / p.size();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
  return std::sqrt(std::max(0.0, eig.eigenvalues()(0)));
}

// Dead reckoning bent through the anchors: the correction at each anchor,
// linearly interpolated (in node index) between anchors, held outside.
std::vector<Eigen::Vector2d> InitialNodes(const Track& t, const std::vector<std::size_t>& anchors) {
  std::vector<Eigen::Vector2d> x = t.dr_xy_m;
  if (anchors.empty()) {
    if (t.known_start_xy_m && !x.empty()) {
      const Eigen::Vector2d c = *t.known_start_xy_m - x.front();
      for (auto& p : x) p += c;
    }
    return x;
  }
  std::vector<std::pair<int, Eigen::Vector2d>> corr;
  for (std::size_t a : anchors) {
    const TrackMark& m = t.marks[a];
    corr.push_back({m.node, m.xy_m - t.dr_xy_m[m.node]});
  }
  std::sort(corr.begin(), corr.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t k = 0; k < x.size(); ++k) {
    const int n = static_cast<int>(k);
    Eigen::Vector2d c;
    if (n <= corr.front().first) {
      c = corr.front().second;
    } else if (n >= corr.back().first) {
      c = corr.back().second;
    } else {
      std::size_t j = 1;
      while (corr[j].first < n) ++j;
      const double w = static_cast<double>(n - corr[j - 1].first) /
                       std::max(1, corr[j].first - corr[j - 1].first);
      c = (1 - w) * corr[j - 1].second + w * corr[j].second;
    }
    x[k] += c;
  }
  return x;
}

// Copies the APs' positions after every iteration (the state is updated
// every iteration when this is installed).
class ConvergenceRecorder : public ceres::IterationCallback {
 public:
  ConvergenceRecorder(std::vector<const double*> blocks, ConvergenceTrace* trace)
      : blocks_(std::move(blocks)), trace_(trace) {}
  /// A solve that continues the trace: its iteration 0 is not a new entry.
  void Continue() { skip_next_start_ = true; }
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 && skip_next_start_) {
      skip_next_start_ = false;
      return ceres::SOLVER_CONTINUE;
    }
    trace_->cost.push_back(s.cost);
    std::vector<Eigen::Vector2d> xy;
    xy.reserve(blocks_.size());
    for (const double* b : blocks_) xy.emplace_back(b[0], b[1]);
    trace_->ap_xy_m.push_back(std::move(xy));
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::vector<const double*> blocks_;
  ConvergenceTrace* trace_;
  bool skip_next_start_ = false;
};

// What the rounds before set aside or loosened (BuildMap's outer loop).
struct SetAside {
  std::set<std::string> sessions, aps;
  /// Session id -> factor on its heading bias / step scale prior sigma.
  std::map<std::string, Vec2> loosen;
};

// Model choice by held-out readings: each walk cut into blocks of block_ns
// from its first node; the readings in blocks with index % folds == fold are
// left out of the solve and scored at its solution.
struct Holdout {
  TimeNs block_ns = 0;
  int folds = 2, fold = 0;
};

// Something that does not fit, found by CheckPriors.
struct Outlier {
  // kSessionImplausible: a step scale no prior excuses (all such sessions
  // go in one round); kSessionFit: the worst one goes per round.
  enum Kind { kSessionPrior, kSessionFit, kSessionImplausible, kAp, kDevice } kind;
  std::string id;    // session, AP or device
  double score = 0;  // how far out (sigmas), to pick the worst
  std::string reason;
  // kSessionPrior: which prior (0 heading bias, 1 step scale), the
  // estimate, and the prior's sigma it was measured against.
  int prior = -1;
  double value = 0, prior_sigma = 0;
  std::size_t readings = 0;  // kAp: its readings in the solve
};

constexpr const char* kSessionPriorName[2] = {"heading_bias", "step_scale"};

class Builder {
 public:
  Builder(const std::vector<Track>& tracks, const MapBuilderOptions& o, const PriorMap& prior,
          const SetAside& aside, const Holdout* holdout)
      : tracks_(tracks), o_(o), prior_(prior), aside_(aside), holdout_(holdout) {}

  MapBuildResult Run();
  const std::vector<Outlier>& outliers() const { return outliers_; }
  /// The sigma of session ti's heading bias (0) or step scale (1) prior.
  double SessionPriorSigma(std::size_t ti, int which) const;

 private:
  void SelectAnchorsAndGauge();
  void CollectLandmarks();
  void InitialiseLandmarks();
  void SetUpDevices();
  // Adds every residual; `sigma_factor` loosens the radio sigmas, and
  // `hold_path_loss` keeps the path-loss parameters constant.
  void Assemble(ceres::Problem* problem, double sigma_factor, bool hold_path_loss);
  ceres::LossFunction* Loss(double sigma_factor) const;
  // The factor of one radio reading of `ap` by track ti, radio sigmas times
  // f, and its parameter blocks (the order the factor takes them).
  ceres::CostFunction* RadioFactor(std::size_t ti, const TrackReading& r, ApState* ap, double f,
                                   std::vector<double*>* blocks);
  bool HeldOut(const Track& t, const TrackReading& r) const;
  // The held-out readings' robust cost at the solution, per block (Holdout).
  void ScoreHeldOut();

 public:
  /// (track, block) -> (held-out readings scored, their robust cost).
  using BlockCosts = std::map<std::pair<int, TimeNs>, std::pair<std::size_t, double>>;
  const BlockCosts& held_out_blocks() const { return held_out_blocks_; }

 private:
  ceres::Solver::Options SolverOptions() const;
  void ComputeCovariance();
  void CheckPriors();
  double MultiStartRefinement(const ceres::Solver::Options& so,
                              const std::vector<std::vector<double>>& start_state);
  /// Every parameter block's values, in the problem's block order.
  std::vector<std::vector<double>> State() const;
  void SetState(const std::vector<std::vector<double>>& state);
  // Nightly runs: each prior-map AP re-estimated from tonight's readings
  // alone (poses held as solved); those that moved significantly lose their
  // prior, and the problem is solved again. Returns how many.
  std::size_t ReleaseMovedLandmarks();
  void Collect();

  const std::vector<Track>& tracks_;
  const MapBuilderOptions& o_;
  const PriorMap& prior_;
  const SetAside& aside_;
  const Holdout* holdout_;                                     // null: every reading in the solve
  std::vector<std::pair<int, const TrackReading*>> held_out_;  // (track, reading)
  BlockCosts held_out_blocks_;
  std::vector<Outlier> outliers_;
  bool released_resolve_ = false;                                 // a release's second solve ran
  ceres::TerminationType last_termination_ = ceres::CONVERGENCE;  // of that solve
  std::vector<std::pair<std::size_t, double>> session_fit_;       // per track: readings, median |r|
  std::vector<int> radio_block_track_;  // per radio_blocks_ entry: its track
  MeasurementKind kind_ = MeasurementKind::kRssi;
  MapBuildResult res_;
  std::vector<std::vector<std::size_t>> anchors_;  // per track, mark indices
  std::vector<std::vector<Vec2>> nodes_;
  std::vector<Vec2> session_;               // heading bias, step scale
  std::vector<std::vector<double>> drift_;  // per track, per displacement: heading drift (rad)
  std::vector<ApState> aps_;
  std::map<std::string, int> ap_index_;
  Vec2 shared_pl_{};
  double shared_a_prior_ = 0;  // prior mean of the shared A
  Vec2 range_cal_{1.0, 0.0};
  std::map<std::string, double> offsets_;
  std::set<std::string> free_devices_;
  std::vector<bool> placed_;
  std::vector<bool> scale_free_;  // per track: step-length scale estimated
  std::vector<std::vector<Eigen::Vector2d>> initial_nodes_;
  std::vector<std::unique_ptr<ceres::LossFunction>> losses_;
  ceres::LossFunction* fix_loss_ = nullptr;           // owned by losses_
  ceres::LossFunction* prior_loss_ = nullptr;         // owned by losses_
  std::unique_ptr<ceres::Problem> problem_;           // the fine stage's, for covariance
  std::vector<int> cov_aps_;                          // APs with a computed covariance
  std::vector<ceres::ResidualBlockId> radio_blocks_;  // the fine problem's radio residuals
  std::map<std::ptrdiff_t, ceres::ResidualBlockId> prior_blocks_;  // AP index -> its map prior
  Eigen::MatrixXd joint_cov_;
  bool joint_ = false;
};

void Builder::SelectAnchorsAndGauge() {
  anchors_.resize(tracks_.size());
  std::size_t n_anchors = 0, n_start = 0;
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    const Track& t = tracks_[i];
    if (aside_.sessions.count(t.id) > 0) continue;  // set aside: anchors nothing
    for (std::size_t m = 0; m < t.marks.size(); ++m) {
      if (o_.anchors.IsAnchor(m, t.marks.size())) anchors_[i].push_back(m);
    }
    n_anchors += anchors_[i].size();
    n_start += t.known_start_xy_m.has_value();
  }
  std::vector<std::string> how;
  if (n_anchors > 0) how.push_back(std::to_string(n_anchors) + " anchors");
  if (n_start > 0 && n_anchors == 0) how.push_back(std::to_string(n_start) + " known starts");
  if (prior_.map != nullptr)
    how.push_back(std::string("prior map (") + (prior_.hold ? "held" : "soft") + ")");
  if (how.empty()) {
    std::size_t n_marks = 0;
    for (const Track& t : tracks_) n_marks += t.marks.size();
    if (n_marks == 0) {
      throw std::invalid_argument(
          "cannot fix the gauge (translation, rotation): no session has a marked location, none "
          "a known start pose, and there is no prior map; record marks (at least one) or give "
          "--prior-map");
    }
    throw std::invalid_argument(
        "cannot fix the gauge (translation, rotation): no anchors (marks used as anchors: "
        "none), no known start pose and no prior map; use --anchors first or give --prior-map");
  }
  for (std::size_t i = 0; i < how.size(); ++i) res_.summary.gauge += (i ? " + " : "") + how[i];
}

void Builder::CollectLandmarks() {
  std::map<std::string, ApState> by_id;
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    const Track& t = tracks_[ti];
    if (aside_.sessions.count(t.id) > 0) continue;
    for (std::size_t r = 0; r < t.readings.size(); ++r) {
      if (aside_.aps.count(t.readings[r].landmark) > 0) continue;
      // A held-out reading neither initialises nor admits an AP.
      if (HeldOut(t, t.readings[r])) continue;
      ApState& ap = by_id[t.readings[r].landmark];
      ap.id = t.readings[r].landmark;
      ap.obs.push_back({static_cast<int>(ti), static_cast<int>(r)});
      ap.sessions.insert(t.id);
    }
  }
  for (auto& [id, ap] : by_id) {
    if (prior_.map != nullptr) ap.prior = prior_.map->Find(id);
    if (ap.prior != nullptr && std::sqrt(ap.prior->covariance_m2.trace()) > prior_.max_ap_sigma_m) {
      std::ostringstream s;
      s << "map position too uncertain (sigma " << std::sqrt(ap.prior->covariance_m2.trace())
        << " m > " << prior_.max_ap_sigma_m << " m)";
      res_.dropped.push_back({id, ap.obs.size(), s.str(), "prior_too_uncertain"});
      res_.summary.readings_dropped += ap.obs.size();
      continue;
    }
    if (ap.prior == nullptr) {
      std::vector<Eigen::Vector2d> where;
      for (const auto& [ti, r] : ap.obs) {
        const Vec2& n = nodes_[ti][tracks_[ti].readings[r].node];
        where.push_back({n[0], n[1]});
      }
      std::string reason, kind;
      if (ap.obs.size() < o_.min_readings) {
        reason = "read " + std::to_string(ap.obs.size()) + " times (fewer than " +
                 std::to_string(o_.min_readings) + ")";
        kind = "few_readings";
      } else if (SmallerSpread(where) < o_.min_spread_m) {
        std::ostringstream s;
        s << "read from positions too close to a line (spread " << SmallerSpread(where) << " m < "
          << o_.min_spread_m << " m)";
        reason = s.str();
        kind = "collinear";
      }
      if (!reason.empty()) {
        res_.dropped.push_back({id, ap.obs.size(), reason, kind});
        res_.summary.readings_dropped += ap.obs.size();
        continue;
      }
    }
    ap_index_[id] = static_cast<int>(aps_.size());
    aps_.push_back(std::move(ap));
  }
}

void Builder::InitialiseLandmarks() {
  const PathLossParams pl0 = o_.initial_path_loss;
  shared_pl_ = {pl0.a_dbm, pl0.gamma};
  // One pair against a prior map (refine's default): start from, and hold
  // A's prior around, the median of the map's own pairs.
  shared_a_prior_ = pl0.a_dbm;
  if (kind_ == MeasurementKind::kRssi && !o_.per_ap_path_loss && !o_.fixed_path_loss &&
      o_.shared_path_loss_from_prior && prior_.map != nullptr && !prior_.map->aps.empty()) {
    std::vector<double> a, g;
    for (const MapAp& m : prior_.map->aps) {
      a.push_back(m.path_loss.a_dbm);
      g.push_back(m.path_loss.gamma);
    }
    std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
    std::nth_element(g.begin(), g.begin() + g.size() / 2, g.end());
    shared_pl_ = {a[a.size() / 2], std::clamp(g[g.size() / 2], o_.gamma_min, o_.gamma_max)};
    shared_a_prior_ = shared_pl_[0];
  }
  for (ApState& ap : aps_) {
    ap.pl = {pl0.a_dbm, pl0.gamma};
    if (ap.prior != nullptr) {
      ap.xy = {ap.prior->xy_m.x(), ap.prior->xy_m.y()};
      if (kind_ == MeasurementKind::kRssi)
        ap.pl = {ap.prior->path_loss.a_dbm, ap.prior->path_loss.gamma};
      continue;
    }
    // Multi-start trilateration from the initial poses; the strongest
    // readings' centroid where it is refused.
    std::vector<RangeObservation> obs;
    std::vector<std::pair<double, Eigen::Vector2d>> strength;
    for (const auto& [ti, r] : ap.obs) {
      const TrackReading& rd = tracks_[ti].readings[r];
      const Eigen::Vector2d p(nodes_[ti][rd.node][0], nodes_[ti][rd.node][1]);
      RangeObservation ob;
      ob.from_xy_m = p;
      if (kind_ == MeasurementKind::kRssi) {
        ob.range_m = DistanceFromRssiM(rd.value, pl0);
        ob.sigma_m = std::max(0.5, DistanceSigmaM(rd.value, pl0, o_.rssi_sigma_db));
        strength.push_back({rd.value, p});
      } else {
        ob.range_m = rd.value;
        ob.sigma_m = o_.range_sigma_m;
        strength.push_back({-rd.value, p});
      }
      obs.push_back(ob);
    }
    LandmarkInitOptions io;
    io.min_observations = 3;
    io.min_spread_m = 0;
    io.max_rms_sigma = 1e9;  // biased ranges fit poorly; the solver refines
    const LandmarkInitResult init = InitializeLandmark(obs, io);
    if (init.ok) {
      ap.xy = {init.xy_m.x(), init.xy_m.y()};
      ++res_.summary.aps_trilaterated;
      continue;
    }
    std::sort(strength.begin(), strength.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    const std::size_t k = std::max<std::size_t>(1, std::min<std::size_t>(10, strength.size() / 5));
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (std::size_t i = 0; i < k; ++i) c += strength[i].second / static_cast<double>(k);
    ap.xy = {c.x(), c.y()};
    ++res_.summary.aps_centroid;
  }
}

void Builder::SetUpDevices() {
  if (kind_ != MeasurementKind::kRssi) return;
  const std::map<std::string, double> none;
  const std::map<std::string, double>& known =
      prior_.map != nullptr ? prior_.map->device_offsets_db : none;
  // Every device's offset is free with a prior (the map's value, else 0 dB);
  // the A priors and the offset priors together fix their common level. A
  // held map holds the devices it knows.
  for (const Track& t : tracks_) {
    offsets_[t.device] = known.count(t.device) ? known.at(t.device) : 0.0;
    const bool held = known.count(t.device) > 0 && prior_.hold;
    if (o_.estimate_device_offsets && !held) free_devices_.insert(t.device);
  }
}

ceres::LossFunction* Builder::Loss(double f) const {
  // The loss of the residual whitened by f sigma, written for the residual
  // whitened by sigma: rho_a(s / f^2) = rho_{a f}(s) / f^2.
  ceres::LossFunction* base = nullptr;
  switch (o_.loss) {
    case MapBuilderOptions::Loss::kNone:
      base = nullptr;
      break;
    case MapBuilderOptions::Loss::kHuber:
      base = new ceres::HuberLoss(o_.loss_scale * f);
      break;
    case MapBuilderOptions::Loss::kCauchy:
      base = new ceres::CauchyLoss(o_.loss_scale * f);
      break;
  }
  if (f == 1.0) return base;
  if (base == nullptr) return new ceres::ScaledLoss(nullptr, 1.0 / (f * f), ceres::TAKE_OWNERSHIP);
  return new ceres::ScaledLoss(base, 1.0 / (f * f), ceres::TAKE_OWNERSHIP);
}

ceres::CostFunction* Builder::RadioFactor(std::size_t ti, const TrackReading& r, ApState* ap,
                                          double f, std::vector<double*>* blocks) {
  const Track& t = tracks_[ti];
  double* node = nodes_[ti][static_cast<std::size_t>(r.node)].data();
  double* pl = o_.per_ap_path_loss ? ap->pl.data() : shared_pl_.data();
  if (kind_ == MeasurementKind::kRssi) {
    const double sigma = o_.rssi_sigma_db * f;
    if (free_devices_.count(t.device)) {
      *blocks = {node, ap->xy.data(), pl, &offsets_[t.device]};
      return RssiFactorWithOffset::Create(r.value, sigma, r.lever_m);
    }
    *blocks = {node, ap->xy.data(), pl};
    return RssiFactor::Create(r.value, sigma, offsets_[t.device], r.lever_m);
  }
  if (o_.estimate_range_calibration) {
    *blocks = {node, ap->xy.data(), range_cal_.data()};
    return CalibratedRangeFactor::Create(r.value, o_.range_sigma_m * f);
  }
  *blocks = {node, ap->xy.data()};
  return RangeFactor::Create(r.value, o_.range_sigma_m * f);
}

bool Builder::HeldOut(const Track& t, const TrackReading& r) const {
  if (holdout_ == nullptr || holdout_->block_ns <= 0) return false;
  const TimeNs since = t.node_t_ns[static_cast<std::size_t>(r.node)] - t.node_t_ns.front();
  return (since / holdout_->block_ns) % holdout_->folds == holdout_->fold;
}

void Builder::ScoreHeldOut() {
  const std::unique_ptr<ceres::LossFunction> loss(Loss(1.0));
  for (const auto& [ti, r] : held_out_) {
    ApState& ap = aps_[static_cast<std::size_t>(ap_index_.at(r->landmark))];
    std::vector<double*> blocks;
    const std::unique_ptr<ceres::CostFunction> factor(
        RadioFactor(static_cast<std::size_t>(ti), *r, &ap, 1.0, &blocks));
    // Only what the solve estimated can predict (a device only held-out
    // readings use cannot).
    if (!std::all_of(blocks.begin(), blocks.end(),
                     [&](double* b) { return problem_->HasParameterBlock(b); })) {
      continue;
    }
    double e = 0;
    if (!factor->Evaluate(blocks.data(), &e, nullptr) || !std::isfinite(e)) continue;
    const double e2 = std::min(e * e, 1e300);
    double rho[3] = {e2, 1, 0};
    if (loss) loss->Evaluate(e2, rho);
    const Track& t = tracks_[static_cast<std::size_t>(ti)];
    const TimeNs block =
        (t.node_t_ns[static_cast<std::size_t>(r->node)] - t.node_t_ns.front()) / holdout_->block_ns;
    auto& [n, cost] = held_out_blocks_[{ti, block}];
    ++n;
    cost += 0.5 * rho[0];
  }
}

void Builder::Assemble(ceres::Problem* P, double f, bool hold_path_loss) {
  MapBuildSummary& sm = res_.summary;
  const bool count = P == problem_.get();  // the fine problem: counted, its radio blocks kept
  // One loss object for all radio residuals (the problem does not own it).
  ceres::LossFunction* loss = Loss(f);
  if (loss != nullptr) losses_.emplace_back(loss);
  auto prior2 = [&](double* block, const Eigen::Vector2d& xy, const Eigen::Matrix2d& cov) {
    P->AddResidualBlock(PositionPriorFactor::Create(xy, cov), nullptr, block);
    if (count) ++sm.anchor_residuals;
  };
  const bool bias = o_.estimate_heading_bias;
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (!placed_[ti]) continue;
    const Track& t = tracks_[ti];
    const bool scale = scale_free_[ti];
    std::vector<Vec2>& x = nodes_[ti];
    for (std::size_t k = 0; k + 1 < x.size(); ++k) {
      const Eigen::Vector2d delta = t.dr_xy_m[k + 1] - t.dr_xy_m[k];
      if (bias && !drift_[ti].empty()) {
        P->AddResidualBlock(PdrOdometryFactorWithDrift::Create(delta, t.delta_covariance_m2[k]),
                            nullptr, x[k].data(), x[k + 1].data(), session_[ti].data(),
                            &drift_[ti][k]);
        if (k == 0) {
          P->SetParameterBlockConstant(&drift_[ti][0]);  // the bias is the session's
        } else {
          // Between the two displacements' midpoints.
          const double walked =
              std::max(0.1, 0.5 * ((t.dr_xy_m[k] - t.dr_xy_m[k - 1]).norm() + delta.norm()));
          P->AddResidualBlock(RandomWalkFactor<1>::Create(Eigen::Matrix<double, 1, 1>(
                                  o_.heading_drift_sigma_rad_per_sqrt_m * std::sqrt(walked))),
                              nullptr, &drift_[ti][k - 1], &drift_[ti][k]);
          if (count) ++sm.anchor_residuals;
        }
      } else if (bias || scale) {
        P->AddResidualBlock(PdrOdometryFactorWithBias::Create(delta, t.delta_covariance_m2[k]),
                            nullptr, x[k].data(), x[k + 1].data(), session_[ti].data());
      } else {
        P->AddResidualBlock(PdrOdometryFactor::Create(delta, t.delta_covariance_m2[k]), nullptr,
                            x[k].data(), x[k + 1].data());
      }
      if (count) ++sm.odometry_residuals;
    }
    if ((bias || scale) && x.size() >= 2) {
      P->AddResidualBlock(GaussianPriorFactor<2>::Create(
                              Eigen::Vector2d(0.0, 1.0),
                              Eigen::Vector2d(SessionPriorSigma(ti, 0), SessionPriorSigma(ti, 1))),
                          nullptr, session_[ti].data());
      if (count) ++sm.anchor_residuals;
      if (!(bias && scale)) {
        P->SetManifold(session_[ti].data(), new ceres::SubsetManifold(2, {bias ? 1 : 0}));
      }
    }
    for (std::size_t a : anchors_[ti]) {
      const TrackMark& m = t.marks[a];
      prior2(x[m.node].data(), m.xy_m,
             o_.anchor_sigma_m * o_.anchor_sigma_m * Eigen::Matrix2d::Identity());
    }
    if (o_.walkable != nullptr) {
      for (Vec2& node : x) {
        P->AddResidualBlock(WalkableFactor::Create(*o_.walkable, o_.walkable_sigma_m), nullptr,
                            node.data());
        if (count) ++sm.walkable_residuals;
      }
    }
    for (const TrackFix& fx : t.fixes) {
      P->AddResidualBlock(PositionPriorFactor::Create(
                              fx.xy_m, fx.sigma_m * fx.sigma_m * Eigen::Matrix2d::Identity()),
                          fix_loss_, x[fx.node].data());
      if (count) ++sm.fix_residuals;
    }
    if (anchors_[ti].empty() && t.known_start_xy_m) {
      prior2(x[0].data(), *t.known_start_xy_m,
             o_.start_sigma_m * o_.start_sigma_m * Eigen::Matrix2d::Identity());
    }
    for (const TrackReading& r : t.readings) {
      const auto it = ap_index_.find(r.landmark);
      if (it == ap_index_.end()) continue;
      ApState& ap = aps_[it->second];
      if (HeldOut(t, r)) {
        if (count) held_out_.push_back({static_cast<int>(ti), &r});
        continue;
      }
      std::vector<double*> blocks;
      ceres::CostFunction* factor = RadioFactor(ti, r, &ap, f, &blocks);
      const ceres::ResidualBlockId id = P->AddResidualBlock(factor, loss, blocks);
      if (count) {
        ++sm.rssi_residuals;
        if (ap.prior != nullptr) ++sm.map_readings;
        radio_blocks_.push_back(id);
        radio_block_track_.push_back(static_cast<int>(ti));
      }
    }
  }
  // Landmark priors (a previous map) and path-loss priors.
  const bool hold_map = prior_.map != nullptr && prior_.hold;
  for (ApState& ap : aps_) {
    if (!P->HasParameterBlock(ap.xy.data())) continue;
    if (ap.prior != nullptr) {
      if (hold_map) {
        P->SetParameterBlockConstant(ap.xy.data());
      } else {
        // Robust: an AP that really moved breaks free of where it was.
        const ceres::ResidualBlockId id = P->AddResidualBlock(
            PositionPriorFactor::Create(ap.prior->xy_m,
                                        ap.prior->covariance_m2 * prior_.covariance_scale),
            prior_loss_, ap.xy.data());
        if (count) {
          ++sm.anchor_residuals;
          prior_blocks_[&ap - aps_.data()] = id;
        }
      }
    }
    if (kind_ != MeasurementKind::kRssi || !o_.per_ap_path_loss) continue;
    if (hold_path_loss || (hold_map && ap.prior != nullptr)) {
      P->SetParameterBlockConstant(ap.pl.data());
      continue;
    }
    const double a_mean =
        ap.prior != nullptr ? ap.prior->path_loss.a_dbm : o_.initial_path_loss.a_dbm;
    P->AddResidualBlock(PathLossPriorFactor::Create(a_mean, o_.path_loss_a_sigma_db, o_.gamma_min,
                                                    o_.gamma_max, kGammaPenaltySigma),
                        nullptr, ap.pl.data());
    if (count) ++sm.anchor_residuals;
  }
  if (kind_ == MeasurementKind::kRssi && !o_.per_ap_path_loss &&
      P->HasParameterBlock(shared_pl_.data())) {
    if (hold_path_loss) {
      P->SetParameterBlockConstant(shared_pl_.data());
    } else {
      P->AddResidualBlock(
          PathLossPriorFactor::Create(shared_a_prior_, o_.path_loss_a_sigma_db, o_.gamma_min,
                                      o_.gamma_max, kGammaPenaltySigma),
          nullptr, shared_pl_.data());
    }
  }
  for (const std::string& dev : free_devices_) {
    if (!P->HasParameterBlock(&offsets_[dev])) continue;
    const double mean = prior_.map != nullptr && prior_.map->device_offsets_db.count(dev)
                            ? prior_.map->device_offsets_db.at(dev)
                            : 0.0;
    P->AddResidualBlock(
        GaussianPriorFactor<1>::Create(Eigen::Matrix<double, 1, 1>(mean),
                                       Eigen::Matrix<double, 1, 1>(o_.device_offset_sigma_db)),
        nullptr, &offsets_[dev]);
  }
  if (kind_ == MeasurementKind::kRange && o_.estimate_range_calibration &&
      P->HasParameterBlock(range_cal_.data())) {
    if (hold_path_loss) P->SetParameterBlockConstant(range_cal_.data());
    P->AddResidualBlock(GaussianPriorFactor<2>::Create(
                            Eigen::Vector2d(1.0, 0.0),
                            Eigen::Vector2d(o_.range_scale_sigma, o_.range_offset_sigma_m)),
                        nullptr, range_cal_.data());
  }
}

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
    ceres::Solve(so, problem_.get(), &sum);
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
    const bool as_is = IsKeptAsIs(from);
    const std::string name = as_is ? from.substr(0, from.size() - kStartAsIs.size()) : from;
    for (const Track::Start& st : t.starts) {
      if (st.how != name || st.node_xy_m.size() != init.size()) continue;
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
        res_.summary.start_kept_how = from;
        return seconds;
      }
      ceres::Solver::Summary sum;
      ceres::Solve(so, problem_.get(), &sum);
      seconds += sum.total_time_in_seconds;
      res_.summary.starts_tried = 2;
      if (!sum.IsSolutionUsable()) {  // the dead reckoning's solve stays
        SetState(best_state);
        res_.summary.start_kept = 0;
        res_.summary.start_kept_how = "dead reckoning";
        res_.summary.warnings.push_back("the refinement from the start '" + st.how +
                                        "' was not usable; the dead reckoning's solve is kept");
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

void Builder::CheckPriors() {
  std::vector<std::string>& w = res_.summary.warnings;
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
  if (!w.empty() && res_.summary.message.empty()) {
    res_.summary.message = std::to_string(w.size()) +
                           " estimate(s) far outside their priors (the assumed RSSI level, "
                           "path loss or odometry does not fit the data): " +
                           w.front();
  }
}

// `problem` again, its parameter blocks in one array in the order its
// residual blocks first use them (residual blocks, manifolds, bounds and
// constant blocks alike; the cost and loss functions shared, not owned). ceres::Covariance
// orders the parameter blocks by their addresses, so on separately
// allocated blocks its sparse QR's column order, and the last digits of
// the covariance, followed the heap's layout: the same build gave another
// joint covariance after a mkdir (one digit of ekf_seed.json in the Slurm
// test). In one array the order is the problem's own.
class ContiguousCopy {
 public:
  explicit ContiguousCopy(ceres::Problem& problem) {
    ceres::Problem::Options po;
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    copy_ = std::make_unique<ceres::Problem>(po);
    // GetParameterBlocks lists them by address too: ordered instead as the
    // residual blocks (kept in the order they were added) first use them.
    std::vector<ceres::ResidualBlockId> residuals;
    problem.GetResidualBlocks(&residuals);
    std::vector<double*> blocks, in;
    std::unordered_set<double*> seen;
    for (ceres::ResidualBlockId id : residuals) {
      problem.GetParameterBlocksForResidualBlock(id, &in);
      for (double* b : in) {
        if (seen.insert(b).second) blocks.push_back(b);
      }
    }
    std::size_t total = 0;
    for (double* b : blocks) total += static_cast<std::size_t>(problem.ParameterBlockSize(b));
    values_.resize(total);
    std::size_t at = 0;
    for (double* b : blocks) {
      const int n = problem.ParameterBlockSize(b);
      double* mine = values_.data() + at;
      std::copy(b, b + n, mine);
      at += static_cast<std::size_t>(n);
      to_copy_[b] = mine;
      copy_->AddParameterBlock(mine, n);
    }
    for (ceres::ResidualBlockId id : residuals) {
      problem.GetParameterBlocksForResidualBlock(id, &in);
      for (double*& b : in) b = to_copy_.at(b);
      copy_->AddResidualBlock(
          const_cast<ceres::CostFunction*>(problem.GetCostFunctionForResidualBlock(id)),
          const_cast<ceres::LossFunction*>(problem.GetLossFunctionForResidualBlock(id)), in);
    }
    for (double* b : blocks) {
      double* mine = to_copy_.at(b);
      if (const ceres::Manifold* m = problem.GetManifold(b)) {
        copy_->SetManifold(mine, const_cast<ceres::Manifold*>(m));
      }
      if (problem.IsParameterBlockConstant(b)) copy_->SetParameterBlockConstant(mine);
      for (int k = 0; k < problem.ParameterBlockSize(b); ++k) {
        const double lo = problem.GetParameterLowerBound(b, k),
                     hi = problem.GetParameterUpperBound(b, k);
        if (lo > -std::numeric_limits<double>::max()) copy_->SetParameterLowerBound(mine, k, lo);
        if (hi < std::numeric_limits<double>::max()) copy_->SetParameterUpperBound(mine, k, hi);
      }
    }
  }
  ceres::Problem* problem() { return copy_.get(); }
  const double* operator()(const double* original) const { return to_copy_.at(original); }

 private:
  std::vector<double> values_;
  std::unordered_map<const double*, double*> to_copy_;
  std::unique_ptr<ceres::Problem> copy_;
};

void Builder::ComputeCovariance() {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> free;
  for (std::size_t i = 0; i < aps_.size(); ++i) {
    if (problem_->HasParameterBlock(aps_[i].xy.data()) &&
        !problem_->IsParameterBlockConstant(aps_[i].xy.data())) {
      free.push_back(static_cast<int>(i));
    }
  }
  // A very weak prior (1 km) on each AP at its estimate: it leaves the
  // covariance of an AP the data places as it is, and turns an AP the
  // robust loss has all but switched off into a huge sigma (then left out
  // of the map) instead of a rank-deficient problem for all.
  for (int i : free) {
    ApState& ap = aps_[i];
    problem_->AddResidualBlock(PositionPriorFactor::Create(Eigen::Vector2d(ap.xy[0], ap.xy[1]),
                                                           1e6 * Eigen::Matrix2d::Identity()),
                               nullptr, ap.xy.data());
  }
  const bool joint = free.size() <= o_.max_joint_covariance_aps;
  std::vector<std::pair<const double*, const double*>> blocks;
  for (std::size_t a = 0; a < free.size(); ++a) {
    for (std::size_t b = joint ? a : a; b < (joint ? free.size() : a + 1); ++b) {
      blocks.push_back({aps_[free[a]].xy.data(), aps_[free[b]].xy.data()});
    }
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  co.num_threads = 1;  // threaded SuiteSparseQR differs in the last digits run to run
  ceres::Covariance cov(co);
  ContiguousCopy copy(*problem_);
  for (auto& [a, b] : blocks) {
    a = copy(a);
    b = copy(b);
  }
  // Nothing free (a held map): nothing to compute.
  res_.summary.covariance_ok = blocks.empty() || cov.Compute(blocks, copy.problem());
  if (res_.summary.covariance_ok) {
    cov_aps_ = free;
    joint_cov_ = Eigen::MatrixXd::Zero(2 * free.size(), 2 * free.size());
    for (std::size_t a = 0; a < free.size(); ++a) {
      for (std::size_t b = a; b < (joint ? free.size() : a + 1); ++b) {
        Eigen::Matrix<double, 2, 2, Eigen::RowMajor> C;
        cov.GetCovarianceBlock(copy(aps_[free[a]].xy.data()), copy(aps_[free[b]].xy.data()),
                               C.data());
        joint_cov_.block<2, 2>(2 * a, 2 * b) = C;
        joint_cov_.block<2, 2>(2 * b, 2 * a) = C.transpose();
      }
    }
    joint_ = joint;
    res_.summary.covariance = free.empty() ? "none" : joint ? "joint" : "marginal";
  }
  res_.summary.covariance_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void Builder::Collect() {
  LandmarkMap& map = res_.map;
  map.kind = kind_;
  map.range_scale = range_cal_[0];
  map.range_offset_m = range_cal_[1];
  if (kind_ == MeasurementKind::kRssi) {
    // A nightly map keeps the devices its prior knew that nobody walked
    // with tonight; a device whose offset no reading used is not written
    // (0 dB would read as estimated).
    if (prior_.map != nullptr) map.device_offsets_db = prior_.map->device_offsets_db;
    for (const auto& [dev, offset] : offsets_) {
      if (problem_->HasParameterBlock(&offsets_.at(dev))) map.device_offsets_db[dev] = offset;
    }
  }
  std::map<int, int> cov_slot;
  for (std::size_t k = 0; k < cov_aps_.size(); ++k) cov_slot[cov_aps_[k]] = static_cast<int>(k);
  std::vector<int> joint_rows;
  for (std::size_t i = 0; i < aps_.size(); ++i) {
    const ApState& ap = aps_[i];
    if (!problem_->HasParameterBlock(ap.xy.data())) continue;  // only in unplaced sessions
    MapAp m;
    m.id = ap.id;
    m.xy_m = Eigen::Vector2d(ap.xy[0], ap.xy[1]);
    const Vec2& pl = o_.per_ap_path_loss ? ap.pl : shared_pl_;
    m.path_loss = {pl[0], pl[1]};
    m.readings = ap.obs.size();
    m.sessions.assign(ap.sessions.begin(), ap.sessions.end());
    const auto slot = cov_slot.find(static_cast<int>(i));
    if (slot != cov_slot.end()) {
      m.covariance_m2 = joint_cov_.block<2, 2>(2 * slot->second, 2 * slot->second);
      const double sigma = std::sqrt(m.covariance_m2.trace());
      if (!(sigma <= o_.max_ap_sigma_m)) {
        std::ostringstream why;
        why << "not placed by the data: position sigma " << sigma << " m > " << o_.max_ap_sigma_m
            << " m";
        res_.dropped.push_back({ap.id, ap.obs.size(), why.str(), "not_placed"});
        ++res_.summary.aps_unplaced;
        continue;
      }
      joint_rows.push_back(slot->second);
    } else if (ap.prior != nullptr) {
      m.covariance_m2 = ap.prior->covariance_m2 * prior_.covariance_scale;
    } else {
      m.covariance_m2 = Eigen::Matrix2d::Identity() * 1e4;  // unknown: very loose
    }
    map.aps.push_back(m);
  }
  if (joint_ && joint_rows.size() == map.aps.size()) {
    const std::size_t n = joint_rows.size();
    map.joint_covariance_m2.resize(2 * n, 2 * n);
    for (std::size_t a = 0; a < n; ++a) {
      for (std::size_t b = 0; b < n; ++b) {
        map.joint_covariance_m2.block<2, 2>(2 * a, 2 * b) =
            joint_cov_.block<2, 2>(2 * joint_rows[a], 2 * joint_rows[b]);
      }
    }
  }
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (!placed_[ti]) continue;
    const Track& t = tracks_[ti];
    RefinedTrack r;
    r.id = t.id;
    r.node_t_ns = t.node_t_ns;
    for (const Vec2& p : nodes_[ti]) r.node_xy_m.push_back({p[0], p[1]});
    r.dr_node_xy_m = initial_nodes_[ti];
    r.heading_bias_radians = session_[ti][0];
    r.step_scale = session_[ti][1];
    r.anchor_marks = anchors_[ti];
    if (ti < session_fit_.size()) {
      r.radio_readings = session_fit_[ti].first;
      r.median_radio_residual_sigmas = session_fit_[ti].second;
    }
    r.dr_t_ns = t.dr_t_ns;
    r.dr_path_xy_m = t.dr_path_xy_m;
    res_.tracks.push_back(std::move(r));
  }
}

std::size_t Builder::ReleaseMovedLandmarks() {
  std::vector<int> moved;
  for (const auto& [index, block] : prior_blocks_) {
    ApState& ap = aps_[static_cast<std::size_t>(index)];
    if (ap.obs.size() < o_.min_readings) continue;
    // Tonight's readings of this AP alone, everything else held as solved.
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem local(po);
    std::vector<Vec2> nodes;  // copies: the local problem holds them constant
    nodes.reserve(ap.obs.size());
    Vec2 xy = ap.xy;
    Vec2 pl = o_.per_ap_path_loss ? ap.pl : shared_pl_;
    Vec2 cal = range_cal_;
    const std::unique_ptr<ceres::LossFunction> owned_loss(Loss(1.0));
    ceres::LossFunction* loss = owned_loss.get();
    for (const auto& [ti, k] : ap.obs) {
      if (!placed_[static_cast<std::size_t>(ti)]) continue;
      const Track& t = tracks_[static_cast<std::size_t>(ti)];
      const TrackReading& r = t.readings[static_cast<std::size_t>(k)];
      nodes.push_back(nodes_[static_cast<std::size_t>(ti)][static_cast<std::size_t>(r.node)]);
      double* node = nodes.back().data();
      if (kind_ == MeasurementKind::kRssi) {
        local.AddResidualBlock(
            RssiFactor::Create(r.value, o_.rssi_sigma_db, offsets_[t.device], r.lever_m), loss,
            node, xy.data(), pl.data());
        local.SetParameterBlockConstant(pl.data());
      } else {
        local.AddResidualBlock(CalibratedRangeFactor::Create(r.value, o_.range_sigma_m), loss, node,
                               xy.data(), cal.data());
        local.SetParameterBlockConstant(cal.data());
      }
      local.SetParameterBlockConstant(node);
    }
    if (nodes.size() < o_.min_readings) continue;
    ceres::Solver::Options so = DefaultSolverOptions();
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = 50;
    so.num_threads = 1;
    // From tonight's joint estimate and from where the map had it.
    Vec2 best = xy;
    double best_cost = std::numeric_limits<double>::infinity();
    for (const Vec2& start : {ap.xy, Vec2{ap.prior->xy_m.x(), ap.prior->xy_m.y()}}) {
      xy = start;
      ceres::Solver::Summary sum;
      ceres::Solve(so, &local, &sum);
      if (sum.IsSolutionUsable() && sum.final_cost < best_cost) {
        best_cost = sum.final_cost;
        best = xy;
      }
    }
    if (!std::isfinite(best_cost)) continue;  // neither start converged: no verdict
    xy = best;
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = 0;  // a direction tonight's readings do not fix: no verdict
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{xy.data(), xy.data()}};
    Eigen::Matrix2d C;
    if (!cov.Compute(blocks, &local) || !cov.GetCovarianceBlock(xy.data(), xy.data(), C.data())) {
      continue;
    }
    const Eigen::Vector2d d(xy[0] - ap.prior->xy_m.x(), xy[1] - ap.prior->xy_m.y());
    const Eigen::Matrix2d S = ap.prior->covariance_m2 * prior_.covariance_scale + C;
    const double q = d.dot(S.ldlt().solve(d));
    if (d.norm() >= prior_.release_min_move_m && q >= prior_.release_mahalanobis2) {
      moved.push_back(static_cast<int>(index));
      ap.xy = xy;  // restart it from tonight's own estimate
    }
  }
  for (int index : moved) {
    problem_->RemoveResidualBlock(prior_blocks_.at(index));
    prior_blocks_.erase(index);
    --res_.summary.anchor_residuals;
    res_.released.push_back(aps_[static_cast<std::size_t>(index)].id);
  }
  return moved.size();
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
  if (o_.coarse_to_fine) {
    ceres::Problem coarse(po);
    Assemble(&coarse, o_.coarse_sigma_factor, true);
    ceres::Solve(so, &coarse, &res_.summary.coarse);
  }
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
  const std::vector<std::vector<double>> start_state =
      o_.walkable != nullptr ? State() : std::vector<std::vector<double>>{};
  ceres::Solve(fine_options, problem_.get(), &res_.summary.fine);
  res_.summary.final_cost = res_.summary.fine.final_cost;
  res_.summary.solve_seconds = std::max(0.0, res_.summary.coarse.total_time_in_seconds) +
                               res_.summary.fine.total_time_in_seconds;
  res_.summary.solve_seconds += MultiStartRefinement(so, start_state);
  if (!res_.summary.fine.IsSolutionUsable()) {
    res_.summary.message = "Ceres: " + res_.summary.fine.message;
  }
  if (prior_.map != nullptr && !prior_.hold && prior_.release_moved &&
      res_.summary.message.empty()) {
    if (ReleaseMovedLandmarks() > 0) {
      ceres::Solver::Summary again;
      if (recorder) recorder->Continue();
      ceres::Solve(fine_options, problem_.get(), &again);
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
  if (holdout_ != nullptr) ScoreHeldOut();
  // The solve that ended the work stopped at the cap (a multi-start keeps
  // its best start's summary; a release's second solve is appended).
  {
    const ceres::TerminationType last =
        released_resolve_ ? last_termination_ : res_.summary.fine.termination_type;
    const bool capped = last == ceres::NO_CONVERGENCE;
    res_.summary.converged = last == ceres::CONVERGENCE;
    if (capped) {
      res_.summary.warnings.push_back(
          "the solve stopped at the iteration cap (" + std::to_string(o_.max_iterations) +
          ") before converging: a longer solve (--max-iterations) reaches a lower cost");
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
  if (!o_.compute_covariance && !res_.map.aps.empty()) {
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
    const std::string what =
        "no reading of the map's landmarks was used (" + std::to_string(prior_.map->aps.size()) +
        " in the map, " + std::to_string(res_.dropped.size()) +
        " landmark(s) left out; an empty "
        "map, a session without scans or away from the map, or every landmark too uncertain)";
    // A floor plan or fingerprint fixes still tie the walk down: then it is
    // only a warning.
    if (prior_.require_readings && res_.summary.walkable_residuals == 0 &&
        res_.summary.fix_residuals == 0) {
      res_.summary.message = what + ": the trajectory is not refined against the map";
    } else {
      res_.summary.warnings.push_back(what + ": the result is not tied to the map");
    }
  }
  return std::move(res_);
}

}  // namespace

namespace {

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
    // What to do with what does not fit: loosen priors the data contradicts
    // (once per prior), set aside every AP out, then the worst session out.
    std::vector<std::size_t> loosen_now;
    const Outlier* worst_session = nullptr;
    std::vector<const Outlier*> aps_out;
    const Outlier* worst_device = nullptr;
    std::vector<const Outlier*> implausible;
    const std::vector<Outlier>& out = builder.outliers();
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
    std::vector<std::pair<std::string, std::string>> sessions_out;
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
    const bool act = !loosen_now.empty() || !sessions_out.empty() || !aps_out.empty();
    std::string too_little;
    const double keep = 1.0 - options.max_set_aside_fraction;
    if (!sessions_out.empty() &&
        static_cast<double>(session_ids.size() - aside.sessions.size() - sessions_out.size()) <
            keep * static_cast<double>(session_ids.size())) {
      too_little = "setting aside " + std::to_string(aside.sessions.size() + sessions_out.size()) +
                   " of " + std::to_string(session_ids.size()) +
                   " session(s) would leave too few; the first: " + sessions_out.front().second;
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
        r.summary.message += " (" + too_little + ": nothing more is set aside)";
      } else if (act && round >= options.max_set_aside_rounds && !r.summary.message.empty()) {
        r.summary.message +=
            " (still, after " + std::to_string(round) + " round(s) of setting aside)";
      }
      // What was set aside or loosened is said where a reader looks.
      for (const LoosenedPrior& lp : loosened) {
        std::ostringstream w;
        w << "session '" << lp.session << "': its " << lp.what << " prior was loosened (estimate "
          << lp.value << ", " << lp.sigmas << " sigma of the prior; sigma " << lp.sigma_from
          << " -> " << lp.sigma_to << ")";
        r.summary.warnings.push_back(w.str());
      }
      if (!excluded_sessions.empty()) {
        r.summary.warnings.push_back(
            std::to_string(excluded_sessions.size()) +
            " session(s) set aside, not fitting (excluded_sessions); first: " +
            excluded_sessions.front().reason);
      }
      if (!excluded_aps.empty()) {
        r.summary.warnings.push_back(std::to_string(excluded_aps.size()) +
                                     " AP(s) set aside, not fitting (excluded_aps); first '" +
                                     excluded_aps.front().id + "': " + excluded_aps.front().reason);
      }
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

// BuildMap without the refine weight's choice.
MapBuildResult BuildMapChoosingDrift(const std::vector<Track>& tracks,
                                     const MapBuilderOptions& options, const PriorMap& prior) {
  if (!options.choose_heading_drift || !options.estimate_heading_bias) {
    return SolveSettingAside(tracks, options, prior);
  }
  // Heading drift off or on, chosen by held-out readings. First the data
  // with drift off, setting aside what does not fit: that also fixes what
  // both candidates leave out, so they are scored on the same readings.
  MapBuilderOptions off = options;
  off.heading_drift_sigma_rad_per_sqrt_m = 0.0;
  SetAside aside;
  MapBuildResult r = SolveSettingAside(tracks, off, prior, &aside);
  // Each candidate solved with alternate blocks of every walk's readings
  // left out (a fold each), the held-out readings scored at its solution.
  const std::vector<double> candidates = {0.0, options.auto_heading_drift_sigma_rad_per_sqrt_m};
  std::vector<Builder::BlockCosts> blocks(candidates.size());
  std::vector<bool> usable(candidates.size(), true);
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    MapBuilderOptions o = options;
    o.heading_drift_sigma_rad_per_sqrt_m = candidates[c];
    o.compute_covariance = false;
    o.record_convergence = false;
    for (int fold = 0; fold < options.holdout_folds && usable[c]; ++fold) {
      const Holdout h{static_cast<TimeNs>(options.holdout_block_s * 1e9), options.holdout_folds,
                      fold};
      try {
        Builder b(tracks, o, prior, aside, &h);
        const MapBuildResult fit = b.Run();
        usable[c] = fit.summary.fine.IsSolutionUsable();
        blocks[c].insert(b.held_out_blocks().begin(), b.held_out_blocks().end());
      } catch (const std::invalid_argument&) {
        usable[c] = false;
      }
    }
  }
  // Paired over the blocks both scored: on only when its held-out cost is
  // lower by more than two standard errors of the mean difference (off
  // otherwise: the simpler model unless the data ask for more).
  std::vector<double> d;
  double sum_off = 0, sum_on = 0;
  std::size_t readings = 0;
  for (const auto& [key, v] : blocks[0]) {
    const auto it = blocks[1].find(key);
    if (it == blocks[1].end()) continue;
    d.push_back(v.second - it->second.second);
    sum_off += v.second;
    sum_on += it->second.second;
    readings += v.first;
  }
  double mean = 0, se = 0;
  for (double x : d) mean += x / static_cast<double>(d.size());
  if (d.size() >= 2) {
    double var = 0;
    for (double x : d) var += (x - mean) * (x - mean) / static_cast<double>(d.size() - 1);
    se = std::sqrt(var / static_cast<double>(d.size()));
  }
  const bool scored = usable[0] && usable[1] && d.size() >= 2;
  const double z = scored && se > 0 ? mean / se : 0.0;
  bool on = scored && z > 2.0;
  ModelChoice m;
  m.model = "heading_drift";
  std::ostringstream criterion;
  criterion << "held-out readings: alternate blocks of " << options.holdout_block_s
            << " s of each walk left out (" << options.holdout_folds << " folds), each model "
            << "scored by their robust cost at its solution; on (" << candidates[1] * 180.0 / kPi
            << " deg per sqrt(m)) only when lower than off by more than 2 standard errors of "
            << "the paired per-block difference";
  m.criterion = criterion.str();
  const double per = readings > 0 ? 1.0 / static_cast<double>(readings) : 0.0;
  m.evidence = {{"off", usable[0] ? sum_off * per : std::numeric_limits<double>::infinity()},
                {"on", usable[1] ? sum_on * per : std::numeric_limits<double>::infinity()},
                {"blocks", static_cast<double>(d.size())},
                {"readings", static_cast<double>(readings)},
                {"z", z}};
  if (on) {
    MapBuilderOptions with = options;
    with.heading_drift_sigma_rad_per_sqrt_m = candidates[1];
    MapBuildResult r_on = SolveSettingAside(tracks, with, prior);
    if (r_on.summary.IsSolutionUsable() || !r.summary.IsSolutionUsable()) {
      r = std::move(r_on);
    } else {
      on = false;
      r.summary.warnings.push_back(
          "heading drift: on predicted the held-out readings better, but its solve with every "
          "reading was not usable (" +
          r_on.summary.message + "); off kept");
    }
  }
  if (!scored) {
    r.summary.warnings.push_back(
        "heading drift: no choice could be made (a candidate's held-out solve was not usable, or "
        "fewer than two blocks were scored by both: walks shorter than " +
        std::to_string(2 * options.holdout_block_s) + " s?); off kept");
  }
  m.chosen = on ? "on" : "off";
  r.summary.models.push_back(m);
  return r;
}

}  // namespace

MapBuildResult BuildMap(const std::vector<Track>& tracks, const MapBuilderOptions& options,
                        const PriorMap& prior) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  MapBuildResult r = BuildMapChoosingDrift(tracks, options, prior);
  // How much the map's WiFi weighs in a refinement against it: chosen by
  // held-out marks on these sessions (solvers/refine.h), recorded in the map.
  const bool rssi = !tracks.empty() && tracks.front().kind == MeasurementKind::kRssi;
  if (options.choose_refine_rssi_sigma && rssi && !prior.hold && r.summary.IsSolutionUsable()) {
    MapBuilderOptions build = options;
    for (const ModelChoice& m : r.summary.models) {
      if (m.model == "heading_drift") {
        build.heading_drift_sigma_rad_per_sqrt_m =
            m.chosen == "on" ? options.auto_heading_drift_sigma_rad_per_sqrt_m : 0.0;
      }
    }
    std::vector<std::string> aside;
    for (const ExcludedSession& e : r.excluded_sessions) aside.push_back(e.id);
    for (const std::string& id : r.unplaced_sessions) aside.push_back(id);
    std::vector<ModelChoice> choices;
    RefineChoice chosen;
    try {
      chosen = ChooseRefineSettings(tracks, build, prior, aside, {}, &choices);
    } catch (const std::exception& e) {
      // An optional step: the map stands without it.
      choices = {{"refine_rssi_sigma_db", std::string("none: ") + e.what(), "", {}}};
      if (options.walkable != nullptr) {
        choices.push_back({"refine_start", choices.front().chosen, "", {}});
      }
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
