#include "iloc/solvers/path_loss_fit_ls.h"

#include <ceres/ceres.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "iloc/solvers/solver_options.h"
#include "iloc/radio/path_loss.h"

namespace iloc {
namespace {

// r = (rssi - PL(d; A, gamma)) in dB; the distance is data here.
struct RangeRssiResidual {
  RangeRssiResidual(double d, double rssi) : d_(d), rssi_(rssi) {}
  template <typename T>
  bool operator()(const T* const path_loss, T* r) const {
    r[0] = T(rssi_) - PredictRssiDbm(T(d_), path_loss[0], path_loss[1]);
    return true;
  }
  double d_, rssi_;
};

// Quadratic penalty for gamma outside [lo, hi] (keeps the fit physical).
struct GammaRangePrior {
  GammaRangePrior(double lo, double hi) : lo_(lo), hi_(hi) {}
  template <typename T>
  bool operator()(const T* const path_loss, T* r) const {
    const T g = path_loss[1];
    r[0] = g < T(lo_) ? T(10.0) * (T(lo_) - g) : g > T(hi_) ? T(10.0) * (g - T(hi_)) : T(0.0);
    return true;
  }
  double lo_, hi_;
};

void Solve(const std::vector<const RangeSample*>& samples, const LsFitOptions& o, double* params) {
  ceres::Problem problem;
  for (const RangeSample* s : samples) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RangeRssiResidual, 1, 2>(
                                 new RangeRssiResidual(s->distance_m, s->rssi_dbm)),
                             o.huber_db > 0 ? new ceres::HuberLoss(o.huber_db) : nullptr, params);
  }
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GammaRangePrior, 1, 2>(
                               new GammaRangePrior(o.gamma_min, o.gamma_max)),
                           nullptr, params);
  ceres::Solver::Options options = DefaultSolverOptions();
  options.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  SolveProblem(options, &problem, &summary);
}

}  // namespace

bool LsFitOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "LsFitOptions: " + what;
    return false;
  };
  if (!(std::isfinite(huber_db) && huber_db >= 0)) {
    return fail("huber_db must be finite and >= 0 (0: plain least squares)");
  }
  if (!(std::isfinite(min_samples_per_ap) && min_samples_per_ap >= 1)) {
    return fail("min_samples_per_ap must be finite and at least 1");
  }
  if (!(std::isfinite(gamma_min) && gamma_min > 0)) return fail("gamma_min must be finite and > 0");
  if (!(std::isfinite(gamma_max) && gamma_max >= gamma_min)) {
    return fail("gamma_max must be finite and >= gamma_min");
  }
  return true;
}

PathLossFit FitPathLossLeastSquares(const std::vector<RangeSample>& samples, std::size_t num_aps,
                                    const LsFitOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  if (samples.empty()) throw std::invalid_argument("FitPathLossLeastSquares: no samples");
  std::vector<const RangeSample*> all;
  for (const RangeSample& s : samples) all.push_back(&s);
  double global[2] = {-40.0, 3.0};
  Solve(all, o, global);
  PathLossFit fit;
  fit.global = {global[0], global[1]};
  fit.samples = samples.size();
  std::vector<PathLossParams> used = {fit.global};
  if (o.per_ap) {
    std::vector<std::vector<const RangeSample*>> by_ap(num_aps);
    for (const RangeSample& s : samples) by_ap.at(s.ap).push_back(&s);
    fit.per_ap.assign(num_aps, fit.global);
    for (std::size_t a = 0; a < num_aps; ++a) {
      if (by_ap[a].size() < o.min_samples_per_ap) continue;
      double p[2] = {global[0], global[1]};
      Solve(by_ap[a], o, p);
      fit.per_ap[a] = {p[0], p[1]};
    }
    used = fit.per_ap;
  }
  fit.sigma_db = RssiResidualRms(samples, used);
  fit.distance = DistanceErrors(samples, used);
  return fit;
}

}  // namespace iloc
