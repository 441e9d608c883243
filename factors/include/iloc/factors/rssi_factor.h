#pragma once
/// RSSI factor (SPEC §3 eq. 2.3.1, §5): one per (scan, AP) reading.
///
///   r = (rssi_dbm - offset_db - (A - 10 gamma log10(max(d, d_min)))) / sigma_db
///   d = |device_xy + lever - ap_xy|                           [m, map frame]
///
/// Dimensionless (whitened). Blocks, in order:
///   device_xy[2] (m), ap_xy[2] (m), path_loss[2] = {A (dBm at 1 m), gamma}.
/// `lever` (m, default 0) is where the reading was heard relative to the
/// pose node, from the dead reckoning: readings heard between nodes are
/// placed without a node each.
/// `offset_db` is a known device offset (the variant with the offset as a
/// parameter block is RssiFactorWithOffset). d is floored at
/// kMinDistanceM: sqrt(0) is never differentiated (the squared distance is
/// floored before the root) and log10(0) never evaluated.

#include <ceres/autodiff_cost_function.h>

#include <cmath>

#include <Eigen/Core>

#include "iloc/factors/whitening.h"
#include "iloc/radio/path_loss.h"

namespace iloc {

/// The distance |a - b| floored at kMinDistanceM, safe for Jets at a == b.
template <typename T>
T FlooredDistance(const T* a, const T* b) {
  using std::sqrt;
  const T dx = a[0] - b[0], dy = a[1] - b[1];
  const T d2 = dx * dx + dy * dy;
  const T floor2 = T(kMinDistanceM * kMinDistanceM);
  return d2 < floor2 ? T(kMinDistanceM) : sqrt(d2);
}

class RssiFactor {
 public:
  static constexpr int kNumResiduals = 1, kXySize = 2, kPathLossSize = 2;

  /// @param lever_m where the reading was heard relative to the pose node
  ///        (m, map frame): the device is at device_xy + lever_m.
  RssiFactor(double rssi_dbm, double sigma_db, double offset_db = 0.0,
             const Eigen::Vector2d& lever_m = Eigen::Vector2d::Zero())
      : rssi_dbm_(internal::Finite(rssi_dbm, "RssiFactor", "rssi_dbm")),
        inv_sigma_(internal::InverseSigma(sigma_db, "RssiFactor")),
        offset_db_(internal::Finite(offset_db, "RssiFactor", "offset_db")),
        lever_m_(lever_m) {}

  template <typename T>
  bool operator()(const T* const device_xy, const T* const ap_xy, const T* const path_loss,
                  T* residual) const {
    const T at[2] = {device_xy[0] + T(lever_m_.x()), device_xy[1] + T(lever_m_.y())};
    const T d = FlooredDistance(at, ap_xy);
    residual[0] =
        (T(rssi_dbm_ - offset_db_) - PredictRssiDbm(d, path_loss[0], path_loss[1])) * T(inv_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(double rssi_dbm, double sigma_db, double offset_db = 0.0,
                                     const Eigen::Vector2d& lever_m = Eigen::Vector2d::Zero()) {
    return new ceres::AutoDiffCostFunction<RssiFactor, kNumResiduals, kXySize, kXySize,
                                           kPathLossSize>(
        new RssiFactor(rssi_dbm, sigma_db, offset_db, lever_m));
  }

 private:
  double rssi_dbm_, inv_sigma_, offset_db_;
  Eigen::Vector2d lever_m_;
};

/// RSSI factor with the device's RSSI offset as an unknown (SPEC §5: the
/// optional per-device RSSI offset), one per (scan, AP) reading.
///
///   r = (rssi_dbm - offset_db - (A - 10 gamma log10(max(d, d_min)))) / sigma_db
///   d = |device_xy + lever - ap_xy|                           [m, map frame]
///
/// Dimensionless (whitened). Blocks, in order:
///   device_xy[2] (m), ap_xy[2] (m), path_loss[2] = {A (dBm at 1 m), gamma},
///   offset_db[1] (dB: how far that device's readings lie above the model).
/// The distance floor is the same as RssiFactor's (FlooredDistance).
class RssiFactorWithOffset {
 public:
  static constexpr int kNumResiduals = 1, kXySize = 2, kPathLossSize = 2, kOffsetSize = 1;

  /// @param lever_m as RssiFactor's: the device is at device_xy + lever_m.
  RssiFactorWithOffset(double rssi_dbm, double sigma_db,
                       const Eigen::Vector2d& lever_m = Eigen::Vector2d::Zero())
      : rssi_dbm_(internal::Finite(rssi_dbm, "RssiFactorWithOffset", "rssi_dbm")),
        inv_sigma_(internal::InverseSigma(sigma_db, "RssiFactorWithOffset")),
        lever_m_(lever_m) {}

  template <typename T>
  bool operator()(const T* const device_xy, const T* const ap_xy, const T* const path_loss,
                  const T* const offset_db, T* residual) const {
    const T at[2] = {device_xy[0] + T(lever_m_.x()), device_xy[1] + T(lever_m_.y())};
    const T d = FlooredDistance(at, ap_xy);
    residual[0] = (T(rssi_dbm_) - offset_db[0] - PredictRssiDbm(d, path_loss[0], path_loss[1])) *
                  T(inv_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(double rssi_dbm, double sigma_db,
                                     const Eigen::Vector2d& lever_m = Eigen::Vector2d::Zero()) {
    return new ceres::AutoDiffCostFunction<RssiFactorWithOffset, kNumResiduals, kXySize, kXySize,
                                           kPathLossSize, kOffsetSize>(
        new RssiFactorWithOffset(rssi_dbm, sigma_db, lever_m));
  }

 private:
  double rssi_dbm_, inv_sigma_;
  Eigen::Vector2d lever_m_;
};

}  // namespace iloc
