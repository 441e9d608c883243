#include "iloc/solvers/robust_lateration.h"

#include <ceres/ceres.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "iloc/factors/rssi_factor.h"
#include "iloc/solvers/solver_options.h"

namespace iloc {
namespace {

// The options, checked before the members built from them.
const RobustLaterationOptions& Checked(const RobustLaterationOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  return options;
}

}  // namespace

bool RobustLaterationOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "RobustLaterationOptions: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (n != 0 && n < 3) return fail("n must be 0 (all heard) or at least 3");
  if (linear_n < 3) return fail("linear_n must be at least 3");
  if (loss != RobustLoss::kNone && !positive(loss_scale)) {
    return fail("loss_scale must be finite and > 0");
  }
  if (!positive(sigma_db)) return fail("sigma_db must be finite and > 0");
  if (!(max_distance_m > 0)) return fail("max_distance_m must be > 0 (infinity: no cap)");
  return true;
}

RobustLaterationLocator::RobustLaterationLocator(std::vector<std::optional<Eigen::Vector2d>> ap_xy,
                                                 std::vector<PathLossParams> params,
                                                 const RobustLaterationOptions& options)
    : ap_xy_(ap_xy),
      params_(params.size() == 1 ? std::vector<PathLossParams>(ap_xy.size(), params[0]) : params),
      options_(Checked(options)),
      linear_(ap_xy, params, options.linear_n, options.max_distance_m) {}

LocationEstimate RobustLaterationLocator::Locate(const std::vector<double>& rssi) const {
  LocationEstimate start = linear_.Locate(rssi);
  if (!start.valid) return start;
  std::vector<int> loud = LoudestWithPositions(rssi, ap_xy_);
  if (options_.n > 0 && static_cast<int>(loud.size()) > options_.n) loud.resize(options_.n);
  if (loud.size() < 3) return start;
  double xy[2] = {start.x_m, start.y_m};
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<std::array<double, 2>> aps(loud.size()), pl(loud.size());
  for (std::size_t i = 0; i < loud.size(); ++i) {
    aps[i] = {ap_xy_[loud[i]]->x(), ap_xy_[loud[i]]->y()};
    pl[i] = {params_[loud[i]].a_dbm, params_[loud[i]].gamma};
    ceres::LossFunction* loss = nullptr;
    if (options_.loss == RobustLoss::kHuber) loss = new ceres::HuberLoss(options_.loss_scale);
    if (options_.loss == RobustLoss::kCauchy) loss = new ceres::CauchyLoss(options_.loss_scale);
    problem.AddResidualBlock(RssiFactor::Create(rssi[loud[i]], options_.sigma_db), loss, xy,
                             aps[i].data(), pl[i].data());
    problem.SetParameterBlockConstant(aps[i].data());
    problem.SetParameterBlockConstant(pl[i].data());
  }
  ceres::Solver::Options options = DefaultSolverOptions();
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  ceres::Solver::Summary summary;
  SolveProblem(options, &problem, &summary);
  if (!summary.IsSolutionUsable()) return start;
  LocationEstimate est;
  est.x_m = xy[0];
  est.y_m = xy[1];
  est.valid = std::isfinite(xy[0]) && std::isfinite(xy[1]);
  return est.valid ? est : start;
}

}  // namespace iloc
