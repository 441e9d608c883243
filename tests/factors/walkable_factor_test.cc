#include "iloc/factors/walkable_factor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "jacobian_check.h"

namespace iloc {
namespace {

// A 20 m x 10 m floor with a 4 m x 4 m shop at x 8..12, y 3..7 (metres).
FloorPlan Plan() {
  FloorPlan p;
  p.width_m = 20;
  p.height_m = 10;
  p.outline = {{{{0, 0}, {20, 0}, {20, 10}, {0, 10}}}};
  p.obstacles = {{{{8, 3}, {12, 3}, {12, 7}, {8, 7}}}};
  return p;
}

TEST(WalkableFactor, ResidualIsTheDistanceToWalkableOverSigma) {
  const WalkableGrid grid(Plan(), 0.1, 5.0);
  const WalkableFactor f(grid, 0.5);
  double r = -1;
  const double corridor[2] = {4.0, 5.0};
  ASSERT_TRUE(f(corridor, &r));
  EXPECT_NEAR(r, 0.0, 1e-9);
  // 1.5 m into the shop from its west wall: 1.5 / 0.5 = 3.
  const double shop[2] = {9.5, 5.0};
  ASSERT_TRUE(f(shop, &r));
  EXPECT_NEAR(r, 3.0, 0.2);
  EXPECT_NEAR(r, grid.DistanceAt({9.5, 5.0}) / 0.5, 0.05);
  EXPECT_THROW(WalkableFactor(grid, 0.0), std::invalid_argument);
  EXPECT_THROW(WalkableFactor(grid, std::numeric_limits<double>::infinity()),
               std::invalid_argument);
}

// Beyond the grid's margin the distance is held at its edge value: finite,
// and no gradient (a pose that far out is not pulled back by this factor).
TEST(WalkableFactor, BeyondTheMarginTheResidualIsHeldAndGivesNoPull) {
  const WalkableGrid grid(Plan(), 0.1, 5.0);
  std::unique_ptr<ceres::CostFunction> cost(WalkableFactor::Create(grid, 0.5));
  double r_far = 0, r_farther = 0, J[2] = {1, 1};
  double* jac[1] = {J};
  const double far[2] = {-40.0, 5.0}, farther[2] = {-400.0, 5.0};
  const double* p_far[1] = {far};
  const double* p_farther[1] = {farther};
  ASSERT_TRUE(cost->Evaluate(p_far, &r_far, jac));
  ASSERT_TRUE(cost->Evaluate(p_farther, &r_farther, nullptr));
  EXPECT_TRUE(std::isfinite(r_far));
  EXPECT_NEAR(r_far, r_farther, 1e-9);
  EXPECT_NEAR(r_far, 5.0 / 0.5, 0.5);  // the margin's 5 m, in sigmas
  EXPECT_EQ(J[0], 0.0);
  EXPECT_EQ(J[1], 0.0);
}

TEST(WalkableFactor, JacobianMatchesNumericDiffAndPointsOut) {
  const WalkableGrid grid(Plan(), 0.1, 5.0);
  std::unique_ptr<ceres::CostFunction> cost(WalkableFactor::Create(grid, 0.5));
  // Inside the shop, off the cell centres and away from the ridge.
  const double xy[2] = {9.03, 4.47};
  // (The field is smooth within a cell: differentiate with millimetre steps.)
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {xy}, 1e-6, 1e-4);
  double r = 0, J[2];
  double* jac[1] = {J};
  const double* params[1] = {xy};
  ASSERT_TRUE(cost->Evaluate(params, &r, jac));
  // The nearest walkable place is the west wall (x = 8): the residual grows
  // going east, into the shop.
  EXPECT_NEAR(J[0], 1.0 / 0.5, 0.2);
  EXPECT_NEAR(J[1], 0.0, 0.2);
  // Outside the outline, beyond the west edge.
  const double out[2] = {-2.03, 5.01};
  testing::ExpectJacobiansMatchNumericDiff(cost.get(), {out}, 1e-6, 1e-4);
}

}  // namespace
}  // namespace iloc
