#pragma once
/// Interpolated position factor (SPEC §5 anchors): a marked location whose
/// time lies between the times of two poses p_i and p_j.
///
///   r = L^T (((1 - alpha) p_i + alpha p_j) - mark_xy)        [dimensionless]
///
/// where alpha = (t_mark - t_i) / (t_j - t_i) in [0, 1] and L L^T =
/// information = covariance^-1 (2x2, map frame, m^-2), so that |r|^2 is the
/// squared Mahalanobis distance (see whitening.h).
/// Blocks, in order: p_i[2] (m, map frame), p_j[2] (m, map frame).

#include <ceres/autodiff_cost_function.h>

#include <Eigen/Core>
#include <cmath>
#include <stdexcept>

#include "iloc/factors/whitening.h"

namespace iloc {

class InterpolatedPositionFactor {
 public:
  static constexpr int kNumResiduals = 2, kXySize = 2;

  /// @param mark_xy_m the marked location (m, map frame).
  /// @param covariance_m2 its 2x2 covariance (m^2), symmetric positive definite.
  /// @param alpha the mark's time as a fraction of the way from p_i to p_j.
  /// @throws std::invalid_argument if the covariance is not SPD or alpha is
  ///         not a finite number in [0, 1].
  InterpolatedPositionFactor(const Eigen::Vector2d& mark_xy_m, const Eigen::Matrix2d& covariance_m2,
                             double alpha)
      : mark_xy_m_(mark_xy_m),
        sqrt_information_t_(SqrtInformationT(covariance_m2, "InterpolatedPositionFactor")),
        alpha_(CheckedAlpha(alpha)) {}

  template <typename T>
  bool operator()(const T* const p_i, const T* const p_j, T* residual) const {
    const T a(alpha_), b(1.0 - alpha_);
    const T ex = (b * p_i[0] + a * p_j[0]) - T(mark_xy_m_.x());
    const T ey = (b * p_i[1] + a * p_j[1]) - T(mark_xy_m_.y());
    WhitenXy(sqrt_information_t_, ex, ey, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& mark_xy_m,
                                     const Eigen::Matrix2d& covariance_m2, double alpha) {
    return new ceres::AutoDiffCostFunction<InterpolatedPositionFactor, kNumResiduals, kXySize,
                                           kXySize>(
        new InterpolatedPositionFactor(mark_xy_m, covariance_m2, alpha));
  }

 private:
  static double CheckedAlpha(double alpha) {
    if (!std::isfinite(alpha) || alpha < 0.0 || alpha > 1.0) {
      throw std::invalid_argument("InterpolatedPositionFactor: alpha must be in [0, 1]");
    }
    return alpha;
  }

  Eigen::Vector2d mark_xy_m_;
  Eigen::Matrix2d sqrt_information_t_;  // L^T, upper triangular
  double alpha_;
};

}  // namespace iloc
