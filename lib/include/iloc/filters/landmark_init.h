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
  double sigma_m = 1;  ///< range noise plus the position's uncertainty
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
  /// InitializeLandmarkRssi: reject when another distinct minimum costs less
  /// than this much more than the best (chi-square units, scaled by the
  /// best fit's reduced chi-square when it is above 1).
  double ambiguity_chi2 = 2.0;
  /// Accept only if the larger principal position sigma of the estimate is
  /// below this (m): a landmark placed from weak geometry pulls the pose
  /// more than it helps (InitializeLandmarkRssi only).
  double max_sigma_m = 1e9;
  /// ... and below this fraction of the distance from the estimate to the
  /// nearest place it was read from (at least 1 m): the EKF linearises the
  /// log-distance model there, which holds only while the landmark's
  /// uncertainty is small against its distance (InitializeLandmarkRssi
  /// only; infinity: no limit).
  double max_sigma_fraction = 1e9;
  /// InitializeLandmarkRssi: accept only if at least this share of the
  /// position's likelihood over the whole area the readings allow lies
  /// near the fit, within 3 of its larger sigmas (at least 1.5 cells of the
  /// coarse grid). The likelihood has A profiled, its prior included. It
  /// covers the readings' box widened by the distance the prior power gives
  /// the weakest reading (1-50 m): a fine grid (41 points an axis) over the
  /// disk near the fit, a coarse one (41 points an axis) over the rest of
  /// the box, each point weighed by its cell's area. The EKF carries the
  /// landmark as the fit's Gaussian, which holds 99 % within 3 sigma. Weak,
  /// far readings can fit a minimum with a sigma of 2 m while the likelihood
  /// is hardly lower 30 m away; then the Gaussian is not the landmark.
  /// 0: no test.
  double min_likelihood_share = 0.0;
  int starts = 12;      ///< starting points on a ring around the centroid
  int iterations = 15;  ///< Gauss-Newton iterations per start

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

struct LandmarkInitResult {
  bool ok = false;
  std::string reason;  ///< why not, when !ok
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance_m2 = Eigen::Matrix2d::Zero();  ///< (J^T W J)^-1
  double rms_sigma = 0;                                     ///< RMS whitened residual of the best
};

/// @throws std::invalid_argument for invalid options.
LandmarkInitResult InitializeLandmark(const std::vector<RangeObservation>& obs,
                                      const LandmarkInitOptions& options = {});

/// An RSSI reading of an unseen landmark, taken at `from_xy_m`.
struct RssiObservation {
  Eigen::Vector2d from_xy_m;
  double rssi_dbm = 0;
  double sigma_db = 4;  ///< RSSI noise plus the position's uncertainty in dB
};

struct RssiInitResult {
  bool ok = false;
  std::string reason;
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  double a_dbm = 0;                                      ///< RSSI at 1 m
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< of (x, y, A)
  double rms_sigma = 0;
};

/// The landmark's position and its RSSI at 1 m from RSSI readings, h = A -
/// 10 gamma log10 |p - m| with gamma known and A unknown (prior a_prior_dbm
/// +- a_prior_sigma_db, one more residual): the device offset and the AP's
/// power (and the first wall) are absorbed into A, so only the shape of the
/// RSSI over the walk places the landmark. Multi-start Gauss-Newton on (x,
/// y, A); the same spread and residual tests as InitializeLandmark, the
/// ambiguity test on the cost difference (ambiguity_chi2).
/// @throws std::invalid_argument for a gamma or prior that is not finite and
/// positive, a reading that is not finite, or invalid options.
RssiInitResult InitializeLandmarkRssi(const std::vector<RssiObservation>& obs, double gamma,
                                      double a_prior_dbm, double a_prior_sigma_db,
                                      const LandmarkInitOptions& options = {});

}  // namespace iloc
