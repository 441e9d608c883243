#include "iloc/factors/whitening.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>

namespace iloc {
namespace {

TEST(SqrtInformationT, IsTheUpperTriangularSquareRootOfTheInverseCovariance) {
  Eigen::Matrix2d cov;
  cov << 2.0, 0.8, 0.8, 1.0;
  const Eigen::Matrix2d lt = SqrtInformationT(cov, "test");
  EXPECT_EQ(lt(1, 0), 0.0);
  EXPECT_GT(lt(0, 0), 0.0);
  EXPECT_GT(lt(1, 1), 0.0);
  EXPECT_TRUE((lt.transpose() * lt).isApprox(cov.inverse(), 1e-12)) << lt;
  // Diagonal: 1 / sigma.
  const Eigen::Matrix2d diag = SqrtInformationT(Eigen::Vector2d(4.0, 0.25).asDiagonal(), "test");
  EXPECT_NEAR(diag(0, 0), 0.5, 1e-12);
  EXPECT_NEAR(diag(1, 1), 2.0, 1e-12);
  EXPECT_NEAR(diag(0, 1), 0.0, 1e-12);
}

TEST(SqrtInformationT, ThrowsNamingTheCaller) {
  Eigen::Matrix2d indefinite, negative, nan;
  indefinite << 1.0, 2.0, 2.0, 1.0;
  negative << -1.0, 0.0, 0.0, -1.0;
  nan << 1.0, std::numeric_limits<double>::quiet_NaN(), 0.0, 1.0;
  for (const Eigen::Matrix2d& bad : {indefinite, negative, nan, Eigen::Matrix2d::Zero().eval()}) {
    try {
      SqrtInformationT(bad, "SomeFactor");
      ADD_FAILURE() << "no exception for\n" << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()), "SomeFactor: covariance is not symmetric positive definite");
    }
  }
}

TEST(WhitenXy, MultipliesByTheSqrtInformation) {
  Eigen::Matrix2d lt;
  lt << 2.0, -1.0, 0.0, 0.5;
  double r[2];
  WhitenXy(lt, 3.0, 4.0, r);
  EXPECT_EQ(r[0], 2.0 * 3.0 - 1.0 * 4.0);
  EXPECT_EQ(r[1], 0.5 * 4.0);
}

}  // namespace
}  // namespace iloc
