#include "iloc/motion/orientation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "iloc/core/angles.h"
#include "iloc/sim/scenarios.h"
#include "test_util.h"

namespace iloc {
namespace {

TEST(WalkingYaw, FlatAndUprightPhonePointingNorth) {
  // Flat, screen up, top to magnetic north: device y = earth y.
  EXPECT_NEAR(WalkingYaw(Eigen::Quaterniond::Identity()), kPi / 2, 1e-12);
  // Upright, screen facing the walker who faces north: device y = up,
  // device z = south.
  const Eigen::Quaterniond upright(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()));
  EXPECT_NEAR(WalkingYaw(upright), kPi / 2, 1e-9);
  // Facing east, tilted 40 degrees.
  const Eigen::Quaterniond east(Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitZ()) *
                                Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()));
  EXPECT_NEAR(WalkingYaw(east), 0.0, 1e-9);
  // Declination: magnetic north 10 degrees east of map north.
  EXPECT_NEAR(WalkingYaw(Eigen::Quaterniond::Identity(), DegreesToRadians(10)),
              kPi / 2 - DegreesToRadians(10), 1e-12);
}

TEST(AttitudeFromGravityAndField, RecoversAKnownAttitude) {
  const Eigen::Quaterniond truth(Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitY()));
  const Eigen::Vector3d g_earth(0, 0, 9.8), b_earth(0, 25, -43);
  const Eigen::Quaterniond q =
      AttitudeFromGravityAndField(truth.inverse() * g_earth, truth.inverse() * b_earth);
  EXPECT_LT(q.angularDistance(truth), 1e-9);
}

// IMU samples of a known rotation: yaw turning at `yaw_rate` with a fixed
// tilt, a gyro bias, and a magnetic disturbance between t = 20 and 30 s.
std::vector<ImuSample> Rotation(double yaw_rate, const Eigen::Vector3d& bias, bool disturb,
                                std::vector<double>* true_yaw) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<ImuSample> imu;
  const double dt = 0.02, tilt = 0.3;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * dt;
    const double yaw = 0.5 + yaw_rate * t;
    const Eigen::Quaterniond q(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()));
    // Body rate of q(t) = Rz(yaw) Rx(tilt): R^T (0, 0, yaw_rate).
    const Eigen::Vector3d omega = q.inverse() * Eigen::Vector3d(0, 0, yaw_rate);
    Eigen::Vector3d field(0, 25, -43);
    if (disturb && t > 20 && t < 30) field += Eigen::Vector3d(30, -10, 0);
    ImuSample s;
    s.t_ns = SecondsToNs(t);
    s.accel_mps2 =
        q.inverse() * Eigen::Vector3d(0, 0, 9.8) + 0.05 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.gyro_radps = omega + bias + 0.003 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.mag_ut = q.inverse() * field + 0.5 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.fields = kImuAccel | kImuGyro | kImuMag;
    imu.push_back(s);
    true_yaw->push_back(WalkingYaw(q));
  }
  return imu;
}

double RmsDeg(const std::vector<double>& yaw, const std::vector<double>& truth, std::size_t from) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = from; i < yaw.size(); ++i) {
    const double e = NormalizeAngle(yaw[i] - truth[i]);
    sum += e * e;
    ++n;
  }
  return RadiansToDegrees(std::sqrt(sum / n));
}

TEST(OrientationEkf, FollowsAKnownRotationWithGyroBias) {
  std::vector<double> truth;
  const std::vector<ImuSample> imu =
      Rotation(0.2, Eigen::Vector3d(0.004, -0.003, 0.01), false, &truth);
  HeadingOptions o;
  o.source = HeadingSource::kTwoStageEkf;
  EXPECT_LT(RmsDeg(ComputeWalkingYaw(imu, o), truth, 250), 3.0);
  o.source = HeadingSource::kAccelMag;
  EXPECT_LT(RmsDeg(ComputeWalkingYaw(imu, o), truth, 250), 4.0);
  // The gyroscope alone drifts with its bias: 0.01 rad/s over 60 s.
  o.source = HeadingSource::kGyro;
  EXPECT_GT(RmsDeg(ComputeWalkingYaw(imu, o), truth, 250), 10.0);
}

TEST(OrientationEkf, RidesOutAMagneticDisturbance) {
  std::vector<double> truth;
  const std::vector<ImuSample> imu = Rotation(0.2, Eigen::Vector3d::Zero(), true, &truth);
  HeadingOptions o;
  o.source = HeadingSource::kTwoStageEkf;
  const double ekf = RmsDeg(ComputeWalkingYaw(imu, o), truth, 250);
  o.source = HeadingSource::kAccelMag;
  const double compass = RmsDeg(ComputeWalkingYaw(imu, o), truth, 250);
  EXPECT_LT(ekf, 3.0);
  EXPECT_GT(compass, 3 * ekf);
}

TEST(OrientationEkf, BeatsTheCompassOnSimulatedWalksWithDisturbances) {
  // The thesis's finding, on the corridor scenario (4 strong disturbances).
  const Simulation sim = Simulate(MakeScenario("corridor", 11), 11);
  double ekf = 0, compass = 0;
  for (std::size_t i = 0; i < sim.sessions.size(); ++i) {
    const auto& s = sim.sessions[i];
    const auto& t = sim.truth.sessions[i];
    for (HeadingSource source : {HeadingSource::kTwoStageEkf, HeadingSource::kAccelMag}) {
      HeadingOptions o;
      o.source = source;
      const std::vector<double> yaw = ComputeWalkingYaw(s.imu, o);
      double sum = 0;
      std::size_t n = 0, k = 0;
      for (const TruePose& p : t.trajectory) {
        while (k + 1 < s.imu.size() && s.imu[k].t_ns < p.t_ns) ++k;
        const double e = NormalizeAngle(yaw[k] - p.yaw_radians);
        sum += e * e;
        ++n;
      }
      (source == HeadingSource::kTwoStageEkf ? ekf : compass) += std::sqrt(sum / n);
    }
  }
  EXPECT_LT(ekf, 0.5 * compass) << "ekf " << RadiansToDegrees(ekf / 3) << " deg, compass "
                                << RadiansToDegrees(compass / 3) << " deg";
}

TEST(MagneticReference, MediansOfMagnitudeAndDip) {
  std::vector<double> truth;
  const std::vector<ImuSample> imu = Rotation(0.2, Eigen::Vector3d::Zero(), true, &truth);
  const MagneticReference ref = EstimateMagneticReference(imu);
  ASSERT_TRUE(ref.valid);
  EXPECT_NEAR(ref.field_ut, std::hypot(25.0, 43.0), 1.0);
  EXPECT_NEAR(ref.dip_radians, std::atan2(43.0, 25.0), 0.03);
}

TEST(HeadingSource, NamesRoundTripAndUnknownIsAnError) {
  for (HeadingSource s : {HeadingSource::kTwoStageEkf, HeadingSource::kAccelMag,
                          HeadingSource::kGyro, HeadingSource::kRotationVector}) {
    EXPECT_EQ(ParseHeadingSource(HeadingSourceName(s)), s);
  }
  EXPECT_THROW(ParseHeadingSource("sextant"), std::invalid_argument);
  OrientationEkfOptions bad;
  bad.mag_sigma_radians = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_THROW(OrientationEkf{bad}, std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17: HeadingOptions
// had no IsValid; only PdrOptions checked it).
TEST(HeadingOptions, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(HeadingOptions().IsValid(&error)) << error;
  const char* name = "HeadingOptions";
  HeadingOptions o;
  o.ekf.accel_sigma = 0;
  EXPECT_TRUE(Refuses(o, name, "ekf: "));
  o = {};
  o.declination_radians = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Refuses(o, name, "declination_radians"));
  o = {};
  o.accel_mag_time_constant_s = 0;
  EXPECT_TRUE(Refuses(o, name, "accel_mag_time_constant_s"));
  // ComputeWalkingYaw refuses them, whatever the source.
  std::vector<double> truth;
  const std::vector<ImuSample> imu = Rotation(0.2, Eigen::Vector3d::Zero(), true, &truth);
  o = {};
  o.source = HeadingSource::kRotationVector;
  EXPECT_NO_THROW(ComputeWalkingYaw(imu, o));
  o.declination_radians = std::nan("");
  EXPECT_THROW(ComputeWalkingYaw(imu, o), std::invalid_argument);
}

}  // namespace
}  // namespace iloc
