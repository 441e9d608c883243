#include "iloc/motion/pdr.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>

#include "iloc/core/angles.h"
#include "iloc/sim/simulator.h"
#include "test_util.h"

namespace iloc {
namespace {

Simulation Walk(const std::vector<double>& route, std::uint64_t seed,
                const std::vector<MagneticDisturbance>& disturbances = {}) {
  Scenario sc;
  sc.name = "pdr-test";
  sc.imu.disturbances = disturbances;
  WalkPlan plan;
  plan.session_id = "walk";
  plan.walker_id = "w";
  plan.device_id = "phone";
  plan.route_xy_m = route;
  plan.step_length_m = 0.75;
  plan.cadence_hz = 1.8;
  sc.walks.push_back(plan);
  return Simulate(sc, seed);
}

PdrOptions ConstantSteps(HeadingSource source) {
  PdrOptions o;
  o.heading.source = source;
  o.step_length.model = StepLengthModel::kConstant;
  o.step_length.constant_m = 0.75;
  return o;
}

TEST(Pdr, StraightWalkEndsWhereTheWalkerDid) {
  const Simulation sim = Walk({0, 0, 30, 0}, 1);
  const Session& s = sim.sessions[0];
  for (HeadingSource h : {HeadingSource::kRotationVector, HeadingSource::kTwoStageEkf}) {
    const PdrTrajectory pdr = RunPdr(s, ConstantSteps(h), s.marks.front().t_ns, 0, 0);
    const Eigen::Vector2d end = pdr.PositionAt(s.marks.back().t_ns);
    EXPECT_NEAR(end.x(), s.marks.back().x_m, 1.5) << HeadingSourceName(h);
    EXPECT_NEAR(end.y(), s.marks.back().y_m, 1.0) << HeadingSourceName(h);
    // Uncertainty grows with every step.
    for (std::size_t i = 1; i < pdr.steps.size(); ++i) {
      EXPECT_GT(pdr.steps[i].covariance_m2.trace(), pdr.steps[i - 1].covariance_m2.trace());
    }
  }
}

TEST(Pdr, SquareWalkCloses) {
  const Simulation sim = Walk({0, 0, 10, 0, 10, 10, 0, 10, 0, 0}, 2);
  const Session& s = sim.sessions[0];
  ASSERT_EQ(s.marks.size(), 5u);
  const PdrTrajectory pdr =
      RunPdr(s, ConstantSteps(HeadingSource::kTwoStageEkf), s.marks.front().t_ns, 0, 0);
  for (const MarkedLocation& m : s.marks) {
    const Eigen::Vector2d p = pdr.PositionAt(m.t_ns);
    EXPECT_LT(std::hypot(p.x() - m.x_m, p.y() - m.y_m), 1.5)
        << "mark at " << m.x_m << ", " << m.y_m;
  }
  const std::vector<double> errors = SegmentErrors(pdr, s.marks);
  ASSERT_EQ(errors.size(), 4u);
  for (double e : errors) EXPECT_LT(e, 1.5);
}

TEST(Pdr, MissingHeadingSourceIsAnError) {
  Session s;
  s.id = "no-rotation";
  for (int i = 0; i < 100; ++i) {
    ImuSample m;
    m.t_ns = i * 20 * kNsPerMillisecond;
    m.accel_mps2 = {0, 0, 9.8};
    m.fields = kImuAccel;
    s.imu.push_back(m);
  }
  EXPECT_THROW(RunPdr(s, ConstantSteps(HeadingSource::kRotationVector), 0, 0, 0),
               std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17: PdrOptions had
// no IsValid, so a negative Weinberg constant walked backwards silently).
TEST(Pdr, InvalidOptionsAreRefusedNamingTheField) {
  PdrOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.step_length.weinberg_k = -0.45;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("weinberg_k"), std::string::npos) << error;
  o = PdrOptions{};
  o.step_length.min_m = 2.0;  // above max_m
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("min_m"), std::string::npos) << error;
  o = PdrOptions{};
  o.heading_sigma_radians = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.IsValid(&error));
  o = PdrOptions{};
  o.steps.min_step_interval_s = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("steps: "), std::string::npos) << error;
  // RunPdr refuses them too.
  Session s;
  s.id = "walk";
  ImuSample m;
  m.accel_mps2 = {0, 0, 9.8};
  m.fields = kImuAccel;
  s.imu.push_back(m);
  o = ConstantSteps(HeadingSource::kAccelMag);
  o.step_length.scale = 0;
  EXPECT_THROW(RunPdr(s, o, 0, 0, 0), std::invalid_argument);
}

// A walk 60 m east and back, with or without two strong magnetic
// disturbances beside the corridor (the rotation vector follows the
// disturbed compass, simulator.h).
Simulation DisturbedWalk(bool disturbed) {
  std::vector<MagneticDisturbance> spots;
  for (double x : {15.0, 40.0}) {
    MagneticDisturbance d;
    d.x_m = x;
    d.y_m = 1.0;
    d.radius_m = 3.0;
    d.east_ut = 25.0;
    d.north_ut = -15.0;
    if (disturbed) spots.push_back(d);
  }
  return Walk({0, 0, 60, 0, 0, 0}, 7, spots);
}

// The PDR's heading error against the simulator's truth, its slow part (the
// session's mean) taken out: what EstimateHeadingError measures without it,
// its RMS (rad) and the distance (m) over which its autocorrelation falls
// below 1/e.
std::pair<double, double> TrueVaryingHeadingError(const Simulation& sim, const PdrTrajectory& pdr) {
  const std::vector<TruePose>& truth = sim.truth.sessions[0].trajectory;
  std::vector<double> e;
  double walked = 0;
  for (const PdrStep& step : pdr.steps) {
    auto it = std::lower_bound(truth.begin(), truth.end(), step.t_ns,
                               [](const TruePose& p, TimeNs t) { return p.t_ns < t; });
    if (it == truth.end()) break;
    e.push_back(NormalizeAngle(step.yaw_radians - it->yaw_radians));
    walked += step.length_m;
  }
  const std::size_t n = e.size();
  double mean = 0, var = 0;
  for (double v : e) mean += v / n;
  for (double& v : e) v -= mean;
  for (double v : e) var += v * v / n;
  std::size_t lag = 1;
  for (; lag < n / 2; ++lag) {
    double c = 0;
    for (std::size_t i = 0; i + lag < n; ++i) c += e[i] * e[i + lag];
    if (c / ((n - lag) * var) < std::exp(-1.0)) break;
  }
  return {std::sqrt(var), lag * walked / n};
}

// Without ground truth, against the gyroscope: a disturbed walk's heading
// error is measured near its true size, and far above an undisturbed one's.
TEST(HeadingError, MeasuresTheSourcesErrorAgainstTheGyroscope) {
  double sigma[2], truth[2];
  for (bool disturbed : {false, true}) {
    const Simulation sim = DisturbedWalk(disturbed);
    const Session& s = sim.sessions[0];
    PdrOptions o;
    o.heading.source = HeadingSource::kRotationVector;
    const PdrTrajectory pdr = RunPdr(s, o, s.marks.front().t_ns, 0, 0);
    const HeadingErrorEstimate e = EstimateHeadingError(s.imu, pdr);
    ASSERT_TRUE(e.valid);
    EXPECT_GT(e.steps, 100u);
    sigma[disturbed] = e.sigma_rad;
    const auto [true_sigma, true_length] = TrueVaryingHeadingError(sim, pdr);
    truth[disturbed] = true_sigma;
    if (disturbed) {  // a disturbance turns the heading over metres, not a step
      EXPECT_GT(e.length_m, 0.5 * true_length) << e.length_m << " vs " << true_length;
      EXPECT_LT(e.length_m, 2.0 * true_length) << e.length_m << " vs " << true_length;
      EXPECT_GT(e.length_m, 1.5);
    }
  }
  EXPECT_GT(truth[1], 3 * truth[0]) << "the disturbances must turn the rotation vector";
  EXPECT_GT(sigma[1], 0.5 * truth[1]) << sigma[1] << " vs " << truth[1];
  EXPECT_LT(sigma[1], 2.0 * truth[1]) << sigma[1] << " vs " << truth[1];
  EXPECT_GT(sigma[1], 3 * sigma[0]) << sigma[1] << " vs " << sigma[0];
  EXPECT_LT(sigma[0], 3.0 * kPi / 180.0);
}

// A heading source whose error is a known Gauss-Markov process (sigma,
// length) against a gyroscope that is exact: EstimateHeadingError gives
// both back. The detrending takes part of a slow error with the drift
// (read off the residual alone, on venue-like steps, sigma came out 5-18 %
// and the length 4-36 % short at 3-8 m); the estimate undoes that through
// the detrending's own operator, so it holds at every length.
TEST(HeadingError, RecoversAKnownGaussMarkovErrorThroughTheDetrending) {
  const double sigma = 10.0 * kPi / 180.0, step_s = 0.55;
  const std::size_t steps = 1500;
  // 100 Hz, at rest, not turning: the gyro's yaw is 0 throughout.
  const TimeNs t0 = 1'000'000'000;
  const TimeNs end = t0 + static_cast<TimeNs>((steps + 2) * step_s * 1e9);
  std::vector<ImuSample> imu;
  imu.reserve(static_cast<std::size_t>((end - t0) / 10'000'000) + 1);
  for (TimeNs t = t0; t <= end; t += 10'000'000) {
    ImuSample m;
    m.t_ns = t;
    m.accel_mps2 = Eigen::Vector3d(0, 0, 9.81);
    m.fields = kImuAccel | kImuGyro;
    imu.push_back(m);
  }
  for (double length : {2.0, 5.0, 10.0}) {
    double sigma_sum = 0, length_sum = 0;
    const int seeds = 12;
    for (int seed = 0; seed < seeds; ++seed) {
      // The draws from mt19937's own output (its sequence is fixed by the
      // standard; the library's distributions are not).
      std::mt19937 rng(static_cast<unsigned>(100 + seed));
      auto uniform = [&] { return (static_cast<double>(rng()) + 0.5) / 4294967296.0; };
      auto normal = [&] {
        return std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * kPi * uniform());
      };
      PdrTrajectory pdr;
      pdr.start_t_ns = t0;
      double e = sigma * normal();
      for (std::size_t k = 0; k < steps; ++k) {
        PdrStep st;
        st.t_ns = t0 + static_cast<TimeNs>((k + 1) * step_s * 1e9);
        st.yaw_radians = e;                   // the gyro's yaw is 0 throughout
        st.length_m = 0.5 + 0.4 * uniform();  // steps of 0.5-0.9 m
        pdr.steps.push_back(st);
        const double rho = std::exp(-st.length_m / length);
        e = rho * e + std::sqrt(1 - rho * rho) * sigma * normal();
      }
      const HeadingErrorEstimate est = EstimateHeadingError(imu, pdr);
      ASSERT_TRUE(est.valid);
      sigma_sum += est.sigma_rad / sigma;
      length_sum += est.length_m / length;
    }
    EXPECT_NEAR(sigma_sum / seeds, 1.0, 0.07) << "length " << length;
    EXPECT_NEAR(length_sum / seeds, 1.0, 0.15) << "length " << length;
  }
}

TEST(HeadingError, NothingIsMeasuredWithoutAGyroscopeOrSteps) {
  const Simulation sim = DisturbedWalk(true);
  Session s = sim.sessions[0];
  PdrOptions o;
  o.heading.source = HeadingSource::kRotationVector;
  const PdrTrajectory pdr = RunPdr(s, o, s.marks.front().t_ns, 0, 0);
  for (ImuSample& m : s.imu) m.fields = static_cast<std::uint8_t>(m.fields & ~kImuGyro);
  EXPECT_FALSE(EstimateHeadingError(s.imu, pdr).valid);
  PdrTrajectory few = pdr;
  few.steps.resize(HeadingErrorOptions{}.min_steps - 1);
  EXPECT_FALSE(EstimateHeadingError(sim.sessions[0].imu, few).valid);
  HeadingErrorOptions bad;
  bad.detrend_window_s = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("detrend_window_s"), std::string::npos) << error;
  EXPECT_THROW(EstimateHeadingError(sim.sessions[0].imu, pdr, bad), std::invalid_argument);
}

TEST(SegmentErrors, DisplacementDifferenceBetweenMarks) {
  PdrTrajectory pdr;
  pdr.start_t_ns = 0;
  pdr.steps.push_back({kNsPerSecond, 1, 0, 0, 1, Eigen::Matrix2d::Zero()});
  pdr.steps.push_back({2 * kNsPerSecond, 2, 0, 0, 1, Eigen::Matrix2d::Zero()});
  // Halfway through the second step the walker is at (1.5, 0).
  EXPECT_NEAR(pdr.PositionAt(1500 * kNsPerMillisecond).x(), 1.5, 1e-12);
  const std::vector<MarkedLocation> marks = {{0, 10, 10}, {2 * kNsPerSecond, 12, 11}};
  const std::vector<double> e = SegmentErrors(pdr, marks);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NEAR(e[0], 1.0, 1e-12);  // (2, 0) walked against (2, 1) true
}

TEST(StepLength, ConstantWeinbergAndClamp) {
  StepLengthOptions o;
  o.model = StepLengthModel::kConstant;
  o.constant_m = 0.8;
  EXPECT_DOUBLE_EQ(StepLength(o, 5, 1), 0.8);
  o.scale = 1.1;
  EXPECT_DOUBLE_EQ(StepLength(o, 5, 1), 0.88);
  o = StepLengthOptions();
  o.model = StepLengthModel::kWeinberg;
  o.weinberg_k = 0.5;
  EXPECT_NEAR(StepLength(o, 17, 1), 0.5 * 2.0, 1e-12);  // 16^(1/4) = 2
  EXPECT_DOUBLE_EQ(StepLength(o, 1e6, 0), o.max_m);
  EXPECT_THROW(ParseStepLengthModel("stride"), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17:
// StepLengthOptions had no IsValid; only PdrOptions checked it).
TEST(StepLength, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(StepLengthOptions().IsValid(&error)) << error;
  const char* name = "StepLengthOptions";
  StepLengthOptions o;
  o.constant_m = 0;
  EXPECT_TRUE(Refuses(o, name, "constant_m"));
  o = {};
  o.weinberg_k = -0.45;
  EXPECT_TRUE(Refuses(o, name, "weinberg_k"));
  o = {};
  o.scale = std::nan("");
  EXPECT_TRUE(Refuses(o, name, "scale"));
  o = {};
  o.min_m = 0;
  EXPECT_TRUE(Refuses(o, name, "min_m"));
  o = {};
  o.max_m = 0.1;  // below min_m
  EXPECT_TRUE(Refuses(o, name, "max_m"));
  // StepLength refuses them; PdrOptions names the nested struct.
  EXPECT_NO_THROW(StepLength(StepLengthOptions(), 5, 1));
  o = {};
  o.weinberg_k = 0;
  EXPECT_THROW(StepLength(o, 5, 1), std::invalid_argument);
  PdrOptions pdr;
  pdr.step_length = o;
  EXPECT_TRUE(Refuses(pdr, "PdrOptions: step_length: StepLengthOptions", "weinberg_k"));
}

}  // namespace
}  // namespace iloc
