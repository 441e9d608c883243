// The offline solver's landmark re-seeding: after a joint solve, each AP
// the map does not hold is searched for over the whole region its readings
// were taken in (the poses, devices and calibration held as solved), moved
// where its readings fit far better, and the problem solved again; the new
// solution is kept only when its joint cost is lower (Builder::Run).

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <ceres/ceres.h>

#include "iloc/radio/path_loss.h"
#include "iloc/solvers/solver_options.h"
#include "map_builder_internal.h"
#include "parallel_for.h"

namespace iloc {
namespace builder_internal {

namespace {

// At most this many grid points per search; the spacing grows with the area.
constexpr double kMaxCells = 900.0;
// The coarse grid scores at most this many of the readings (evenly spread
// over them); the finer grids and the comparison score them all.
constexpr std::size_t kCoarseReadings = 150;
// The coarse grid's best points refined on the finer grid.
constexpr std::size_t kCoarseBest = 3;
// The margin around the readings' box searched (m), at least.
constexpr double kMinMarginM = 10.0;

}  // namespace

double Builder::ReseedCost(const ApState& ap, const std::vector<SeenFrom>& seen,
                           const Eigen::Vector2d& c, const ceres::LossFunction* loss,
                           const Vec2* pl_in, Vec2* pl_out) const {
  auto rho = [&](double s) {
    if (!loss) return s;
    double r[3];
    loss->Evaluate(s, r);
    return r[0];
  };
  double cost = 0;
  if (kind_ == MeasurementKind::kRssi) {
    const double w = 1.0 / (o_.rssi_sigma_db * o_.rssi_sigma_db);
    // The AP's own pair, free: A has its prior (as the solve's), and is
    // profiled out with gamma unless a pair is given.
    const bool own = o_.per_ap_path_loss && !o_.fixed_path_loss;
    const double a0 = o_.initial_path_loss.a_dbm;
    const double p = 1.0 / (o_.path_loss_a_sigma_db * o_.path_loss_a_sigma_db);
    double a = 0, g = 0;
    if (pl_in != nullptr) {
      a = (*pl_in)[0];
      g = (*pl_in)[1];
    } else if (!o_.per_ap_path_loss) {
      a = shared_pl_[0];
      g = shared_pl_[1];
    } else if (!own) {
      a = ap.pl[0];
      g = ap.pl[1];
    } else {
      // The weighted least squares of y = A - gamma L, L = 10 log10 d, with
      // A's prior; gamma inside its bounds.
      double n = 0, sl = 0, sll = 0, sy = 0, syl = 0;
      for (const SeenFrom& s : seen) {
        const double l = 10.0 * std::log10(std::max((s.xy - c).norm(), kMinDistanceM));
        n += 1;
        sl += l;
        sll += l * l;
        sy += s.value;
        syl += s.value * l;
      }
      // A (w n + p) - gamma w sl = w sy + p a0;  -A sl + gamma sll = -syl
      const double m11 = w * n + p, m12 = -w * sl, m21 = -sl, m22 = sll;
      const double det = m11 * m22 - m12 * m21;
      const double b1 = w * sy + p * a0, b2 = -syl;
      g = std::abs(det) > 1e-12 ? (m11 * b2 - m21 * b1) / det : o_.initial_path_loss.gamma;
      g = std::clamp(g, o_.gamma_min, o_.gamma_max);
      a = (w * (sy + g * sl) + p * a0) / (w * n + p);
    }
    if (own) cost += 0.5 * p * (a - a0) * (a - a0);
    for (const SeenFrom& s : seen) {
      const double e = s.value - PredictRssiDbm((s.xy - c).norm(), a, g);
      cost += 0.5 * rho(e * e * w);
    }
    if (pl_out != nullptr) *pl_out = {a, g};
  } else {
    const double w = 1.0 / (o_.range_sigma_m * o_.range_sigma_m);
    const bool cal = o_.estimate_range_calibration;
    for (const SeenFrom& s : seen) {
      const double d = std::max((s.xy - c).norm(), kMinDistanceM);
      const double e = s.value - (cal ? range_cal_[0] * d + range_cal_[1] : d);
      cost += 0.5 * rho(e * e * w);
    }
  }
  return cost;
}

std::size_t Builder::ReseedLandmarks() {
  const bool held_map = prior_.map != nullptr && prior_.hold;
  std::vector<std::size_t> candidates;
  for (std::size_t i = 0; i < aps_.size(); ++i) {
    const ApState& ap = aps_[i];
    if (ap.prior != nullptr || held_map || ap.obs.size() < o_.min_readings) continue;
    if (!problem_->HasParameterBlock(ap.xy.data()) ||
        problem_->IsParameterBlockConstant(ap.xy.data())) {
      continue;
    }
    candidates.push_back(i);
  }
  std::vector<char> moved(candidates.size(), 0);
  solvers_internal::ParallelFor(candidates.size(), o_.threads, [&](std::size_t j) {
    ApState& ap = aps_[candidates[j]];
    std::vector<SeenFrom> seen;
    seen.reserve(ap.obs.size());
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector2d hi = -lo;
    for (const auto& [ti, k] : ap.obs) {
      if (!placed_[static_cast<std::size_t>(ti)]) continue;
      const Track& t = tracks_[static_cast<std::size_t>(ti)];
      const TrackReading& r = t.readings[static_cast<std::size_t>(k)];
      const Vec2& node = nodes_[static_cast<std::size_t>(ti)][static_cast<std::size_t>(r.node)];
      // As RadioFactor places them: an RSSI reading where it was heard,
      // less its device's offset; a range at its node.
      const bool rssi = kind_ == MeasurementKind::kRssi;
      const Eigen::Vector2d xy =
          Eigen::Vector2d(node[0], node[1]) + (rssi ? r.lever_m : Eigen::Vector2d::Zero().eval());
      seen.push_back({xy, r.value - (rssi ? offsets_.at(t.device) : 0.0)});
      lo = lo.cwiseMin(xy);
      hi = hi.cwiseMax(xy);
    }
    if (seen.size() < o_.min_readings) return;
    const Eigen::Vector2d here(ap.xy[0], ap.xy[1]);
    const double margin = std::max(kMinMarginM, 0.25 * (hi - lo).maxCoeff());
    lo -= Eigen::Vector2d::Constant(margin);
    hi += Eigen::Vector2d::Constant(margin);
    const Eigen::Vector2d size = hi - lo;
    const double step = std::max(0.5, std::sqrt(size.x() * size.y() / kMaxCells));
    const std::unique_ptr<ceres::LossFunction> loss(Loss(1.0));
    std::vector<SeenFrom> few;
    const std::size_t stride = (seen.size() + kCoarseReadings - 1) / kCoarseReadings;
    for (std::size_t i = 0; i < seen.size(); i += stride) few.push_back(seen[i]);
    // A coarse grid and a finer one around each of its best few points, on
    // a subset of the readings; the best point found and the AP's own are
    // then compared on all of them.
    std::vector<std::pair<double, Eigen::Vector2d>> coarse;
    for (double x = lo.x(); x <= hi.x(); x += step) {
      for (double y = lo.y(); y <= hi.y(); y += step) {
        coarse.push_back({ReseedCost(ap, few, {x, y}, loss.get(), nullptr, nullptr), {x, y}});
      }
    }
    const std::size_t keep = std::min(kCoarseBest, coarse.size());
    std::partial_sort(coarse.begin(), coarse.begin() + static_cast<std::ptrdiff_t>(keep),
                      coarse.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    double fine = std::numeric_limits<double>::infinity();
    Eigen::Vector2d at = here;
    for (std::size_t b = 0; b < keep; ++b) {
      for (int dx = -4; dx <= 4; ++dx) {
        for (int dy = -4; dy <= 4; ++dy) {
          const Eigen::Vector2d p = coarse[b].second + Eigen::Vector2d(dx, dy) * (step / 4.0);
          const double c = ReseedCost(ap, few, p, loss.get(), nullptr, nullptr);
          if (c < fine) {
            fine = c;
            at = p;
          }
        }
      }
    }
    const double best = ReseedCost(ap, seen, at, loss.get(), nullptr, nullptr);
    // Where it is: with its own path loss or the pair that fits there best.
    const double now = std::min(ReseedCost(ap, seen, here, loss.get(), nullptr, nullptr),
                                kind_ == MeasurementKind::kRssi && o_.per_ap_path_loss
                                    ? ReseedCost(ap, seen, here, loss.get(), &ap.pl, nullptr)
                                    : std::numeric_limits<double>::infinity());
    // Another basin (farther than the grid resolves) that fits clearly
    // better: the joint solve is restarted with the AP there.
    if ((at - here).norm() > 2.0 * step && best < now - o_.reseed_min_gain) {
      Vec2 pl{};
      ReseedCost(ap, seen, at, loss.get(), nullptr, &pl);
      ap.xy = {at.x(), at.y()};
      if (kind_ == MeasurementKind::kRssi && o_.per_ap_path_loss && !o_.fixed_path_loss) {
        ap.pl = pl;
      }
      moved[j] = 1;
    }
  });
  return static_cast<std::size_t>(std::count(moved.begin(), moved.end(), 1));
}

void Builder::ReseedAndSolve(const ceres::Solver::Options& so, ConvergenceRecorder* recorder) {
  // The held-out solves that choose a model compare the models from the
  // same starts; the build they choose for is re-seeded.
  if (holdout_ != nullptr) return;
  for (int round = 0; round < reseed_rounds_; ++round) {
    if (!res_.summary.fine.IsSolutionUsable()) return;
    const std::vector<std::vector<double>> before = State();
    const std::size_t traced = res_.convergence.cost.size();
    const std::size_t moved = ReseedLandmarks();
    if (moved == 0) return;
    // One trace: the solve's iteration 0 is not a new entry, as its
    // iterations below are merged without it.
    if (recorder != nullptr) recorder->Continue();
    ceres::Solver::Summary again;
    SolveProblem(so, problem_.get(), &again);
    res_.summary.solve_seconds += again.total_time_in_seconds;
    ++res_.summary.reseed_solves;
    if (!again.IsSolutionUsable() || !(again.final_cost < res_.summary.fine.final_cost)) {
      // The model prefers the solution it had: restored, and the trace
      // without the rejected solve.
      SetState(before);
      if (recorder != nullptr) {
        res_.convergence.cost.resize(traced);
        res_.convergence.ap_xy_m.resize(traced);
      }
      return;
    }
    res_.summary.aps_reseeded += moved;
    // One trace: the solve's iterations follow the first's.
    std::vector<ceres::IterationSummary> iterations = std::move(res_.summary.fine.iterations);
    if (again.iterations.size() > 1) {
      iterations.insert(iterations.end(), again.iterations.begin() + 1, again.iterations.end());
    }
    res_.summary.fine = std::move(again);
    res_.summary.fine.iterations = std::move(iterations);
    res_.summary.final_cost = res_.summary.fine.final_cost;
  }
}

}  // namespace builder_internal
}  // namespace iloc
