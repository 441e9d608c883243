#pragma once
/// Phone orientation and walking heading (SPEC §2, thesis §2.2.5).
///
/// Attitudes are unit quaternions `earth_q_device` rotating device-frame
/// vectors into the earth frame (x east, y magnetic north, z up).
///
/// Sources of heading, all behind HeadingSource:
/// - kTwoStageEkf: the two-stage EKF (after Sabatelli et al. 2013) as a
///   multiplicative EKF: nominal attitude + gyro bias, error state
///   [dtheta (earth frame), dbias]. Predict with the gyroscope; stage 1
///   corrects with the accelerometer's gravity direction and zeroes the yaw
///   part of that correction; stage 2 corrects yaw only, from the
///   magnetometer's horizontal direction. The magnetometer is gated when the
///   field's magnitude or dip departs from the reference (local
///   disturbances) or its innovation is implausible; the accelerometer's
///   noise grows with how far |a| is from gravity (walking).
/// - kAccelMag: the "Android orientation sensor": a tilt-compensated compass
///   from low-passed accelerometer and magnetometer only (TRIAD).
/// - kGyro: gyroscope integration from the first accelerometer+magnetometer
///   attitude, no corrections.
/// - kRotationVector: the phone's own fused orientation, where recorded.
///
/// The walking direction of a phone held top-forward is the horizontal part
/// of the device's (0, 1, -1) direction (top and back of the phone), which
/// stays well defined from flat (screen up) to upright (screen to the face).

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "iloc/core/imu.h"
#include "iloc/core/time.h"

namespace iloc {

enum class HeadingSource { kTwoStageEkf, kAccelMag, kGyro, kRotationVector };

/// The default source for a recording: the phone's rotation vector when it
/// was recorded (the best on real phones, measured on ILC), otherwise the
/// two-stage EKF.
HeadingSource DefaultHeadingSource(const std::vector<ImuSample>& imu);

/// "two-stage-ekf", "accel-mag", "gyro", "rotation-vector".
std::string HeadingSourceName(HeadingSource source);
/// @throws std::invalid_argument for an unknown name (listing the known).
HeadingSource ParseHeadingSource(const std::string& name);

/// The map angle (counter-clockwise from east, radians) of the walking
/// direction for a phone held top-forward. `declination_radians` is the
/// bearing of magnetic north from the map's +y (east positive).
double WalkingYaw(const Eigen::Quaterniond& earth_q_device, double declination_radians = 0);

/// The undisturbed magnetic field of a recording, for gating.
struct MagneticReference {
  double field_ut = 0;     ///< magnitude (uT)
  double dip_radians = 0;  ///< inclination below the horizon
  bool valid = false;
};

/// Medians of the field magnitude and of the dip (angle between the field
/// and the plane normal to the low-passed accelerometer) over a recording:
/// the majority of a walk is away from disturbances.
MagneticReference EstimateMagneticReference(const std::vector<ImuSample>& imu);

/// The attitude whose z axis is `gravity_device` (up) and whose y axis is
/// the horizontal part of `field_device` (magnetic north): TRIAD, as
/// Android's SensorManager.getRotationMatrix.
Eigen::Quaterniond AttitudeFromGravityAndField(const Eigen::Vector3d& accel_device,
                                               const Eigen::Vector3d& field_device);

struct OrientationEkfOptions {
  double gyro_noise_density = 0.003;  ///< rad/s/sqrt(Hz)
  double gyro_bias_walk = 2e-4;       ///< rad/s/sqrt(s)
  double initial_bias_sigma_radps = 0.003;
  bool estimate_bias = true;
  /// Gravity-direction noise (unit vector, ~rad) at rest, and its growth per
  /// m/s^2 that |a| departs from gravity. 0.05 (it was 0.15): a walker's
  /// bounce departs by several m/s^2, and 0.15 all but switched the
  /// accelerometer off while walking, leaving the tilt to the gyroscope's
  /// bias and the compass's tilt compensation to that tilt (docs/motion.md:
  /// chosen on corridor seeds 11-19 odd and ILC F3/F4, reported on the even
  /// seeds, the table's scenarios and F7/F8).
  double accel_sigma = 0.03;
  double accel_sigma_per_mps2 = 0.05;
  /// Magnetometer yaw noise (rad): large, so that yaw follows the compass
  /// slowly and the gyroscope carries the turns. Defaults chosen on the ILC
  /// traces and the simulator together (docs/motion.md).
  double mag_sigma_radians = 0.6;
  /// Gates: skip the magnetometer when |B| is off the reference by more than
  /// this fraction, or the dip by more than this angle.
  double mag_magnitude_gate = 0.12;
  double mag_dip_gate_radians = 0.144;
  /// Skip when the yaw innovation exceeds this many sigmas of
  /// sqrt(yaw variance + mag_gate_sigma^2) ...
  double mag_innovation_gate_sigmas = 3.0;
  /// ... where mag_gate_sigma is the yaw error of a clean reading (rad).
  double mag_gate_sigma_radians = 0.07;
  /// ... unless the magnetometer has been refused for this long (s): then
  /// trust it again (the estimate has drifted).
  double mag_recover_after_s = 10.0;

  bool IsValid(std::string* error) const;
};

/// The two-stage EKF. Feed samples in time order.
class OrientationEkf {
 public:
  /// @throws std::invalid_argument if the options are not valid.
  explicit OrientationEkf(const OrientationEkfOptions& options = {},
                          const MagneticReference& reference = {});

  /// Predict with the gyroscope, then the two correction stages. Samples
  /// without an accelerometer and gyroscope reading are skipped.
  void Update(const ImuSample& sample);

  bool initialised() const { return initialised_; }
  const Eigen::Quaterniond& attitude() const { return q_; }
  const Eigen::Vector3d& gyro_bias() const { return bias_; }
  /// 1-sigma of the yaw error (rad).
  double yaw_sigma() const { return std::sqrt(P_(2, 2)); }
  std::size_t mag_updates() const { return mag_updates_; }
  std::size_t mag_rejections() const { return mag_rejections_; }

 private:
  void Initialise(const ImuSample& sample);
  void Correct(const Eigen::Matrix<double, Eigen::Dynamic, 6>& H, const Eigen::VectorXd& innovation,
               const Eigen::MatrixXd& R, bool zero_yaw);

  OrientationEkfOptions options_;
  MagneticReference reference_;
  bool initialised_ = false;
  TimeNs last_t_ns_ = 0;
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d bias_ = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 6, 6> P_ = Eigen::Matrix<double, 6, 6>::Identity();
  double gravity_mps2_ = 9.81;
  TimeNs last_mag_accept_ns_ = 0;
  std::size_t mag_updates_ = 0, mag_rejections_ = 0;
};

/// Per-sample walking yaw (map angle, radians) of a recording from one
/// source, aligned with `imu` (NaN where the source has no value yet).
struct HeadingOptions {
  HeadingSource source = HeadingSource::kTwoStageEkf;
  OrientationEkfOptions ekf;
  double declination_radians = 0;
  double accel_mag_time_constant_s = 0.3;  ///< low-pass of the baseline

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};
/// @throws std::invalid_argument for invalid options.
std::vector<double> ComputeWalkingYaw(const std::vector<ImuSample>& imu,
                                      const HeadingOptions& options);

}  // namespace iloc
