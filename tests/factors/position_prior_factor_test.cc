#include "iloc/factors/position_prior_factor.h"

#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "factors/evaluate_cost.h"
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

TEST(PositionPriorFactor, JacobianIsTheSqrtInformationByHand) {
  // cov = [2 0.8; 0.8 1]: information = [1 -0.8; -0.8 2] / 1.36, whose
  // Cholesky factor L has L11 = 1/sqrt(1.36), L21 = -0.8/sqrt(1.36) and
  // L22 = sqrt(2/1.36 - 0.64/1.36) = 1. The residual is L^T (x - prior), so
  // dr/dx = L^T = [1/sqrt(1.36) -0.8/sqrt(1.36); 0 1], wherever x is.
  Eigen::Matrix2d cov;
  cov << 2.0, 0.8, 0.8, 1.0;
  std::unique_ptr<ceres::CostFunction> cost(
      PositionPriorFactor::Create(Eigen::Vector2d(-1, 4), cov));
  const double k = 1.0 / std::sqrt(1.36);
  for (const Eigen::Vector2d& x :
       {Eigen::Vector2d(-1, 4), Eigen::Vector2d(0.5, 3.0), Eigen::Vector2d(-30, 70)}) {
    const testing::CostEvaluation e = testing::EvaluateCost(*cost, {x.data()});
    ASSERT_TRUE(e.ok);
    EXPECT_NEAR(e.J(0, 0, 0), k, 1e-12) << x.transpose();
    EXPECT_NEAR(e.J(0, 0, 1), -0.8 * k, 1e-12) << x.transpose();
    EXPECT_NEAR(e.J(0, 1, 0), 0.0, 1e-12) << x.transpose();
    EXPECT_NEAR(e.J(0, 1, 1), 1.0, 1e-12) << x.transpose();
    // And the residual is that matrix times the offset: (1.5, -1) at (0.5, 3).
    const Eigen::Vector2d d = x - Eigen::Vector2d(-1, 4);
    EXPECT_NEAR(e.residuals[0], k * d.x() - 0.8 * k * d.y(), 1e-12);
    EXPECT_NEAR(e.residuals[1], d.y(), 1e-12);
  }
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
