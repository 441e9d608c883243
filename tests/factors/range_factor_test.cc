#include "iloc/factors/range_factor.h"
#include "iloc/radio/path_loss.h"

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

// d = |(4, 6) - (1, 2)| = |(3, 4)| = 5 m.
constexpr double kPose[2] = {4.0, 6.0}, kLandmark[2] = {1.0, 2.0};

// An ordinary range: landmark within 5 m of the origin, pose 2-20 m from it.
struct Geometry {
  double pose[2], landmark[2];
};

Geometry RandomGeometry(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-5.0, 5.0), d(2.0, 20.0), angle(-3.14159, 3.14159);
  Geometry g;
  g.landmark[0] = u(rng);
  g.landmark[1] = u(rng);
  const double dist = d(rng), theta = angle(rng);
  g.pose[0] = g.landmark[0] + dist * std::cos(theta);
  g.pose[1] = g.landmark[1] + dist * std::sin(theta);
  return g;
}

TEST(RangeFactor, RefusesASigmaOrRangeThatIsNotAMeasurement) {
  for (const double sigma : {0.0, -0.5, std::nan(""), kInf}) {
    EXPECT_THROW(RangeFactor(5.0, sigma), std::invalid_argument) << sigma;
    EXPECT_THROW(CalibratedRangeFactor(5.0, sigma), std::invalid_argument) << sigma;
  }
  EXPECT_THROW(RangeFactor(std::nan(""), 0.5), std::invalid_argument);
  EXPECT_THROW(CalibratedRangeFactor(kInf, 0.5), std::invalid_argument);
  EXPECT_NO_THROW(RangeFactor(5.0, 0.5));
}

TEST(RangeFactor, ResidualAtAHandComputedPoint) {
  double r = 1.0;
  ASSERT_TRUE(RangeFactor(5.0, 0.5)(kPose, kLandmark, &r));
  EXPECT_NEAR(r, 0.0, 1e-12);
  ASSERT_TRUE(RangeFactor(7.0, 0.5)(kPose, kLandmark, &r));
  EXPECT_NEAR(r, (7.0 - 5.0) / 0.5, 1e-12);
  ASSERT_TRUE(RangeFactor(4.0, 0.5)(kPose, kLandmark, &r));
  EXPECT_NEAR(r, (4.0 - 5.0) / 0.5, 1e-12);
  // Symmetric in pose and landmark.
  ASSERT_TRUE(RangeFactor(4.0, 0.5)(kLandmark, kPose, &r));
  EXPECT_NEAR(r, -2.0, 1e-12);
}

TEST(RangeFactor, ResidualScalesWithInverseSigma) {
  double r1 = 0, r2 = 0, r4 = 0;
  ASSERT_TRUE(RangeFactor(9.0, 1.0)(kPose, kLandmark, &r1));
  ASSERT_TRUE(RangeFactor(9.0, 2.0)(kPose, kLandmark, &r2));
  ASSERT_TRUE(RangeFactor(9.0, 4.0)(kPose, kLandmark, &r4));
  EXPECT_NEAR(r1, 4.0, 1e-12);
  EXPECT_NEAR(r2, 2.0, 1e-12);
  EXPECT_NEAR(r4, 1.0, 1e-12);
}

TEST(RangeFactor, JacobiansMatchNumericDiffAtOrdinaryNearAndFarPoints) {
  std::unique_ptr<ceres::CostFunction> cost(RangeFactor::Create(12.0, 0.7));
  std::mt19937 rng(31);
  for (int i = 0; i < 8; ++i) {
    const Geometry g = RandomGeometry(rng);
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {g.pose, g.landmark});
  }
  // Near the origin, so that the checker's Ridders steps (at least 0.32 m at
  // first) do not reach the floor: d = 0.5 m, above the 0.1 m floor.
  const double near_landmark[2] = {-0.3, 0.2}, near_pose[2] = {-0.3 + 0.3, 0.2 - 0.4};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {near_pose, near_landmark});
  const double landmark[2] = {-5.0, 8.0}, far_pose[2] = {-5.0 - 300.0, 8.0 + 400.0};  // 500 m
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {far_pose, landmark});
}

TEST(RangeFactor, JacobianIsTheUnitVectorOverSigma) {
  std::unique_ptr<ceres::CostFunction> cost(RangeFactor::Create(7.0, 0.5));
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {kPose, kLandmark});
  ASSERT_TRUE(e.ok);
  // r = (range - d) / sigma, dd/dpose = (3, 4) / 5.
  EXPECT_NEAR(e.J(0, 0, 0), -0.6 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(0, 0, 1), -0.8 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 0, 0), 0.6 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 0, 1), 0.8 / 0.5, 1e-12);
}

TEST(RangeFactor, FiniteWithThePoseOnTheLandmark) {
  std::unique_ptr<ceres::CostFunction> cost(RangeFactor::Create(2.0, 0.5));
  const double p[2] = {3.0, -1.0};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p, p});
  ASSERT_TRUE(e.ok);
  EXPECT_TRUE(e.AllFinite());
  EXPECT_NEAR(e.residuals[0], (2.0 - kMinDistanceM) / 0.5, 1e-12);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(e.J(0, 0, c), 0.0);
    EXPECT_EQ(e.J(1, 0, c), 0.0);
  }
}

TEST(CalibratedRangeFactor, ResidualAtAHandComputedPoint) {
  double r = 1.0;
  const double identity[2] = {1.0, 0.0};
  ASSERT_TRUE(CalibratedRangeFactor(5.0, 0.5)(kPose, kLandmark, identity, &r));
  EXPECT_NEAR(r, 0.0, 1e-12);
  // scale 1.1, offset 0.3 m: predicted 1.1 * 5 + 0.3 = 5.8 m.
  const double calibration[2] = {1.1, 0.3};
  ASSERT_TRUE(CalibratedRangeFactor(7.0, 0.5)(kPose, kLandmark, calibration, &r));
  EXPECT_NEAR(r, (7.0 - 5.8) / 0.5, 1e-12);
  // scale 0: the prediction is the offset alone.
  const double offset_only[2] = {0.0, 2.0};
  ASSERT_TRUE(CalibratedRangeFactor(7.0, 0.5)(kPose, kLandmark, offset_only, &r));
  EXPECT_NEAR(r, (7.0 - 2.0) / 0.5, 1e-12);
}

TEST(CalibratedRangeFactor, IdentityCalibrationAgreesWithRangeFactor) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-30.0, 30.0);
  const double identity[2] = {1.0, 0.0};
  for (int i = 0; i < 10; ++i) {
    const double pose[2] = {u(rng), u(rng)}, landmark[2] = {u(rng), u(rng)};
    const double range = std::abs(u(rng)), sigma = 0.1 + std::abs(u(rng)) / 10.0;
    double expected = 0, actual = 0;
    ASSERT_TRUE(RangeFactor(range, sigma)(pose, landmark, &expected));
    ASSERT_TRUE(CalibratedRangeFactor(range, sigma)(pose, landmark, identity, &actual));
    EXPECT_NEAR(actual, expected, 1e-12);
  }
}

TEST(CalibratedRangeFactor, ResidualScalesWithInverseSigma) {
  const double calibration[2] = {1.2, -1.0};  // predicts 5 m
  double r1 = 0, r2 = 0, r4 = 0;
  ASSERT_TRUE(CalibratedRangeFactor(9.0, 1.0)(kPose, kLandmark, calibration, &r1));
  ASSERT_TRUE(CalibratedRangeFactor(9.0, 2.0)(kPose, kLandmark, calibration, &r2));
  ASSERT_TRUE(CalibratedRangeFactor(9.0, 4.0)(kPose, kLandmark, calibration, &r4));
  EXPECT_NEAR(r1, 4.0, 1e-12);
  EXPECT_NEAR(r2, 2.0, 1e-12);
  EXPECT_NEAR(r4, 1.0, 1e-12);
}

TEST(CalibratedRangeFactor, JacobiansMatchNumericDiffAtOrdinaryAndEdgePoints) {
  std::unique_ptr<ceres::CostFunction> cost(CalibratedRangeFactor::Create(12.0, 0.7));
  std::mt19937 rng(32);
  std::uniform_real_distribution<double> scale(0.8, 1.2), offset(-2.0, 2.0);
  for (int i = 0; i < 8; ++i) {
    const Geometry g = RandomGeometry(rng);
    const double calibration[2] = {scale(rng), offset(rng)};
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {g.pose, g.landmark, calibration});
  }
  const double calibration[2] = {0.9, 0.4}, zero_scale[2] = {0.0, 0.4};
  const double near_landmark[2] = {-0.3, 0.2}, near_pose[2] = {-0.3 - 0.4, 0.2 + 0.3};  // 0.5 m
  const double landmark[2] = {-5.0, 8.0}, far_pose[2] = {-5.0 - 300.0, 8.0 + 400.0};    // 500 m
  for (const double* c : {calibration, zero_scale}) {
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {near_pose, near_landmark, c});
    testing::ExpectJacobiansMatchNumericDiff(cost.get(), {far_pose, landmark, c});
  }
}

TEST(CalibratedRangeFactor, JacobiansAtAHandComputedPoint) {
  std::unique_ptr<ceres::CostFunction> cost(CalibratedRangeFactor::Create(7.0, 0.5));
  const double calibration[2] = {2.0, 0.3};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {kPose, kLandmark, calibration});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.J(0, 0, 0), -2.0 * 0.6 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(0, 0, 1), -2.0 * 0.8 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 0, 0), 2.0 * 0.6 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(1, 0, 1), 2.0 * 0.8 / 0.5, 1e-12);
  EXPECT_NEAR(e.J(2, 0, 0), -5.0 / 0.5, 1e-12);  // -d / sigma
  EXPECT_NEAR(e.J(2, 0, 1), -1.0 / 0.5, 1e-12);
  // With scale 0 the positions have no influence.
  const double zero_scale[2] = {0.0, 0.3};
  const testing::CostEvaluation z = testing::EvaluateCost(*cost, {kPose, kLandmark, zero_scale});
  ASSERT_TRUE(z.ok);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(z.J(0, 0, c), 0.0);
    EXPECT_EQ(z.J(1, 0, c), 0.0);
  }
  EXPECT_NEAR(z.J(2, 0, 0), -5.0 / 0.5, 1e-12);
}

TEST(CalibratedRangeFactor, FiniteWithThePoseOnTheLandmark) {
  std::unique_ptr<ceres::CostFunction> cost(CalibratedRangeFactor::Create(2.0, 0.5));
  const double p[2] = {3.0, -1.0}, calibration[2] = {1.5, 0.2};
  const testing::CostEvaluation e = testing::EvaluateCost(*cost, {p, p, calibration});
  ASSERT_TRUE(e.ok);
  EXPECT_TRUE(e.AllFinite());
  EXPECT_NEAR(e.residuals[0], (2.0 - (1.5 * kMinDistanceM + 0.2)) / 0.5, 1e-12);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(e.J(0, 0, c), 0.0);
    EXPECT_EQ(e.J(1, 0, c), 0.0);
  }
  EXPECT_NEAR(e.J(2, 0, 0), -kMinDistanceM / 0.5, 1e-12);
  EXPECT_NEAR(e.J(2, 0, 1), -1.0 / 0.5, 1e-12);
}

}  // namespace
}  // namespace iloc
