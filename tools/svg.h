#pragma once
// SVG figures written by the project (no plotting dependency): a plot with
// data coordinates, nice axis ticks, lines, markers, covariance ellipses,
// heat-map cells and a legend. Used by `iloc report`.

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace iloc::tools {

/// printf of one number (here, in the report library, so that the tests
/// link it without the command line; commands.h declares it too).
std::string Fmt(const char* format, double v);

/// Closed interval of data values.
struct Span {
  double lo = 0, hi = 1;
  /// Grows to include v (NaN and inf ignored).
  void Include(double v);
  /// An empty span (lo > hi) until something is included.
  static Span Empty();
  bool empty() const { return !(lo <= hi); }
  /// Widened by `fraction` of its width on both sides; a point becomes a
  /// unit-wide span.
  Span Padded(double fraction) const;
};

/// About `count` round tick values (1, 2, 5 x 10^k steps) covering `s`.
std::vector<double> NiceTicks(Span s, int count);

/// Semi-axes (a >= b) and the angle of a (radians, from +x towards +y) of
/// the ellipse x^T C^-1 x = k2 for a 2x2 covariance C. 95 %: k2 = 5.991.
struct EllipseAxes {
  double a = 0, b = 0, angle_radians = 0;
};
EllipseAxes CovarianceEllipse(const Eigen::Matrix2d& covariance, double k2);

/// A perceptually ordered colour for t in [0, 1] (viridis), as "#rrggbb".
std::string Viridis(double t);

/// Text escaped for XML / HTML.
std::string XmlEscape(const std::string& text);

/// One figure. Data coordinates are mapped into the plot area; with
/// `equal_aspect` one metre is the same length along x and y (floor plans).
class SvgPlot {
 public:
  struct Options {
    double width_px = 560, height_px = 400;
    bool equal_aspect = false;
    bool log_x = false;       ///< x axis in log10 (x must be > 0)
    bool colour_bar = false;  ///< leave room for ColourBar() on the right
    std::string title, x_label, y_label;
    /// Unique within the page (names the plot's clip path).
    std::string id;
  };
  SvgPlot(Span x, Span y, const Options& options);

  /// A line through `points`; `tooltip` (hover text, a <title>) when given.
  void Polyline(const std::vector<Eigen::Vector2d>& points, const std::string& colour,
                double width_px = 1.5, const std::string& dash = "", double opacity = 1.0,
                const std::string& tooltip = "");
  /// A marker of radius r_px; `fill` "none" draws a ring.
  void Dot(const Eigen::Vector2d& p, double r_px, const std::string& fill,
           const std::string& stroke = "none", const std::string& tooltip = "");
  void Cross(const Eigen::Vector2d& p, double half_px, const std::string& colour);
  /// The ellipse x^T C^-1 x = k2 around `centre` (data units), lightly
  /// filled; with `dash` (an SVG dash array) a dashed outline, unfilled.
  void Ellipse(const Eigen::Vector2d& centre, const Eigen::Matrix2d& covariance, double k2,
               const std::string& colour, const std::string& dash = "");
  /// A filled rectangle between two data corners.
  void Cell(double x0, double y0, double x1, double y1, const std::string& fill,
            const std::string& tooltip = "");
  void Segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const std::string& colour,
               double width_px = 1.0);
  /// A line from `from` to `to` with an arrowhead (head_px long) whose tip
  /// stops `gap_px` short of `to` (room for a marker there).
  void Arrow(const Eigen::Vector2d& from, const Eigen::Vector2d& to, const std::string& colour,
             double width_px = 1.2, double head_px = 7, double gap_px = 0);
  /// A polygon: its rings (data units; even-odd, so the rings after the
  /// first cut holes).
  using Rings = std::vector<std::vector<Eigen::Vector2d>>;
  struct PolygonStyle {
    std::string fill = "none";
    double fill_opacity = 1.0;
    std::string stroke = "#888";
    double stroke_width_px = 0.6;
    double stroke_opacity = 1.0;
    std::string css_class;
  };
  /// Polygons in one group of `style`, each one <path> (of class
  /// `css_class` when given). Vertices closer than half a pixel to the last
  /// one drawn are left out; rings left with fewer than 3 are skipped.
  void Polygons(const std::vector<const Rings*>& polygons, const PolygonStyle& style);
  void Polygon(const Rings& rings, const PolygonStyle& style) { Polygons({&rings}, style); }
  void Label(const Eigen::Vector2d& p, const std::string& text, double size_px = 10,
             const std::string& colour = "#333");
  /// A line of text centred in the plot area (`<text class="message">`): a
  /// panel that has too little to draw says so.
  void Message(const std::string& text);
  /// A legend entry (drawn top right); `style`: "line", "dash", "dot", "box"
  /// (a filled swatch) or "cross".
  void Legend(const std::string& label, const std::string& colour, const std::string& style);
  /// A colour bar for Viridis from lo to hi, with a unit label.
  void ColourBar(double lo, double hi, const std::string& label);

  /// The finished <svg> element.
  std::string Svg() const;

  /// Data -> pixel.
  double Px(double x) const;
  double Py(double y) const;
  /// The data extent shown (as given; log10 for a log x axis).
  const Span& x_span() const { return x_; }
  const Span& y_span() const { return y_; }

 private:
  Span x_, y_;
  Options o_;
  double left_, top_, plot_w_, plot_h_;
  std::string body_;
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> legend_;
  bool colour_bar_ = false;
  double bar_lo_ = 0, bar_hi_ = 1;
  std::string bar_label_;
};

}  // namespace iloc::tools
