#include "iloc/factors/prior_factors.h"

#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "factors/evaluate_cost.h"
#include "jacobian_check.h"

namespace iloc {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(GaussianPriorFactor, ResidualIsPerCoordinateWhitenedOffset) {
  const GaussianPriorFactor<3> f(Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Vector3d(0.5, 2.0, 4.0));
  const double x[3] = {2.0, 0.0, 3.0};
  double r[3];
  ASSERT_TRUE(f(x, r));
  EXPECT_NEAR(r[0], (2.0 - 1.0) / 0.5, 1e-12);
  EXPECT_NEAR(r[1], (0.0 - 2.0) / 2.0, 1e-12);
  EXPECT_EQ(r[2], 0.0);
  // N = 1.
  const GaussianPriorFactor<1> g(Eigen::Matrix<double, 1, 1>(-40.0),
                                 Eigen::Matrix<double, 1, 1>(5.0));
  const double a[1] = {-52.5};
  ASSERT_TRUE(g(a, r));
  EXPECT_NEAR(r[0], -2.5, 1e-12);
}

TEST(GaussianPriorFactor, SquaredNormIsTheDiagonalMahalanobisDistance) {
  const Eigen::Vector4d mean(1.0, -2.0, 0.5, 10.0), sigma(0.3, 1.5, 2.0, 0.1);
  const GaussianPriorFactor<4> f(mean, sigma);
  const Eigen::Vector4d x(1.4, -0.5, -1.0, 10.2);
  double r[4];
  ASSERT_TRUE(f(x.data(), r));
  const Eigen::Vector4d e = x - mean;
  const Eigen::Matrix4d information = sigma.array().square().inverse().matrix().asDiagonal();
  EXPECT_NEAR(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3], e.dot(information * e), 1e-9);
  EXPECT_GT(e.dot(information * e), 1.0);
}

TEST(GaussianPriorFactor, JacobianIsTheInverseSigmaDiagonal) {
  const Eigen::Vector3d sigma(0.5, 2.0, 4.0);
  std::unique_ptr<ceres::CostFunction> cost(
      GaussianPriorFactor<3>::Create(Eigen::Vector3d(1.0, 2.0, 3.0), sigma));
  ASSERT_EQ(cost->num_residuals(), 3);
  ASSERT_EQ(cost->parameter_block_sizes(), std::vector<int32_t>{3});
  const double x[3] = {-7.0, 0.1, 9.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {x});
  ASSERT_TRUE(e.ok);
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) {
      EXPECT_EQ(e.J(0, row, col), row == col ? 1.0 / sigma[row] : 0.0) << row << "," << col;
    }
  }
}

TEST(GaussianPriorFactor, JacobiansMatchNumericDiff) {
  std::mt19937 rng(51);
  std::normal_distribution<double> normal(0.0, 10.0);
  std::unique_ptr<ceres::CostFunction> cost2(
      GaussianPriorFactor<2>::Create(Eigen::Vector2d(3.0, -1.0), Eigen::Vector2d(0.2, 7.0)));
  std::unique_ptr<ceres::CostFunction> cost5(
      GaussianPriorFactor<5>::Create(Eigen::Matrix<double, 5, 1>::Constant(2.0),
                                     Eigen::Matrix<double, 5, 1>::LinSpaced(0.5, 3.0)));
  for (int i = 0; i < 5; ++i) {
    const std::vector<double> x2 = {normal(rng), normal(rng)};
    std::vector<double> x5(5);
    for (double& v : x5) v = normal(rng);
    testing::ExpectJacobiansMatchNumericDiff(cost2.get(), {x2.data()});
    testing::ExpectJacobiansMatchNumericDiff(cost5.get(), {x5.data()});
  }
  const double at_mean[2] = {3.0, -1.0};
  testing::ExpectJacobiansMatchNumericDiff(cost2.get(), {at_mean});
}

TEST(GaussianPriorFactor, RejectsSigmaThatIsNotPositiveAndFiniteAndAMeanThatIsNotFinite) {
  const Eigen::Vector2d mean(0.0, 0.0);
  for (const double bad : {0.0, -1.0, kNan, kInf, -kInf}) {
    EXPECT_THROW(GaussianPriorFactor<2>(mean, Eigen::Vector2d(1.0, bad)), std::invalid_argument)
        << bad;
    EXPECT_THROW(GaussianPriorFactor<2>(mean, Eigen::Vector2d(bad, 1.0)), std::invalid_argument)
        << bad;
  }
  EXPECT_THROW(GaussianPriorFactor<2>(Eigen::Vector2d(kNan, 0.0), Eigen::Vector2d(1.0, 1.0)),
               std::invalid_argument);
  EXPECT_THROW(GaussianPriorFactor<2>(Eigen::Vector2d(0.0, kInf), Eigen::Vector2d(1.0, 1.0)),
               std::invalid_argument);
  EXPECT_NO_THROW(GaussianPriorFactor<2>(mean, Eigen::Vector2d(1e-6, 1e6)));
}

TEST(PathLossPriorFactor, ResidualOnAIsAGaussianPrior) {
  const PathLossPriorFactor f(-40.0, 2.5);
  const double pl[2] = {-45.0, 3.0};
  double r[2];
  ASSERT_TRUE(f(pl, r));
  EXPECT_NEAR(r[0], -5.0 / 2.5, 1e-12);
  EXPECT_EQ(r[1], 0.0);
  const PathLossPriorFactor wide(-40.0, 5.0);
  ASSERT_TRUE(wide(pl, r));
  EXPECT_NEAR(r[0], -1.0, 1e-12);
}

TEST(PathLossPriorFactor, GammaPenaltyIsZeroInsideAndOneSidedOutside) {
  const PathLossPriorFactor f(-40.0, 2.5);  // defaults: [1.5, 6.0], sigma 0.1
  double r[2];
  for (const double inside : {1.5001, 2.0, 3.7, 5.9999}) {
    const double pl[2] = {-40.0, inside};
    ASSERT_TRUE(f(pl, r));
    EXPECT_EQ(r[1], 0.0) << inside;
  }
  const double above[2] = {-40.0, 6.5};
  ASSERT_TRUE(f(above, r));
  EXPECT_NEAR(r[1], (6.5 - 6.0) / 0.1, 1e-12);
  const double below[2] = {-40.0, 1.2};
  ASSERT_TRUE(f(below, r));
  EXPECT_NEAR(r[1], (1.2 - 1.5) / 0.1, 1e-12);
  // Non-default bounds and scale.
  const PathLossPriorFactor g(-40.0, 2.5, 2.0, 4.0, 0.5);
  const double g_above[2] = {-40.0, 5.0}, g_below[2] = {-40.0, 1.75}, g_inside[2] = {-40.0, 1.6};
  ASSERT_TRUE(g(g_above, r));
  EXPECT_NEAR(r[1], (5.0 - 4.0) / 0.5, 1e-12);
  ASSERT_TRUE(g(g_below, r));
  EXPECT_NEAR(r[1], (1.75 - 2.0) / 0.5, 1e-12);
  ASSERT_TRUE(f(g_inside, r));  // 1.6 is inside the default bounds
  EXPECT_EQ(r[1], 0.0);
  ASSERT_TRUE(g(g_inside, r));  // but below g's
  EXPECT_NEAR(r[1], (1.6 - 2.0) / 0.5, 1e-12);
}

TEST(PathLossPriorFactor, GammaPenaltyIsContinuousAtTheBounds) {
  const PathLossPriorFactor f(-40.0, 2.5, 2.0, 4.0, 0.01);
  double r[2];
  for (const double bound : {2.0, 4.0}) {
    for (const double eps : {-1e-9, 0.0, 1e-9}) {
      const double pl[2] = {-40.0, bound + eps};
      ASSERT_TRUE(f(pl, r));
      EXPECT_NEAR(r[1], 0.0, 2e-7) << bound << " " << eps;
    }
  }
}

TEST(PathLossPriorFactor, JacobiansMatchNumericDiffInsideAboveAndBelowTheBounds) {
  std::unique_ptr<ceres::CostFunction> cost(PathLossPriorFactor::Create(-40.0, 2.5, 2.0, 4.0, 0.2));
  std::mt19937 rng(52);
  std::uniform_real_distribution<double> a(-60.0, -20.0), inside(2.05, 3.95), above(4.05, 9.0),
      below(-1.0, 1.95);
  for (int i = 0; i < 4; ++i) {
    for (const double gamma : {inside(rng), above(rng), below(rng)}) {
      const double pl[2] = {a(rng), gamma};
      testing::ExpectJacobiansMatchNumericDiff(cost.get(), {pl});
    }
  }
  // The exact Jacobian in each region.
  const double inside_pl[2] = {-38.0, 3.0}, above_pl[2] = {-38.0, 4.5}, below_pl[2] = {-38.0, 1.5};
  const testing::CostEvaluation in = testing::EvaluateCost(*cost, {inside_pl});
  const testing::CostEvaluation up = testing::EvaluateCost(*cost, {above_pl});
  const testing::CostEvaluation down = testing::EvaluateCost(*cost, {below_pl});
  ASSERT_TRUE(in.ok && up.ok && down.ok);
  for (const testing::CostEvaluation* e : {&in, &up, &down}) {
    EXPECT_NEAR(e->J(0, 0, 0), 1.0 / 2.5, 1e-12);
    EXPECT_EQ(e->J(0, 0, 1), 0.0);
    EXPECT_EQ(e->J(0, 1, 0), 0.0);
  }
  EXPECT_EQ(in.J(0, 1, 1), 0.0);
  EXPECT_NEAR(up.J(0, 1, 1), 1.0 / 0.2, 1e-12);
  EXPECT_NEAR(down.J(0, 1, 1), 1.0 / 0.2, 1e-12);
}

TEST(PathLossPriorFactor, RejectsUnphysicalArguments) {
  EXPECT_THROW(PathLossPriorFactor(-40.0, 0.0), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, -2.0), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, kNan), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(kNan, 2.0), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, 2.0, 4.0, 3.0), std::invalid_argument);  // min > max
  EXPECT_THROW(PathLossPriorFactor(-40.0, 2.0, kNan, 3.0), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, 2.0, 1.5, kInf), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, 2.0, 1.5, 6.0, 0.0), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, 2.0, 1.5, 6.0, -0.1), std::invalid_argument);
  EXPECT_THROW(PathLossPriorFactor(-40.0, 2.0, 1.5, 6.0, kInf), std::invalid_argument);
  EXPECT_NO_THROW(PathLossPriorFactor(-40.0, 2.0, 3.0, 3.0));  // a single allowed gamma
}

TEST(PathLossPriorFactor, CreatePassesEveryArgument) {
  const double pl[2] = {-45.0, 6.5}, low[2] = {-45.0, 1.75};
  std::unique_ptr<ceres::CostFunction> defaults(PathLossPriorFactor::Create(-40.0, 2.5));
  testing::CostEvaluation e = testing::EvaluateCost(*defaults, {pl});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], -2.0, 1e-12);
  EXPECT_NEAR(e.residuals[1], (6.5 - 6.0) / 0.1, 1e-12);
  std::unique_ptr<ceres::CostFunction> custom(
      PathLossPriorFactor::Create(-44.0, 0.5, 2.0, 4.0, 0.5));
  e = testing::EvaluateCost(*custom, {low});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], -2.0, 1e-12);
  EXPECT_NEAR(e.residuals[1], (1.75 - 2.0) / 0.5, 1e-12);
  e = testing::EvaluateCost(*custom, {pl});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[1], (6.5 - 4.0) / 0.5, 1e-12);
}

TEST(GaussianPriorFactor, CreatePassesMeanAndSigma) {
  std::unique_ptr<ceres::CostFunction> cost(
      GaussianPriorFactor<2>::Create(Eigen::Vector2d(1.0, -2.0), Eigen::Vector2d(0.5, 4.0)));
  const double x[2] = {2.0, 2.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {x});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], 2.0, 1e-12);
  EXPECT_NEAR(e.residuals[1], 1.0, 1e-12);
}

TEST(RandomWalkFactor, ResidualIsTheWhitenedStep) {
  const RandomWalkFactor<2> f(Eigen::Vector2d(0.5, 2.0));
  const double a[2] = {1.0, -1.0}, b[2] = {2.0, 3.0};
  double r[2];
  ASSERT_TRUE(f(a, b, r));
  EXPECT_NEAR(r[0], (2.0 - 1.0) / 0.5, 1e-12);
  EXPECT_NEAR(r[1], (3.0 + 1.0) / 2.0, 1e-12);
  ASSERT_TRUE(f(b, a, r));  // the step backwards: the sign flips
  EXPECT_NEAR(r[0], -2.0, 1e-12);
  ASSERT_TRUE(f(a, a, r));  // no step, no cost
  EXPECT_EQ(r[0], 0.0);
  EXPECT_EQ(r[1], 0.0);
}

TEST(RandomWalkFactor, JacobiansAreTheInverseSigmasByHand) {
  // r_k = (x_j[k] - x_i[k]) / sigma_k: dr/dx_j = diag(1/sigma) = -dr/dx_i,
  // at every point. sigma (0.5, 2): diag(2, 0.5).
  std::unique_ptr<ceres::CostFunction> cost(RandomWalkFactor<2>::Create(Eigen::Vector2d(0.5, 2.0)));
  const double a[2] = {1.0, -1.0}, b[2] = {2.0, 3.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {a, b});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], 2.0, 1e-12);
  EXPECT_NEAR(e.residuals[1], 2.0, 1e-12);
  const double inv[2] = {2.0, 0.5};
  for (int row = 0; row < 2; ++row) {
    for (int col = 0; col < 2; ++col) {
      const double expected = row == col ? inv[row] : 0.0;
      EXPECT_NEAR(e.J(1, row, col), expected, 1e-12) << row << col;
      EXPECT_NEAR(e.J(0, row, col), -expected, 1e-12) << row << col;
    }
  }
}

TEST(RandomWalkFactor, JacobiansMatchNumericDiffAndBadSigmasThrow) {
  std::unique_ptr<ceres::CostFunction> cost(
      RandomWalkFactor<1>::Create(Eigen::Matrix<double, 1, 1>(0.05)));
  for (const double x : {0.0, 0.3, -2.0}) {
    const double a[1] = {x}, b[1] = {0.5 * x + 0.1};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {a, b});
  }
  for (const double bad : {0.0, -1.0, kNan, kInf}) {
    EXPECT_THROW(RandomWalkFactor<1>(Eigen::Matrix<double, 1, 1>(bad)), std::invalid_argument)
        << bad;
  }
}

TEST(MeanPriorFactor, ResidualIsTheWhitenedMeanOfOneCoordinate) {
  // Three blocks of {bias, scale}: only the biases' mean counts.
  const MeanPriorFactor f({1.0, 1.0, 1.0}, 2, 0, 0.1, 0.01);
  const double a[2] = {0.3, 1.0}, b[2] = {-0.1, 7.0}, c[2] = {0.4, -3.0};
  const double* blocks[3] = {a, b, c};
  double r = 0, ja[2], jb[2], jc[2];
  double* jac[3] = {ja, jb, jc};
  ASSERT_TRUE(f.Evaluate(blocks, &r, jac));
  EXPECT_NEAR(r, ((0.3 - 0.1 + 0.4) / 3 - 0.1) / 0.01, 1e-12);
  for (const double* j : {ja, jb, jc}) {
    EXPECT_NEAR(j[0], 1.0 / (3 * 0.01), 1e-12);
    EXPECT_EQ(j[1], 0.0);
  }
  // Turning every block's bias by the same amount moves the mean by it.
  const double a2[2] = {0.3 + 0.05, 1.0}, b2[2] = {-0.1 + 0.05, 7.0}, c2[2] = {0.4 + 0.05, -3.0};
  const double* turned[3] = {a2, b2, c2};
  double r2 = 0;
  ASSERT_TRUE(f.Evaluate(turned, &r2, nullptr));
  EXPECT_NEAR(r2 - r, 0.05 / 0.01, 1e-9);
  testing::ExpectJacobiansMatchNumericDiff(&f, {a, b, c});
  // A null Jacobian (a constant block) is skipped.
  double* some[3] = {ja, nullptr, jc};
  EXPECT_TRUE(f.Evaluate(blocks, &r, some));
  // Weighted: a block with 4 times the weight counts 4 times.
  const MeanPriorFactor w({4.0, 1.0}, 2, 0, 0.0, 0.5);
  const double* two[2] = {a, b};
  double rw = 0, jw0[2], jw1[2];
  double* jw[2] = {jw0, jw1};
  ASSERT_TRUE(w.Evaluate(two, &rw, jw));
  EXPECT_NEAR(rw, (4 * 0.3 + 1 * -0.1) / 5 / 0.5, 1e-12);
  EXPECT_NEAR(jw0[0], 4.0 / 5 / 0.5, 1e-12);
  EXPECT_NEAR(jw1[0], 1.0 / 5 / 0.5, 1e-12);
  testing::ExpectJacobiansMatchNumericDiff(&w, {a, b});
}

TEST(MeanPriorFactor, RejectsBadShapesAndSigmas) {
  const std::vector<double> two = {1.0, 1.0};
  EXPECT_THROW(MeanPriorFactor({}, 2, 0, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(MeanPriorFactor(two, 0, 0, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(MeanPriorFactor(two, 2, 2, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(MeanPriorFactor(two, 2, -1, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(MeanPriorFactor(two, 2, 0, kNan, 1.0), std::invalid_argument);
  for (const double bad : {0.0, -1.0, kNan, kInf}) {
    EXPECT_THROW(MeanPriorFactor(two, 2, 0, 0.0, bad), std::invalid_argument) << bad;
    EXPECT_THROW(MeanPriorFactor({1.0, bad}, 2, 0, 0.0, 1.0), std::invalid_argument) << bad;
  }
}

}  // namespace
}  // namespace iloc
