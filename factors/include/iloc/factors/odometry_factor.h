#pragma once
/// PDR odometry factors (SPEC §5): the dead-reckoned displacement between two
/// consecutive poses, with a covariance from step-length and heading
/// uncertainty.
///
/// PdrOdometryFactor:
///   r = L^T ((p_j - p_i) - delta_xy)                         [dimensionless]
/// Blocks, in order: p_i[2] (m, map frame), p_j[2] (m, map frame).
///
/// PdrOdometryFactorWithBias (a per-session heading bias and step-length
/// scale):
///   r = L^T (R(-b) (p_j - p_i) / s - delta_xy)               [dimensionless]
///   R(b) = [cos b, -sin b; sin b, cos b]   (counter-clockwise by b, SPEC §1)
/// The map displacement is taken back into the dead reckoning's frame and
/// units, where the covariance was computed: a walk shrunk together with its
/// scale does not shrink its residuals (written as s R(b) delta, a smaller
/// s would always fit the noise better, and the scale would collapse).
/// Blocks, in order: p_i[2] (m), p_j[2] (m),
///   session[2] = {heading bias b (rad), step-length scale s (dimensionless)}.
///
/// PdrOdometryFactorWithDrift: the same with the heading bias b + d_k, where
/// d_k is this displacement's heading drift (a random walk over the walk,
/// RandomWalkFactor in prior_factors.h; gyro and wheel headings wander):
///   r = L^T (R(-(b + d_k)) (p_j - p_i) / s - delta_xy)       [dimensionless]
/// Blocks, in order: p_i[2] (m), p_j[2] (m), session[2] as above,
///   drift[1] = {d_k (rad)}.
///
/// In all three, delta_xy (m) is the PDR displacement in the map frame and
/// L L^T = information = covariance^-1 (2x2, m^-2), so that |r|^2 is the
/// squared Mahalanobis distance (see whitening.h).

#include <ceres/autodiff_cost_function.h>

#include <Eigen/Core>
#include <cmath>

#include "iloc/factors/whitening.h"

namespace iloc {

class PdrOdometryFactor {
 public:
  static constexpr int kNumResiduals = 2, kXySize = 2;

  /// @param delta_xy_m the PDR displacement p_j - p_i (m, map frame).
  /// @param covariance_m2 its 2x2 covariance (m^2), symmetric positive definite.
  /// @throws std::invalid_argument if the covariance is not SPD.
  PdrOdometryFactor(const Eigen::Vector2d& delta_xy_m, const Eigen::Matrix2d& covariance_m2)
      : delta_xy_m_(delta_xy_m),
        sqrt_information_t_(SqrtInformationT(covariance_m2, "PdrOdometryFactor")) {}

  template <typename T>
  bool operator()(const T* const p_i, const T* const p_j, T* residual) const {
    const T ex = (p_j[0] - p_i[0]) - T(delta_xy_m_.x());
    const T ey = (p_j[1] - p_i[1]) - T(delta_xy_m_.y());
    WhitenXy(sqrt_information_t_, ex, ey, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& delta_xy_m,
                                     const Eigen::Matrix2d& covariance_m2) {
    return new ceres::AutoDiffCostFunction<PdrOdometryFactor, kNumResiduals, kXySize, kXySize>(
        new PdrOdometryFactor(delta_xy_m, covariance_m2));
  }

 private:
  Eigen::Vector2d delta_xy_m_;
  Eigen::Matrix2d sqrt_information_t_;  // L^T, upper triangular
};

class PdrOdometryFactorWithBias {
 public:
  static constexpr int kNumResiduals = 2, kXySize = 2, kSessionSize = 2;
  static constexpr double kMinStepScale = 0.05;

  /// @param delta_xy_m the PDR displacement p_j - p_i (m, map frame), before
  ///        the session's heading bias and step-length scale.
  /// @param covariance_m2 its 2x2 covariance (m^2), symmetric positive definite.
  /// @throws std::invalid_argument if the covariance is not SPD.
  PdrOdometryFactorWithBias(const Eigen::Vector2d& delta_xy_m, const Eigen::Matrix2d& covariance_m2)
      : delta_xy_m_(delta_xy_m),
        sqrt_information_t_(SqrtInformationT(covariance_m2, "PdrOdometryFactorWithBias")) {}

  template <typename T>
  bool operator()(const T* const p_i, const T* const p_j, const T* const session,
                  T* residual) const {
    using std::cos;
    using std::sin;
    // A step scale at or below kMinStepScale is not a walk: the evaluation
    // fails (Ceres then rejects the step) rather than divide by ~0.
    if (!(session[1] > T(kMinStepScale))) return false;
    const T c = cos(session[0]), s = sin(session[0]);
    const T mx = p_j[0] - p_i[0], my = p_j[1] - p_i[1];
    // R(-b) m / scale - delta
    const T ex = (c * mx + s * my) / session[1] - T(delta_xy_m_.x());
    const T ey = (-s * mx + c * my) / session[1] - T(delta_xy_m_.y());
    WhitenXy(sqrt_information_t_, ex, ey, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& delta_xy_m,
                                     const Eigen::Matrix2d& covariance_m2) {
    return new ceres::AutoDiffCostFunction<PdrOdometryFactorWithBias, kNumResiduals, kXySize,
                                           kXySize, kSessionSize>(
        new PdrOdometryFactorWithBias(delta_xy_m, covariance_m2));
  }

 private:
  Eigen::Vector2d delta_xy_m_;
  Eigen::Matrix2d sqrt_information_t_;  // L^T, upper triangular
};

class PdrOdometryFactorWithDrift {
 public:
  static constexpr int kNumResiduals = 2, kXySize = 2, kSessionSize = 2, kDriftSize = 1;

  /// As PdrOdometryFactorWithBias. @throws std::invalid_argument if the
  /// covariance is not SPD.
  PdrOdometryFactorWithDrift(const Eigen::Vector2d& delta_xy_m,
                             const Eigen::Matrix2d& covariance_m2)
      : biased_(delta_xy_m, covariance_m2) {}

  template <typename T>
  bool operator()(const T* const p_i, const T* const p_j, const T* const session,
                  const T* const drift, T* residual) const {
    const T turned[2] = {session[0] + drift[0], session[1]};
    return biased_(p_i, p_j, turned, residual);
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& delta_xy_m,
                                     const Eigen::Matrix2d& covariance_m2) {
    return new ceres::AutoDiffCostFunction<PdrOdometryFactorWithDrift, kNumResiduals, kXySize,
                                           kXySize, kSessionSize, kDriftSize>(
        new PdrOdometryFactorWithDrift(delta_xy_m, covariance_m2));
  }

 private:
  PdrOdometryFactorWithBias biased_;
};

}  // namespace iloc
