#pragma once
/// A deterministic simulator of phone recordings (raw IMU, WiFi scans,
/// marked locations) and their ground truth, from a seed.
///
/// Radio: each AP follows the log-distance model (SPEC §3) in the reference-
/// power form rssi = A - 10 gamma log10(d) - (attenuation of each wall the
/// ray crosses) + shadowing + device offset + temporal noise, rounded to whole
/// dBm like a phone. Shadowing is log-normal and, when
/// `shadowing_correlation_m` > 0, spatially correlated (a Gaussian field with
/// correlation exp(-d^2 / (2 l^2)), drawn as random Fourier features per AP).
/// Readings under the sensitivity floor are missing; others are dropped at
/// random; some are reported stale (the phone repeats its cached value with
/// the old last-seen time, as ILC phones do).
///
/// Motion: a walker follows a route of waypoints at its cadence and step
/// length, turning with a bounded rate. The phone is held top-forward with a
/// per-walker pitch, swaying with the gait. IMU at `imu_rate_hz`:
/// accelerometer (gravity + gait + centripetal, per-device scale and bias),
/// gyroscope (with a constant bias and noise), magnetometer (earth field plus
/// local disturbances near chosen spots), linear acceleration, and the
/// phone's own rotation vector (whose yaw follows the disturbed compass with
/// a lag, as a fused phone orientation does).

#include <cstdint>
#include <string>
#include <vector>

#include "iloc/core/ground_truth.h"
#include "iloc/core/session.h"

namespace iloc {

struct RadioOptions {
  double shadowing_sigma_db = 4.0;       ///< static log-normal shadowing
  double shadowing_correlation_m = 3.0;  ///< 0 = independent per reading
  double temporal_sigma_db = 2.0;        ///< scan-to-scan noise
  double sensitivity_dbm = -95.0;        ///< weaker readings are missing
  double drop_probability = 0.05;        ///< random misses above the floor
  double stale_probability = 0.05;       ///< cached repeats of the last value
  double scan_interval_min_s = 2.0;      ///< scans every U(min, max) s
  double scan_interval_max_s = 4.0;
  double device_offset_sigma_db = 3.0;  ///< per-device RSSI offset spread

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// A spot where steel or concrete bends the magnetic field (earth frame).
struct MagneticDisturbance {
  double x_m = 0, y_m = 0;
  double radius_m = 2.0;                        ///< Gaussian fall-off
  double east_ut = 0, north_ut = 0, up_ut = 0;  ///< field added at the centre
};

struct ImuOptions {
  double rate_hz = 50.0;
  double accel_noise_mps2 = 0.05;
  double gyro_noise_radps = 0.005;
  double gyro_bias_sigma_radps = 0.01;  ///< per session constant bias
  double mag_noise_ut = 0.5;
  double earth_field_ut = 50.0;
  double dip_degrees = 60.0;         ///< inclination, field points down
  double declination_degrees = 0.0;  ///< magnetic north vs map +y
  double gravity_mps2 = 9.81;
  std::vector<MagneticDisturbance> disturbances;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// One walker carrying one device along one route: one session.
struct WalkPlan {
  std::string session_id;
  std::string walker_id;
  std::string device_id;
  std::vector<double> route_xy_m;  ///< x0, y0, x1, y1, ...: waypoints
  std::vector<bool> mark_at;       ///< per waypoint: mark it (empty = all)
  double step_length_m = 0.75;
  double cadence_hz = 1.8;
  double pitch_degrees = 20.0;  ///< how far the phone's top is raised
  double start_time_s = 0.0;
  double stand_s = 2.0;  ///< still at start and end
  bool record_imu = true;
};

/// A surveyor standing still at reference points (fingerprint collection):
/// one mark then `scans_per_point` scans at each point; no IMU.
struct SurveyPlan {
  std::string session_id;
  std::string device_id;
  std::vector<double> points_xy_m;
  int scans_per_point = 4;
  double start_time_s = 0.0;
};

struct Scenario {
  std::string name;
  std::string floor = "F1";
  Building building;
  std::vector<TrueAp> aps;
  RadioOptions radio;
  ImuOptions imu;
  std::vector<WalkPlan> walks;
  std::vector<SurveyPlan> surveys;
  double truth_rate_hz = 10.0;  ///< ground-truth trajectory sampling
  /// The random stream of the first session (walks, then surveys, one
  /// each); the others follow. Streams below it belong to earlier nights.
  std::uint64_t first_session_stream = 1;
};

struct Simulation {
  std::vector<Session> sessions;
  GroundTruth truth;
};

/// Runs a scenario. Deterministic: the same scenario and seed give the same
/// output, bit for bit. @throws std::invalid_argument for an inconsistent
/// scenario (a route with fewer than two points, a non-positive rate, ...),
/// naming the invalid RadioOptions or ImuOptions field.
Simulation Simulate(const Scenario& scenario, std::uint64_t seed);

/// The RSSI the radio model predicts without any noise (no shadowing, no
/// device offset), for tests and for checking solvers against truth.
double PredictRssiDbm(const Building& building, const TrueAp& ap, double x_m, double y_m);

}  // namespace iloc
