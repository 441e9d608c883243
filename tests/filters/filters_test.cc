#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "iloc/core/alignment.h"
#include "iloc/core/angles.h"
#include "iloc/core/errors.h"
#include "iloc/filters/ekf.h"
#include "iloc/filters/landmark_init.h"
#include "iloc/filters/particle_map_matcher.h"
#include "iloc/filters/range_slam.h"
#include "iloc/io/map_io.h"
#include "iloc/io/plaza_reader.h"
#include "test_util.h"

namespace iloc {
namespace {

TEST(EkfCorrect, MatchesTheClosedFormKalmanFilter) {
  // x ~ N(0, 4), z = x + v, v ~ N(0, 1), z = 2: x = 2 * 4/5, P = 4/5.
  Eigen::VectorXd x = Eigen::VectorXd::Zero(1);
  Eigen::MatrixXd P = Eigen::MatrixXd::Constant(1, 1, 4.0);
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(1, 1), R = Eigen::MatrixXd::Identity(1, 1);
  Eigen::VectorXd y(1);
  y << 2.0;
  EXPECT_NEAR(EkfCorrect(y, H, R, 0, &x, &P), 4.0 / 5.0, 1e-12);
  EXPECT_NEAR(x(0), 1.6, 1e-12);
  EXPECT_NEAR(P(0, 0), 0.8, 1e-12);
  // Two states, observe the first: the correlated second moves by P21/P11.
  Eigen::VectorXd x2 = Eigen::VectorXd::Zero(2);
  Eigen::MatrixXd P2(2, 2);
  P2 << 2, 1, 1, 3;
  Eigen::MatrixXd H2(1, 2);
  H2 << 1, 0;
  y << 1.0;
  EkfCorrect(y, H2, R, 0, &x2, &P2);
  EXPECT_NEAR(x2(0), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(x2(1), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(P2(1, 1), 3 - 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(P2(0, 1), P2(1, 0), 1e-15);
  // A gated outlier changes nothing.
  y << 100.0;
  const Eigen::VectorXd before = x2;
  EXPECT_GT(EkfCorrect(y, H2, R, 9.0, &x2, &P2), 9.0);
  EXPECT_EQ(x2, before);
}

// A consider parameter (Schmidt-Kalman): the second state, correlated with
// the observed first, is neither moved nor narrowed; the first is corrected
// as the full filter corrects it, and their covariance is (I - K H) P's.
TEST(EkfCorrect, AConsiderParameterStaysAsItIsAndKeepsItsVariance) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2);
  Eigen::MatrixXd P(2, 2);
  P << 2, 1, 1, 3;
  Eigen::MatrixXd H(1, 2);
  H << 1, 0;
  const Eigen::MatrixXd R = Eigen::MatrixXd::Identity(1, 1);
  Eigen::VectorXd y(1);
  y << 1.0;
  EXPECT_NEAR(EkfCorrect(y, H, R, 0, &x, &P, 1), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(x(0), 2.0 / 3.0, 1e-12);
  EXPECT_EQ(x(1), 0.0);
  EXPECT_NEAR(P(0, 0), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(P(0, 1), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(P(1, 0), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(P(1, 1), 3.0, 1e-12);
  // An index outside the state is refused.
  EXPECT_THROW(EkfCorrect(y, H, R, 0, &x, &P, 2), std::invalid_argument);
  EXPECT_THROW(EkfCorrect(y, H, R, 0, &x, &P, -2), std::invalid_argument);
}

TEST(InitializeLandmark, RecoversAKnownApAndRefusesALine) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.3);
  const Eigen::Vector2d ap(12, -7);
  std::vector<RangeObservation> square, line;
  for (int i = 0; i < 20; ++i) {
    const double s = i * 1.0;
    const Eigen::Vector2d p = i < 10 ? Eigen::Vector2d(s, 0) : Eigen::Vector2d(9, s - 9);
    square.push_back({p, (ap - p).norm() + noise(rng), 0.3});
    const Eigen::Vector2d q(s, 0);
    line.push_back({q, (ap - q).norm() + noise(rng), 0.3});
  }
  const LandmarkInitResult ok = InitializeLandmark(square);
  ASSERT_TRUE(ok.ok) << ok.reason;
  EXPECT_LT((ok.xy_m - ap).norm(), 1.0);
  EXPECT_GT(ok.covariance_m2.trace(), 0);
  const LandmarkInitResult no = InitializeLandmark(line);
  EXPECT_FALSE(no.ok);
  EXPECT_NE(no.reason.find("line"), std::string::npos) << no.reason;
  EXPECT_FALSE(InitializeLandmark({square[0], square[1]}).ok);
}

// Invalid settings are refused, naming the field (issue 17:
// LandmarkInitOptions had no IsValid; RangeSlamOptions checked part of it).
TEST(InitializeLandmark, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(LandmarkInitOptions().IsValid(&error)) << error;
  const char* name = "LandmarkInitOptions";
  LandmarkInitOptions o;
  o.min_observations = 0;
  EXPECT_TRUE(Refuses(o, name, "min_observations"));
  o = {};
  o.starts = 0;
  EXPECT_TRUE(Refuses(o, name, "starts"));
  o = {};
  o.iterations = -1;
  EXPECT_TRUE(Refuses(o, name, "iterations"));
  o = {};
  o.min_spread_m = -1;
  EXPECT_TRUE(Refuses(o, name, "min_spread_m"));
  o = {};
  o.max_rms_sigma = 0;
  EXPECT_TRUE(Refuses(o, name, "max_rms_sigma"));
  o = {};
  o.ambiguity_ratio = std::nan("");
  EXPECT_TRUE(Refuses(o, name, "ambiguity_ratio"));
  o = {};
  o.distinct_m = -2;
  EXPECT_TRUE(Refuses(o, name, "distinct_m"));
  o = {};
  o.ambiguity_chi2 = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Refuses(o, name, "ambiguity_chi2"));
  o = {};
  o.max_sigma_m = 0;
  EXPECT_TRUE(Refuses(o, name, "max_sigma_m"));
  o.max_sigma_m = std::numeric_limits<double>::infinity();  // no limit
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o = {};
  o.min_likelihood_share = -0.1;
  EXPECT_TRUE(Refuses(o, name, "min_likelihood_share"));
  o.min_likelihood_share = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(Refuses(o, name, "min_likelihood_share"));
  // Both initialisations refuse them.
  const std::vector<RangeObservation> ranges = {
      {{0, 0}, 5, 0.3}, {{10, 0}, 5, 0.3}, {{5, 8}, 5, 0.3}};
  const std::vector<RssiObservation> rssi = {{{0, 0}, -60, 2}, {{10, 0}, -60, 2}, {{5, 8}, -60, 2}};
  EXPECT_NO_THROW(InitializeLandmark(ranges));
  EXPECT_NO_THROW(InitializeLandmarkRssi(rssi, 3, -40, 8));
  o = {};
  o.iterations = 0;
  EXPECT_THROW(InitializeLandmark(ranges, o), std::invalid_argument);
  EXPECT_THROW(InitializeLandmarkRssi(rssi, 3, -40, 8, o), std::invalid_argument);
}

// A robot on a 20 m circle with two beacons; odometry with a heading bias.
struct CircleRun {
  double dr_error = 0, slam_error = 0, landmark_error = 0;
};
CircleRun Circle(unsigned seed, RangeSlamEkf* ekf, RangeSlamEkf* dr) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector2d beacons[2] = {{5, 25}, {30, 5}};
  Eigen::Vector3d truth(20, 0, kPi / 2);
  ekf->SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  dr->SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  const double step = 0.2, turn = step / 20.0;
  for (int k = 0; k < 2000; ++k) {
    truth(0) += step * std::cos(truth(2));
    truth(1) += step * std::sin(truth(2));
    truth(2) += turn;
    const double d = step * (1 + 0.02 * n(rng)), dt = turn + 0.002 + 0.002 * n(rng);
    ekf->Predict(d, dt);
    dr->Predict(d, dt);
    if (k % 5 == 0) {
      for (int b = 0; b < 2; ++b) {
        ekf->CorrectRange("b" + std::to_string(b),
                          (beacons[b] - truth.head<2>()).norm() + 0.1 * n(rng), 0.1);
      }
    }
  }
  CircleRun r;
  r.slam_error = (ekf->pose().head<2>() - truth.head<2>()).norm();
  r.dr_error = (dr->pose().head<2>() - truth.head<2>()).norm();
  for (int b = 0; b < 2; ++b) {
    Eigen::Vector2d xy;
    if (ekf->Landmark("b" + std::to_string(b), &xy))
      r.landmark_error += (xy - beacons[b]).norm() / 2;
    else
      r.landmark_error += 1e9;
  }
  return r;
}

// Invalid settings are refused at construction, naming the field (issue
// 17: RangeSlamOptions had no IsValid).
TEST(RangeSlamEkf, InvalidOptionsAreRefusedNamingTheField) {
  RangeSlamOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.gate = 0;  // no gate: valid
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.gate = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("gate"), std::string::npos) << error;
  EXPECT_THROW(RangeSlamEkf{o}, std::invalid_argument);
  o = RangeSlamOptions{};
  o.max_buffer = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("max_buffer"), std::string::npos) << error;
  o = RangeSlamOptions{};
  o.distance_sigma_fraction = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(o.IsValid(&error));
  o = RangeSlamOptions{};
  o.init.starts = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("init"), std::string::npos) << error;
  // Every rule of the initialisation's options, not only those the EKF once
  // checked itself: refused when the filter is made, not at its first
  // landmark.
  o = RangeSlamOptions{};
  o.init.ambiguity_ratio = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("init: LandmarkInitOptions"), std::string::npos) << error;
  EXPECT_NE(error.find("ambiguity_ratio"), std::string::npos) << error;
  EXPECT_THROW(RangeSlamEkf{o}, std::invalid_argument);
}

// PredictStep along an absolute measured heading (a rotation vector): its
// error is a Gauss-Markov process, so the heading's variance settles at the
// error's, where the increments' random walk grows without end; a constant
// bias in the state grows the cross-track variance with the distance; and
// without either it is PredictTurnThenMove by the measured turn.
TEST(RangeSlamEkf, AMeasuredHeadingsErrorStaysBoundedAndItsBiasDoesNot) {
  auto walk = [](const RangeSlamOptions& o, bool by_turns) {
    RangeSlamEkf ekf(o);
    ekf.SetPose({0, 0, 0}, Eigen::Vector3d(0.01, 0.01, 0.04).asDiagonal());
    double yaw = 0;
    for (int k = 1; k <= 500; ++k) {
      const double next = 0.05 * std::sin(k / 10.0);
      if (by_turns) {
        ekf.PredictTurnThenMove(0.7, next - yaw);
      } else {
        ekf.PredictStep(0.7, next);
      }
      yaw = next;
    }
    EXPECT_NEAR(ekf.pose()(2), yaw, 1e-12) << "the mean follows the measured heading";
    return ekf;
  };
  RangeSlamOptions o;
  const RangeSlamEkf by_turns = walk(o, true), plain = walk(o, false);
  EXPECT_LT((by_turns.state() - plain.state()).norm(), 1e-12);
  EXPECT_LT((by_turns.covariance() - plain.covariance()).norm(), 1e-12);
  const double st = o.heading_sigma_rad + o.heading_sigma_per_m * 0.7;
  EXPECT_NEAR(plain.covariance()(2, 2), 0.04 + 500 * st * st, 1e-9);  // a random walk

  o.heading_error_sigma_rad = 0.2;
  o.heading_error_length_m = 5.0;
  const RangeSlamEkf gm = walk(o, false);
  const double phi = std::exp(-0.7 / 5.0);
  EXPECT_NEAR(gm.covariance()(2, 2), 0.04 + st * st / (1 - phi * phi), 1e-6);

  o.heading_bias_sigma_rad = 0.1;
  const RangeSlamEkf biased = walk(o, false);
  const double walked = 500 * 0.7, bias_var = 0.1 * 0.1 * walked * walked;
  EXPECT_GT(biased.covariance()(1, 1), 0.9 * bias_var);
  // The Gauss-Markov error alone: cross-track variance 2 sigma^2 length
  // distance for a walk much longer than the length.
  EXPECT_NEAR(gm.covariance()(1, 1), 2 * 0.04 * 5.0 * walked, 0.1 * 2 * 0.04 * 5.0 * walked);
  EXPECT_LT(gm.covariance()(1, 1), 0.2 * bias_var);
  EXPECT_GT(biased.covariance()(2, 2), 0.1 * 0.1 + 0.04 - 1e-9);

  o = RangeSlamOptions{};
  std::string error;
  o.heading_error_length_m = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("heading_error_length_m"), std::string::npos) << error;
  o = RangeSlamOptions{};
  o.heading_bias_sigma_rad = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("heading_bias_sigma_rad"), std::string::npos) << error;
}

// PredictStep's covariance is the spread of the errors its model makes: many
// walks whose measured heading carries a bias (with its random walk) and a
// Gauss-Markov error drawn as the options say, dead-reckoned along it,
// end where the filter's covariance says (its Jacobians and the bias
// walk's noise, each sign of them).
TEST(RangeSlamEkf, PredictStepsCovarianceIsTheSpreadOfItsModelsErrors) {
  RangeSlamOptions o;
  o.distance_sigma_m = 0;
  o.distance_sigma_fraction = 0;
  o.heading_error_sigma_rad = 0.08;
  o.heading_error_length_m = 4.0;
  o.heading_bias_sigma_rad = 0.06;
  const int steps = 150;
  const double step_m = 0.7, st = o.heading_sigma_rad + o.heading_sigma_per_m * step_m;
  const double phi = std::exp(-step_m / o.heading_error_length_m);
  auto truth_heading = [](int k) { return 0.03 * k; };  // a wide turn
  std::mt19937 rng(11);
  std::normal_distribution<double> n01(0, 1);
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  const int walks = 4000;
  std::vector<double> yaw(steps + 1);
  for (int w = 0; w < walks; ++w) {
    double c = o.heading_bias_sigma_rad * n01(rng), g = o.heading_error_sigma_rad * n01(rng);
    Eigen::Vector2d truth(0, 0), dr(0, 0);
    for (int k = 1; k <= steps; ++k) {
      c += st * n01(rng);
      g = phi * g + std::sqrt(1 - phi * phi) * o.heading_error_sigma_rad * n01(rng);
      const double h = truth_heading(k), y = h + c + g;
      truth += step_m * Eigen::Vector2d(std::cos(h), std::sin(h));
      dr += step_m * Eigen::Vector2d(std::cos(y), std::sin(y));
    }
    spread += (dr - truth) * (dr - truth).transpose() / walks;
  }
  // The filter along the measurement-free mean: the truth's headings.
  RangeSlamEkf ekf(o);
  ekf.SetPose({0, 0, truth_heading(0)},
              Eigen::Vector3d(1e-10, 1e-10, std::pow(o.heading_error_sigma_rad, 2)).asDiagonal());
  for (int k = 1; k <= steps; ++k) ekf.PredictStep(step_m, truth_heading(k));
  const Eigen::Matrix2d cov = ekf.pose_covariance().topLeftCorner<2, 2>();
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(cov(i, i), spread(i, i), 0.1 * spread(i, i)) << i << "\n" << cov << "\n" << spread;
  }
  EXPECT_NEAR(cov(0, 1), spread(0, 1), 0.1 * std::sqrt(spread(0, 0) * spread(1, 1)));
}

// The NIS over the readings corrected with: about 1 where the readings'
// noise is the sigma given (a little under: the 3-sigma gate cuts the
// tail), about 4 where the sigma given is half the noise (overconfident);
// the noise share leaves the down-weighting out (a sigma given twice the
// noise, its reading's own share a quarter: about 1 again). Gated readings
// are not in it.
TEST(RangeSlamEkf, TheNisMeasuresHowTheInnovationsFitTheCovariance) {
  auto run = [](double given_db, double share, int iterations = 1) {
    RangeSlamOptions o;
    o.estimate_landmark_power = false;
    o.rssi_iterations = iterations;
    RangeSlamEkf ekf(o);
    SlamMap map;
    map.landmarks.push_back({"a", {12, 0}});
    map.landmarks.push_back({"b", {0, 9}});
    map.covariance = Eigen::MatrixXd::Identity(4, 4) * 1e-6;
    ekf.LoadMap(map);
    ekf.SetPose({0, 0, 0}, Eigen::Vector3d(0.04, 0.04, 1e-4).asDiagonal());
    ekf.set_nis_noise_share(share);
    std::mt19937 rng(11);
    std::normal_distribution<double> noise(0.0, 3.0);  // dB
    const Eigen::Vector2d p(0, 0);
    for (int k = 0; k < 400; ++k) {
      ekf.Predict(0.0, 0.0);
      for (const MapLandmark& l : map.landmarks) {
        const double h = -40.0 - 30.0 * std::log10((l.xy_m - p).norm());
        ekf.CorrectRssi(l.id, h + noise(rng), given_db, -40.0, 3.0);
      }
    }
    EXPECT_EQ(ekf.nis_readings() + ekf.gated(), 800u);
    return ekf.nis_sum() / static_cast<double>(ekf.nis_readings());
  };
  const double fits = run(3.0, 1.0), overconfident = run(1.5, 1.0), shared = run(6.0, 0.25);
  // What `iloc track` warns above: n chi-square(1) readings' mean at 0.999.
  const double bound = ChiSquareQuantile(800, 0.999) / 800;
  EXPECT_GT(fits, 0.85);
  EXPECT_LT(fits, std::min(1.05, bound));
  EXPECT_GT(overconfident, 2.0);  // 4 less the gated tail (beyond 4.5 dB)
  EXPECT_GT(shared, 0.85);
  EXPECT_LT(shared, bound);
  EXPECT_NEAR(ChiSquareQuantile(10, 0.99), 23.21, 0.25);  // the table's value
  EXPECT_THROW(ChiSquareQuantile(0, 0.99), std::invalid_argument);
  // The iterated update reads its first linearisation's innovation alike.
  const double iterated = run(3.0, 1.0, 3), iterated_over = run(1.5, 1.0, 3);
  EXPECT_GT(iterated, 0.85);
  EXPECT_LT(iterated, bound);
  EXPECT_GT(iterated_over, 2.0);
}

// A phone whose heading reads 0.15 rad left of the walk, around a 20 m square
// among three known beacons: the bias in the state learns it (yaw = theta +
// c), and the path ends nearer than without it.
TEST(RangeSlamEkf, TheHeadingBiasInTheStateLearnsAConstantTurn) {
  const double bias = 0.15;
  auto run = [&](double bias_sigma, double* learned) {
    RangeSlamOptions o;
    o.heading_error_sigma_rad = 0.02;
    o.heading_bias_sigma_rad = bias_sigma;
    RangeSlamEkf ekf(o);
    SlamMap map;
    map.landmarks.push_back({"a", {-5, -5}});
    map.landmarks.push_back({"b", {25, 0}});
    map.landmarks.push_back({"c", {10, 25}});
    map.covariance = Eigen::MatrixXd::Identity(6, 6) * 1e-4;
    ekf.LoadMap(map);
    ekf.SetPose({0, 0, bias}, Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
    if (bias_sigma > 0) {  // theta = yaw - c: anti-correlated with the bias
      EXPECT_NEAR(ekf.covariance()(2, 3), -bias_sigma * bias_sigma, 1e-12);
    }
    Eigen::Vector2d p(0, 0);
    for (int side = 0; side < 8; ++side) {
      const double heading = (side % 4) * kPi / 2;
      for (int k = 0; k < 29; ++k) {
        p += 0.7 * Eigen::Vector2d(std::cos(heading), std::sin(heading));
        ekf.PredictStep(0.7, NormalizeAngle(heading + bias));
        for (const MapLandmark& l : map.landmarks) ekf.CorrectRange(l.id, (p - l.xy_m).norm(), 0.3);
      }
    }
    *learned = ekf.heading_bias_rad();
    return (ekf.pose().head<2>() - p).norm();
  };
  double learned = 0, none = 0;
  const double with_bias = run(0.2, &learned), without = run(0, &none);
  EXPECT_NEAR(learned, bias, 0.03);
  EXPECT_EQ(none, 0.0);  // not in the state
  EXPECT_LT(with_bias, 0.5 * without) << with_bias << " vs " << without;
}

TEST(RangeSlamEkf, BeatsDeadReckoningAndInitialisesBothBeacons) {
  RangeSlamEkf ekf, dr;
  const CircleRun r = Circle(3, &ekf, &dr);
  EXPECT_EQ(ekf.num_landmarks(), 2u);
  EXPECT_GT(r.dr_error, 3.0);
  EXPECT_LT(r.slam_error, 0.5 * r.dr_error);
  EXPECT_LT(r.landmark_error, 3.0) << "slam " << r.slam_error << " dr " << r.dr_error;
  // The covariance stays symmetric positive semi-definite.
  const Eigen::Matrix3d P = ekf.pose_covariance();
  EXPECT_NEAR((P - P.transpose()).norm(), 0, 1e-9);
  EXPECT_GT(P.determinant(), 0);
}

TEST(RangeSlamEkf, MultiUserContinuesFromASavedMap) {
  RangeSlamEkf first, dr;
  Circle(3, &first, &dr);
  testing::TempDir dir("map");
  WriteLandmarkMap(dir.File("map.json"), FromSlamMap(first.Map(), "test", MeasurementKind::kRange));
  const SlamMap map = ToSlamMap(ReadLandmarkMap(dir.File("map.json")));
  ASSERT_EQ(map.landmarks.size(), 2u);
  EXPECT_NEAR((map.covariance - first.Map().covariance).norm(), 0, 1e-9);
  RangeSlamEkf second;
  second.LoadMap(map);
  second.SetPose(Eigen::Vector3d(20, 0, kPi / 2), Eigen::Matrix3d::Identity() * 1e-6);
  // The first range is used at once: no delayed initialisation needed.
  EXPECT_TRUE(
      second.CorrectRange("b0", (Eigen::Vector2d(5, 25) - Eigen::Vector2d(20, 0)).norm(), 0.1));
  EXPECT_THROW(second.LoadMap(map), std::invalid_argument);  // ids twice
  testing::WriteText(
      dir.File("bad.json"),
      "{\"format\":\"iloc.map/1\",\"landmarks\":[{\"id\":\"a\",\"x_m\":\"1\",\"y_m\":2}]}");
  EXPECT_THROW(ReadLandmarkMap(dir.File("bad.json")), ParseError);
}

TEST(RangeSlamEkf, EstimatesARangeCalibration) {
  RangeSlamOptions o;
  o.estimate_range_calibration = true;
  o.scale_sigma = 0.1;
  o.offset_sigma_m = 1.0;
  RangeSlamEkf ekf(o);
  const Eigen::Vector2d beacons[3] = {{5, 25}, {30, 5}, {-10, -5}};
  Eigen::Vector3d truth(20, 0, kPi / 2);
  ekf.SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  for (int k = 0; k < 4000; ++k) {
    truth(0) += 0.2 * std::cos(truth(2));
    truth(1) += 0.2 * std::sin(truth(2));
    truth(2) += 0.01;
    ekf.Predict(0.2, 0.01);
    if (k % 4 == 0) {
      for (int b = 0; b < 3; ++b) {
        ekf.CorrectRange("b" + std::to_string(b),
                         1.05 * (beacons[b] - truth.head<2>()).norm() - 0.8, 0.05);
      }
    }
  }
  EXPECT_NEAR(ekf.range_calibration()(0), 1.05, 0.02);
  EXPECT_NEAR(ekf.range_calibration()(1), -0.8, 0.4);
}

TEST(AlignRigid2d, RecoversARotationAndTranslation) {
  const Eigen::Rotation2Dd rot(0.7);
  const Eigen::Vector2d t(3, -2);
  std::vector<Eigen::Vector2d> src = {{0, 0}, {1, 0}, {0, 2}, {5, 5}}, dst;
  for (const auto& p : src) dst.push_back(rot * p + t);
  const Rigid2d T = AlignRigid2d(src, dst);
  for (std::size_t i = 0; i < src.size(); ++i) EXPECT_LT((T.Apply(src[i]) - dst[i]).norm(), 1e-9);
  EXPECT_GT(T.R.determinant(), 0);
}

TEST(AlignSimilarity2d, RecoversAScaleRotationAndTranslation) {
  const Eigen::Rotation2Dd rot(-1.2);
  const Eigen::Vector2d t(-4, 7);
  std::vector<Eigen::Vector2d> src = {{0, 0}, {1, 0}, {0, 2}, {5, 5}, {-3, 1}}, dst;
  for (const auto& p : src) dst.push_back(0.96 * (rot * p) + t);
  const Similarity2d T = AlignSimilarity2d(src, dst);
  EXPECT_NEAR(T.s, 0.96, 1e-12);
  for (std::size_t i = 0; i < src.size(); ++i) EXPECT_LT((T.Apply(src[i]) - dst[i]).norm(), 1e-9);
  // A reflected copy is not a similarity: the best proper one leaves a
  // residual and a scale below 1 (Umeyama's sign), never a mirror.
  std::vector<Eigen::Vector2d> mirrored;
  for (const auto& p : src) mirrored.emplace_back(p.x(), -p.y());
  const Similarity2d M = AlignSimilarity2d(src, mirrored);
  EXPECT_GT(M.R.determinant(), 0);
  EXPECT_LT(M.s, 1.0);
  // One point: scale 1 and the shift.
  const Similarity2d one = AlignSimilarity2d({{1, 2}}, {{4, 4}});
  EXPECT_EQ(one.s, 1.0);
  EXPECT_LT((one.Apply({1, 2}) - Eigen::Vector2d(4, 4)).norm(), 1e-12);
}

TEST(PlazaReader, SortsRangesAndRejectsBadRows) {
  testing::TempDir dir("plaza");
  const std::string p = dir.File("P");
  testing::WriteText(p + "_DR.txt", "  1.0e+000\t 0.5\t 0.01\r\n  2.0e+000\t 0.5\t 0.0\r\n");
  testing::WriteText(p + "_TD.txt", "3.0 2 5 10.5\n1.5 2 6 7.25\n");
  testing::WriteText(p + "_TL.txt", "5 1.0 2.0\n6 3.0 4.0\n");
  const PlazaData d = ReadPlaza(p);
  ASSERT_EQ(d.odo_t_s.size(), 2u);
  ASSERT_EQ(d.ranges.size(), 2u);
  EXPECT_EQ(d.unsorted_ranges, 1u);
  EXPECT_EQ(d.ranges[0].beacon, 6);
  EXPECT_DOUBLE_EQ(d.beacons.at(5).y(), 2.0);
  EXPECT_TRUE(d.truth.empty());
  testing::WriteText(p + "_TD.txt", "3.0 2 5\n");
  try {
    ReadPlaza(p);
    FAIL();
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), 1u);
    EXPECT_NE(std::string(e.what()).find("expected 4 numbers"), std::string::npos);
  }
  testing::WriteText(p + "_TD.txt", "3.0 2 5 abc\n");
  EXPECT_THROW(ReadPlaza(p), ParseError);
  // Finite but not a measurement: refused by file and line, not solved.
  auto refused = [&](const std::string& file, const std::string& text, const std::string& what) {
    testing::WriteText(p + "_TD.txt", "3.0 2 5 10.5\n");
    testing::WriteText(p + "_TL.txt", "5 1.0 2.0\n");
    testing::WriteText(p + file, text);
    try {
      ReadPlaza(p);
      ADD_FAILURE() << text;
    } catch (const ParseError& e) {
      EXPECT_EQ(e.line(), 2u) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    }
  };
  refused("_TD.txt", "3.0 2 5 10.5\n4.0 2 5 1e300\n", "range beyond 10 km");
  refused("_TD.txt", "3.0 2 5 10.5\n4.0 2 5.5 3\n", "beacon id");
  refused("_TD.txt", "3.0 2 5 10.5\n4.0 2 1e300 3\n", "beacon id");
  refused("_TL.txt", "5 1.0 2.0\n-6 3.0 4.0\n", "beacon id");
  refused("_DR.txt", "  1.0\t 0.5\t 0.01\n  2.0\t 1e5\t 0.0\n", "distance beyond 1 km");
  testing::WriteText(p + "_DR.txt", "  1.0\t 0.5\t 0.01\n");
  refused("_TD.txt", "3.0 2 5 10.5\n1e12 2 5 3\n", "time outside");
  refused("_TD.txt", "3.0 2 5 10.5\n-9e9 2 5 3\n", "time outside");
  // Unix seconds are times, not corrupt rows.
  testing::WriteText(p + "_DR.txt", "  1.7e9\t 0.5\t 0.01\n  1.7e9\t 0.5\t 0.0\n");
  testing::WriteText(p + "_TD.txt", "1.7e9 2 5 10.5\n");
  EXPECT_NO_THROW(ReadPlaza(p));
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

// Plaza1 (docs/filters.md): measured EKF SLAM with range calibration 0.77 m
// trajectory and 1.57 m landmark RMSE aligned; dead reckoning 1.51 m.
TEST(FiltersRealData, Plaza1EkfSlamBeatsDeadReckoning) {
  const std::string dir = testing::SharedData("plaza");
  if (dir.empty()) GTEST_SKIP() << "../shared/data/plaza is missing";
  const PlazaData d = ReadPlaza(dir + "/Plaza1");
  EXPECT_EQ(d.unsorted_ranges, 2u);
  auto run = [&](bool slam) {
    RangeSlamOptions o;
    o.estimate_range_calibration = true;
    RangeSlamEkf ekf(o);
    ekf.SetPose({d.truth[0].x_m, d.truth[0].y_m, d.truth[0].yaw_radians},
                Eigen::Matrix3d::Identity() * 1e-4);
    std::vector<Eigen::Vector2d> est, truth;
    std::size_t j = 0;
    for (std::size_t k = 0; k < d.odo_t_s.size(); ++k) {
      for (; j < d.ranges.size() && d.ranges[j].t_s <= d.odo_t_s[k]; ++j) {
        if (slam) ekf.CorrectRange(std::to_string(d.ranges[j].beacon), d.ranges[j].range_m, 2.0);
      }
      ekf.Predict(d.odo_distance_m[k], d.odo_dtheta_rad[k]);
      est.push_back(ekf.pose().head<2>());
      truth.push_back({d.truth[k + 1].x_m, d.truth[k + 1].y_m});
    }
    const Rigid2d T = AlignRigid2d(est, truth);
    double s = 0;
    for (std::size_t i = 0; i < est.size(); ++i) s += (T.Apply(est[i]) - truth[i]).squaredNorm();
    return std::sqrt(s / est.size());
  };
  const double dr = run(false), slam = run(true);
  EXPECT_NEAR(dr, 1.51, 0.05);
  EXPECT_LT(slam, 0.85);
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

TEST(RangeSlamEkf, RssiMeasurementFormInitialisesAndCorrects) {
  // The circle of the range tests, with RSSI readings of a known model.
  RangeSlamOptions o;
  o.estimate_rssi_offset = true;
  RangeSlamEkf ekf(o), dr;
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector2d beacons[3] = {{5, 25}, {30, 5}, {12, 12}};
  Eigen::Vector3d truth(20, 0, kPi / 2);
  ekf.SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  dr.SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  for (int k = 0; k < 2000; ++k) {
    truth(0) += 0.2 * std::cos(truth(2));
    truth(1) += 0.2 * std::sin(truth(2));
    truth(2) += 0.01;
    const double d = 0.2 * (1 + 0.02 * n(rng)), dt = 0.012 + 0.002 * n(rng);
    ekf.Predict(d, dt);
    dr.Predict(d, dt);
    if (k % 5 != 0) continue;
    for (int b = 0; b < 3; ++b) {
      const double dist = (beacons[b] - truth.head<2>()).norm();
      // The phone reads 3 dB weak: the offset state should find it.
      const double rssi = -40 - 30 * std::log10(dist) - 3 + 2 * n(rng);
      ekf.CorrectRssi("b" + std::to_string(b), rssi, 2.0, -40, 3.0);
    }
  }
  EXPECT_EQ(ekf.num_landmarks(), 3u);
  for (const MapLandmark& l : ekf.Map().landmarks) EXPECT_TRUE(l.placed_by_filter) << l.id;
  const double slam = (ekf.pose().head<2>() - truth.head<2>()).norm();
  const double dead = (dr.pose().head<2>() - truth.head<2>()).norm();
  EXPECT_LT(slam, 0.5 * dead) << "slam " << slam << " dr " << dead;
  // The offset trades off against landmarks initialised before it was
  // known (measured -1.3 dB here): only its direction is well observed.
  EXPECT_LT(ekf.rssi_offset_db(), -0.5);
  EXPECT_GT(ekf.rssi_offset_db(), -6.0);
}

TEST(InitializeLandmarkRssi, RecoversPositionAndPowerAndRefusesALine) {
  // An AP whose RSSI at 1 m (-31 dBm: a strong phone) is far from the prior
  // (-40 +- 8): the shape of the readings must place it anyway.
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 2.0);
  const Eigen::Vector2d ap(8, 6);
  const double a_true = -31, gamma = 3;
  std::vector<RssiObservation> corner, line;
  for (int i = 0; i < 30; ++i) {
    const double s = i * 0.7;
    const Eigen::Vector2d p = i < 15 ? Eigen::Vector2d(s, 0) : Eigen::Vector2d(10, s - 10);
    corner.push_back({p, a_true - 10 * gamma * std::log10((ap - p).norm()) + noise(rng), 2.0});
    const Eigen::Vector2d q(s, 0);
    line.push_back({q, a_true - 10 * gamma * std::log10((ap - q).norm()) + noise(rng), 2.0});
  }
  const RssiInitResult ok = InitializeLandmarkRssi(corner, gamma, -40, 8);
  ASSERT_TRUE(ok.ok) << ok.reason;
  // Bounds from the noise: 30 readings of 2 dB give A to about 1 dB and the
  // position to about a metre at these distances.
  EXPECT_LT((ok.xy_m - ap).norm(), 1.5) << ok.xy_m.transpose();
  EXPECT_NEAR(ok.a_dbm, a_true, 2.5);
  EXPECT_GT(ok.covariance(2, 2), 0);
  EXPECT_LT(std::sqrt(ok.covariance(2, 2)), 3.0);
  // A range initialiser told the prior's power would put it much closer.
  std::vector<RangeObservation> ranges;
  for (const RssiObservation& o : corner) {
    ranges.push_back({o.from_xy_m, std::pow(10.0, (-40 - o.rssi_dbm) / 30.0), 1.0});
  }
  const LandmarkInitResult biased = InitializeLandmark(ranges);
  ASSERT_TRUE(biased.ok) << biased.reason;
  EXPECT_GT((biased.xy_m - ap).norm(), (ok.xy_m - ap).norm());
  const RssiInitResult no = InitializeLandmarkRssi(line, gamma, -40, 8);
  EXPECT_FALSE(no.ok);
  EXPECT_NE(no.reason.find("line"), std::string::npos) << no.reason;
  EXPECT_FALSE(InitializeLandmarkRssi({corner[0], corner[1]}, gamma, -40, 8).ok);
  EXPECT_THROW(InitializeLandmarkRssi(corner, 0.0, -40, 8), std::invalid_argument);
  EXPECT_THROW(InitializeLandmarkRssi(corner, gamma, -40, 0.0), std::invalid_argument);
  std::vector<RssiObservation> bad = corner;
  bad[3].sigma_db = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(InitializeLandmarkRssi(bad, gamma, -40, 8), std::invalid_argument);
  EXPECT_FALSE(InitializeLandmarkRssi({}, gamma, -40, 8).ok);
  // A bound on the position sigma refuses what the geometry cannot give.
  LandmarkInitOptions tight;
  tight.max_sigma_m = 0.01;
  const RssiInitResult uncertain = InitializeLandmarkRssi(corner, gamma, -40, 8, tight);
  EXPECT_FALSE(uncertain.ok);
  EXPECT_NE(uncertain.reason.find("uncertain"), std::string::npos) << uncertain.reason;
  // ... and a bound relative to the distance to the nearest reading (the
  // EKF's linearisation holds only while the sigma is small against it):
  // just above the fit's ratio it is placed, just below it is not.
  const double sigma =
      std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(ok.covariance.topLeftCorner<2, 2>())
                    .eigenvalues()(1));
  double nearest = 1e9;
  for (const RssiObservation& o : corner)
    nearest = std::min(nearest, (o.from_xy_m - ok.xy_m).norm());
  const double ratio = sigma / std::max(1.0, nearest);
  LandmarkInitOptions relative;
  relative.max_sigma_fraction = 1.01 * ratio;
  EXPECT_TRUE(InitializeLandmarkRssi(corner, gamma, -40, 8, relative).ok);
  relative.max_sigma_fraction = 0.99 * ratio;
  const RssiInitResult near = InitializeLandmarkRssi(corner, gamma, -40, 8, relative);
  EXPECT_FALSE(near.ok);
  EXPECT_NE(near.reason.find("for its distance"), std::string::npos) << near.reason;
  relative.max_sigma_fraction = 0;
  EXPECT_THROW(InitializeLandmarkRssi(corner, gamma, -40, 8, relative), std::invalid_argument);
}

// Weak readings around a loop (14 of them, -64 to -78 dBm: what the
// session EKF buffered on simulated venue seed 26, walker 2, for an AP 30 m
// outside the loop): the fit finds a minimum inside the loop with a sigma
// of 2 m, yet the likelihood is hardly lower 30 m away. The Gaussian the EKF
// would carry is not the landmark: refused by the likelihood-share test,
// while readings around a near AP keep their landmark.
TEST(InitializeLandmarkRssi, RefusesAFitWhoseLikelihoodIsMostlyElsewhere) {
  const double loop[14][4] = {
      {66.10, 60.00, -74, 5.13},  {79.63, 59.15, -78, 5.66}, {79.63, 56.49, -77, 5.79},
      {79.53, 53.16, -73, 6.48},  {79.43, 49.17, -71, 7.20}, {79.32, 45.17, -66, 9.71},
      {79.25, 41.84, -64, 11.67}, {76.08, 40.61, -76, 6.43}, {71.42, 40.75, -71, 7.35},
      {68.77, 40.82, -77, 5.97},  {64.11, 40.94, -76, 6.02}, {60.29, 41.91, -76, 5.95},
      {62.74, 47.29, -75, 5.73},  {69.25, 60.96, -73, 5.84}};
  std::vector<RssiObservation> far;
  for (const auto& r : loop) far.push_back({{r[0], r[1]}, r[2], r[3]});
  LandmarkInitOptions o;  // the session EKF's placement tests, without this one
  o.min_observations = 6;
  o.min_spread_m = 2.0;
  o.max_sigma_fraction = 0.3;
  const RssiInitResult placed = InitializeLandmarkRssi(far, 3, -40, 8, o);
  ASSERT_TRUE(placed.ok) << placed.reason;
  // Inside the loop, 29 m from the AP (89.2, 26.1), with a sigma of 2 m.
  EXPECT_GT((placed.xy_m - Eigen::Vector2d(89.2, 26.1)).norm(), 20.0) << placed.xy_m.transpose();
  EXPECT_LT(std::sqrt(placed.covariance(0, 0)), 3.0);
  o.min_likelihood_share = 0.9;
  const RssiInitResult refused = InitializeLandmarkRssi(far, 3, -40, 8, o);
  EXPECT_FALSE(refused.ok);
  EXPECT_NE(refused.reason.find("likelihood is away from the fit"), std::string::npos)
      << refused.reason;
  // Even at a share of 0.3 (most of it is elsewhere).
  o.min_likelihood_share = 0.3;
  EXPECT_FALSE(InitializeLandmarkRssi(far, 3, -40, 8, o).ok);
  // Readings around an AP 2-8 m away (RecoversPositionAndPowerAndRefusesALine's
  // corner): placed with the test as without it.
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 2.0);
  const Eigen::Vector2d ap(8, 6);
  std::vector<RssiObservation> corner;
  for (int i = 0; i < 30; ++i) {
    const double s = i * 0.7;
    const Eigen::Vector2d p = i < 15 ? Eigen::Vector2d(s, 0) : Eigen::Vector2d(10, s - 10);
    corner.push_back({p, -31 - 30 * std::log10((ap - p).norm()) + noise(rng), 2.0});
  }
  LandmarkInitOptions d;
  d.min_likelihood_share = 0.9;
  const RssiInitResult near = InitializeLandmarkRssi(corner, 3, -40, 8, d);
  ASSERT_TRUE(near.ok) << near.reason;
  EXPECT_LT((near.xy_m - ap).norm(), 1.5);
  o.min_likelihood_share = 1.5;
  EXPECT_THROW(InitializeLandmarkRssi(corner, 3, -40, 8, o), std::invalid_argument);
}

// A map landmark 12 m from its AP, held with a tight covariance: its
// readings' innovations stay far beyond what the filter expects. The check
// takes it out and places it afresh from the readings; without the check
// it stays where it was (its readings are all gated).
TEST(RangeSlamEkf, ALandmarkWhoseInnovationsStayLargeIsPlacedAfresh) {
  // Between two landmarks the map has right: taking it out shifts the
  // state of the one after it.
  const Eigen::Vector2d ap(12, 10), wrong(24, 10), left(-3, 10), right(12, 24);
  auto run = [&](RangeSlamEkf* ekf) {
    SlamMap map;
    map.landmarks.push_back({"left", left});
    map.landmarks.push_back({"ap", wrong});
    map.landmarks.push_back({"right", right});
    map.covariance = Eigen::MatrixXd::Identity(6, 6) * 0.01;
    ekf->LoadMap(map);
    Eigen::Vector3d pose(0, 0, 0);
    ekf->SetPose(pose, Eigen::Matrix3d::Identity() * 1e-4);
    std::mt19937 rng(5);
    std::normal_distribution<double> n(0, 1);
    // Four laps of a 20 m square around the AP, a reading every metre.
    for (int lap = 0; lap < 4; ++lap) {
      for (int side = 0; side < 4; ++side) {
        for (int k = 0; k < 20; ++k) {
          ekf->Predict(1.0, k == 19 ? kPi / 2 : 0.0);
          pose(0) += std::cos(pose(2));
          pose(1) += std::sin(pose(2));
          if (k == 19) pose(2) += kPi / 2;
          for (const auto& [id, xy] : {std::pair<std::string, Eigen::Vector2d>{"left", left},
                                       {"ap", ap},
                                       {"right", right}}) {
            const double d = (xy - pose.head<2>()).norm();
            ekf->CorrectRssi(id, -40 - 30 * std::log10(d) + 2 * n(rng), 2.0, -40, 3.0);
          }
        }
      }
    }
  };
  RangeSlamOptions o;
  o.distance_sigma_fraction = 0.01;
  o.heading_sigma_per_m = 0.001;
  RangeSlamEkf held(o);
  run(&held);
  Eigen::Vector2d xy;
  ASSERT_TRUE(held.Landmark("ap", &xy));
  EXPECT_EQ(held.landmarks_reset(), 0u);
  EXPECT_LT((xy - wrong).norm(), 1.0) << xy.transpose();
  o.landmark_check_window = 5;
  RangeSlamEkf checked(o);
  run(&checked);
  EXPECT_GE(checked.landmarks_reset(), 1u);
  EXPECT_EQ(checked.landmarks_dropped(), 0u);
  ASSERT_TRUE(checked.Landmark("ap", &xy));
  EXPECT_LT((xy - ap).norm(), 2.0) << xy.transpose();
  // The others kept their places (and their rows) through the removal.
  for (const auto& [id, truth] :
       {std::pair<std::string, Eigen::Vector2d>{"left", left}, {"right", right}}) {
    ASSERT_TRUE(checked.Landmark(id, &xy)) << id;
    EXPECT_LT((xy - truth).norm(), 0.5) << id << " " << xy.transpose();
  }
  EXPECT_EQ(checked.num_landmarks(), 3u);
  EXPECT_EQ(checked.landmarks_placed(), checked.landmarks_reset());
  // With no reset allowed an AP is dropped at its first failed check and
  // not used again: the wrong one, and any the pose it pulled before its
  // window filled then contradicts.
  o.max_landmark_resets = 0;
  RangeSlamEkf dropped(o);
  run(&dropped);
  EXPECT_GE(dropped.landmarks_reset(), 1u);
  EXPECT_EQ(dropped.landmarks_dropped(), dropped.landmarks_reset());
  EXPECT_FALSE(dropped.Landmark("ap", &xy));
  EXPECT_EQ(dropped.num_landmarks(), 3u - dropped.landmarks_dropped());
  EXPECT_EQ(dropped.landmarks_placed(), 0u);
  // The check's options are checked.
  std::string error;
  o.landmark_check_level = 1.0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("landmark_check_level"), std::string::npos) << error;
  o = {};
  o.landmark_check_window = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("landmark_check_window"), std::string::npos) << error;
}

// A square walk (25 m sides, four laps) with a heading bias in the
// odometry and RSSI readings of three APs of their own power, read by a
// phone `offset_db` strong. (Not the circle of the tests above: on a circle
// the distances to an AP and to its inverse point keep a constant ratio, so
// with the power free the two fit the same, an exact ambiguity that only
// the power's prior can break.)
double RssiSquare(unsigned seed, double offset_db, RangeSlamEkf* ekf, RangeSlamEkf* dr,
                  double* pose_error, double* dr_error) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector2d beacons[3] = {{8, 30}, {32, 6}, {12, 12}};
  const double power[3] = {-36, -43, -39};
  Eigen::Vector3d truth(0, 0, 0);
  ekf->SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  dr->SetPose(truth, Eigen::Matrix3d::Identity() * 1e-6);
  for (int k = 0; k < 2000; ++k) {
    // 125 steps of 0.2 m per side, then a quarter turn.
    const double turn = (k + 1) % 125 == 0 ? kPi / 2 : 0.0;
    truth(0) += 0.2 * std::cos(truth(2));
    truth(1) += 0.2 * std::sin(truth(2));
    truth(2) += turn;
    const double d = 0.2 * (1 + 0.02 * n(rng)), dt = turn + 0.001 + 0.002 * n(rng);
    ekf->Predict(d, dt);
    dr->Predict(d, dt);
    if (k % 5 != 0) continue;
    for (int b = 0; b < 3; ++b) {
      const double dist = (beacons[b] - truth.head<2>()).norm();
      const double rssi = power[b] + offset_db - 30 * std::log10(dist) + 2 * n(rng);
      ekf->CorrectRssi("b" + std::to_string(b), rssi, 2.0, -40, 3.0);
    }
  }
  *pose_error = (ekf->pose().head<2>() - truth.head<2>()).norm();
  *dr_error = (dr->pose().head<2>() - truth.head<2>()).norm();
  double e = 0;
  for (int b = 0; b < 3; ++b) {
    Eigen::Vector2d xy;
    e += ekf->Landmark("b" + std::to_string(b), &xy) ? (xy - beacons[b]).norm() / 3 : 1e9;
  }
  return e;
}

// The iterated update is the Gauss-Newton solution of the prior and the
// reading: at its estimate the gradient of the MAP cost vanishes,
// P0^-1 (x - x0) = H(x)^T (z - h(x)) / R. The EKF's single linearisation is
// off it when the reading is strongly non-linear (a landmark close by).
TEST(RangeSlamEkf, IteratedRssiUpdateReachesTheMapEstimate) {
  SlamMap map;
  map.landmarks = {{"ap", {2, 0}}};
  map.covariance = Eigen::Matrix2d::Identity();
  const double a = -40, gamma = 3, sigma = 2;
  const double z = a - 10 * gamma * std::log10(0.8);  // heard as if 0.8 m away
  Eigen::Matrix<double, 5, 5> P0 = Eigen::Matrix<double, 5, 5>::Identity();
  P0(2, 2) = 0.01;
  Eigen::Matrix<double, 5, 1> x0;
  x0 << 0, 0, 0, 2, 0;
  // The MAP cost's gradient at x (heading and landmark included).
  auto gradient = [&](const Eigen::Matrix<double, 5, 1>& x) {
    const Eigen::Vector2d delta = x.segment<2>(3) - x.head<2>();
    const double d = delta.norm();
    const double h = a - 10 * gamma * std::log10(d);
    const double g = -10.0 * gamma / (std::log(10.0) * d * d);
    Eigen::Matrix<double, 1, 5> H;
    H << -g * delta.x(), -g * delta.y(), 0, g * delta.x(), g * delta.y();
    return Eigen::Matrix<double, 5, 1>(P0.inverse() * (x - x0) -
                                       H.transpose() * (z - h) / (sigma * sigma));
  };
  double norms[2];
  for (const int iterations : {1, 50}) {
    RangeSlamOptions o;
    o.gate = 0;
    o.rssi_iterations = iterations;
    RangeSlamEkf ekf(o);
    ekf.SetPose(Eigen::Vector3d::Zero(), P0.topLeftCorner<3, 3>());
    ekf.LoadMap(map);
    ASSERT_TRUE(ekf.CorrectRssi("ap", z, sigma, a, gamma));
    Eigen::Vector2d m;
    ASSERT_TRUE(ekf.Landmark("ap", &m));
    Eigen::Matrix<double, 5, 1> x;
    x << ekf.pose(), m;
    norms[iterations == 1 ? 0 : 1] = gradient(x).norm();
  }
  EXPECT_LT(norms[1], 1e-6);
  EXPECT_GT(norms[0], 1e-2);  // the EKF's one step is not there
}

// With each landmark's power in the state, a landmark an earlier session's
// filter placed corrects an RSSI reading only where its position relative to
// the pose is known to within loaded_max_sigma_fraction of their distance
// (NaN: init's); an offline map's landmarks, and this filter's own, are not
// tested, and nor is anything without the power in the state.
TEST(RangeSlamEkf, AnEarlierFiltersLandmarkIsReadOnlyWhereItIsKnownForItsDistance) {
  auto reading = [](const Eigen::Vector2d& at, bool by_filter, double fraction,
                    std::size_t* deferred, bool power = true) {
    SlamMap map;
    map.landmarks = {{"ap", at, -40.0, 1.0}};
    map.landmarks[0].placed_by_filter = by_filter;
    map.covariance = 9.0 * Eigen::Matrix2d::Identity();  // 3 m
    RangeSlamOptions o;
    o.gate = 0;
    o.estimate_landmark_power = power;
    o.init.max_sigma_fraction = 0.3;  // the sessions' (the library's is none)
    o.loaded_max_sigma_fraction = fraction;
    RangeSlamEkf ekf(o);
    ekf.SetPose(Eigen::Vector3d::Zero(), 0.01 * Eigen::Matrix3d::Identity());
    ekf.LoadMap(map);
    const bool defers = ekf.Defers("ap");
    EXPECT_FALSE(ekf.Defers("unknown"));
    // Heard as if 1 m away.
    const bool used = ekf.CorrectRssi("ap", -40.0, 4.0, -40.0, 3.0);
    EXPECT_EQ(defers, !used);  // no gate: a reading not skipped corrects
    *deferred = ekf.deferred();
    EXPECT_EQ(ekf.Map().landmarks.at(0).placed_by_filter, by_filter);
    if (!used) {
      EXPECT_EQ(ekf.pose(), Eigen::Vector3d::Zero());
    }
    return used;
  };
  std::size_t deferred = 0;
  // 3 m (and the pose's 0.1 m) against 0.3 x 4 m: skipped.
  EXPECT_FALSE(reading({4, 0}, true, 0.3, &deferred));
  EXPECT_EQ(deferred, 1u);
  // NaN is init's bound (0.3 here; below, none when lifted).
  EXPECT_FALSE(reading({4, 0}, true, std::numeric_limits<double>::quiet_NaN(), &deferred));
  // An offline map's landmark, no test, a looser one, no power: it corrects.
  EXPECT_TRUE(reading({4, 0}, false, 0.3, &deferred));
  EXPECT_EQ(deferred, 0u);
  EXPECT_TRUE(reading({4, 0}, true, std::numeric_limits<double>::infinity(), &deferred));
  EXPECT_TRUE(reading({4, 0}, true, 0.9, &deferred));
  EXPECT_TRUE(reading({4, 0}, true, 0.3, &deferred, false));
  // Far enough for its sigma: 3.0 m < 0.3 x 12 m.
  EXPECT_TRUE(reading({12, 0}, true, 0.3, &deferred));
  EXPECT_EQ(deferred, 0u);
  {
    RangeSlamOptions o;
    o.estimate_landmark_power = true;
    o.init.max_sigma_fraction = std::numeric_limits<double>::infinity();
    o.loaded_max_sigma_fraction = std::numeric_limits<double>::quiet_NaN();
    RangeSlamEkf ekf(o);
    SlamMap map;
    map.landmarks = {{"ap", {4, 0}, -40.0, 1.0}};
    map.landmarks[0].placed_by_filter = true;
    map.covariance = 9.0 * Eigen::Matrix2d::Identity();
    ekf.LoadMap(map);
    EXPECT_FALSE(ekf.Defers("ap"));  // init's bound lifted: this one too
  }
  // The flags follow their landmarks when one is taken out: an offline
  // map's landmark fails the innovation check and goes, and the earlier
  // filter's one behind it is still tested.
  {
    RangeSlamOptions o;
    o.gate = 0;
    o.estimate_landmark_power = true;
    o.loaded_max_sigma_fraction = 0.3;
    o.landmark_check_window = 1;
    RangeSlamEkf ekf(o);
    ekf.SetPose(Eigen::Vector3d::Zero(), 0.01 * Eigen::Matrix3d::Identity());
    SlamMap map;
    map.landmarks = {{"offline", {2, 0}, -40.0, 1.0}, {"earlier", {0, 4}, -40.0, 1.0}};
    map.landmarks[1].placed_by_filter = true;
    map.covariance = 0.01 * Eigen::MatrixXd::Identity(4, 4);
    map.covariance.block<2, 2>(2, 2) = 9.0 * Eigen::Matrix2d::Identity();
    ekf.LoadMap(map);
    EXPECT_FALSE(ekf.Defers("offline"));
    EXPECT_TRUE(ekf.Defers("earlier"));
    EXPECT_FALSE(ekf.CorrectRssi("offline", -100.0, 1.0, -40.0, 3.0));  // 51 dB off: taken out
    EXPECT_EQ(ekf.landmarks_reset(), 1u);
    ASSERT_EQ(ekf.num_landmarks(), 1u);
    EXPECT_TRUE(ekf.Defers("earlier"));
    EXPECT_FALSE(ekf.CorrectRssi("earlier", -40.0, 4.0, -40.0, 3.0));
    EXPECT_EQ(ekf.deferred(), 1u);
    EXPECT_TRUE(ekf.Map().landmarks.at(0).placed_by_filter);
  }
  RangeSlamOptions bad;
  bad.loaded_max_sigma_fraction = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("loaded_max_sigma_fraction"), std::string::npos) << error;
}

TEST(RangeSlamEkf, AMapLandmarkWithoutAPowerSigmaGetsTheOptionsOne) {
  SlamMap map;
  map.landmarks = {{"ap", {3, 4}, -42.0, std::numeric_limits<double>::quiet_NaN()},
                   {"known", {8, 1}, -38.0, 1.0}};
  map.covariance = Eigen::MatrixXd::Identity(4, 4);
  RangeSlamOptions o;
  o.estimate_landmark_power = true;
  EXPECT_EQ(o.map_power_sigma_db, 4.0);  // build-map's maps: measured better than 2 dB
  for (const double sigma : {4.0, 1.5}) {
    o.map_power_sigma_db = sigma;
    RangeSlamEkf ekf(o);
    ekf.LoadMap(map);
    const SlamMap back = ekf.Map();
    ASSERT_EQ(back.landmarks.size(), 2u);
    EXPECT_NEAR(back.landmarks[0].a_variance_db2, sigma * sigma, 1e-9) << sigma;
    EXPECT_NEAR(back.landmarks[1].a_variance_db2, 1.0, 1e-9);  // the map's own is kept
  }
}

TEST(RangeSlamEkf, LandmarkPowerAbsorbsAStrongPhoneAndTravelsWithTheMap) {
  RangeSlamOptions with;
  with.estimate_landmark_power = true;
  RangeSlamOptions without;  // one model power for every AP, as the thesis
  RangeSlamEkf a(with), b(without), dr1, dr2;
  double pose_a, pose_b, dead_a, dead_b;
  const double land_a = RssiSquare(4, 7.0, &a, &dr1, &pose_a, &dead_a);
  const double land_b = RssiSquare(4, 7.0, &b, &dr2, &pose_b, &dead_b);
  EXPECT_EQ(a.num_landmarks(), 3u);
  // Without the power every range is 0.58 of the truth; with it the
  // landmarks land within the drift of the walk that placed them.
  EXPECT_LT(land_a, 0.5 * land_b) << "with " << land_a << " without " << land_b;
  EXPECT_LT(land_a, 5.0);
  EXPECT_LT(pose_a, 0.5 * dead_a) << "pose " << pose_a << " dr " << dead_a;
  // The map carries each landmark's power (true power + the phone's 7 dB).
  const SlamMap map = a.Map();
  ASSERT_EQ(map.landmarks.size(), 3u);
  const double expect[3] = {-29, -36, -32};
  for (int i = 0; i < 3; ++i) {
    const MapLandmark& l = map.landmarks[i];
    const int k = l.id.back() - '0';
    EXPECT_NEAR(l.a_dbm, expect[k], 4.0) << l.id;
    EXPECT_GT(l.a_variance_db2, 0);
  }
  // Through the map file and into a second run with a weaker phone, whose
  // offset (-7 dB against the first) the offset state takes up.
  testing::TempDir dir("power");
  WriteLandmarkMap(dir.File("map.json"), FromSlamMap(map, "test", MeasurementKind::kRssi));
  const SlamMap back = ToSlamMap(ReadLandmarkMap(dir.File("map.json")));
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(back.landmarks[i].a_dbm, map.landmarks[i].a_dbm, 1e-9);
    EXPECT_NEAR(back.landmarks[i].a_variance_db2, map.landmarks[i].a_variance_db2,
                1e-6 * map.landmarks[i].a_variance_db2);
  }
  RangeSlamOptions second_options = with;
  second_options.estimate_rssi_offset = true;
  second_options.rssi_offset_sigma_db = 10;
  RangeSlamEkf second(second_options), dr3;
  second.LoadMap(back);
  double pose2, dead2;
  RssiSquare(6, 0.0, &second, &dr3, &pose2, &dead2);
  EXPECT_EQ(second.num_landmarks(), 3u);  // no landmark placed twice
  EXPECT_NEAR(second.rssi_offset_db(), -7.0, 2.5);
  EXPECT_LT(pose2, 0.5 * dead2) << "pose " << pose2 << " dr " << dead2;
  // A map without powers cannot start a filter that estimates them.
  SlamMap no_power = back;
  no_power.landmarks[0].a_dbm = std::numeric_limits<double>::quiet_NaN();
  RangeSlamEkf third(with);
  EXPECT_THROW(third.LoadMap(no_power), std::invalid_argument);
  testing::WriteText(dir.File("bad.json"),
                     "{\"format\":\"iloc.map/1\",\"landmarks\":[{\"id\":\"a\",\"x_m\":1,\"y_m\":2,"
                     "\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3,\"a_sigma_db\":-1}]}");
  try {
    ReadLandmarkMap(dir.File("bad.json"));
    FAIL();
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("landmarks[0].a_sigma_db"), std::string::npos) << e.what();
  }
}

TEST(RangeSlamEkf, CorrectWalkablePullsAPoseOutOfAShop) {
  FloorPlan plan;
  plan.width_m = 20;
  plan.height_m = 10;
  plan.outline = {{{{0, 0}, {20, 0}, {20, 10}, {0, 10}}}};
  plan.obstacles = {{{{8, 3}, {12, 3}, {12, 7}, {8, 7}}}};
  const WalkableGrid grid(plan, 0.1, 5.0);
  RangeSlamEkf ekf;
  // 1 m into the shop from its west wall, 2 m of position uncertainty.
  ekf.SetPose({9.0, 5.0, 0.0}, Eigen::Vector3d(4.0, 4.0, 0.01).asDiagonal());
  ASSERT_TRUE(ekf.CorrectWalkable(grid, 0.3));
  EXPECT_LT(ekf.pose().x(), 8.3);               // most of the way out, westwards
  EXPECT_NEAR(ekf.pose().y(), 5.0, 0.05);       // not along the wall
  EXPECT_LT(ekf.pose_covariance()(0, 0), 4.0);  // and surer of x
  // Where people walk nothing changes.
  RangeSlamEkf free;
  free.SetPose({4.0, 5.0, 0.0}, Eigen::Vector3d(4.0, 4.0, 0.01).asDiagonal());
  EXPECT_FALSE(free.CorrectWalkable(grid, 0.3));
  EXPECT_EQ(free.pose(), Eigen::Vector3d(4.0, 5.0, 0.0));
}

// Two mapped landmarks, six steps and twelve ranges from `o`'s filter: a
// state whose pose, odometry scale and landmarks are correlated.
RangeSlamEkf CorrelatedByRanges(const RangeSlamOptions& o) {
  RangeSlamEkf ekf(o);
  ekf.SetPose({0.0, 0.0, 0.3}, Eigen::Vector3d(0.04, 0.04, 0.01).asDiagonal());
  SlamMap map;
  map.landmarks = {{"a", {6.0, 2.0}}, {"b", {3.0, -5.0}}};
  map.covariance = Eigen::MatrixXd::Identity(4, 4) * 0.5;
  ekf.LoadMap(map);
  for (int k = 0; k < 6; ++k) {
    ekf.PredictTurnThenMove(0.8, 0.05);
    ekf.CorrectRange("a", 5.5 - 0.4 * k, 0.3);
    ekf.CorrectRange("b", 5.0 + 0.3 * k, 0.3);
  }
  return ekf;
}

// The odometry scale as a consider parameter: carried at 1 with its prior
// variance through steps, range corrections and a position fix, never
// corrected, while it widens the pose's covariance beyond that of a filter
// without it; estimated, the same corrections move it.
TEST(RangeSlamEkf, AConsideredOdometryScaleIsCarriedNeverCorrected) {
  auto run = [](bool in_state, bool consider) {
    RangeSlamOptions o;
    o.estimate_odometry_scale = in_state;
    o.odometry_scale_consider = consider;
    o.odometry_scale_sigma = 0.1;
    RangeSlamEkf ekf = CorrelatedByRanges(o);
    EXPECT_TRUE(ekf.SetPositionMarginal(ekf.pose().head<2>() + Eigen::Vector2d(0.3, 0.1),
                                        0.5 * ekf.pose_covariance().topLeftCorner<2, 2>()));
    for (int k = 0; k < 4; ++k) ekf.PredictTurnThenMove(0.8, 0.0);
    return ekf;
  };
  const RangeSlamEkf considered = run(true, true), estimated = run(true, false),
                     without = run(false, false);
  EXPECT_EQ(considered.odometry_scale(), 1.0);
  EXPECT_NEAR(considered.covariance()(3, 3), 0.01, 1e-15);
  EXPECT_GT(std::abs(estimated.odometry_scale() - 1.0), 1e-4);
  EXPECT_LT(estimated.covariance()(3, 3), 0.01);
  const double wide = considered.pose_covariance().topLeftCorner(2, 2).trace();
  EXPECT_GT(wide, without.pose_covariance().topLeftCorner(2, 2).trace());
}

// With a considered scale, the position's marginal replaced is the
// Schmidt-Kalman update of the equivalent position fix: the gain's scale
// row zeroed, Joseph's form (EkfCorrect with the consider index).
TEST(RangeSlamEkf, SetPositionMarginalOfAConsideredScaleIsTheSchmidtUpdate) {
  RangeSlamOptions o;
  o.estimate_odometry_scale = true;
  o.odometry_scale_consider = true;
  RangeSlamEkf ekf = CorrelatedByRanges(o);
  Eigen::VectorXd x = ekf.state();
  Eigen::MatrixXd P = ekf.covariance();
  ASSERT_GT(std::abs(P(3, 0)) + std::abs(P(3, 1)), 1e-4);  // the scale is correlated
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2, x.size());
  H(0, 0) = H(1, 1) = 1;
  Eigen::MatrixXd R(2, 2);
  R << 0.3, 0.1, 0.1, 0.5;
  Eigen::VectorXd y(2);
  y << 0.7, -0.4;
  // The full update's position marginal is the Schmidt update's too.
  const Eigen::MatrixXd S = H * P * H.transpose() + R;
  const Eigen::Vector2d mean = x.head<2>() + (P * H.transpose() * S.inverse() * y).head<2>();
  const Eigen::Matrix2d cov = (P - P * H.transpose() * S.inverse() * H * P).topLeftCorner<2, 2>();
  EkfCorrect(y, H, R, 0, &x, &P, 3);
  ASSERT_TRUE(ekf.SetPositionMarginal(mean, 0.5 * (cov + cov.transpose())));
  EXPECT_LT((ekf.state() - x).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((ekf.covariance() - P).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(ekf.odometry_scale(), 1.0);
  // A consider parameter needs the scale in the state.
  RangeSlamOptions bad;
  bad.odometry_scale_consider = true;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("odometry_scale_consider"), std::string::npos) << error;
}

// Replacing the position's marginal by a linear position fix's posterior
// gives the whole state that fix's Kalman update gives: the heading, the
// odometry scale and the landmarks move through their correlation with the
// position.
TEST(RangeSlamEkf, SetPositionMarginalIsTheKalmanUpdateOfAPositionFix) {
  RangeSlamOptions o;
  o.estimate_odometry_scale = true;
  RangeSlamEkf ekf = CorrelatedByRanges(o);
  const Eigen::VectorXd x = ekf.state();
  const Eigen::MatrixXd P = ekf.covariance();
  ASSERT_GT(std::abs(P(0, 5)) + std::abs(P(1, 6)) + std::abs(P(2, 0)), 1e-4);
  // A fix z of the position with noise R, as the EKF would take it.
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2, x.size());
  H(0, 0) = H(1, 1) = 1;
  Eigen::Matrix2d R;
  R << 0.3, 0.1, 0.1, 0.5;
  const Eigen::Vector2d z = x.head<2>() + Eigen::Vector2d(0.7, -0.4);
  const Eigen::MatrixXd K = P * H.transpose() * (H * P * H.transpose() + R).inverse();
  const Eigen::VectorXd x1 = x + K * (z - x.head<2>());
  const Eigen::MatrixXd P1 = P - K * H * P;
  ASSERT_TRUE(ekf.SetPositionMarginal(x1.head<2>(), P1.topLeftCorner<2, 2>()));
  EXPECT_LT((ekf.state() - x1).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((ekf.covariance() - P1).cwiseAbs().maxCoeff(), 1e-9);
  // A covariance that is no covariance changes nothing.
  const Eigen::VectorXd before = ekf.state();
  Eigen::Matrix2d bad;
  bad << 1.0, 2.0, 2.0, 1.0;  // not positive definite
  EXPECT_FALSE(ekf.SetPositionMarginal({1, 1}, bad));
  EXPECT_FALSE(ekf.SetPositionMarginal({std::nan(""), 1}, Eigen::Matrix2d::Identity()));
  EXPECT_EQ(ekf.state(), before);
  double a = 0;
  EXPECT_FALSE(ekf.LandmarkPower("a", &a));  // positions only: no power in the state
}

// Eight APs round (5, 0); a scan heard at (3, 2) without noise.
WifiEvidence EightApsAndAScanAt(const Eigen::Vector2d& at, MatcherScan* scan) {
  WifiEvidence wifi;
  for (int a = 0; a < 8; ++a) {
    const double angle = a * kPi / 4;
    wifi.aps.push_back({{5 + 12 * std::cos(angle), 12 * std::sin(angle)}, 0.0, -40, 3.0});
  }
  scan->readings.clear();
  for (std::uint32_t a = 0; a < wifi.aps.size(); ++a) {
    scan->readings.push_back(
        {a, -40 - 30 * std::log10(std::max(1.0, (wifi.aps[a].xy_m - at).norm()))});
  }
  return wifi;
}

// PositionPosteriorOnGrid's answer (mean, cov) against the posterior of the
// prior (prior_mean, prior_cov) and the scan summed on a 5 mm square of 3 m
// round it.
void ExpectBayesOnAFineSquare(const MatcherScan& scan, const WifiEvidence& wifi,
                              const ParticleMapMatcherOptions& o, const Eigen::Vector2d& prior_mean,
                              const Eigen::Matrix2d& prior_cov, const Eigen::Vector2d& mean,
                              const Eigen::Matrix2d& cov) {
  const double step = 0.005;
  const Eigen::Matrix2d prior_inv = prior_cov.inverse();
  std::vector<std::pair<Eigen::Vector2d, double>> pts;
  double best = -1e300;
  for (double x = mean.x() - 1.5; x <= mean.x() + 1.5; x += step) {
    for (double y = mean.y() - 1.5; y <= mean.y() + 1.5; y += step) {
      const Eigen::Vector2d p(x, y);
      const double l = -0.5 * (p - prior_mean).dot(prior_inv * (p - prior_mean)) +
                       o.wifi_weight / static_cast<double>(scan.readings.size()) *
                           ScanLogLikelihood(scan, wifi, p, o);
      pts.push_back({p, l});
      best = std::max(best, l);
    }
  }
  double total = 0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (auto& [p, l] : pts) {
    l = std::exp(l - best);
    total += l;
    m += l * p;
  }
  m /= total;
  Eigen::Matrix2d c = Eigen::Matrix2d::Zero();
  for (const auto& [p, l] : pts) c += l / total * (p - m) * (p - m).transpose();
  EXPECT_LT((mean - m).norm(), 0.1 * std::sqrt(c.trace())) << m.transpose();
  EXPECT_LT((cov - c).norm(), 0.15 * c.norm()) << "\n" << cov << "\n" << c;
}

TEST(PositionPosteriorOnGrid, AScanMovesAnUncertainPositionToWhereItWasHeard) {
  const Eigen::Vector2d heard(3, 2);
  MatcherScan scan;
  const WifiEvidence wifi = EightApsAndAScanAt(heard, &scan);
  ParticleMapMatcherOptions o;
  o.wifi_weight = 8;  // the eight readings at full weight, 1 dB each: a sharp likelihood
  o.rssi_sigma_db = 1;
  Eigen::Vector2d mean(7, -1);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Identity() * 9.0;
  ASSERT_TRUE(PositionPosteriorOnGrid(&scan, {nullptr, &wifi}, o, &mean, &cov));
  EXPECT_LT((mean - heard).norm(), 0.3) << mean.transpose();
  EXPECT_LT(cov.trace(), 0.5);
  // Against Bayes's rule summed on a fine square (5 mm) round it: the same
  // mean and covariance, though the posterior is far narrower than the
  // prior's grid (its second pass).
  ExpectBayesOnAFineSquare(scan, wifi, o, Eigen::Vector2d(7, -1), Eigen::Matrix2d::Identity() * 9.0,
                           mean, cov);
  // The same from a small, turned prior near the place: it stays near.
  const Eigen::Rotation2Dd turn(0.7);
  Eigen::Vector2d near = heard + Eigen::Vector2d(0.2, -0.1);
  Eigen::Matrix2d small = turn.toRotationMatrix() * Eigen::Vector2d(0.01, 0.04).asDiagonal() *
                          turn.toRotationMatrix().transpose();
  const Eigen::Vector2d near0 = near;
  const Eigen::Matrix2d small0 = small;
  ASSERT_TRUE(PositionPosteriorOnGrid(&scan, {nullptr, &wifi}, o, &near, &small));
  EXPECT_LT((near - heard).norm(), (near0 - heard).norm());
  EXPECT_LT(small.trace(), small0.trace());
  ExpectBayesOnAFineSquare(scan, wifi, o, near0, small0, near, small);
  // At the default weight (a scan as one reading) it moves less, the same way.
  Eigen::Vector2d soft(7, -1);
  Eigen::Matrix2d soft_cov = Eigen::Matrix2d::Identity() * 9.0;
  ASSERT_TRUE(PositionPosteriorOnGrid(&scan, {nullptr, &wifi}, {}, &soft, &soft_cov));
  EXPECT_LT((soft - heard).norm(), (Eigen::Vector2d(7, -1) - heard).norm());
  EXPECT_GT((soft - heard).norm(), (mean - heard).norm());
  // Too few readings, no weight, or no evidence: nothing changes.
  MatcherScan two = scan;
  two.readings.resize(2);
  Eigen::Vector2d m(7, -1);
  Eigen::Matrix2d c = Eigen::Matrix2d::Identity();
  EXPECT_FALSE(PositionPosteriorOnGrid(&two, {nullptr, &wifi}, o, &m, &c));
  ParticleMapMatcherOptions none;
  none.wifi_weight = 0;
  EXPECT_FALSE(PositionPosteriorOnGrid(&scan, {nullptr, &wifi}, none, &m, &c));
  EXPECT_FALSE(PositionPosteriorOnGrid(nullptr, {nullptr, &wifi}, o, &m, &c));
  c << 1.0, 2.0, 2.0, 1.0;
  EXPECT_FALSE(PositionPosteriorOnGrid(&scan, {nullptr, &wifi}, o, &m, &c));
  EXPECT_EQ(m, Eigen::Vector2d(7, -1));
  // A reading of a landmark the evidence does not hold is refused.
  MatcherScan unknown = scan;
  unknown.readings[0].first = 99;
  c = Eigen::Matrix2d::Identity();
  EXPECT_THROW(PositionPosteriorOnGrid(&unknown, {nullptr, &wifi}, o, &m, &c),
               std::invalid_argument);
}

TEST(PositionPosteriorOnGrid, APlanTruncatesTheGaussianAtAWall) {
  FloorPlan plan;
  plan.width_m = 20;
  plan.height_m = 10;
  plan.outline = {{{{0, 0}, {20, 0}, {20, 10}, {0, 10}}}};
  plan.obstacles = {{{{8, 3}, {12, 3}, {12, 7}, {8, 7}}}};  // a shop
  const WalkableGrid grid(plan, 0.1, 5.0);
  ParticleMapMatcherOptions o;
  o.walkable_sigma_m = 0.1;
  // On the middle of the shop's 4 m south wall, 0.5 m of spread along it
  // and 1 m across: what is left is south of it, a half-normal (mean 0.8
  // sigma out, variance 0.36 sigma^2).
  Eigen::Vector2d mean(10, 3);
  Eigen::Matrix2d cov = Eigen::Vector2d(0.25, 1.0).asDiagonal();
  ASSERT_TRUE(PositionPosteriorOnGrid(nullptr, {&grid, nullptr}, o, &mean, &cov));
  EXPECT_NEAR(mean.y(), 3.0 - 0.8, 0.15);
  EXPECT_NEAR(mean.x(), 10.0, 0.02);   // not along the wall
  EXPECT_NEAR(cov(1, 1), 0.36, 0.08);  // surer across it
  EXPECT_NEAR(cov(0, 0), 0.25, 0.03);  // as sure as before along it
  // Evidence that weighs every point alike (the wall's weight at a huge
  // sigma) returns the prior, however small and however turned: the grid's
  // own bias is taken off.
  o.walkable_sigma_m = 1e6;
  for (double sd : {0.05, 0.3, 4.0}) {
    const Eigen::Rotation2Dd turn(0.5);
    const Eigen::Matrix2d tilted = turn.toRotationMatrix() *
                                   Eigen::Vector2d(sd * sd, 4 * sd * sd).asDiagonal() *
                                   turn.toRotationMatrix().transpose();
    Eigen::Vector2d m(10, 3);
    Eigen::Matrix2d c = tilted;
    ASSERT_TRUE(PositionPosteriorOnGrid(nullptr, {&grid, nullptr}, o, &m, &c)) << sd;
    EXPECT_LT((m - Eigen::Vector2d(10, 3)).norm(), 1e-6 * sd) << sd;
    EXPECT_LT((c - tilted).norm(), 1e-6 * tilted.norm()) << sd;
  }
  o.walkable_sigma_m = 0.1;
  // Where the whole prior is walkable the plan says nothing.
  Eigen::Vector2d open(4, 5);
  Eigen::Matrix2d small = Eigen::Matrix2d::Identity() * 0.25;
  EXPECT_FALSE(PositionPosteriorOnGrid(nullptr, {&grid, nullptr}, o, &open, &small));
  EXPECT_EQ(open, Eigen::Vector2d(4, 5));
}

// An L of 2 m wide corridors (east along y 0..2, then north along x 38..40)
// around a block nobody walks into; the walk's dead reckoning turns 10 degrees
// off and strides 8 % long.
struct LCorridorWalk {
  WalkableGrid grid;
  std::vector<MatcherStep> steps;
  std::vector<Eigen::Vector2d> truth = {{1, 1}}, dr = {{1, 1}};
};

LCorridorWalk MakeLCorridorWalk() {
  FloorPlan plan;
  plan.width_m = 40;
  plan.height_m = 40;
  plan.outline = {{{{0, 0}, {40, 0}, {40, 40}, {0, 40}}}};
  plan.obstacles = {{{{0, 2}, {38, 2}, {38, 40}, {0, 40}}}};
  LCorridorWalk w{WalkableGrid(plan, 0.25, 5.0), {}, {{1, 1}}, {{1, 1}}};
  const double bias = 10 * kPi / 180, scale = 1.08, len = 0.7;
  for (int k = 0; k < 110; ++k) {
    const bool north = w.truth.back().x() >= 39.0;
    const double yaw = north ? kPi / 2 : 0.0;
    w.truth.push_back(w.truth.back() + len * Eigen::Vector2d(std::cos(yaw), std::sin(yaw)));
    w.steps.push_back({static_cast<TimeNs>(k + 1) * 500000000, len * scale, yaw + bias});
    w.dr.push_back(w.dr.back() +
                   len * scale * Eigen::Vector2d(std::cos(yaw + bias), std::sin(yaw + bias)));
  }
  return w;
}

double MeanError(const MapMatchedPath& p, const std::vector<Eigen::Vector2d>& truth) {
  double e = 0;
  for (std::size_t k = 0; k < truth.size(); ++k) e += (p.xy_m[k] - truth[k]).norm() / truth.size();
  return e;
}

TEST(ParticleMapMatcher, KeepsADriftingWalkInItsCorridors) {
  const LCorridorWalk w = MakeLCorridorWalk();
  const WalkableGrid& grid = w.grid;
  const std::vector<MatcherStep>& steps = w.steps;
  const std::vector<Eigen::Vector2d>& truth = w.truth;
  const std::vector<Eigen::Vector2d>& dr = w.dr;
  const double bias = 10 * kPi / 180;
  const MapMatchedPath path = MatchToFloorPlan(steps, 0, truth.front(), grid);
  ASSERT_EQ(path.xy_m.size(), truth.size());
  double e_pf = 0, e_dr = 0, off_pf = 0, off_dr = 0;
  for (std::size_t k = 0; k < truth.size(); ++k) {
    e_pf += (path.xy_m[k] - truth[k]).norm() / truth.size();
    e_dr += (dr[k] - truth[k]).norm() / truth.size();
    off_pf += grid.DistanceAt(path.xy_m[k]) / truth.size();
    off_dr += grid.DistanceAt(dr[k]) / truth.size();
  }
  EXPECT_LT(e_pf, 0.4 * e_dr) << "matched " << e_pf << " m, dead reckoning " << e_dr << " m";
  EXPECT_LT(off_pf, 0.2 * off_dr) << off_pf << " vs " << off_dr;
  // It learns that the walk turned left of the truth.
  EXPECT_LT(path.heading_bias_radians, -0.5 * bias);
  // The same seed, the same path.
  const MapMatchedPath again = MatchToFloorPlan(steps, 0, truth.front(), grid);
  EXPECT_EQ(again.xy_m.back(), path.xy_m.back());
  ParticleMapMatcherOptions bad;
  bad.particles = 1;
  EXPECT_THROW(MatchToFloorPlan(steps, 0, truth.front(), grid, bad), std::invalid_argument);
  bad = ParticleMapMatcherOptions();
  bad.resample_jitter_m = -1;
  EXPECT_THROW(MatchToFloorPlan(steps, 0, truth.front(), grid, bad), std::invalid_argument);
}

TEST(ParticleMapMatcher, JitterAfterResamplingFollowsAWanderingHeading) {
  // The same L with the heading wandering too (a random walk of 4.6 degrees
  // per step): without the jitter the tight plan likelihood leaves a few
  // identical survivors that cannot follow it.
  LCorridorWalk w = MakeLCorridorWalk();
  std::mt19937 rng(5);
  std::normal_distribution<double> turn(0.0, 0.08);
  double wander = 0;
  for (MatcherStep& st : w.steps) st.yaw_radians += (wander += turn(rng));
  ParticleMapMatcherOptions none;
  none.resample_jitter_m = 0;
  const double with = MeanError(MatchToFloorPlan(w.steps, 0, w.truth.front(), w.grid), w.truth);
  const double without =
      MeanError(MatchToFloorPlan(w.steps, 0, w.truth.front(), w.grid, none), w.truth);
  EXPECT_LT(with, 0.9 * without) << with << " m with the jitter, " << without << " m without";
  // And it follows: the mean error stays within the corridor's width (2 m)
  // over the 75 m walk.
  EXPECT_LT(with, 1.5);
}

// Six APs around an open 40 m x 30 m hall (no plan), a walk around it whose
// dead reckoning turns 12 degrees off and strides 10 % short, a phone 5 dB
// strong, RSSI = model + N(0, 3 dB) every 4 steps.
struct WifiWalk {
  WifiEvidence wifi;
  std::vector<MatcherStep> steps;
  std::vector<Eigen::Vector2d> truth, dr;
};

WifiWalk MakeWifiWalk() {
  WifiWalk w;
  w.wifi.aps = {{{0, 0}, 0.5, -38, 2.8},  {{40, 0}, 0.5, -42, 3.0},  {{40, 30}, 0.5, -40, 2.9},
                {{0, 30}, 0.5, -36, 3.2}, {{20, 15}, 0.5, -41, 3.0}, {{20, -5}, 0.5, -39, 2.7}};
  std::mt19937 rng(33);
  std::normal_distribution<double> noise(0.0, 3.0);
  const double bias = 12 * kPi / 180, scale = 0.9, len = 0.7;
  const Eigen::Vector2d corners[] = {{5, 5}, {35, 5}, {35, 25}, {5, 25}, {5, 6}};
  w.truth = {corners[0]};
  w.dr = {corners[0]};
  for (int leg = 0; leg < 4; ++leg) {
    const Eigen::Vector2d dir = (corners[leg + 1] - corners[leg]).normalized();
    const double yaw = std::atan2(dir.y(), dir.x());
    const int n = static_cast<int>((corners[leg + 1] - corners[leg]).norm() / len);
    for (int i = 0; i < n; ++i) {
      w.truth.push_back(w.truth.back() + len * dir);
      const TimeNs t = static_cast<TimeNs>(w.steps.size() + 1) * 500000000;
      w.steps.push_back({t, len * scale, yaw + bias});
      w.dr.push_back(w.dr.back() +
                     len * scale * Eigen::Vector2d(std::cos(yaw + bias), std::sin(yaw + bias)));
      if (w.steps.size() % 4 == 0) {
        MatcherScan scan{t, {}};
        for (std::uint32_t a = 0; a < w.wifi.aps.size(); ++a) {
          const MatcherAp& ap = w.wifi.aps[a];
          const double d = std::max(1.0, (w.truth.back() - ap.xy_m).norm());
          scan.readings.push_back({a, ap.a_dbm - 10 * ap.gamma * std::log10(d) + 5.0 + noise(rng)});
        }
        w.wifi.scans.push_back(scan);
      }
    }
  }
  return w;
}

TEST(ParticleMapMatcher, WifiAgainstAMapPullsABiasedWalkBack) {
  const WifiWalk w = MakeWifiWalk();
  const MapMatchedPath path = MatchParticles(w.steps, 0, w.truth.front(), {nullptr, &w.wifi});
  ASSERT_EQ(path.xy_m.size(), w.truth.size());
  EXPECT_EQ(path.scans_used, w.wifi.scans.size());
  double e_pf = 0, e_dr = 0;
  for (std::size_t k = 0; k < w.truth.size(); ++k) {
    e_pf += (path.xy_m[k] - w.truth[k]).norm() / w.truth.size();
    e_dr += (w.dr[k] - w.truth[k]).norm() / w.truth.size();
  }
  EXPECT_LT(e_pf, 0.4 * e_dr) << "with WiFi " << e_pf << " m, dead reckoning " << e_dr << " m";
  // With the WiFi weighed out, the same particles stay with the dead reckoning.
  ParticleMapMatcherOptions off;
  off.wifi_weight = 0;
  const MapMatchedPath blind = MatchParticles(w.steps, 0, w.truth.front(), {nullptr, &w.wifi}, off);
  EXPECT_EQ(blind.scans_used, 0u);
  double e_blind = 0;
  for (std::size_t k = 0; k < w.truth.size(); ++k)
    e_blind += (blind.xy_m[k] - w.truth[k]).norm() / w.truth.size();
  EXPECT_GT(e_blind, 2.0 * e_pf);
}

TEST(ParticleMapMatcher, ScanLikelihoodPeaksAtTheReadingsPlaceWhateverThePhonesOffset) {
  WifiWalk w = MakeWifiWalk();
  const MatcherScan& scan = w.wifi.scans[10];
  const Eigen::Vector2d at = w.truth[4 * 11];  // where scan 10 was taken (after step 44)
  ParticleMapMatcherOptions o;
  const double here = ScanLogLikelihood(scan, w.wifi, at, o);
  for (const Eigen::Vector2d& away :
       {Eigen::Vector2d(at.x() + 8, at.y()), Eigen::Vector2d(at.x(), at.y() - 8),
        Eigen::Vector2d(20, 15)}) {
    EXPECT_GT(here, ScanLogLikelihood(scan, w.wifi, away, o)) << away.transpose();
  }
  // A common offset moves the likelihood only through its prior: with a
  // loose prior, the same fit.
  o.rssi_offset_sigma_db = 1e6;
  MatcherScan shifted = scan;
  for (auto& r : shifted.readings) r.second -= 9.0;
  EXPECT_NEAR(ScanLogLikelihood(shifted, w.wifi, at, o), ScanLogLikelihood(scan, w.wifi, at, o),
              1e-6);
  // Fewer readings than min_scan_readings: no evidence.
  MatcherScan two = scan;
  two.readings.resize(2);
  EXPECT_EQ(ScanLogLikelihood(two, w.wifi, at, o), 0.0);
  // Bad evidence is refused, not read.
  WifiEvidence late = w.wifi;
  std::swap(late.scans[0], late.scans[1]);
  EXPECT_THROW(MatchParticles(w.steps, 0, w.truth.front(), {nullptr, &late}),
               std::invalid_argument);
  WifiEvidence unknown = w.wifi;
  unknown.scans[3].readings[0].first = 99;
  EXPECT_THROW(MatchParticles(w.steps, 0, w.truth.front(), {nullptr, &unknown}),
               std::invalid_argument);
  unknown = w.wifi;
  unknown.scans[3].readings[0].second = std::nan("");
  EXPECT_THROW(MatchParticles(w.steps, 0, w.truth.front(), {nullptr, &unknown}),
               std::invalid_argument);
  EXPECT_THROW(MatchParticles(w.steps, 0, w.truth.front(), {nullptr, nullptr}),
               std::invalid_argument);
}

TEST(ParticleMapMatcher, AScanIsReadWhereTheLastStepBeforeItEnded) {
  // One 10 m step east at t = 1 s; a scan heard at the start, (0, 0).
  WifiEvidence wifi;
  for (int a = 0; a < 8; ++a) {
    const double angle = a * kPi / 4;
    wifi.aps.push_back({{5 + 12 * std::cos(angle), 12 * std::sin(angle)}, 0.0, -40, 3.0});
  }
  MatcherScan at_start{500000000, {}};
  for (std::uint32_t a = 0; a < wifi.aps.size(); ++a) {
    at_start.readings.push_back({a, -40 - 30 * std::log10(std::max(1.0, wifi.aps[a].xy_m.norm()))});
  }
  const std::vector<MatcherStep> steps = {{1000000000, 10.0, 0.0}};
  // The scan weighed as its 8 readings independently (a scan weighs as one
  // reading by default): strong enough to show where it is read.
  ParticleMapMatcherOptions strong;
  strong.wifi_weight = static_cast<double>(at_start.readings.size());
  auto end_x = [&](TimeNs scan_t) {
    WifiEvidence e = wifi;
    e.scans = {at_start};
    e.scans[0].t_ns = scan_t;
    return MatchParticles(steps, 0, {0, 0}, {nullptr, &e}, strong).xy_m.back().x();
  };
  ParticleMapMatcherOptions off;
  off.wifi_weight = 0;
  WifiEvidence none = wifi;
  none.scans = {at_start};
  const double blind = MatchParticles(steps, 0, {0, 0}, {nullptr, &none}, off).xy_m.back().x();
  // Heard before the step: read at the start, where it fits every particle
  // alike (within the start spread): the step's end stays where it was.
  EXPECT_NEAR(end_x(500000000), blind, 0.3);
  // Heard after the last step: read at its end, it pulls the particles
  // that stepped short.
  EXPECT_LT(end_x(1500000000), blind - 0.5);
}

}  // namespace
}  // namespace iloc
