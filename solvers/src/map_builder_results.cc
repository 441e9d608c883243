// The offline solver's results: covariance, the map and tracks, and the
// release of landmarks that moved against a prior map.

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

namespace {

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

}  // namespace

void Builder::ComputeCovariance() {
  const auto t0 = std::chrono::steady_clock::now();
  // The held turn and scale (hold_rotation_, hold_scale_) fixed where the
  // solve stops in a valley the data do not see; the covariance keeps that
  // valley's width, as the heading and scale priors alone give it (an AP far from the one anchored
  // place is uncertain across the line to it by the map's turn).
  for (ceres::ResidualBlockId id : gauge_blocks_) problem_->RemoveResidualBlock(id);
  gauge_blocks_.clear();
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
  if (!joint) {
    res_.summary.warnings.push_back(
        std::to_string(free.size()) + " APs solved, more than the " +
        std::to_string(o_.max_joint_covariance_aps) +
        " of a joint covariance: the map has their marginals only, and so has the EKF seed "
        "(its landmarks start uncorrelated)");
  }
  std::vector<std::pair<const double*, const double*>> blocks;
  for (std::size_t a = 0; a < free.size(); ++a) {
    for (std::size_t b = a; b < (joint ? free.size() : a + 1); ++b) {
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
  {
    const SerialOpenMp serial;
    res_.summary.covariance_ok = blocks.empty() || cov.Compute(blocks, copy.problem());
  }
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
    r.heading_error_from = t.heading_error_from;
    r.heading_error_sigma_rad = t.heading_error_sigma_rad;
    r.heading_error_length_m = t.heading_error_length_m;
    r.heading_sigma_per_step_rad = t.heading_sigma_per_step_rad;
    r.anchor_marks = anchors_[ti];
    if (ti < session_fit_.size()) {
      r.radio_readings = session_fit_[ti].first;
      r.median_radio_residual_sigmas = session_fit_[ti].second;
    }
    r.dr_t_ns = t.dr_t_ns;
    r.dr_path_xy_m = t.dr_path_xy_m;
    if (ti == 0 && res_.summary.start_kept_unsolved) {
      r.kept_path_t_ns = kept_path_t_ns_;
      r.kept_path_xy_m = kept_path_xy_m_;
    }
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
      SolveProblem(so, &local, &sum);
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

}  // namespace builder_internal
}  // namespace iloc
