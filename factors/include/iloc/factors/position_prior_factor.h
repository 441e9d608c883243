#pragma once
/// Position prior / anchor factor (SPEC §5): a marked location, a known start
/// position, or an AP position from a previous map.
///
///   r = L^T (xy - prior_xy)                                  [dimensionless]
///
/// where L L^T = information = covariance^-1 (2x2, map frame, m^-2), so that
/// |r|^2 is the squared Mahalanobis distance.
/// Blocks, in order: xy[2] (m, map frame).

#include <ceres/autodiff_cost_function.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <stdexcept>

namespace iloc {

class PositionPriorFactor {
 public:
  static constexpr int kNumResiduals = 2;
  static constexpr int kXySize = 2;

  /// @param prior_xy_m the prior position (m).
  /// @param covariance_m2 its 2x2 covariance (m^2), symmetric positive
  ///        definite.
  /// @throws std::invalid_argument if the covariance is not SPD.
  PositionPriorFactor(const Eigen::Vector2d& prior_xy_m,
                      const Eigen::Matrix2d& covariance_m2)
      : prior_xy_m_(prior_xy_m) {
    const Eigen::LLT<Eigen::Matrix2d> llt(covariance_m2.inverse());
    if (!covariance_m2.allFinite() || llt.info() != Eigen::Success ||
        covariance_m2.determinant() <= 0.0) {
      throw std::invalid_argument(
          "PositionPriorFactor: covariance is not symmetric positive definite");
    }
    sqrt_information_t_ = llt.matrixL().transpose();
  }

  template <typename T>
  bool operator()(const T* const xy, T* residual) const {
    const T dx = xy[0] - T(prior_xy_m_.x());
    const T dy = xy[1] - T(prior_xy_m_.y());
    residual[0] = T(sqrt_information_t_(0, 0)) * dx +
                  T(sqrt_information_t_(0, 1)) * dy;
    residual[1] = T(sqrt_information_t_(1, 0)) * dx +
                  T(sqrt_information_t_(1, 1)) * dy;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& prior_xy_m,
                                     const Eigen::Matrix2d& covariance_m2) {
    return new ceres::AutoDiffCostFunction<PositionPriorFactor, kNumResiduals,
                                           kXySize>(
        new PositionPriorFactor(prior_xy_m, covariance_m2));
  }

 private:
  Eigen::Vector2d prior_xy_m_;
  Eigen::Matrix2d sqrt_information_t_;  // L^T, upper triangular
};

}  // namespace iloc
