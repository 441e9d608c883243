#pragma once
/// Range-only EKF SLAM (SPEC §4, thesis §3.3-3.4): state q = [x, y, theta,
/// m1x, m1y, ...] and covariance P. Landmarks are known by id (a BSSID or a
/// beacon id); unseen ones are initialised late, from buffered (pose,
/// range) pairs (landmark_init.h). Between the pose and the landmarks, in
/// this order, as the options ask: the odometry scale, the measured
/// heading's bias, the range calibration [scale, offset], the device's RSSI
/// offset. A saved map (landmark means, their joint
/// covariance, ids) starts the next session: multi-user EKF SLAM.

#include <limits>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/filters/landmark_init.h"
#include "iloc/core/landmark_map.h"
#include "iloc/core/walkable_grid.h"

namespace iloc {

/// The chi-square quantile at `level` for k degrees of freedom, by Wilson
/// and Hilferty's cube-root normal approximation (within 1 % for k >= 3 at
/// levels up to 0.99, a few per cent beyond). @throws std::invalid_argument
/// for k < 1 or a level outside (0, 1).
double ChiSquareQuantile(int k, double level);

struct RangeSlamOptions {
  /// Odometry noise per prediction: sigma_d = distance_sigma_m + fraction * d,
  /// sigma_theta = heading_sigma_rad + heading_per_m * d.
  double distance_sigma_m = 0.01;
  double distance_sigma_fraction = 0.05;
  double heading_sigma_rad = 0.002;
  double heading_sigma_per_m = 0.01;
  /// PredictStep: the measured heading is absolute (a compass, a phone's
  /// rotation vector) and its error b is a Gauss-Markov process in the
  /// distance walked, not a random walk: stationary sigma
  /// heading_error_sigma_rad, correlation length heading_error_length_m
  /// (b' = phi b + w, phi = exp(-d / length), var w = (1 - phi^2) sigma^2).
  /// This error's part of the heading's uncertainty then stays bounded
  /// while the position's grows by its correlated stretches (a compass
  /// disturbance turns a few steps together). 0: the increments' random
  /// walk alone.
  double heading_error_sigma_rad = 0.0;
  double heading_error_length_m = 5.0;
  /// PredictStep: the measured heading's constant part of the error (a
  /// declination, how the phone sits in the hand) in the state, prior 0 +-
  /// this sigma: the measured heading is the true one plus this bias plus the
  /// Gauss-Markov error. 0: not in the state. It decays nowhere, so the
  /// position's uncertainty grows with the distance from the start; the
  /// increments' noise (heading_sigma_rad, heading_sigma_per_m) is then its
  /// random walk (the phone shifts in the hand), not the heading's.
  double heading_bias_sigma_rad = 0.0;
  /// Innovation gate (squared Mahalanobis, 1 dof): 9 = 3 sigma; 0: none.
  double gate = 9.0;
  /// CorrectRssi: Gauss-Newton iterations of the update (an iterated EKF:
  /// the path-loss model relinearised at each new estimate); 1 = the EKF.
  /// The gate reads the first linearisation's innovation.
  int rssi_iterations = 1;
  LandmarkInitOptions init;
  /// At most this many buffered observations per unseen landmark.
  std::size_t max_buffer = 200;
  /// Buffer a new observation only this far (m) from the last one kept.
  double buffer_spacing_m = 0.5;
  /// Estimate a range calibration r = scale * |p - m| + offset in the state
  /// (the range-only counterpart of path-loss parameters; Plaza's ranges
  /// have one). Prior: scale 1 +- scale_sigma, offset 0 +- offset_sigma_m.
  bool estimate_range_calibration = false;
  /// Estimate a scale on the odometry distances (a PDR step-length scale,
  /// a wheel-radius error): prior 1 +- odometry_scale_sigma.
  bool estimate_odometry_scale = false;
  double odometry_scale_sigma = 0.15;
  /// With estimate_odometry_scale: the scale is a consider parameter (the
  /// Schmidt-Kalman filter): in the state at 1 +- odometry_scale_sigma, so
  /// that its uncertainty widens the poses' covariance as the walk goes,
  /// but never corrected. For a scale nothing observes: RSSI read by
  /// landmarks whose power is in the state fits a walk k times longer as
  /// well (SessionTrackerOptions::odometry_scale).
  bool odometry_scale_consider = false;
  /// Estimate the device's RSSI offset (dB) for CorrectRssi: prior 0 +-
  /// rssi_offset_sigma_db.
  bool estimate_rssi_offset = false;
  double rssi_offset_sigma_db = 4.0;
  double scale_sigma = 0.05;
  double offset_sigma_m = 0.5;
  /// CorrectRssi only: each landmark carries its own RSSI at 1 m, A, in the
  /// state ([x, y, A] per landmark), initialised with its position from the
  /// readings' shape (InitializeLandmarkRssi) with the prior a_dbm argument
  /// +- landmark_power_sigma_db. A then absorbs the device offset of the
  /// phone that placed it, the AP's transmit power and its first wall.
  bool estimate_landmark_power = false;
  double landmark_power_sigma_db = 8.0;
  /// A landmark whose innovations stay too large for the filter's own
  /// uncertainty is taken out of the state and placed afresh from new
  /// readings: its last `landmark_check_window` squared innovations
  /// (normalised by their predicted variance, gated ones included), which
  /// for a consistent filter are chi-square with one degree of freedom each,
  /// are summed and tested against the chi-square quantile at
  /// `landmark_check_level`. A wrong early landmark otherwise pulls every
  /// later pose. 0: no check. The AP is no longer used by this filter (one
  /// session) when the check fails it for the (max_landmark_resets + 1)-th
  /// time; a removal counts as a reset either way. The reading that failed
  /// the check corrects nothing. A loaded map's landmark is checked too: once
  /// taken out it is placed afresh from this session's readings, or missing
  /// from the map this filter saves.
  int landmark_check_window = 0;
  double landmark_check_level = 0.99;
  int max_landmark_resets = 2;
  /// A loaded map landmark without a power variance gets this sigma (dB):
  /// build-map's maps give none. 4 dB measured better than 2 dB on the
  /// seeded runs of venue seeds 1-3 (7.08 / 5.51 / 4.30 -> 6.99 / 4.71 /
  /// 3.86 m) and ILC (5.34 -> 4.75 m), the corridor 2.35 -> 2.42 m
  /// (docs/filters.md).
  double map_power_sigma_db = 4.0;
  /// With estimate_landmark_power: a landmark an earlier session's filter
  /// placed (LoadMap of a landmark with placed_by_filter: the map the last
  /// session left) corrects an RSSI reading only where its position
  /// relative to the pose is known to within this fraction of their
  /// distance (the larger principal sigma of landmark minus pose, against
  /// max(1 m, distance)). It is the bound a new landmark's own sigma meets
  /// against the places it was read from (init.max_sigma_fraction), asked
  /// again of the next walker. Nearer, the log-distance model linearised
  /// about the landmark's mean does not hold, and a landmark one walk placed
  /// metres off drags the next walker's pose with it (its covariance with
  /// this pose starts at zero); such a reading is skipped (deferred()). Not
  /// tested: the landmarks this filter places (it tracks their covariance
  /// with its poses) and a map file's (iloc.map/1 keeps no placed_by_filter:
  /// build-map's, or a saved filter map reloaded). NaN: the same as
  /// init.max_sigma_fraction; infinity: no test.
  double loaded_max_sigma_fraction = std::numeric_limits<double>::infinity();

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// A landmark of a saved map.
struct MapLandmark {
  std::string id;
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  /// RSSI at 1 m (dBm) and its variance (dB^2) when the filter estimated it
  /// (estimate_landmark_power) or the map has it; NaN when unknown.
  double a_dbm = std::numeric_limits<double>::quiet_NaN();
  double a_variance_db2 = std::numeric_limits<double>::quiet_NaN();
  /// Placed by a filter from one session's readings (Map() of the session
  /// that placed it), not by the offline solver from every session's.
  bool placed_by_filter = false;
  /// The readings that placed it and that it corrected, counted on from a
  /// loaded map's (LoadMap) by the filters that held it.
  std::size_t readings = 0;
};

/// The map part of an EKF state: landmarks and their joint covariance.
struct SlamMap {
  std::vector<MapLandmark> landmarks;
  Eigen::MatrixXd covariance;  ///< 2N x 2N, landmark order
};

/// The EKF's view of a map (io/map_io.h reads and writes maps): landmark
/// means and a 2N x 2N covariance (the joint one when the map has it, else
/// block-diagonal from the marginals).
SlamMap ToSlamMap(const LandmarkMap& map);
/// An EKF map part as a map (marginals from the joint covariance).
LandmarkMap FromSlamMap(const SlamMap& slam, const std::string& frame, MeasurementKind kind);

class RangeSlamEkf {
 public:
  explicit RangeSlamEkf(const RangeSlamOptions& options = {});

  /// Sets the pose and its covariance (3x3). Keeps the landmarks. With the
  /// heading bias c in the state the heading is a measured one minus c:
  /// its variance gains c's and its covariances are c's, negated (theta =
  /// yaw - c); PredictStep's next turn starts from theta + c.
  void SetPose(const Eigen::Vector3d& pose, const Eigen::Matrix3d& covariance);
  /// Adds the landmarks of a saved map (multi-user SLAM); their covariance
  /// with the pose starts at zero. With estimate_landmark_power every
  /// landmark needs a finite a_dbm (its variance defaults to
  /// map_power_sigma_db squared); the saved covariance between powers and
  /// positions is not kept (zero).
  void LoadMap(const SlamMap& map);

  /// Odometry: move `distance_m` along theta, then turn by `dtheta_rad`
  /// (the Plaza convention, eqs. 3.3.17-3.3.18).
  void Predict(double distance_m, double dtheta_rad);
  /// PDR step: turn by `dtheta_rad`, then move `distance_m`.
  void PredictTurnThenMove(double distance_m, double dtheta_rad);
  /// PDR step along an absolute measured heading: with
  /// heading_error_sigma_rad > 0, theta' = yaw + phi (theta - yaw_before) +
  /// w (the heading error decays towards the measurement, see the option),
  /// then move; otherwise PredictTurnThenMove by the measured turn. The
  /// first call's yaw_before is SetPose's heading. With the heading bias c
  /// in the state (heading_bias_sigma_rad): theta' = yaw - c + phi (theta -
  /// yaw_before + c) + w.
  void PredictStep(double distance_m, double measured_yaw_rad);

  /// A range to landmark `id` with noise sigma. Returns true if it was
  /// used to correct the state (false: buffered, gated, or not yet known).
  bool CorrectRange(const std::string& id, double range_m, double sigma_m);
  /// Map matching: the pose's distance to the nearest walkable place of a
  /// floor plan, measured as 0 with noise sigma_m (h = d(p), its gradient by
  /// central differences over half a cell). Nothing happens where the pose
  /// is walkable (d = 0, no gradient). Not gated. Returns true if it corrected.
  bool CorrectWalkable(const WalkableGrid& grid, double sigma_m);
  /// An RSSI reading of landmark `id` used directly: h = A - 10 gamma
  /// log10(|p - m|) (the noise is Gaussian in dB, not in metres). An unseen
  /// landmark is buffered with the model's range for initialisation. With
  /// estimate_landmark_power, A is the landmark's state and `a_dbm` only
  /// its prior when it is initialised.
  bool CorrectRssi(const std::string& id, double rssi_dbm, double sigma_db, double a_dbm,
                   double gamma);

  /// The position's marginal replaced by (mean, covariance), the rest of
  /// the state (heading, scales, landmarks) moved through its Gaussian
  /// conditional on the position: with p the position and Q = P_{:,p}
  /// P_pp^-1, x += Q (mean - x_p) and P += Q (covariance - P_pp) Q^T. The
  /// update a numerical posterior of the position makes (PositionPosteriorOnGrid,
  /// particle_map_matcher.h): Bayes's rule on the position, moment-matched,
  /// where a linearised update of a strongly non-linear measurement is not.
  /// A considered odometry scale keeps its mean and variance, its
  /// covariances with the rest the update's (the Schmidt-Kalman filter's).
  /// Not gated. False (nothing changed) for a non-finite mean or a
  /// covariance that is not symmetric positive definite.
  bool SetPositionMarginal(const Eigen::Vector2d& mean, const Eigen::Matrix2d& covariance);
  /// Landmark `id`'s RSSI at 1 m in the state; false if it is not in the
  /// state or its power is not estimated.
  bool LandmarkPower(const std::string& id, double* a_dbm) const;

  Eigen::Vector3d pose() const { return x_.head<3>(); }
  /// The whole state and its covariance, laid out as the class comment says.
  const Eigen::VectorXd& state() const { return x_; }
  const Eigen::MatrixXd& covariance() const { return P_; }
  /// The range calibration (scale, offset m); (1, 0) when not estimated.
  Eigen::Vector2d range_calibration() const;
  /// The odometry distance scale; 1 when not estimated.
  double odometry_scale() const;
  /// The measured heading's bias (rad); 0 when not estimated.
  double heading_bias_rad() const { return hb_ >= 0 ? x_(hb_) : 0.0; }
  /// The device RSSI offset (dB); 0 when not estimated.
  double rssi_offset_db() const { return rssi_ >= 0 ? x_(rssi_) : 0.0; }
  Eigen::Matrix3d pose_covariance() const { return P_.topLeftCorner<3, 3>(); }
  std::size_t num_landmarks() const { return ids_.size(); }
  /// Landmark `id`'s estimate; false if not (yet) in the state.
  bool Landmark(const std::string& id, Eigen::Vector2d* xy, Eigen::Matrix2d* cov = nullptr) const;
  const std::vector<std::string>& landmark_ids() const { return ids_; }
  SlamMap Map() const;
  std::size_t gated() const { return gated_; }
  /// Landmarks taken out by the innovation check (landmark_check_window),
  /// and the APs no longer used after max_landmark_resets.
  std::size_t landmarks_reset() const { return resets_; }
  /// Landmarks placed from buffered readings (not loaded from a map).
  std::size_t landmarks_placed() const { return placed_; }
  /// The ids of the landmarks placed by this filter (not loaded), each once.
  const std::set<std::string>& placed_ids() const { return placed_ids_; }
  std::size_t landmarks_dropped() const { return dropped_.size(); }
  std::size_t corrections() const { return corrections_; }
  /// The readings' normalised innovation squared, y^2 / (H P H^T + share
  /// R) at the first linearisation, summed over the scalar corrections made
  /// (CorrectRssi, CorrectRange; not gated ones, not the plan's, not
  /// SetPositionMarginal), and their number: a consistent filter's mean is
  /// about 1 (a chi-square with one degree of freedom each; a little less
  /// with the gate, which cuts its tail), larger where the covariance is
  /// too small for the innovations (overconfident), smaller where the
  /// readings' noise is smaller than R says.
  double nis_sum() const { return nis_sum_; }
  std::size_t nis_readings() const { return nis_readings_; }
  /// The share of the next corrections' R that is the reading's own noise
  /// (1, the default: all of it); the rest down-weighs the update (a scan's
  /// readings sharing their errors weigh as fewer: SessionTrackerOptions::
  /// scan_weight), and the NIS leaves it out.
  void set_nis_noise_share(double share) { nis_share_ = share; }
  /// RSSI readings of an earlier filter's landmarks too uncertain for their
  /// distance (loaded_max_sigma_fraction), skipped.
  std::size_t deferred() const { return deferred_; }
  /// True if an RSSI reading of landmark `id` from the pose now would be
  /// skipped (loaded_max_sigma_fraction); false when it is not in the state.
  bool Defers(const std::string& id) const;

 private:
  void Augment(const std::string& id, const Eigen::Vector2d& xy, const Eigen::Matrix2d& cov,
               std::size_t readings);
  /// One scalar measurement of landmark number `landmark` with Jacobian H
  /// (1 x n): the landmark's innovation check, then the gated correction.
  bool CorrectScalar(int landmark, const Eigen::MatrixXd& H, double innovation, double sigma);
  /// H P H^T for a measurement row H (1 x n), from its non-zero columns.
  double PredictedVariance(const Eigen::MatrixXd& H) const;
  /// Records a normalised squared innovation of landmark `landmark`; true
  /// if the check then took the landmark out of the state.
  bool CheckLandmark(int landmark, double nis);
  /// Takes landmark `landmark` out of the state (marginalises it).
  void RemoveLandmark(int landmark);
  /// h(x) of an RSSI reading of landmark number `landmark` and its Jacobian
  /// row (1 x n) at x.
  double LineariseRssi(int landmark, double a_dbm, double gamma, const Eigen::VectorXd& x,
                       Eigen::MatrixXd* H) const;
  /// True if an RSSI reading of landmark number `landmark` from the pose
  /// is skipped (loaded_max_sigma_fraction).
  bool TooUncertainForItsDistance(int landmark) const;
  /// Buffers (pose, range) for an unseen landmark and tries to initialise it.
  void BufferForInit(const std::string& id, double range_m, double sigma_m);
  /// The same for an RSSI reading when the landmark power is estimated.
  void BufferRssiForInit(const std::string& id, double rssi_dbm, double sigma_db, double a_dbm,
                         double gamma);
  /// Appends a landmark block: mean, covariance (its own), the pose's rows
  /// as the position's cross-covariances; `readings` placed it.
  void AppendLandmark(const std::string& id, const Eigen::VectorXd& mean,
                      const Eigen::MatrixXd& covariance, std::size_t readings);
  int Stride() const { return options_.estimate_landmark_power ? 3 : 2; }
  int Index(int landmark) const { return base_ + Stride() * landmark; }
  /// phi: the heading error's decay over this motion (1: a random walk);
  /// extra_heading_var: its process variance beyond the increments'.
  /// absolute_heading: PredictStep's (the increments' noise walks the bias).
  void PredictMotion(double distance_m, double dtheta_rad, bool turn_first, double phi = 1.0,
                     double extra_heading_var = 0.0, bool absolute_heading = false);

  RangeSlamOptions options_;
  int odo_ = -1;             // index of the odometry scale, -1 if none
  int consider_ = -1;        // a consider parameter: odo_ with odometry_scale_consider, else -1
  int hb_ = -1;              // index of the measured heading's bias, -1 if none
  int cal_ = -1;             // index of the range scale (offset follows), -1 if none
  int rssi_ = -1;            // index of the device RSSI offset, -1 if none
  int base_ = 3;             // index of the first landmark
  double measured_yaw_ = 0;  // PredictStep's last measured heading
  Eigen::VectorXd x_;
  Eigen::MatrixXd P_;
  std::vector<std::string> ids_;
  std::vector<bool> has_power_;  // per landmark: its A is estimated (RSSI-placed or loaded)
  std::vector<bool> tested_;     // per landmark: an earlier filter's (loaded_max_sigma_fraction)
  std::vector<bool> by_filter_;  // per landmark: placed by a filter (this one or an earlier)
  std::vector<std::size_t> readings_;     // per landmark: readings that placed or corrected it
  std::vector<std::vector<double>> nis_;  // per landmark: its last normalised squared innovations
  std::map<std::string, int> resets_of_;  // id -> times taken out by the check
  std::set<std::string> dropped_;         // ids no longer used (too many resets)
  std::map<std::string, int> index_;      // id -> landmark number
  std::map<std::string, std::vector<RangeObservation>> pending_;
  std::map<std::string, std::vector<RssiObservation>> pending_rssi_;
  std::size_t gated_ = 0, corrections_ = 0, resets_ = 0, placed_ = 0, deferred_ = 0;
  double nis_sum_ = 0, nis_share_ = 1;
  std::size_t nis_readings_ = 0;
  std::set<std::string> placed_ids_;
  double check_quantile_ = 0;  // the chi-square quantile of the landmark check
};

}  // namespace iloc
