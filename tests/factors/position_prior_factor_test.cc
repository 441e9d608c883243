#include "iloc/factors/position_prior_factor.h"

#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "jacobian_check.h"

namespace iloc {
namespace {

TEST(PositionPriorFactor, ResidualIsWhitenedOffset) {
  Eigen::Matrix2d cov;
  cov << 4.0, 0.0, 0.0, 0.25;  // sigma 2 m in x, 0.5 m in y
  const PositionPriorFactor f(Eigen::Vector2d(1.0, 2.0), cov);
  const double xy[2] = {3.0, 1.0};
  double r[2];
  ASSERT_TRUE(f(xy, r));
  EXPECT_NEAR(r[0], (3.0 - 1.0) / 2.0, 1e-12);
  EXPECT_NEAR(r[1], (1.0 - 2.0) / 0.5, 1e-12);
  const double at_prior[2] = {1.0, 2.0};
  ASSERT_TRUE(f(at_prior, r));
  EXPECT_EQ(r[0], 0.0);
  EXPECT_EQ(r[1], 0.0);
}

TEST(PositionPriorFactor, SquaredNormIsMahalanobisForCorrelatedCovariance) {
  Eigen::Matrix2d cov;
  cov << 2.0, 0.8, 0.8, 1.0;
  const Eigen::Vector2d prior(-1, 4);
  const PositionPriorFactor f(prior, cov);
  const Eigen::Vector2d x(0.5, 3.0);
  double r[2];
  ASSERT_TRUE(f(x.data(), r));
  const Eigen::Vector2d d = x - prior;
  EXPECT_NEAR(r[0] * r[0] + r[1] * r[1], d.dot(cov.inverse() * d), 1e-12);
}

TEST(PositionPriorFactor, JacobiansMatchNumericDiff) {
  Eigen::Matrix2d cov;
  cov << 2.0, 0.8, 0.8, 1.0;
  std::unique_ptr<ceres::CostFunction> cost(
      PositionPriorFactor::Create(Eigen::Vector2d(-1, 4), cov));
  std::mt19937 rng(2021);
  std::normal_distribution<double> normal(0.0, 10.0);
  for (int i = 0; i < 5; ++i) {
    std::vector<double> xy = {normal(rng), normal(rng)};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {xy.data()});
  }
  // Edge points: on the prior itself (zero residual), and a nearly singular
  // covariance (a prior known to millimetres across, metres along), far off.
  std::vector<double> at_prior = {-1.0, 4.0};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {at_prior.data()});
  Eigen::Matrix2d thin;
  thin << 4.0, 1.999, 1.999, 1.0;  // determinant 0.004: condition number ~1e4
  std::unique_ptr<ceres::CostFunction> narrow(
      PositionPriorFactor::Create(Eigen::Vector2d(-1, 4), thin));
  std::vector<double> far = {1e3, -2e3};
  testing::ExpectJacobiansMatchNumericDiff(narrow.get(), {far.data()});
}

TEST(PositionPriorFactor, RejectsCovarianceThatIsNotPositiveDefinite) {
  Eigen::Matrix2d bad;
  bad << 1.0, 2.0, 2.0, 1.0;
  EXPECT_THROW(PositionPriorFactor(Eigen::Vector2d::Zero(), bad), std::invalid_argument);
  EXPECT_THROW(PositionPriorFactor(Eigen::Vector2d::Zero(), Eigen::Matrix2d::Zero()),
               std::invalid_argument);
}

}  // namespace
}  // namespace iloc
