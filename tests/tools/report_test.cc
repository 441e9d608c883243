// The SVG primitives of the report: ticks, covariance ellipses, the plot's
// coordinate mapping and colours.

#include <gtest/gtest.h>

#include <cmath>

#include "svg.h"

namespace iloc::tools {
namespace {

TEST(Svg, NiceTicksAreRoundAndCoverTheSpan) {
  EXPECT_EQ(NiceTicks({0, 10}, 5), (std::vector<double>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(NiceTicks({-3.7, 12.2}, 4), (std::vector<double>{0, 5, 10}));
  const std::vector<double> small = NiceTicks({0.013, 0.041}, 3);
  ASSERT_EQ(small.size(), 3u);
  EXPECT_NEAR(small[0], 0.02, 1e-12);
  EXPECT_NEAR(small[2], 0.04, 1e-12);
  EXPECT_TRUE(NiceTicks({1, 1}, 4).empty());
  EXPECT_TRUE(NiceTicks(Span::Empty(), 4).empty());
}

TEST(Svg, DegenerateSpansGiveNoTicksAndNoNanInTheFigure) {
  // Too narrow for its magnitude (the loop would never advance), not finite.
  EXPECT_TRUE(NiceTicks({1e17, 1e17 + 32}, 5).empty());
  EXPECT_TRUE(NiceTicks({0, INFINITY}, 5).empty());
  EXPECT_LE(NiceTicks({0, 1}, 1000).size(), 1001u);
  SvgPlot p({0, INFINITY}, {NAN, 1}, {});
  p.Polyline({{0, 0}, {1e300, -1e300}, {NAN, 1}}, "#000");
  p.Dot({INFINITY, 0}, 2, "#000");
  p.Segment({0, 0}, {NAN, 0}, "#000");
  p.Cell(0, 0, INFINITY, 1, "#000");
  const std::string svg = p.Svg();
  EXPECT_EQ(svg.find("nan"), std::string::npos) << svg;
  EXPECT_EQ(svg.find("inf"), std::string::npos) << svg;
}

TEST(Svg, CovarianceEllipseHasTheChiSquareAxesAndTheMajorDirection) {
  const double k2 = 5.991;  // 95 %, 2 dof
  EllipseAxes e = CovarianceEllipse((Eigen::Matrix2d() << 4, 0, 0, 1).finished(), k2);
  EXPECT_NEAR(e.a, std::sqrt(k2 * 4), 1e-12);
  EXPECT_NEAR(e.b, std::sqrt(k2), 1e-12);
  EXPECT_NEAR(std::sin(e.angle_radians), 0.0, 1e-12);  // along x
  // Rotated by 30 degrees.
  const double t = 30 * M_PI / 180;
  Eigen::Matrix2d R;
  R << std::cos(t), -std::sin(t), std::sin(t), std::cos(t);
  e = CovarianceEllipse(R * Eigen::Vector2d(9, 0.25).asDiagonal() * R.transpose(), k2);
  EXPECT_NEAR(e.a, 3 * std::sqrt(k2), 1e-9);
  EXPECT_NEAR(e.b, 0.5 * std::sqrt(k2), 1e-9);
  EXPECT_NEAR(std::sin(2 * (e.angle_radians - t)), 0.0, 1e-9);  // the axis, either sign
  // A singular covariance: a line, not NaN.
  e = CovarianceEllipse((Eigen::Matrix2d() << 1, 1, 1, 1).finished(), 1);
  EXPECT_NEAR(e.a, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(e.b, 0.0, 1e-6);
}

TEST(Svg, EqualAspectPlotMapsAMetreToTheSameLengthOnBothAxes) {
  SvgPlot::Options o;
  o.width_px = 600;
  o.height_px = 400;
  o.equal_aspect = true;
  SvgPlot p({0, 100}, {0, 20}, o);
  const double sx = p.Px(10) - p.Px(0), sy = p.Py(0) - p.Py(10);  // y points down
  EXPECT_GT(sx, 0);
  EXPECT_NEAR(sx, sy, 1e-9);
  // Without it, each axis fills its side.
  o.equal_aspect = false;
  SvgPlot q({0, 100}, {0, 20}, o);
  EXPECT_GT(q.Py(0) - q.Py(10), 2 * (q.Px(10) - q.Px(0)));
}

TEST(Svg, ViridisEndsAndEscaping) {
  EXPECT_EQ(Viridis(0), "#440154");
  EXPECT_EQ(Viridis(1), "#fde725");
  EXPECT_EQ(Viridis(-3), Viridis(0));
  EXPECT_EQ(Viridis(NAN), Viridis(0));
  EXPECT_EQ(XmlEscape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
  SvgPlot p({0, 1}, {0, 1}, {});
  p.Label({0.5, 0.5}, "<script>");
  EXPECT_EQ(p.Svg().find("<script>"), std::string::npos);
}

}  // namespace
}  // namespace iloc::tools
