#pragma once
/// One tick of the phone's inertial and magnetic sensors (SPEC §1, §2).
///
/// All vectors are in the Android *device frame*: x to the right of the
/// screen, y up along the screen (towards the top of the phone), z out of the
/// screen. A walker holds the phone top-forward, so device +y is the walking
/// direction when the phone is level.

#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "iloc/core/time.h"

namespace iloc {

/// Which fields of an ImuSample carry a reading (bit flags).
enum ImuField : std::uint8_t {
  kImuAccel = 1u << 0,        ///< accel_mps2
  kImuGyro = 1u << 1,         ///< gyro_radps
  kImuMag = 1u << 2,          ///< mag_ut
  kImuLinearAccel = 1u << 3,  ///< linear_accel_mps2
  kImuRotation = 1u << 4,     ///< rotation
  kImuAccelRaw = 1u << 5,     ///< accel_raw_mps2
  kImuGyroRaw = 1u << 6,      ///< gyro_raw_radps
  kImuMagRaw = 1u << 7,       ///< mag_raw_ut
};

/// One sample of the motion sensors. Fields not flagged in `fields` are
/// unspecified (zero) and must not be read.
struct ImuSample {
  TimeNs t_ns = 0;
  /// Specific force including gravity (m/s^2): a phone at rest reads about
  /// +9.8 on the axis pointing up.
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();
  /// Angular rate (rad/s), right-handed about each device axis.
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
  /// Calibrated magnetic field (micro tesla).
  Eigen::Vector3d mag_ut = Eigen::Vector3d::Zero();
  /// Acceleration without gravity (m/s^2), when the phone provides it.
  Eigen::Vector3d linear_accel_mps2 = Eigen::Vector3d::Zero();
  /// The phone's own fused orientation (Android rotation vector): rotates
  /// device-frame vectors into the earth frame (x east, y magnetic north,
  /// z up). Unit norm.
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  /// Uncalibrated readings (Android *_UNCALIBRATED sensors, no bias removed).
  Eigen::Vector3d accel_raw_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_raw_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d mag_raw_ut = Eigen::Vector3d::Zero();
  /// Bit set of ImuField values.
  std::uint8_t fields = 0;

  bool Has(ImuField field) const { return (fields & field) != 0; }
};

}  // namespace iloc
