#include "iloc/factors/odometry_factor.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "factors/evaluate_cost.h"
#include "iloc/factors/whitening.h"
#include "jacobian_check.h"

namespace iloc {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix2d CorrelatedCovariance() {
  Eigen::Matrix2d cov;
  cov << 0.5, 0.2, 0.2, 0.3;
  return cov;
}

std::vector<Eigen::Matrix2d> CovariancesThatAreNotPositiveDefinite() {
  Eigen::Matrix2d indefinite, negative, singular, nan;
  indefinite << 1.0, 2.0, 2.0, 1.0;
  negative << -1.0, 0.0, 0.0, -2.0;
  singular << 1.0, 1.0, 1.0, 1.0;
  nan << std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 1.0;
  return {indefinite, negative, singular, nan, Eigen::Matrix2d::Zero()};
}

TEST(PdrOdometryFactor, ResidualIsWhitenedDisplacementError) {
  Eigen::Matrix2d cov;
  cov << 4.0, 0.0, 0.0, 0.25;  // sigma 2 m in x, 0.5 m in y
  const PdrOdometryFactor f(Eigen::Vector2d(2.0, 0.0), cov);
  const double p_i[2] = {1.0, 1.0}, p_j[2] = {4.0, 2.0};  // moved (3, 1), PDR said (2, 0)
  double r[2];
  ASSERT_TRUE(f(p_i, p_j, r));
  EXPECT_NEAR(r[0], 1.0 / 2.0, 1e-12);
  EXPECT_NEAR(r[1], 1.0 / 0.5, 1e-12);
  // Exactly the PDR displacement: zero.
  const double p_k[2] = {3.0, 1.0};
  ASSERT_TRUE(f(p_i, p_k, r));
  EXPECT_EQ(r[0], 0.0);
  EXPECT_EQ(r[1], 0.0);
  // The order of the poses matters: p_i -> p_j, not p_j -> p_i.
  ASSERT_TRUE(f(p_k, p_i, r));
  EXPECT_NEAR(r[0], -4.0 / 2.0, 1e-12);
  EXPECT_NEAR(r[1], 0.0, 1e-12);
}

TEST(PdrOdometryFactor, SquaredNormIsMahalanobisForCorrelatedCovariance) {
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  const Eigen::Vector2d delta(0.7, -0.2);
  const PdrOdometryFactor f(delta, cov);
  const Eigen::Vector2d p_i(-3.0, 5.0), p_j(-1.9, 4.4);
  double r[2];
  ASSERT_TRUE(f(p_i.data(), p_j.data(), r));
  const Eigen::Vector2d e = (p_j - p_i) - delta;
  EXPECT_NEAR(r[0] * r[0] + r[1] * r[1], e.dot(cov.inverse() * e), 1e-12);
  EXPECT_GT(e.dot(cov.inverse() * e), 1.0);  // not a trivial zero
}

TEST(PdrOdometryFactor, JacobiansMatchNumericDiff) {
  std::unique_ptr<ceres::CostFunction> cost(
      PdrOdometryFactor::Create(Eigen::Vector2d(0.6, 0.3), CorrelatedCovariance()));
  std::mt19937 rng(11);
  std::normal_distribution<double> normal(0.0, 10.0);
  for (int i = 0; i < 6; ++i) {
    const std::vector<double> p_i = {normal(rng), normal(rng)}, p_j = {normal(rng), normal(rng)};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i.data(), p_j.data()});
  }
  // Zero displacement, and a zero PDR displacement.
  const double p[2] = {2.0, -3.0};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p, p});
  std::unique_ptr<ceres::CostFunction> still(
      PdrOdometryFactor::Create(Eigen::Vector2d::Zero(), CorrelatedCovariance()));
  testing::ExpectJacobiansMatchNumericDiff(still.get(), {p, p});
}

TEST(PdrOdometryFactor, RejectsCovarianceThatIsNotPositiveDefinite) {
  for (const Eigen::Matrix2d& bad : CovariancesThatAreNotPositiveDefinite()) {
    EXPECT_THROW(PdrOdometryFactor(Eigen::Vector2d(1, 0), bad), std::invalid_argument) << bad;
  }
  EXPECT_NO_THROW(PdrOdometryFactor(Eigen::Vector2d(1, 0), CorrelatedCovariance()));
}

TEST(PdrOdometryFactor, JacobiansAreTheSqrtInformationByHand) {
  // r = L^T ((p_j - p_i) - delta): dr/dp_j = L^T and dr/dp_i = -L^T at every
  // point. cov = diag(4, 0.25): L^T = diag(1/2, 2). Correlated
  // cov = [2 0.8; 0.8 1]: L^T = [1/sqrt(1.36) -0.8/sqrt(1.36); 0 1] (the
  // Cholesky factor of the information [1 -0.8; -0.8 2] / 1.36).
  Eigen::Matrix2d diag, corr;
  diag << 4.0, 0.0, 0.0, 0.25;
  corr << 2.0, 0.8, 0.8, 1.0;
  const double k = 1.0 / std::sqrt(1.36);
  const Eigen::Matrix2d diag_lt = (Eigen::Matrix2d() << 0.5, 0.0, 0.0, 2.0).finished();
  const Eigen::Matrix2d corr_lt = (Eigen::Matrix2d() << k, -0.8 * k, 0.0, 1.0).finished();
  const double p_i[2] = {1.0, 1.0}, p_j[2] = {4.0, 2.0};  // moved (3, 1)
  for (const auto& [cov, lt] : {std::make_pair(diag, diag_lt), std::make_pair(corr, corr_lt)}) {
    std::unique_ptr<ceres::CostFunction> cost(
        PdrOdometryFactor::Create(Eigen::Vector2d(2, 0), cov));
    const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j});
    ASSERT_TRUE(e.ok);
    for (int row = 0; row < 2; ++row) {
      for (int col = 0; col < 2; ++col) {
        EXPECT_NEAR(e.J(1, row, col), lt(row, col), 1e-12) << cov;
        EXPECT_NEAR(e.J(0, row, col), -lt(row, col), 1e-12) << cov;
      }
    }
    // The error (3, 1) - (2, 0) = (1, 1), whitened by the same matrix.
    EXPECT_NEAR(e.residuals[0], lt(0, 0) + lt(0, 1), 1e-12);
    EXPECT_NEAR(e.residuals[1], lt(1, 0) + lt(1, 1), 1e-12);
  }
}

// PdrOdometryFactorWithBias: r = L^T (R(-b) (p_j - p_i) / s - delta).

TEST(PdrOdometryFactorWithBias, ResidualAtAHandComputedPoint) {
  Eigen::Matrix2d cov;
  cov << 4.0, 0.0, 0.0, 0.25;  // sigma 2 m in x, 0.5 m in y
  const PdrOdometryFactorWithBias f(Eigen::Vector2d(1.0, 0.0), cov);
  // b = +pi/2 turns the PDR step (1, 0) counter-clockwise to (0, 1) in the
  // map; s = 2 doubles it: a map displacement of (0, 2) fits exactly.
  const double session[2] = {kPi / 2.0, 2.0};
  const double p_i[2] = {1.0, 1.0}, p_j[2] = {1.0, 3.0};
  double r[2];
  ASSERT_TRUE(f(p_i, p_j, session, r));
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 0.0, 1e-12);
  // Moved (1, 1): R(-pi/2) (1, 1) / 2 = (0.5, -0.5); minus (1, 0) = (-0.5, -0.5).
  const double p_k[2] = {2.0, 2.0};
  ASSERT_TRUE(f(p_i, p_k, session, r));
  EXPECT_NEAR(r[0], -0.5 / 2.0, 1e-12);
  EXPECT_NEAR(r[1], -0.5 / 0.5, 1e-12);
  // b = -pi/2: R(pi/2) (1, 1) / 2 = (-0.5, 0.5); minus (1, 0) = (-1.5, 0.5).
  const double clockwise[2] = {-kPi / 2.0, 2.0};
  ASSERT_TRUE(f(p_i, p_k, clockwise, r));
  EXPECT_NEAR(r[0], -1.5 / 2.0, 1e-12);
  EXPECT_NEAR(r[1], 0.5 / 0.5, 1e-12);
  // b = pi: the walk went backwards; s = 0.5: at half the PDR length.
  const double reversed[2] = {kPi, 0.5};
  const double p_back[2] = {0.5, 1.0};
  ASSERT_TRUE(f(p_i, p_back, reversed, r));
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 0.0, 1e-12);
}

TEST(PdrOdometryFactorWithBias, NoBiasUnitScaleAgreesWithPdrOdometryFactor) {
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  std::mt19937 rng(12);
  std::normal_distribution<double> normal(0.0, 5.0);
  const double identity[2] = {0.0, 1.0};
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector2d delta(normal(rng), normal(rng));
    const double p_i[2] = {normal(rng), normal(rng)}, p_j[2] = {normal(rng), normal(rng)};
    double expected[2], actual[2];
    ASSERT_TRUE(PdrOdometryFactor(delta, cov)(p_i, p_j, expected));
    ASSERT_TRUE(PdrOdometryFactorWithBias(delta, cov)(p_i, p_j, identity, actual));
    EXPECT_NEAR(actual[0], expected[0], 1e-12);
    EXPECT_NEAR(actual[1], expected[1], 1e-12);
  }
}

TEST(PdrOdometryFactorWithBias, ShrinkingTheWalkWithItsScaleLeavesTheResidual) {
  // The reason for the R(-b) m / s form: a walk and its scale shrunk together
  // fit no better, so the scale cannot collapse towards 0.
  const PdrOdometryFactorWithBias f(Eigen::Vector2d(0.7, -0.2), CorrelatedCovariance());
  const double p_i[2] = {-3.0, 5.0}, p_j[2] = {-1.9, 4.4}, session[2] = {0.4, 1.3};
  double r[2];
  ASSERT_TRUE(f(p_i, p_j, session, r));
  EXPECT_GT(r[0] * r[0] + r[1] * r[1], 1.0);
  for (const double k : {0.5, 0.1, 3.0}) {
    const double q_i[2] = {k * p_i[0], k * p_i[1]}, q_j[2] = {k * p_j[0], k * p_j[1]};
    const double scaled[2] = {session[0], k * session[1]};
    double q[2];
    ASSERT_TRUE(f(q_i, q_j, scaled, q));
    EXPECT_NEAR(q[0], r[0], 1e-12) << k;
    EXPECT_NEAR(q[1], r[1], 1e-12) << k;
  }
}

TEST(PdrOdometryFactorWithBias, AScaleAtOrBelowTheFloorFailsTheEvaluation) {
  // Not a walk: Ceres is told the point is invalid instead of getting a
  // residual divided by ~0 (or a sign flipped by a negative scale).
  const PdrOdometryFactorWithBias f(Eigen::Vector2d(0.7, -0.2), CorrelatedCovariance());
  const double p_i[2] = {-3.0, 5.0}, p_j[2] = {-1.9, 4.4};
  double r[2];
  for (const double scale : {0.0, -1.0, PdrOdometryFactorWithBias::kMinStepScale}) {
    const double session[2] = {0.4, scale};
    EXPECT_FALSE(f(p_i, p_j, session, r)) << scale;
  }
  const double ok[2] = {0.4, 2 * PdrOdometryFactorWithBias::kMinStepScale};
  EXPECT_TRUE(f(p_i, p_j, ok, r));
  EXPECT_TRUE(std::isfinite(r[0]) && std::isfinite(r[1]));
}

TEST(PdrOdometryFactorWithBias, SquaredNormIsMahalanobisForCorrelatedCovariance) {
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  const Eigen::Vector2d delta(0.7, -0.2), p_i(-3.0, 5.0), p_j(-1.9, 4.4);
  const double b = 0.4, s = 1.3;
  const PdrOdometryFactorWithBias f(delta, cov);
  const double session[2] = {b, s};
  double r[2];
  ASSERT_TRUE(f(p_i.data(), p_j.data(), session, r));
  const Eigen::Matrix2d rot = Eigen::Rotation2Dd(b).toRotationMatrix();
  const Eigen::Vector2d e = rot.transpose() * (p_j - p_i) / s - delta;
  EXPECT_NEAR(r[0] * r[0] + r[1] * r[1], e.dot(cov.inverse() * e), 1e-12);
  EXPECT_GT(e.dot(cov.inverse() * e), 1.0);
}

TEST(PdrOdometryFactorWithBias, JacobiansMatchNumericDiffAtOrdinaryAndEdgePoints) {
  std::unique_ptr<ceres::CostFunction> cost(
      PdrOdometryFactorWithBias::Create(Eigen::Vector2d(0.6, 0.3), CorrelatedCovariance()));
  std::mt19937 rng(13);
  std::normal_distribution<double> normal(0.0, 10.0);
  std::uniform_real_distribution<double> bias(-kPi, kPi), scale(0.7, 1.3);
  for (int i = 0; i < 8; ++i) {
    const std::vector<double> p_i = {normal(rng), normal(rng)}, p_j = {normal(rng), normal(rng)};
    const std::vector<double> session = {bias(rng), scale(rng)};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i.data(), p_j.data(), session.data()});
  }
  // Bias next to +-pi and 0; scale 1 and a short-step 0.5 (the checker's
  // first steps in s are 0.32, so a smaller s would be probed across s = 0,
  // where the residual is not defined); no motion. At exactly +-pi some
  // entries are sin(pi) ~ 1e-16 on both sides, which the checker's relative
  // test cannot compare: see BiasOfPlusAndMinusPi.
  const double p_i[2] = {2.0, -3.0}, p_j[2] = {2.5, -2.0};
  for (const double b : {kPi - 1e-3, -kPi + 1e-3, 0.0}) {
    for (const double s : {0.5, 1.0}) {
      const double session[2] = {b, s};
      testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i, p_j, session});
      testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p_i, p_i, session});  // no motion
    }
  }
}

TEST(PdrOdometryFactorWithBias, BiasOfPlusAndMinusPi) {
  // R(-pi) = R(pi) = -I: r = L^T (-m / s - delta), dr/dp_j = -L^T / s = -dr/dp_i,
  // dr/db = -L^T R'(-b) m / s with R'(-pi) = [0, 1; -1, 0], dr/ds = L^T m / s^2.
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  const Eigen::Vector2d delta(0.6, 0.3);
  std::unique_ptr<ceres::CostFunction> cost(PdrOdometryFactorWithBias::Create(delta, cov));
  const Eigen::Matrix2d lt = SqrtInformationT(cov, "test");
  const double p_i[2] = {2.0, -3.0}, p_j[2] = {2.5, -2.0}, s = 0.8;
  const Eigen::Vector2d m(0.5, 1.0);
  Eigen::Matrix2d dr_dp_j = -lt / s, dr_dsession;
  Eigen::Matrix2d d_rot;
  d_rot << 0.0, 1.0, -1.0, 0.0;
  dr_dsession.col(0) = -lt * d_rot * m / s;
  dr_dsession.col(1) = lt * m / (s * s);
  const Eigen::Vector2d expected_r = lt * (-m / s - delta);
  for (const double b : {kPi, -kPi}) {
    const double session[2] = {b, s};
    const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j, session});
    ASSERT_TRUE(e.ok);
    for (int row = 0; row < 2; ++row) {
      EXPECT_NEAR(e.residuals[row], expected_r[row], 1e-12) << b;
      for (int col = 0; col < 2; ++col) {
        EXPECT_NEAR(e.J(0, row, col), -dr_dp_j(row, col), 1e-12) << b;
        EXPECT_NEAR(e.J(1, row, col), dr_dp_j(row, col), 1e-12) << b;
        EXPECT_NEAR(e.J(2, row, col), dr_dsession(row, col), 1e-12) << b;
      }
    }
  }
}

TEST(PdrOdometryFactorWithBias, JacobiansAtAHandComputedPoint) {
  // Identity covariance: r = R(-b) m / s - delta with m = p_j - p_i, so
  // dr/dp_j = R(-b) / s = -dr/dp_i, dr/db = -R'(-b) m / s, dr/ds = -R(-b) m / s^2.
  std::unique_ptr<ceres::CostFunction> cost(
      PdrOdometryFactorWithBias::Create(Eigen::Vector2d(1.0, 0.0), Eigen::Matrix2d::Identity()));
  const double p_i[2] = {0.0, 0.0}, p_j[2] = {0.0, 2.0}, session[2] = {kPi / 2.0, 2.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j, session});
  ASSERT_TRUE(e.ok);
  // R(-pi/2) / 2 = [0, 0.5; -0.5, 0].
  EXPECT_NEAR(e.J(1, 0, 0), 0.0, 1e-12);
  EXPECT_NEAR(e.J(1, 0, 1), 0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 1, 0), -0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 1, 1), 0.0, 1e-12);
  for (int row = 0; row < 2; ++row) {
    for (int col = 0; col < 2; ++col) EXPECT_EQ(e.J(0, row, col), -e.J(1, row, col));
  }
  // R'(-pi/2) = I, m = (0, 2): dr/db = (0, -1). R(-pi/2) m = (2, 0): dr/ds = (-0.5, 0).
  EXPECT_NEAR(e.J(2, 0, 0), 0.0, 1e-12);
  EXPECT_NEAR(e.J(2, 1, 0), -1.0, 1e-12);
  EXPECT_NEAR(e.J(2, 0, 1), -0.5, 1e-12);
  EXPECT_NEAR(e.J(2, 1, 1), 0.0, 1e-12);
}

TEST(PdrOdometryFactorWithBias, RejectsCovarianceThatIsNotPositiveDefinite) {
  for (const Eigen::Matrix2d& bad : CovariancesThatAreNotPositiveDefinite()) {
    EXPECT_THROW(PdrOdometryFactorWithBias(Eigen::Vector2d(1, 0), bad), std::invalid_argument)
        << bad;
  }
  EXPECT_NO_THROW(PdrOdometryFactorWithBias(Eigen::Vector2d(1, 0), CorrelatedCovariance()));
}

TEST(PdrOdometryFactor, CreatePassesDeltaAndCovariance) {
  Eigen::Matrix2d cov;
  cov << 4.0, 0.0, 0.0, 0.25;
  std::unique_ptr<ceres::CostFunction> cost(PdrOdometryFactor::Create(Eigen::Vector2d(2, 0), cov));
  const double p_i[2] = {1.0, 1.0}, p_j[2] = {4.0, 2.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], 0.5, 1e-12);
  EXPECT_NEAR(e.residuals[1], 2.0, 1e-12);
}

// PdrOdometryFactorWithDrift: the bias b + d_k, otherwise PdrOdometryFactorWithBias.

TEST(PdrOdometryFactorWithDrift, DriftAddsToTheSessionBias) {
  const Eigen::Matrix2d cov = CorrelatedCovariance();
  const Eigen::Vector2d delta(0.7, -0.2);
  const double p_i[2] = {-3.0, 5.0}, p_j[2] = {-1.9, 4.4};
  const PdrOdometryFactorWithDrift f(delta, cov);
  const PdrOdometryFactorWithBias g(delta, cov);
  for (const double d : {0.0, 0.3, -1.2}) {
    const double session[2] = {0.4, 1.3}, drift[1] = {d}, turned[2] = {0.4 + d, 1.3};
    double r[2], expected[2];
    ASSERT_TRUE(f(p_i, p_j, session, drift, r));
    ASSERT_TRUE(g(p_i, p_j, turned, expected));
    EXPECT_NEAR(r[0], expected[0], 1e-12) << d;
    EXPECT_NEAR(r[1], expected[1], 1e-12) << d;
  }
  // Hand-computed: a PDR step (1, 0) turned by b + d = pi/4 + pi/4 = pi/2 at
  // scale 1 is (0, 1) in the map; moving (0, 1) fits, (1, 0) is off by
  // R(-pi/2) (1, 0) - (1, 0) = (-1, -1), whitened by sigma 2 and 0.5.
  Eigen::Matrix2d diag;
  diag << 4.0, 0.0, 0.0, 0.25;
  const PdrOdometryFactorWithDrift h(Eigen::Vector2d(1.0, 0.0), diag);
  const double session[2] = {kPi / 4, 1.0}, drift[1] = {kPi / 4};
  const double a[2] = {0.0, 0.0}, up[2] = {0.0, 1.0}, east[2] = {1.0, 0.0};
  double r[2];
  ASSERT_TRUE(h(a, up, session, drift, r));
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 0.0, 1e-12);
  ASSERT_TRUE(h(a, east, session, drift, r));
  EXPECT_NEAR(r[0], -1.0 / 2.0, 1e-12);
  EXPECT_NEAR(r[1], -1.0 / 0.5, 1e-12);
}

TEST(PdrOdometryFactorWithDrift, JacobiansAtAHandComputedPoint) {
  // Identity covariance, b + d = pi/4 + pi/4 = pi/2, s = 2, m = p_j - p_i =
  // (0, 2): r = R(-pi/2) m / 2 - (1, 0) = (1, 0) - (1, 0) = 0.
  // dr/dp_j = R(-pi/2) / 2 = [0 0.5; -0.5 0] = -dr/dp_i;
  // With theta = b + d, r_x = (cos mx + sin my) / s - 1 and
  // r_y = (-sin mx + cos my) / s, so dr_x/db = dr_x/dd = (-sin mx + cos my) / s
  // = 0 and dr_y/db = dr_y/dd = (-cos mx - sin my) / s = -1;
  // dr/ds = -R(-pi/2) m / s^2 = -(2, 0) / 4 = (-0.5, 0).
  std::unique_ptr<ceres::CostFunction> cost(
      PdrOdometryFactorWithDrift::Create(Eigen::Vector2d(1.0, 0.0), Eigen::Matrix2d::Identity()));
  const double p_i[2] = {0.0, 0.0}, p_j[2] = {0.0, 2.0};
  const double session[2] = {kPi / 4.0, 2.0}, drift[1] = {kPi / 4.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p_i, p_j, session, drift});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.residuals[0], 0.0, 1e-12);
  EXPECT_NEAR(e.residuals[1], 0.0, 1e-12);
  const double dp_j[2][2] = {{0.0, 0.5}, {-0.5, 0.0}};
  for (int row = 0; row < 2; ++row) {
    for (int col = 0; col < 2; ++col) {
      EXPECT_NEAR(e.J(1, row, col), dp_j[row][col], 1e-12);
      EXPECT_NEAR(e.J(0, row, col), -dp_j[row][col], 1e-12);
    }
  }
  EXPECT_NEAR(e.J(2, 0, 0), 0.0, 1e-12);   // dr_x/db
  EXPECT_NEAR(e.J(2, 1, 0), -1.0, 1e-12);  // dr_y/db
  EXPECT_NEAR(e.J(2, 0, 1), -0.5, 1e-12);  // dr_x/ds
  EXPECT_NEAR(e.J(2, 1, 1), 0.0, 1e-12);   // dr_y/ds
  // The drift turns the walk exactly as the bias does: the same column.
  EXPECT_NEAR(e.J(3, 0, 0), 0.0, 1e-12);
  EXPECT_NEAR(e.J(3, 1, 0), -1.0, 1e-12);
  // Off the fit: m = (2, 0) at b + d = pi/2, s = 1 with sigma (2, 0.5):
  // R(-pi/2) (2, 0) = (0, -2); r = L^T ((0, -2) - (1, 0)) = (-1/2, -4);
  // dr/dd = L^T (-sin mx + cos my, -cos mx - sin my) = L^T (-2, 0) = (-1, 0).
  Eigen::Matrix2d cov;
  cov << 4.0, 0.0, 0.0, 0.25;
  std::unique_ptr<ceres::CostFunction> off(
      PdrOdometryFactorWithDrift::Create(Eigen::Vector2d(1.0, 0.0), cov));
  const double east[2] = {2.0, 0.0}, unit[2] = {kPi / 4.0, 1.0};
  const testing::CostEvaluation f = testing::EvaluateCost(*off, {p_i, east, unit, drift});
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.residuals[0], -0.5, 1e-12);
  EXPECT_NEAR(f.residuals[1], -4.0, 1e-12);
  EXPECT_NEAR(f.J(3, 0, 0), -1.0, 1e-12);
  EXPECT_NEAR(f.J(3, 1, 0), 0.0, 1e-12);
}

TEST(PdrOdometryFactorWithDrift, JacobiansMatchNumericDiffAtOrdinaryAndEdgePoints) {
  std::unique_ptr<ceres::CostFunction> cost(
      PdrOdometryFactorWithDrift::Create(Eigen::Vector2d(0.6, 0.3), CorrelatedCovariance()));
  std::mt19937 rng(14);
  std::normal_distribution<double> normal(0.0, 10.0);
  std::uniform_real_distribution<double> angle(-kPi / 2, kPi / 2), scale(0.7, 1.3);
  for (int i = 0; i < 8; ++i) {
    const std::vector<double> p_i = {normal(rng), normal(rng)}, p_j = {normal(rng), normal(rng)};
    const std::vector<double> session = {angle(rng), scale(rng)}, drift = {angle(rng)};
    testing::ExpectJacobiansMatchNumericDiff(
        cost.get(), {p_i.data(), p_j.data(), session.data(), drift.data()});
  }
  // No motion, and a drift of 0 (the checker's first step is then absolute).
  const double p[2] = {2.0, -3.0}, session[2] = {0.2, 1.0}, zero[1] = {0.0};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p, p, session, zero});
  const double q[2] = {2.5, -2.0};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {p, q, session, zero});
}

}  // namespace
}  // namespace iloc
