#include "iloc/motion/orientation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "iloc/core/angles.h"

namespace iloc {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Quaterniond Exp(const Eigen::Vector3d& rotation_vector) {
  const double angle = rotation_vector.norm();
  if (angle < 1e-12) {
    return Eigen::Quaterniond(1, 0.5 * rotation_vector.x(), 0.5 * rotation_vector.y(),
                              0.5 * rotation_vector.z())
        .normalized();
  }
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation_vector / angle));
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

}  // namespace

std::string HeadingSourceName(HeadingSource source) {
  switch (source) {
    case HeadingSource::kTwoStageEkf:
      return "two-stage-ekf";
    case HeadingSource::kAccelMag:
      return "accel-mag";
    case HeadingSource::kGyro:
      return "gyro";
    case HeadingSource::kRotationVector:
      return "rotation-vector";
  }
  return "?";
}

HeadingSource ParseHeadingSource(const std::string& name) {
  for (HeadingSource s : {HeadingSource::kTwoStageEkf, HeadingSource::kAccelMag,
                          HeadingSource::kGyro, HeadingSource::kRotationVector}) {
    if (HeadingSourceName(s) == name) return s;
  }
  throw std::invalid_argument("unknown heading source '" + name +
                              "' (two-stage-ekf, accel-mag, gyro, rotation-vector)");
}

HeadingSource DefaultHeadingSource(const std::vector<ImuSample>& imu) {
  const bool has_rotation =
      std::any_of(imu.begin(), imu.end(), [](const ImuSample& s) { return s.Has(kImuRotation); });
  return has_rotation ? HeadingSource::kRotationVector : HeadingSource::kTwoStageEkf;
}

double WalkingYaw(const Eigen::Quaterniond& earth_q_device, double declination_radians) {
  const Eigen::Vector3d forward = earth_q_device * Eigen::Vector3d(0, 1, -1);
  return NormalizeAngle(std::atan2(forward.y(), forward.x()) - declination_radians);
}

Eigen::Quaterniond AttitudeFromGravityAndField(const Eigen::Vector3d& accel,
                                               const Eigen::Vector3d& field) {
  const Eigen::Vector3d up = accel.normalized();
  Eigen::Vector3d east = field.cross(up);
  if (east.norm() < 1e-9) {  // field parallel to gravity: yaw undefined
    east = Eigen::Vector3d::UnitX().cross(up);
    if (east.norm() < 1e-9) east = Eigen::Vector3d::UnitY().cross(up);
  }
  east.normalize();
  const Eigen::Vector3d north = up.cross(east);
  Eigen::Matrix3d earth_R_device;  // rows: earth axes in device coordinates
  earth_R_device.row(0) = east.transpose();
  earth_R_device.row(1) = north.transpose();
  earth_R_device.row(2) = up.transpose();
  return Eigen::Quaterniond(earth_R_device).normalized();
}

MagneticReference EstimateMagneticReference(const std::vector<ImuSample>& imu) {
  std::vector<double> magnitude, dip;
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();
  bool have_gravity = false;
  for (const ImuSample& s : imu) {
    if (s.Has(kImuAccel)) {
      gravity = have_gravity ? Eigen::Vector3d(0.95 * gravity + 0.05 * s.accel_mps2) : s.accel_mps2;
      have_gravity = true;
    }
    if (!s.Has(kImuMag) || !have_gravity || s.mag_ut.norm() < 1e-6) continue;
    magnitude.push_back(s.mag_ut.norm());
    const double sin_dip = -s.mag_ut.dot(gravity.normalized()) / s.mag_ut.norm();
    dip.push_back(std::asin(std::clamp(sin_dip, -1.0, 1.0)));
  }
  MagneticReference ref;
  if (magnitude.size() < 10) return ref;
  ref.field_ut = Median(magnitude);
  ref.dip_radians = Median(dip);
  ref.valid = true;
  return ref;
}

bool OrientationEkfOptions::IsValid(std::string* error) const {
  const double positive[] = {gyro_noise_density,         accel_sigma,        mag_sigma_radians,
                             mag_gate_sigma_radians,     mag_magnitude_gate, mag_dip_gate_radians,
                             mag_innovation_gate_sigmas, mag_recover_after_s};
  for (double v : positive) {
    if (!(v > 0)) {
      *error = "noise, gate and recovery settings must be positive";
      return false;
    }
  }
  if (!(gyro_bias_walk >= 0 && initial_bias_sigma_radps >= 0 && accel_sigma_per_mps2 >= 0)) {
    *error = "bias and accelerometer growth settings must be >= 0";
    return false;
  }
  return true;
}

OrientationEkf::OrientationEkf(const OrientationEkfOptions& options,
                               const MagneticReference& reference)
    : options_(options), reference_(reference) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("OrientationEkfOptions: " + error);
}

void OrientationEkf::Initialise(const ImuSample& s) {
  q_ = s.Has(kImuMag) ? AttitudeFromGravityAndField(s.accel_mps2, s.mag_ut)
                      : AttitudeFromGravityAndField(s.accel_mps2, Eigen::Vector3d(0, 1, 0));
  bias_.setZero();
  P_.setZero();
  P_.diagonal() << 0.05 * 0.05, 0.05 * 0.05, 0.5 * 0.5,
      Eigen::Vector3d::Constant(options_.initial_bias_sigma_radps *
                                options_.initial_bias_sigma_radps);
  gravity_mps2_ = s.accel_mps2.norm();
  last_t_ns_ = s.t_ns;
  last_mag_accept_ns_ = s.t_ns;
  initialised_ = true;
}

void OrientationEkf::Correct(const Eigen::Matrix<double, Eigen::Dynamic, 6>& H,
                             const Eigen::VectorXd& y, const Eigen::MatrixXd& R, bool zero_yaw) {
  const Eigen::MatrixXd S = H * P_ * H.transpose() + R;
  Eigen::Matrix<double, 6, Eigen::Dynamic> K = P_ * H.transpose() * S.inverse();
  if (zero_yaw) K.row(2).setZero();  // stage 1: the accelerometer says nothing of yaw
  if (!options_.estimate_bias) K.bottomRows<3>().setZero();
  const Eigen::Matrix<double, 6, 1> dx = K * y;
  // Joseph form: valid for the modified gain, keeps P symmetric PSD.
  const Eigen::Matrix<double, 6, 6> I_KH = Eigen::Matrix<double, 6, 6>::Identity() - K * H;
  P_ = I_KH * P_ * I_KH.transpose() + K * R * K.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
  q_ = (Exp(dx.head<3>()) * q_).normalized();
  bias_ += dx.tail<3>();
}

void OrientationEkf::Update(const ImuSample& s) {
  if (!s.Has(kImuAccel) || !s.Has(kImuGyro)) return;
  if (!initialised_) {
    Initialise(s);
    return;
  }
  const double dt = NsToSeconds(s.t_ns - last_t_ns_);
  last_t_ns_ = s.t_ns;
  if (dt <= 0 || dt > 1.0) {  // a gap: start over from the sensors
    Initialise(s);
    return;
  }
  // Predict: body rate without bias; earth-frame attitude error.
  const Eigen::Matrix3d R = q_.toRotationMatrix();
  q_ = (q_ * Exp((s.gyro_radps - bias_) * dt)).normalized();
  Eigen::Matrix<double, 6, 6> F = Eigen::Matrix<double, 6, 6>::Identity();
  F.block<3, 3>(0, 3) = -R * dt;
  Eigen::Matrix<double, 6, 6> Q = Eigen::Matrix<double, 6, 6>::Zero();
  Q.topLeftCorner<3, 3>().diagonal().setConstant(options_.gyro_noise_density *
                                                 options_.gyro_noise_density * dt);
  Q.bottomRightCorner<3, 3>().diagonal().setConstant(options_.gyro_bias_walk *
                                                     options_.gyro_bias_walk * dt);
  P_ = F * P_ * F.transpose() + Q;

  // Stage 1: gravity direction. h = R^T e_z; d h / d dtheta = R^T [e_z]x.
  {
    const Eigen::Matrix3d Rn = q_.toRotationMatrix();
    const double norm = s.accel_mps2.norm();
    if (norm > 1e-6) {
      const Eigen::Vector3d z = s.accel_mps2 / norm;
      const Eigen::Vector3d h = Rn.transpose() * Eigen::Vector3d::UnitZ();
      Eigen::Matrix<double, Eigen::Dynamic, 6> H(3, 6);
      H.setZero();
      H.leftCols<3>() = Rn.transpose() * Skew(Eigen::Vector3d::UnitZ());
      const double sigma =
          options_.accel_sigma + options_.accel_sigma_per_mps2 * std::abs(norm - gravity_mps2_);
      const Eigen::MatrixXd Rm = Eigen::Matrix3d::Identity() * sigma * sigma;
      Correct(H, z - h, Rm, /*zero_yaw=*/true);
    }
  }

  // Stage 2: yaw from the magnetometer's horizontal direction.
  if (!s.Has(kImuMag)) return;
  const double field = s.mag_ut.norm();
  const Eigen::Vector3d m_earth = q_ * s.mag_ut;
  const double dip = std::atan2(-m_earth.z(), std::hypot(m_earth.x(), m_earth.y()));
  bool plausible = field > 1e-6;
  if (reference_.valid) {
    plausible = plausible &&
                std::abs(field - reference_.field_ut) <=
                    options_.mag_magnitude_gate * reference_.field_ut &&
                std::abs(dip - reference_.dip_radians) <= options_.mag_dip_gate_radians;
  }
  if (!plausible) {
    ++mag_rejections_;
    return;
  }
  // The field's bearing in the estimated earth frame is the yaw error.
  const double alpha = std::atan2(m_earth.x(), m_earth.y());
  Eigen::Matrix<double, Eigen::Dynamic, 6> H(1, 6);
  H.setZero();
  H(0, 2) = 1.0;
  // The gate uses the error of a clean reading, not the (inflated) update
  // noise, so that a loose update does not also loosen the gate.
  const double S = P_(2, 2) + options_.mag_gate_sigma_radians * options_.mag_gate_sigma_radians;
  const bool recover = NsToSeconds(s.t_ns - last_mag_accept_ns_) > options_.mag_recover_after_s;
  if (alpha * alpha >
          options_.mag_innovation_gate_sigmas * options_.mag_innovation_gate_sigmas * S &&
      !recover) {
    ++mag_rejections_;
    return;
  }
  Eigen::VectorXd y(1);
  y(0) = alpha;
  Eigen::MatrixXd Rm(1, 1);
  Rm(0, 0) = options_.mag_sigma_radians * options_.mag_sigma_radians;
  Correct(H, y, Rm, /*zero_yaw=*/false);
  last_mag_accept_ns_ = s.t_ns;
  ++mag_updates_;
}

bool HeadingOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "HeadingOptions: " + what;
    return false;
  };
  std::string inner;
  if (!ekf.IsValid(&inner)) return fail("ekf: " + inner);
  if (!std::isfinite(declination_radians)) return fail("declination_radians must be finite");
  if (!(std::isfinite(accel_mag_time_constant_s) && accel_mag_time_constant_s > 0)) {
    return fail("accel_mag_time_constant_s must be finite and > 0");
  }
  return true;
}

std::vector<double> ComputeWalkingYaw(const std::vector<ImuSample>& imu,
                                      const HeadingOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> yaw(imu.size(), nan);
  const double dec = options.declination_radians;
  switch (options.source) {
    case HeadingSource::kRotationVector:
      for (std::size_t i = 0; i < imu.size(); ++i) {
        if (imu[i].Has(kImuRotation)) yaw[i] = WalkingYaw(imu[i].rotation, dec);
      }
      break;
    case HeadingSource::kTwoStageEkf: {
      OrientationEkf ekf(options.ekf, EstimateMagneticReference(imu));
      for (std::size_t i = 0; i < imu.size(); ++i) {
        ekf.Update(imu[i]);
        if (ekf.initialised()) yaw[i] = WalkingYaw(ekf.attitude(), dec);
      }
      break;
    }
    case HeadingSource::kAccelMag: {
      Eigen::Vector3d a = Eigen::Vector3d::Zero(), m = Eigen::Vector3d::Zero();
      bool started = false;
      TimeNs last = 0;
      for (std::size_t i = 0; i < imu.size(); ++i) {
        const ImuSample& s = imu[i];
        if (!s.Has(kImuAccel) || !s.Has(kImuMag)) continue;
        if (!started) {
          a = s.accel_mps2;
          m = s.mag_ut;
          started = true;
        } else {
          const double alpha =
              1.0 - std::exp(-NsToSeconds(s.t_ns - last) / options.accel_mag_time_constant_s);
          a += alpha * (s.accel_mps2 - a);
          m += alpha * (s.mag_ut - m);
        }
        last = s.t_ns;
        yaw[i] = WalkingYaw(AttitudeFromGravityAndField(a, m), dec);
      }
      break;
    }
    case HeadingSource::kGyro: {
      Eigen::Quaterniond q;
      bool started = false;
      TimeNs last = 0;
      for (std::size_t i = 0; i < imu.size(); ++i) {
        const ImuSample& s = imu[i];
        if (!started) {
          if (!s.Has(kImuAccel) || !s.Has(kImuMag)) continue;
          q = AttitudeFromGravityAndField(s.accel_mps2, s.mag_ut);
          started = true;
        } else if (s.Has(kImuGyro)) {
          q = (q * Exp(s.gyro_radps * NsToSeconds(s.t_ns - last))).normalized();
        }
        last = s.t_ns;
        yaw[i] = WalkingYaw(q, dec);
      }
      break;
    }
  }
  return yaw;
}

}  // namespace iloc
