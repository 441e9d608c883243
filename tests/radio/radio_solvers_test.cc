#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "iloc/factors/rssi_factor.h"
#include "iloc/solvers/path_loss_fit_ls.h"
#include "iloc/solvers/robust_lateration.h"
#include "iloc/radio/path_loss.h"
#include "jacobian_check.h"
#include "test_util.h"

namespace iloc {
namespace {

TEST(RssiFactor, ResidualAtAHandComputedPointAndWhitening) {
  const double device[2] = {3, 4}, ap[2] = {0, 0}, pl[2] = {-40, 2};
  double r = 0;
  // d = 5: predicted -40 - 20 log10(5) = -53.979; measured -60, sigma 2.
  ASSERT_TRUE(RssiFactor(-60, 2.0)(device, ap, pl, &r));
  EXPECT_NEAR(r, (-60 + 40 + 20 * std::log10(5.0)) / 2.0, 1e-12);
  ASSERT_TRUE(RssiFactor(-60, 4.0)(device, ap, pl, &r));
  EXPECT_NEAR(r, (-60 + 40 + 20 * std::log10(5.0)) / 4.0, 1e-12);
  // A device offset of +3 dB is taken off the measurement.
  ASSERT_TRUE(RssiFactor(-57, 2.0, 3.0)(device, ap, pl, &r));
  EXPECT_NEAR(r, (-60 + 40 + 20 * std::log10(5.0)) / 2.0, 1e-12);
  // Zero at the truth.
  ASSERT_TRUE(RssiFactor(-40 - 20 * std::log10(5.0), 3.0)(device, ap, pl, &r));
  EXPECT_NEAR(r, 0, 1e-12);
}

TEST(RssiFactor, JacobiansMatchNumericDiffIncludingNearTheFloor) {
  std::mt19937 rng(2021);
  std::uniform_real_distribution<double> u(-20, 20);
  std::unique_ptr<ceres::CostFunction> cost(RssiFactor::Create(-65, 3.0));
  for (int i = 0; i < 6; ++i) {
    std::vector<double> dev = {u(rng), u(rng)}, ap = {u(rng), u(rng)}, pl = {-40 + u(rng) / 4, 3.0};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {dev.data(), ap.data(), pl.data()});
  }
  // Just above the distance floor (0.1 m), where the curvature (1/d^2)
  // makes the checker's finite differences themselves less exact.
  std::vector<double> dev = {1.0, 1.0}, ap = {1.2, 1.0}, pl = {-40, 2.5};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {dev.data(), ap.data(), pl.data()}, 1e-2);
  // At the same point: finite, no NaN from sqrt(0).
  const double same[2] = {1, 1}, p2[2] = {-40, 2.5};
  double r;
  double* jac[3];
  double j0[2], j1[2], j2[2];
  jac[0] = j0;
  jac[1] = j1;
  jac[2] = j2;
  const double* params[3] = {same, same, p2};
  ASSERT_TRUE(cost->Evaluate(params, &r, jac));
  EXPECT_TRUE(std::isfinite(r) && std::isfinite(j0[0]) && std::isfinite(j1[1]) &&
              std::isfinite(j2[1]));
}

TEST(FitPathLossLeastSquares, RecoversGlobalAndPerApParameters) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> dist(1.0, 40.0);
  std::normal_distribution<double> noise(0.0, 4.0);
  const PathLossParams truth[2] = {{-38.0, 2.6}, {-47.0, 3.8}};
  std::vector<RangeSample> samples;
  for (int i = 0; i < 4000; ++i) {
    const int ap = i % 2;
    const double d = dist(rng);
    samples.push_back({ap, d, PredictRssiDbm(d, truth[ap].a_dbm, truth[ap].gamma) + noise(rng)});
  }
  LsFitOptions o;
  o.per_ap = true;
  const PathLossFit fit = FitPathLossLeastSquares(samples, 2, o);
  ASSERT_EQ(fit.per_ap.size(), 2u);
  for (int ap = 0; ap < 2; ++ap) {
    // 2000 readings at 4 dB: A within ~0.6 dB, gamma within ~0.05 (3 sigma).
    EXPECT_NEAR(fit.per_ap[ap].a_dbm, truth[ap].a_dbm, 0.8) << ap;
    EXPECT_NEAR(fit.per_ap[ap].gamma, truth[ap].gamma, 0.08) << ap;
  }
  EXPECT_NEAR(fit.sigma_db, 4.0, 0.2);
  EXPECT_THROW(FitPathLossLeastSquares({}, 1), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17: LsFitOptions had
// no IsValid).
TEST(FitPathLossLeastSquares, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(LsFitOptions().IsValid(&error)) << error;
  const char* name = "LsFitOptions";
  LsFitOptions o;
  o.huber_db = -1;
  EXPECT_TRUE(Refuses(o, name, "huber_db"));
  o = {};
  o.min_samples_per_ap = 0;
  EXPECT_TRUE(Refuses(o, name, "min_samples_per_ap"));
  o = {};
  o.gamma_min = 0;
  EXPECT_TRUE(Refuses(o, name, "gamma_min"));
  o = {};
  o.gamma_max = 1.0;  // below gamma_min
  EXPECT_TRUE(Refuses(o, name, "gamma_max"));
  // FitPathLossLeastSquares refuses them.
  const std::vector<RangeSample> samples = {{0, 1.0, -40.0}, {0, 10.0, -70.0}};
  EXPECT_NO_THROW(FitPathLossLeastSquares(samples, 1));
  o = {};
  o.huber_db = std::nan("");
  EXPECT_THROW(FitPathLossLeastSquares(samples, 1, o), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17:
// RobustLaterationOptions had no IsValid; a linear_n below 3 was raised to 3
// silently).
TEST(RobustLateration, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(RobustLaterationOptions().IsValid(&error)) << error;
  const char* name = "RobustLaterationOptions";
  RobustLaterationOptions o;
  o.n = 2;
  EXPECT_TRUE(Refuses(o, name, "n must be 0"));
  o.n = 3;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o = {};
  o.linear_n = 2;
  EXPECT_TRUE(Refuses(o, name, "linear_n"));
  o = {};
  o.loss_scale = 0;
  EXPECT_TRUE(Refuses(o, name, "loss_scale"));
  o.loss = RobustLoss::kNone;  // no loss: no scale
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o = {};
  o.sigma_db = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Refuses(o, name, "sigma_db"));
  o = {};
  o.max_distance_m = 0;
  EXPECT_TRUE(Refuses(o, name, "max_distance_m"));
  // The locator refuses them.
  const std::vector<std::optional<Eigen::Vector2d>> aps = {
      Eigen::Vector2d(0, 0), Eigen::Vector2d(20, 0), Eigen::Vector2d(0, 20)};
  const PathLossParams pl{-40, 2.5};
  EXPECT_NO_THROW(RobustLaterationLocator(aps, {pl}, RobustLaterationOptions()));
  o = {};
  o.sigma_db = -4;
  EXPECT_THROW(RobustLaterationLocator(aps, {pl}, o), std::invalid_argument);
}

TEST(RobustLateration, AnOutlierApHurtsLinearMoreThanRobust) {
  const std::vector<std::optional<Eigen::Vector2d>> aps = {
      Eigen::Vector2d(0, 0),  Eigen::Vector2d(20, 0),  Eigen::Vector2d(20, 20),
      Eigen::Vector2d(0, 20), Eigen::Vector2d(10, -5), Eigen::Vector2d(-5, 10)};
  const PathLossParams pl{-40, 2.5};
  const Eigen::Vector2d truth(7, 9);
  std::vector<double> rssi;
  for (const auto& ap : aps)
    rssi.push_back(PredictRssiDbm((truth - *ap).norm(), pl.a_dbm, pl.gamma));
  rssi[0] += 15;  // a reflection makes AP 0 look much closer
  const LinearLaterationLocator linear(aps, {pl}, 6);
  RobustLaterationOptions o;
  o.linear_n = 6;
  o.sigma_db = 2.0;
  const RobustLaterationLocator robust(aps, {pl}, o);
  const LocationEstimate a = linear.Locate(rssi), b = robust.Locate(rssi);
  const double linear_error = std::hypot(a.x_m - truth.x(), a.y_m - truth.y());
  const double robust_error = std::hypot(b.x_m - truth.x(), b.y_m - truth.y());
  EXPECT_GT(linear_error, 1.0);
  EXPECT_LT(robust_error, 0.2 * linear_error);
}

}  // namespace
}  // namespace iloc
