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

#include <Eigen/Core>

#include "iloc/factors/whitening.h"

namespace iloc {

class PositionPriorFactor {
 public:
  static constexpr int kNumResiduals = 2;
  static constexpr int kXySize = 2;

  /// @param prior_xy_m the prior position (m).
  /// @param covariance_m2 its 2x2 covariance (m^2), symmetric positive
  ///        definite.
  /// @throws std::invalid_argument if the covariance is not SPD.
  PositionPriorFactor(const Eigen::Vector2d& prior_xy_m, const Eigen::Matrix2d& covariance_m2)
      : prior_xy_m_(prior_xy_m),
        sqrt_information_t_(SqrtInformationT(covariance_m2, "PositionPriorFactor")) {}

  template <typename T>
  bool operator()(const T* const xy, T* residual) const {
    const T dx = xy[0] - T(prior_xy_m_.x());
    const T dy = xy[1] - T(prior_xy_m_.y());
    WhitenXy(sqrt_information_t_, dx, dy, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& prior_xy_m,
                                     const Eigen::Matrix2d& covariance_m2) {
    return new ceres::AutoDiffCostFunction<PositionPriorFactor, kNumResiduals, kXySize>(
        new PositionPriorFactor(prior_xy_m, covariance_m2));
  }

 private:
  Eigen::Vector2d prior_xy_m_;
  Eigen::Matrix2d sqrt_information_t_;  // L^T, upper triangular
};

}  // namespace iloc
