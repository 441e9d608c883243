#include "iloc/factors/interpolated_position_factor.h"

#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "factors/evaluate_cost.h"
#include "iloc/factors/position_prior_factor.h"
#include "jacobian_check.h"

namespace iloc {
namespace {

Eigen::Matrix2d CorrelatedCovariance() {
  Eigen::Matrix2d cov;
  cov << 2.0, -0.6, -0.6, 0.5;
  return cov;
}

TEST(InterpolatedPositionFactor, ResidualAtAHandComputedPoint) {
  Eigen::Matrix2d cov;
  cov << 0.25, 0.0, 0.0, 1.0;  // sigma 0.5 m in x, 1 m in y
  const InterpolatedPositionFactor f(Eigen::Vector2d(2.0, 2.0), cov, 0.25);
  // A quarter of the way from (0, 0) to (10, 4) is (2.5, 1): error (0.5, -1).
  const double p_i[2] = {0.0, 0.0}, p_j[2] = {10.0, 4.0};
  double r[2];
  ASSERT_TRUE(f(p_i, p_j, r));
  EXPECT_NEAR(r[0], 0.5 / 0.5, 1e-12);
  EXPECT_NEAR(r[1], -1.0 / 1.0, 1e-12);
  // alpha weights p_j, not p_i: swapping the poses moves the point to (7.5, 3).
  ASSERT_TRUE(f(p_j, p_i, r));
  EXPECT_NEAR(r[0], 5.5 / 0.5, 1e-12);
  EXPECT_NEAR(r[1], 1.0 / 1.0, 1e-12);
}

TEST(InterpolatedPositionFactor, EndpointsAreAPositionPriorOnOnePose) {
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  const Eigen::Vector2d mark(1.0, -2.0);
  const PositionPriorFactor prior(mark, cov);
  const InterpolatedPositionFactor at_i(mark, cov, 0.0), at_j(mark, cov, 1.0);
  std::mt19937 rng(41);
  std::normal_distribution<double> normal(0.0, 10.0);
  for (int k = 0; k < 5; ++k) {
    const double p_i[2] = {normal(rng), normal(rng)}, p_j[2] = {normal(rng), normal(rng)};
    double expected_i[2], expected_j[2], r_i[2], r_j[2];
    ASSERT_TRUE(prior(p_i, expected_i));
    ASSERT_TRUE(prior(p_j, expected_j));
    ASSERT_TRUE(at_i(p_i, p_j, r_i));
    ASSERT_TRUE(at_j(p_i, p_j, r_j));
    for (int c = 0; c < 2; ++c) {
      EXPECT_NEAR(r_i[c], expected_i[c], 1e-12);
      EXPECT_NEAR(r_j[c], expected_j[c], 1e-12);
    }
  }
}

TEST(InterpolatedPositionFactor, SquaredNormIsMahalanobisForCorrelatedCovariance) {
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  const Eigen::Vector2d mark(1.0, -2.0), p_i(0.0, 1.0), p_j(4.0, -6.0);
  const double alpha = 0.6;
  const InterpolatedPositionFactor f(mark, cov, alpha);
  double r[2];
  ASSERT_TRUE(f(p_i.data(), p_j.data(), r));
  const Eigen::Vector2d e = ((1.0 - alpha) * p_i + alpha * p_j) - mark;
  EXPECT_NEAR(r[0] * r[0] + r[1] * r[1], e.dot(cov.inverse() * e), 1e-12);
  EXPECT_GT(e.dot(cov.inverse() * e), 1.0);
}

TEST(InterpolatedPositionFactor, JacobiansMatchNumericDiffAtOrdinaryAndEdgePoints) {
  std::mt19937 rng(42);
  std::normal_distribution<double> normal(0.0, 10.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Eigen::Vector2d mark(3.0, 4.0);
  for (int k = 0; k < 6; ++k) {
    std::unique_ptr<ceres::CostFunction> cost(
        InterpolatedPositionFactor::Create(mark, CorrelatedCovariance(), unit(rng)));
    const std::vector<double> p_i = {normal(rng), normal(rng)}, p_j = {normal(rng), normal(rng)};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i.data(), p_j.data()});
  }
  const double p_i[2] = {-1.0, 2.0}, p_j[2] = {5.0, 1.0};
  for (const double alpha : {0.0, 1.0, 0.5}) {
    std::unique_ptr<ceres::CostFunction> cost(
        InterpolatedPositionFactor::Create(mark, CorrelatedCovariance(), alpha));
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i, p_j});
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i, p_i});  // no motion
  }
}

TEST(InterpolatedPositionFactor, JacobiansAreTheWeightsTimesSqrtInformation) {
  Eigen::Matrix2d cov;
  cov << 0.25, 0.0, 0.0, 4.0;  // L^T = diag(2, 0.5)
  std::unique_ptr<ceres::CostFunction> cost(
      InterpolatedPositionFactor::Create(Eigen::Vector2d(1.0, 1.0), cov, 0.25));
  const double p_i[2] = {0.0, 0.0}, p_j[2] = {2.0, 2.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.J(0, 0, 0), 0.75 * 2.0, 1e-12);
  EXPECT_NEAR(e.J(0, 1, 1), 0.75 * 0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 0, 0), 0.25 * 2.0, 1e-12);
  EXPECT_NEAR(e.J(1, 1, 1), 0.25 * 0.5, 1e-12);
  EXPECT_EQ(e.J(0, 0, 1), 0.0);
  EXPECT_EQ(e.J(1, 1, 0), 0.0);
}

TEST(InterpolatedPositionFactor, RejectsAlphaOutsideTheUnitIntervalOrNotFinite) {
  const Eigen::Vector2d mark(0.0, 0.0);
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  for (const double alpha :
       {-1e-9, -0.5, 1.0 + 1e-9, 2.0, std::numeric_limits<double>::quiet_NaN(),
        std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(InterpolatedPositionFactor(mark, cov, alpha), std::invalid_argument) << alpha;
  }
  for (const double alpha : {0.0, 0.5, 1.0}) {
    EXPECT_NO_THROW(InterpolatedPositionFactor(mark, cov, alpha)) << alpha;
  }
}

TEST(InterpolatedPositionFactor, RejectsCovarianceThatIsNotPositiveDefinite) {
  Eigen::Matrix2d indefinite, nan;
  indefinite << 1.0, 2.0, 2.0, 1.0;
  nan << 1.0, 0.0, 0.0, std::numeric_limits<double>::quiet_NaN();
  for (const Eigen::Matrix2d& bad : {indefinite, nan, Eigen::Matrix2d::Zero().eval()}) {
    EXPECT_THROW(InterpolatedPositionFactor(Eigen::Vector2d::Zero(), bad, 0.5),
                 std::invalid_argument)
        << bad;
  }
}

TEST(InterpolatedPositionFactor, CreatePassesMarkCovarianceAndAlpha) {
  Eigen::Matrix2d cov;
  cov << 0.25, 0.0, 0.0, 1.0;
  std::unique_ptr<ceres::CostFunction> cost(
      InterpolatedPositionFactor::Create(Eigen::Vector2d(2.0, 2.0), cov, 0.25));
  const double p_i[2] = {0.0, 0.0}, p_j[2] = {10.0, 4.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], 1.0, 1e-12);
  EXPECT_NEAR(e.residuals[1], -1.0, 1e-12);
  EXPECT_THROW(delete InterpolatedPositionFactor::Create(Eigen::Vector2d::Zero(), cov, 1.5),
               std::invalid_argument);
}

}  // namespace
}  // namespace iloc
