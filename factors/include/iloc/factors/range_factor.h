#pragma once
/// Range factors (SPEC §4 eq. 3.3.20, §5: the residual in metres), one per
/// (pose, landmark) range, e.g. a distance inverted from RSSI with the
/// path-loss model.
///
/// RangeFactor:
///   r = (range_m - d) / sigma_m                              [dimensionless]
///   d = max(|pose_xy - landmark_xy|, d_min)                   [m, map frame]
/// Blocks, in order: pose_xy[2] (m), landmark_xy[2] (m).
///
/// CalibratedRangeFactor (a per-landmark or per-device range calibration):
///   r = (range_m - (scale d + offset)) / sigma_m             [dimensionless]
/// Blocks, in order: pose_xy[2] (m), landmark_xy[2] (m),
///   calibration[2] = {scale (dimensionless), offset (m)}.
///
/// d is floored at kMinDistanceM exactly as in the RSSI factors
/// (FlooredDistance): sqrt(0) is never differentiated, and at the floor the
/// Jacobians with respect to the positions are zero.

#include <ceres/autodiff_cost_function.h>

#include "iloc/factors/rssi_factor.h"
#include "iloc/radio/path_loss.h"

namespace iloc {

class RangeFactor {
 public:
  static constexpr int kNumResiduals = 1, kXySize = 2;

  /// @param range_m the measured range (m).
  /// @param sigma_m its standard deviation (m), > 0.
  /// @throws std::invalid_argument unless both are finite and sigma_m > 0.
  RangeFactor(double range_m, double sigma_m)
      : range_m_(internal::Finite(range_m, "RangeFactor", "range_m")),
        inv_sigma_(internal::InverseSigma(sigma_m, "RangeFactor")) {}

  template <typename T>
  bool operator()(const T* const pose_xy, const T* const landmark_xy, T* residual) const {
    residual[0] = (T(range_m_) - FlooredDistance(pose_xy, landmark_xy)) * T(inv_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(double range_m, double sigma_m) {
    return new ceres::AutoDiffCostFunction<RangeFactor, kNumResiduals, kXySize, kXySize>(
        new RangeFactor(range_m, sigma_m));
  }

 private:
  double range_m_, inv_sigma_;
};

class CalibratedRangeFactor {
 public:
  static constexpr int kNumResiduals = 1, kXySize = 2, kCalibrationSize = 2;

  /// @param range_m the measured range (m).
  /// @param sigma_m its standard deviation (m), > 0.
  /// @throws std::invalid_argument unless both are finite and sigma_m > 0.
  CalibratedRangeFactor(double range_m, double sigma_m)
      : range_m_(internal::Finite(range_m, "CalibratedRangeFactor", "range_m")),
        inv_sigma_(internal::InverseSigma(sigma_m, "CalibratedRangeFactor")) {}

  template <typename T>
  bool operator()(const T* const pose_xy, const T* const landmark_xy, const T* const calibration,
                  T* residual) const {
    const T d = FlooredDistance(pose_xy, landmark_xy);
    residual[0] = (T(range_m_) - (calibration[0] * d + calibration[1])) * T(inv_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(double range_m, double sigma_m) {
    return new ceres::AutoDiffCostFunction<CalibratedRangeFactor, kNumResiduals, kXySize, kXySize,
                                           kCalibrationSize>(
        new CalibratedRangeFactor(range_m, sigma_m));
  }

 private:
  double range_m_, inv_sigma_;
};

}  // namespace iloc
