#include "iloc/core/angles.h"

#include <gtest/gtest.h>

namespace iloc {
namespace {

TEST(NormalizeAngle, WrapsIntoHalfOpenRange) {
  EXPECT_NEAR(NormalizeAngle(0.0), 0.0, 1e-15);
  EXPECT_NEAR(NormalizeAngle(3 * kPi / 2), -kPi / 2, 1e-12);
  EXPECT_NEAR(NormalizeAngle(-3 * kPi / 2), kPi / 2, 1e-12);
  EXPECT_NEAR(NormalizeAngle(kPi), -kPi, 1e-12);  // [-pi, pi)
  EXPECT_NEAR(NormalizeAngle(-kPi), -kPi, 1e-12);
  EXPECT_NEAR(NormalizeAngle(20 * kPi + 0.3), 0.3, 1e-9);
}

TEST(BearingToMapAngle, CardinalDirections) {
  // North (bearing 0) is +y: map angle pi/2. East (bearing 90) is +x: 0.
  EXPECT_NEAR(BearingToMapAngle(0.0), kPi / 2, 1e-12);
  EXPECT_NEAR(BearingToMapAngle(kPi / 2), 0.0, 1e-12);
  EXPECT_NEAR(BearingToMapAngle(kPi), -kPi / 2, 1e-12);
  EXPECT_NEAR(BearingToMapAngle(3 * kPi / 2), -kPi, 1e-12);
}

TEST(BearingToMapAngle, InverseOfMapAngleToBearing) {
  for (double b = -7.0; b < 7.0; b += 0.37) {
    EXPECT_NEAR(NormalizeAngle(MapAngleToBearing(BearingToMapAngle(b)) - b), 0.0, 1e-12) << b;
  }
}

}  // namespace
}  // namespace iloc
