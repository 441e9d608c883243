#include "iloc/factors/rssi_factor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "factors/evaluate_cost.h"
#include "jacobian_check.h"

namespace iloc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// d = |(7, 9) - (1, 1)| = |(6, 8)| = 10 m; A = -40 dBm, gamma = 2 predicts
// -40 - 20 log10(10) = -60 dBm.
constexpr double kDevice[2] = {7.0, 9.0}, kAp[2] = {1.0, 1.0}, kPathLoss[2] = {-40.0, 2.0};

// The checker (Ceres' GradientChecker, Ridders' method) starts from steps of
// 0.32 max(1, |x|) m in each coordinate and shrinks them. Across the AP (or
// the distance floor) log10(d) is not smooth, so the geometry is centred near
// the origin to keep those steps well below d.

// An ordinary reading: device and AP 2-20 m apart, their midpoint within
// 0.5 m of the origin.
struct Geometry {
  double device[2], ap[2], path_loss[2];
};

Geometry RandomGeometry(std::mt19937& rng) {
  std::uniform_real_distribution<double> mid(-0.5, 0.5), d(2.0, 20.0), angle(-3.14159, 3.14159),
      a(-50.0, -30.0), gamma(1.8, 4.5);
  Geometry g;
  const double cx = mid(rng), cy = mid(rng), half = d(rng) / 2.0, theta = angle(rng);
  g.device[0] = cx + half * std::cos(theta);
  g.device[1] = cy + half * std::sin(theta);
  g.ap[0] = cx - half * std::cos(theta);
  g.ap[1] = cy - half * std::sin(theta);
  g.path_loss[0] = a(rng);
  g.path_loss[1] = gamma(rng);
  return g;
}

// d(residual)/d(device_xy) = 10 gamma / ln(10) (device - ap) / d^2 / sigma above
// the floor (the AP block is its negative).
double ExactDeviceJacobian(const double* device, const double* ap, double gamma, double sigma,
                           int coordinate) {
  const double dx = device[0] - ap[0], dy = device[1] - ap[1];
  return 10.0 * gamma / std::log(10.0) * (device[coordinate] - ap[coordinate]) /
         (dx * dx + dy * dy) / sigma;
}

TEST(RssiFactor, RefusesASigmaOrReadingThatIsNotAMeasurement) {
  for (const double sigma : {0.0, -4.0, std::nan(""), kInf}) {
    EXPECT_THROW(RssiFactor(-60.0, sigma), std::invalid_argument) << sigma;
    EXPECT_THROW(RssiFactorWithOffset(-60.0, sigma), std::invalid_argument) << sigma;
  }
  EXPECT_THROW(RssiFactor(std::nan(""), 4.0), std::invalid_argument);
  EXPECT_THROW(RssiFactor(-60.0, 4.0, kInf), std::invalid_argument);
  EXPECT_THROW(RssiFactorWithOffset(-kInf, 4.0), std::invalid_argument);
  EXPECT_NO_THROW(RssiFactor(-60.0, 4.0, 3.0));
}

TEST(RssiFactor, ResidualAtTenMetres) {
  double r = 1.0;
  ASSERT_TRUE(RssiFactor(-60.0, 3.0)(kDevice, kAp, kPathLoss, &r));
  EXPECT_NEAR(r, 0.0, 1e-12);
  ASSERT_TRUE(RssiFactor(-66.0, 3.0)(kDevice, kAp, kPathLoss, &r));
  EXPECT_NEAR(r, (-66.0 + 60.0) / 3.0, 1e-12);
  // A known offset of +2 dB is taken off the measurement: -64 - 2 = -66.
  ASSERT_TRUE(RssiFactor(-64.0, 3.0, 2.0)(kDevice, kAp, kPathLoss, &r));
  EXPECT_NEAR(r, -2.0, 1e-12);
  // gamma = 3 predicts -70 dBm.
  const double pl3[2] = {-40.0, 3.0};
  ASSERT_TRUE(RssiFactor(-66.0, 2.0)(kDevice, kAp, pl3, &r));
  EXPECT_NEAR(r, 2.0, 1e-12);
}

TEST(RssiFactor, ResidualScalesWithInverseSigma) {
  double r1 = 0, r2 = 0, r4 = 0;
  ASSERT_TRUE(RssiFactor(-68.0, 1.0)(kDevice, kAp, kPathLoss, &r1));
  ASSERT_TRUE(RssiFactor(-68.0, 2.0)(kDevice, kAp, kPathLoss, &r2));
  ASSERT_TRUE(RssiFactor(-68.0, 4.0)(kDevice, kAp, kPathLoss, &r4));
  EXPECT_NEAR(r1, -8.0, 1e-12);
  EXPECT_NEAR(r2, -4.0, 1e-12);
  EXPECT_NEAR(r4, -2.0, 1e-12);
}

TEST(RssiFactor, JacobiansMatchNumericDiffAtOrdinaryNearAndFarPoints) {
  std::unique_ptr<ceres::CostFunction> cost(RssiFactor::Create(-65.0, 3.0, 1.5));
  std::mt19937 rng(2024);
  for (int i = 0; i < 8; ++i) {
    const Geometry g = RandomGeometry(rng);
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {g.device, g.ap, g.path_loss});
  }
  const double pl[2] = {-42.0, 2.7};
  // d = 1 m and d = 0.5 m (above the 0.1 m floor). At 0.5 m the checker's
  // smallest first step (0.32 m) is 0.64 d, which limits its own accuracy
  // to ~4e-6: the tolerance is 1e-5 there, and the exact Jacobian is checked
  // as well.
  const double one_ap[2] = {-0.3, 0.4}, one_dev[2] = {0.3, -0.4};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {one_dev, one_ap, pl});
  const double near_ap[2] = {-0.15, -0.2}, near_dev[2] = {0.15, 0.2};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {near_dev, near_ap, pl}, 1e-5);
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {near_dev, near_ap, pl});
  ASSERT_TRUE(e.ok);
  for (int c = 0; c < 2; ++c) {
    EXPECT_NEAR(e.J(0, 0, c), ExactDeviceJacobian(near_dev, near_ap, pl[1], 3.0, c), 1e-12);
    EXPECT_NEAR(e.J(1, 0, c), -ExactDeviceJacobian(near_dev, near_ap, pl[1], 3.0, c), 1e-12);
  }
  const double ap[2] = {3.0, -2.0}, far_dev[2] = {3.0 + 300.0, -2.0 - 400.0};  // d = 500 m
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {far_dev, ap, pl});
}

TEST(RssiFactor, FiniteWithTheDeviceOnTheAp) {
  // d = 0 is floored to 0.1 m: prediction A - 10 gamma log10(0.1) = A + 10 gamma.
  const double sigma = 2.0, rssi = -30.0;
  std::unique_ptr<ceres::CostFunction> cost(RssiFactor::Create(rssi, sigma));
  const double ap[2] = {3.0, -2.0}, pl[2] = {-40.0, 2.5};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {ap, ap, pl});
  ASSERT_TRUE(e.ok);
  EXPECT_TRUE(e.AllFinite());
  EXPECT_NEAR(e.residuals[0], (rssi - (-40.0 + 25.0)) / sigma, 1e-12);
  // The floor is a constant: no gradient with respect to the positions.
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(e.J(0, 0, c), 0.0);
    EXPECT_EQ(e.J(1, 0, c), 0.0);
  }
  EXPECT_NEAR(e.J(2, 0, 0), -1.0 / sigma, 1e-12);
  EXPECT_NEAR(e.J(2, 0, 1), -10.0 / sigma, 1e-12);  // -(-10 log10(0.1)) / sigma
}

TEST(RssiFactorWithOffset, ResidualAtTenMetres) {
  double r = 1.0;
  const double no_offset[1] = {0.0}, offset[1] = {2.0};
  ASSERT_TRUE(RssiFactorWithOffset(-60.0, 3.0)(kDevice, kAp, kPathLoss, no_offset, &r));
  EXPECT_NEAR(r, 0.0, 1e-12);
  ASSERT_TRUE(RssiFactorWithOffset(-66.0, 3.0)(kDevice, kAp, kPathLoss, no_offset, &r));
  EXPECT_NEAR(r, -2.0, 1e-12);
  // The offset is taken off the measurement: -64 - 2 = -66.
  ASSERT_TRUE(RssiFactorWithOffset(-64.0, 3.0)(kDevice, kAp, kPathLoss, offset, &r));
  EXPECT_NEAR(r, -2.0, 1e-12);
  const double negative_offset[1] = {-4.0};
  ASSERT_TRUE(RssiFactorWithOffset(-64.0, 3.0)(kDevice, kAp, kPathLoss, negative_offset, &r));
  EXPECT_NEAR(r, 0.0, 1e-12);
}

TEST(RssiFactorWithOffset, AgreesWithRssiFactorGivenTheSameOffset) {
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> u(-20.0, 20.0);
  for (int i = 0; i < 10; ++i) {
    const double dev[2] = {u(rng), u(rng)}, ap[2] = {u(rng), u(rng)};
    const double pl[2] = {-45.0 + u(rng) / 4.0, 2.0 + std::abs(u(rng)) / 10.0};
    const double offset = u(rng) / 2.0, rssi = -70.0 + u(rng), sigma = 1.0 + std::abs(u(rng));
    double expected = 0, actual = 0;
    ASSERT_TRUE(RssiFactor(rssi, sigma, offset)(dev, ap, pl, &expected));
    ASSERT_TRUE(RssiFactorWithOffset(rssi, sigma)(dev, ap, pl, &offset, &actual));
    EXPECT_NEAR(actual, expected, 1e-12);
  }
}

TEST(RssiFactorWithOffset, ResidualScalesWithInverseSigma) {
  const double offset[1] = {1.0};
  double r1 = 0, r2 = 0, r4 = 0;
  ASSERT_TRUE(RssiFactorWithOffset(-67.0, 1.0)(kDevice, kAp, kPathLoss, offset, &r1));
  ASSERT_TRUE(RssiFactorWithOffset(-67.0, 2.0)(kDevice, kAp, kPathLoss, offset, &r2));
  ASSERT_TRUE(RssiFactorWithOffset(-67.0, 4.0)(kDevice, kAp, kPathLoss, offset, &r4));
  EXPECT_NEAR(r1, -8.0, 1e-12);
  EXPECT_NEAR(r2, -4.0, 1e-12);
  EXPECT_NEAR(r4, -2.0, 1e-12);
}

TEST(RssiFactorWithOffset, JacobiansMatchNumericDiffAtOrdinaryNearAndFarPoints) {
  std::unique_ptr<ceres::CostFunction> cost(RssiFactorWithOffset::Create(-65.0, 3.0));
  std::mt19937 rng(2025);
  std::uniform_real_distribution<double> u(-5.0, 5.0);  // offset (dB)
  for (int i = 0; i < 8; ++i) {
    const Geometry g = RandomGeometry(rng);
    const double offset[1] = {u(rng)};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {g.device, g.ap, g.path_loss, offset});
  }
  const double pl[2] = {-42.0, 2.7}, offset[1] = {-3.0};
  // d = 1 m and d = 0.5 m, as for RssiFactor.
  const double one_ap[2] = {0.4, 0.3}, one_dev[2] = {-0.4, -0.3};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {one_dev, one_ap, pl, offset});
  const double near_ap[2] = {0.2, -0.15}, near_dev[2] = {-0.2, 0.15};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {near_dev, near_ap, pl, offset}, 1e-5);
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {near_dev, near_ap, pl, offset});
  ASSERT_TRUE(e.ok);
  for (int c = 0; c < 2; ++c) {
    EXPECT_NEAR(e.J(0, 0, c), ExactDeviceJacobian(near_dev, near_ap, pl[1], 3.0, c), 1e-12);
    EXPECT_NEAR(e.J(1, 0, c), -ExactDeviceJacobian(near_dev, near_ap, pl[1], 3.0, c), 1e-12);
  }
  const double ap[2] = {3.0, -2.0}, far_dev[2] = {3.0 - 400.0, -2.0 + 300.0};  // d = 500 m
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {far_dev, ap, pl, offset});
}

TEST(RssiFactorWithOffset, FiniteWithTheDeviceOnTheAp) {
  const double sigma = 2.0, rssi = -30.0;
  std::unique_ptr<ceres::CostFunction> cost(RssiFactorWithOffset::Create(rssi, sigma));
  const double ap[2] = {3.0, -2.0}, pl[2] = {-40.0, 2.5}, offset[1] = {1.5};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {ap, ap, pl, offset});
  ASSERT_TRUE(e.ok);
  EXPECT_TRUE(e.AllFinite());
  EXPECT_NEAR(e.residuals[0], (rssi - 1.5 - (-40.0 + 25.0)) / sigma, 1e-12);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(e.J(0, 0, c), 0.0);
    EXPECT_EQ(e.J(1, 0, c), 0.0);
  }
  EXPECT_NEAR(e.J(2, 0, 0), -1.0 / sigma, 1e-12);
  EXPECT_NEAR(e.J(2, 0, 1), -10.0 / sigma, 1e-12);
  EXPECT_NEAR(e.J(3, 0, 0), -1.0 / sigma, 1e-12);
}

TEST(RssiFactorLever, PlacesTheDeviceAtTheNodePlusTheLever) {
  // A reading heard 0.7 m along x from its node is the same reading at the
  // node moved by 0.7 m, for both variants.
  const Eigen::Vector2d lever(0.7, -0.2);
  const double node[2] = {3.0, 4.0}, moved[2] = {3.7, 3.8}, ap[2] = {10.0, 1.0};
  const double pl[2] = {-38.0, 2.7}, offset[1] = {1.5};
  double with_lever, at_moved;
  ASSERT_TRUE(RssiFactor(-61.0, 3.0, 1.5, lever)(node, ap, pl, &with_lever));
  ASSERT_TRUE(RssiFactor(-61.0, 3.0, 1.5)(moved, ap, pl, &at_moved));
  EXPECT_NEAR(with_lever, at_moved, 1e-12);
  ASSERT_TRUE(RssiFactorWithOffset(-61.0, 3.0, lever)(node, ap, pl, offset, &with_lever));
  ASSERT_TRUE(RssiFactorWithOffset(-61.0, 3.0)(moved, ap, pl, offset, &at_moved));
  EXPECT_NEAR(with_lever, at_moved, 1e-12);
  std::unique_ptr<ceres::CostFunction> cost(RssiFactor::Create(-61.0, 3.0, 1.5, lever));
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {node, ap, pl});
}

}  // namespace
}  // namespace iloc
