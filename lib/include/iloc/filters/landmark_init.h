#pragma once
/// Delayed landmark initialisation (SPEC §4, thesis §3.3.4): trilateration
/// of (position, range) pairs by multi-start Gauss-Newton. Shared by the EKF
/// SLAM and the offline solver.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace iloc {

struct RangeObservation {
  Eigen::Vector2d from_xy_m;  ///< where the range was taken
  double range_m = 0;
  double sigma_m = 1;         ///< range noise plus the position's uncertainty
};

struct LandmarkInitOptions {
  int min_observations = 3;
  /// Spread test: the smaller principal spread (sqrt of the smaller
  /// eigenvalue of the positions' scatter) must reach this (m): positions
  /// on a line cannot tell a landmark from its mirror image.
  double min_spread_m = 1.5;
  /// Accept only if the RMS of the whitened residuals is below this.
  double max_rms_sigma = 2.5;
  /// Reject when another distinct minimum (farther than `distinct_m`) has a
  /// cost within this factor of the best: a mirror or local minimum.
  double ambiguity_ratio = 1.5;
  double distinct_m = 2.0;
  int starts = 12;       ///< starting points on a ring around the centroid
  int iterations = 15;   ///< Gauss-Newton iterations per start
};

struct LandmarkInitResult {
  bool ok = false;
  std::string reason;               ///< why not, when !ok
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance_m2 = Eigen::Matrix2d::Zero();  ///< (J^T W J)^-1
  double rms_sigma = 0;             ///< RMS whitened residual of the best
};

LandmarkInitResult InitializeLandmark(const std::vector<RangeObservation>& obs,
                                      const LandmarkInitOptions& options = {});

}  // namespace iloc
