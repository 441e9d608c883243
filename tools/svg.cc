#include "svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/Eigenvalues>

namespace iloc::tools {

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f", v);
  return buf;
}

std::string TickText(double v, double step) {
  char buf[32];
  if (std::abs(v) < 1e-9 * std::max(1.0, step)) v = 0;
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

}  // namespace

void Span::Include(double v) {
  if (!std::isfinite(v)) return;
  lo = std::min(lo, v);
  hi = std::max(hi, v);
}

Span Span::Empty() {
  return {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
}

Span Span::Padded(double fraction) const {
  if (empty()) return {0, 1};
  if (hi - lo <= 0) return {lo - 0.5, hi + 0.5};
  const double pad = (hi - lo) * fraction;
  return {lo - pad, hi + pad};
}

std::vector<double> NiceTicks(Span s, int count) {
  std::vector<double> ticks;
  if (s.empty() || !(s.hi > s.lo) || count < 1 || !std::isfinite(s.lo) || !std::isfinite(s.hi) ||
      !std::isfinite(s.hi - s.lo)) {
    return ticks;
  }
  // A span too narrow for its magnitude has no representable steps.
  if (s.hi - s.lo < 1e-9 * std::max(std::abs(s.lo), std::abs(s.hi))) return ticks;
  const double raw = (s.hi - s.lo) / count;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  const double first = std::ceil(s.lo / step - 1e-9);
  for (int k = 0; k <= 4 * count + 4; ++k) {  // bounded: at most a few per count
    const double v = (first + k) * step;
    if (v > s.hi + 1e-9 * step) break;
    ticks.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  }
  return ticks;
}

EllipseAxes CovarianceEllipse(const Eigen::Matrix2d& c, double k2) {
  const Eigen::Matrix2d sym = 0.5 * (c + c.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(sym);
  const Eigen::Vector2d ev = es.eigenvalues().cwiseMax(0.0);  // ascending
  EllipseAxes e;
  e.a = std::sqrt(k2 * ev(1));
  e.b = std::sqrt(k2 * ev(0));
  const Eigen::Vector2d major = es.eigenvectors().col(1);
  e.angle_radians = std::atan2(major.y(), major.x());
  return e;
}

std::string Viridis(double t) {
  // Eleven samples of matplotlib's viridis, linearly interpolated.
  static const double k[11][3] = {{68, 1, 84},    {72, 36, 117},  {65, 68, 135},  {53, 95, 141},
                                  {42, 120, 142}, {33, 145, 140}, {34, 168, 132}, {68, 191, 112},
                                  {122, 209, 81}, {189, 223, 38}, {253, 231, 37}};
  if (!std::isfinite(t)) t = 0;
  t = std::clamp(t, 0.0, 1.0) * 10.0;
  const int i = std::min(9, static_cast<int>(t));
  const double f = t - i;
  char buf[8];
  std::snprintf(buf, sizeof(buf), "#%02x%02x%02x",
                static_cast<int>(std::lround(k[i][0] + f * (k[i + 1][0] - k[i][0]))),
                static_cast<int>(std::lround(k[i][1] + f * (k[i + 1][1] - k[i][1]))),
                static_cast<int>(std::lround(k[i][2] + f * (k[i + 1][2] - k[i][2]))));
  return buf;
}

std::string XmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

SvgPlot::SvgPlot(Span x, Span y, const Options& o) : x_(x), y_(y), o_(o) {
  for (Span* s : {&x_, &y_}) {  // nothing drawable from a span that is not finite
    if (!std::isfinite(s->lo) || !std::isfinite(s->hi) || !std::isfinite(s->hi - s->lo) ||
        s->empty()) {
      *s = {0, 1};
    }
  }
  if (o_.log_x) {
    x_.lo = std::log10(std::max(x_.lo, 1e-6));
    x_.hi = std::log10(std::max(x_.hi, 1e-6));
  }
  if (!(x_.hi > x_.lo)) x_ = {x_.lo - 0.5, x_.lo + 0.5};
  if (!(y_.hi > y_.lo)) y_ = {y_.lo - 0.5, y_.lo + 0.5};
  left_ = 58;
  top_ = o_.title.empty() ? 12 : 30;
  plot_w_ = o_.width_px - left_ - (o_.colour_bar ? 56 : 16);
  plot_h_ = o_.height_px - top_ - 44;
  if (o_.equal_aspect) {
    // Shrink one side so that a metre is as long on both axes.
    const double sx = plot_w_ / (x_.hi - x_.lo), sy = plot_h_ / (y_.hi - y_.lo);
    if (sx > sy) {
      plot_w_ = sy * (x_.hi - x_.lo);
    } else {
      plot_h_ = sx * (y_.hi - y_.lo);
    }
    // The figure shrinks with the plot: no empty band below or beside it.
    o_.width_px = left_ + plot_w_ + (o_.colour_bar ? 56 : 16);
    o_.height_px = top_ + plot_h_ + 44;
  }
}

double SvgPlot::Px(double x) const {
  if (o_.log_x) x = std::log10(std::max(x, 1e-6));
  return left_ + (x - x_.lo) / (x_.hi - x_.lo) * plot_w_;
}

double SvgPlot::Py(double y) const { return top_ + (y_.hi - y) / (y_.hi - y_.lo) * plot_h_; }

void SvgPlot::Polyline(const std::vector<Eigen::Vector2d>& points, const std::string& colour,
                       double width_px, const std::string& dash, double opacity,
                       const std::string& tooltip) {
  if (points.empty()) return;
  std::string pts;
  pts.reserve(points.size() * 12);
  for (const Eigen::Vector2d& p : points) {
    const double px = Px(p.x()), py = Py(p.y());
    if (!std::isfinite(px) || !std::isfinite(py)) continue;
    pts += Num(px) + "," + Num(py) + " ";
  }
  char op[16];
  std::snprintf(op, sizeof(op), "%.2f", opacity);
  body_ += "<polyline fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"" + Num(width_px) +
           "\"" + (dash.empty() ? "" : " stroke-dasharray=\"" + dash + "\"") +
           (opacity < 1 ? " stroke-opacity=\"" + std::string(op) + "\"" : "") + " points=\"" + pts +
           "\"" +
           (tooltip.empty() ? "/>\n" : "><title>" + XmlEscape(tooltip) + "</title></polyline>\n");
}

void SvgPlot::Dot(const Eigen::Vector2d& p, double r_px, const std::string& fill,
                  const std::string& stroke, const std::string& tooltip) {
  if (!std::isfinite(Px(p.x())) || !std::isfinite(Py(p.y()))) return;
  body_ += "<circle cx=\"" + Num(Px(p.x())) + "\" cy=\"" + Num(Py(p.y())) + "\" r=\"" + Num(r_px) +
           "\" fill=\"" + fill + "\" stroke=\"" + stroke + "\" stroke-width=\"0.7\"";
  body_ += tooltip.empty() ? "/>\n" : "><title>" + XmlEscape(tooltip) + "</title></circle>\n";
}

void SvgPlot::Cross(const Eigen::Vector2d& p, double h, const std::string& colour) {
  if (!std::isfinite(Px(p.x())) || !std::isfinite(Py(p.y()))) return;
  const double x = Px(p.x()), y = Py(p.y());
  body_ += "<path d=\"M" + Num(x - h) + " " + Num(y - h) + "L" + Num(x + h) + " " + Num(y + h) +
           "M" + Num(x - h) + " " + Num(y + h) + "L" + Num(x + h) + " " + Num(y - h) +
           "\" stroke=\"" + colour + "\" stroke-width=\"1.5\"/>\n";
}

void SvgPlot::Ellipse(const Eigen::Vector2d& centre, const Eigen::Matrix2d& covariance, double k2,
                      const std::string& colour, const std::string& dash) {
  if (!std::isfinite(Px(centre.x())) || !std::isfinite(Py(centre.y())) || !covariance.allFinite()) {
    return;
  }
  const EllipseAxes e = CovarianceEllipse(covariance, k2);
  // Pixels per metre along each axis (equal when equal_aspect).
  const double sx = plot_w_ / (x_.hi - x_.lo), sy = plot_h_ / (y_.hi - y_.lo);
  const double deg = -e.angle_radians * 180.0 / 3.14159265358979323846;  // y points down
  body_ += "<ellipse cx=\"0\" cy=\"0\" rx=\"" + Num(std::max(0.5, e.a * sx)) + "\" ry=\"" +
           Num(std::max(0.5, e.b * sy)) + "\" transform=\"translate(" + Num(Px(centre.x())) + " " +
           Num(Py(centre.y())) + ") rotate(" + Num(deg) + ")\" " +
           (dash.empty() ? "fill=\"" + colour + "\" fill-opacity=\"0.12\""
                         : "fill=\"none\" stroke-dasharray=\"" + dash + "\"") +
           " stroke=\"" + colour + "\" stroke-width=\"1\"/>\n";
}

void SvgPlot::Cell(double x0, double y0, double x1, double y1, const std::string& fill,
                   const std::string& tooltip) {
  if (!std::isfinite(Px(x0)) || !std::isfinite(Px(x1)) || !std::isfinite(Py(y0)) ||
      !std::isfinite(Py(y1))) {
    return;
  }
  const double px0 = Px(std::min(x0, x1)), px1 = Px(std::max(x0, x1));
  const double py0 = Py(std::max(y0, y1)), py1 = Py(std::min(y0, y1));
  body_ += "<rect x=\"" + Num(px0) + "\" y=\"" + Num(py0) + "\" width=\"" +
           Num(std::max(0.5, px1 - px0 + 0.3)) + "\" height=\"" +
           Num(std::max(0.5, py1 - py0 + 0.3)) + "\" fill=\"" + fill + "\"";
  body_ += tooltip.empty() ? "/>\n" : "><title>" + XmlEscape(tooltip) + "</title></rect>\n";
}

void SvgPlot::Segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const std::string& colour,
                      double width_px) {
  if (!std::isfinite(Px(a.x()) + Py(a.y()) + Px(b.x()) + Py(b.y()))) return;
  body_ += "<line x1=\"" + Num(Px(a.x())) + "\" y1=\"" + Num(Py(a.y())) + "\" x2=\"" +
           Num(Px(b.x())) + "\" y2=\"" + Num(Py(b.y())) + "\" stroke=\"" + colour +
           "\" stroke-width=\"" + Num(width_px) + "\"/>\n";
}

void SvgPlot::Arrow(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                    const std::string& colour, double width_px, double head_px, double gap_px) {
  const double x0 = Px(from.x()), y0 = Py(from.y());
  double x1 = Px(to.x()), y1 = Py(to.y());
  if (!std::isfinite(x0 + y0 + x1 + y1)) return;
  const double full = std::hypot(x1 - x0, y1 - y0);
  if (gap_px > 0 && full > 2 * gap_px) {
    x1 -= gap_px * (x1 - x0) / full;
    y1 -= gap_px * (y1 - y0) / full;
  }
  const double len = std::hypot(x1 - x0, y1 - y0);
  // The head no longer than the shaft; a zero-length arrow is a dot.
  const double h = std::min(head_px, 0.8 * len);
  if (!(h > 0.5)) {
    Dot(to, width_px, colour);
    return;
  }
  const double ux = (x1 - x0) / len, uy = (y1 - y0) / len;
  const double bx = x1 - h * ux, by = y1 - h * uy;  // the head's base
  const double w = 0.45 * h;
  body_ += "<line x1=\"" + Num(x0) + "\" y1=\"" + Num(y0) + "\" x2=\"" + Num(bx) + "\" y2=\"" +
           Num(by) + "\" stroke=\"" + colour + "\" stroke-width=\"" + Num(width_px) + "\"/>\n";
  body_ += "<path d=\"M" + Num(x1) + " " + Num(y1) + "L" + Num(bx - w * uy) + " " +
           Num(by + w * ux) + "L" + Num(bx + w * uy) + " " + Num(by - w * ux) + "Z\" fill=\"" +
           colour + "\"/>\n";
}

void SvgPlot::Polygons(const std::vector<const Rings*>& polygons, const PolygonStyle& st) {
  std::string paths;
  const std::string tag =
      st.css_class.empty() ? "<path d=\"" : "<path class=\"" + XmlEscape(st.css_class) + "\" d=\"";
  for (const Rings* rings : polygons) {
    std::string d;
    for (const auto& ring : *rings) {
      std::string r;
      std::size_t n = 0;
      double lx = 0, ly = 0;
      for (const Eigen::Vector2d& p : ring) {
        const double px = Px(p.x()), py = Py(p.y());
        if (!std::isfinite(px) || !std::isfinite(py)) continue;
        if (n > 0 && std::abs(px - lx) < 0.5 && std::abs(py - ly) < 0.5) continue;
        // After M, further pairs are lines (implicit lineto).
        r += (n++ == 0 ? "M" : " ") + Num(px) + " " + Num(py);
        lx = px;
        ly = py;
      }
      if (n >= 3) d += r + "Z";
    }
    if (!d.empty()) paths += tag + d + "\"/>\n";
  }
  if (paths.empty()) return;
  char op[48];
  body_ += "<g fill-rule=\"evenodd\" fill=\"" + st.fill + "\"";
  if (st.fill != "none" && st.fill_opacity < 1) {
    std::snprintf(op, sizeof(op), " fill-opacity=\"%.2f\"", std::max(0.0, st.fill_opacity));
    body_ += op;
  }
  body_ += " stroke=\"" + st.stroke + "\"";
  if (st.stroke != "none") {
    body_ += " stroke-width=\"" + Num(st.stroke_width_px) + "\"";
    if (st.stroke_opacity < 1) {
      std::snprintf(op, sizeof(op), " stroke-opacity=\"%.2f\"", std::max(0.0, st.stroke_opacity));
      body_ += op;
    }
  }
  body_ += ">\n" + paths + "</g>\n";
}

void SvgPlot::Label(const Eigen::Vector2d& p, const std::string& text, double size_px,
                    const std::string& colour) {
  if (!std::isfinite(Px(p.x()) + Py(p.y()))) return;
  body_ += "<text x=\"" + Num(Px(p.x()) + 4) + "\" y=\"" + Num(Py(p.y()) - 4) + "\" font-size=\"" +
           Num(size_px) + "\" fill=\"" + colour + "\">" + XmlEscape(text) + "</text>\n";
}

void SvgPlot::Message(const std::string& text) {
  body_ += "<text class=\"message\" x=\"" + Num(left_ + plot_w_ / 2) + "\" y=\"" +
           Num(top_ + plot_h_ / 2) +
           "\" font-size=\"12\" fill=\"#8a4b00\" text-anchor=\"middle\">" + XmlEscape(text) +
           "</text>\n";
}

void SvgPlot::Legend(const std::string& label, const std::string& colour,
                     const std::string& style) {
  legend_.push_back({label, {colour, style}});
}

void SvgPlot::ColourBar(double lo, double hi, const std::string& label) {
  colour_bar_ = true;
  bar_lo_ = lo;
  bar_hi_ = hi;
  bar_label_ = label;
}

std::string SvgPlot::Svg() const {
  const double w = o_.width_px, h = o_.height_px;
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + Num(w) + "\" height=\"" +
                  Num(h) + "\" viewBox=\"0 0 " + Num(w) + " " + Num(h) +
                  "\" font-family=\"sans-serif\">\n";
  if (!o_.title.empty()) {
    s += "<text x=\"" + Num(left_) + "\" y=\"18\" font-size=\"13\" font-weight=\"bold\">" +
         XmlEscape(o_.title) + "</text>\n";
  }
  // Grid and ticks.
  const int nx = std::max(2, static_cast<int>(plot_w_ / 80)),
            ny = std::max(2, static_cast<int>(plot_h_ / 50));
  std::string axes;
  for (double t : NiceTicks(x_, nx)) {
    const double px = left_ + (t - x_.lo) / (x_.hi - x_.lo) * plot_w_;
    const double step =
        NiceTicks(x_, nx).size() > 1 ? NiceTicks(x_, nx)[1] - NiceTicks(x_, nx)[0] : 1;
    const std::string text =
        o_.log_x ? TickText(std::pow(10.0, t), std::pow(10.0, t) / 10) : TickText(t, step);
    axes += "<line x1=\"" + Num(px) + "\" y1=\"" + Num(top_) + "\" x2=\"" + Num(px) + "\" y2=\"" +
            Num(top_ + plot_h_) + "\" stroke=\"#e4e4e4\"/>\n";
    axes += "<text x=\"" + Num(px) + "\" y=\"" + Num(top_ + plot_h_ + 14) +
            "\" font-size=\"10\" text-anchor=\"middle\">" + text + "</text>\n";
  }
  const std::vector<double> yt = NiceTicks(y_, ny);
  for (double t : yt) {
    const double py = top_ + (y_.hi - t) / (y_.hi - y_.lo) * plot_h_;
    axes += "<line x1=\"" + Num(left_) + "\" y1=\"" + Num(py) + "\" x2=\"" + Num(left_ + plot_w_) +
            "\" y2=\"" + Num(py) + "\" stroke=\"#e4e4e4\"/>\n";
    axes += "<text x=\"" + Num(left_ - 4) + "\" y=\"" + Num(py + 3) +
            "\" font-size=\"10\" text-anchor=\"end\">" +
            TickText(t, yt.size() > 1 ? yt[1] - yt[0] : 1) + "</text>\n";
  }
  s += axes;
  s += "<rect x=\"" + Num(left_) + "\" y=\"" + Num(top_) + "\" width=\"" + Num(plot_w_) +
       "\" height=\"" + Num(plot_h_) + "\" fill=\"none\" stroke=\"#888\"/>\n";
  // The data, clipped to the plot area.
  const std::string clip = o_.id.empty() ? "clip" : o_.id;
  s += "<clipPath id=\"" + clip + "\"><rect x=\"" + Num(left_) + "\" y=\"" + Num(top_) +
       "\" width=\"" + Num(plot_w_) + "\" height=\"" + Num(plot_h_) + "\"/></clipPath>\n";
  s += "<g clip-path=\"url(#" + clip + ")\">\n" + body_ + "</g>\n";
  s += "<text x=\"" + Num(left_ + plot_w_ / 2) + "\" y=\"" + Num(top_ + plot_h_ + 32) +
       "\" font-size=\"11\" text-anchor=\"middle\">" + XmlEscape(o_.x_label) + "</text>\n";
  s += "<text transform=\"translate(14 " + Num(top_ + plot_h_ / 2) +
       ") rotate(-90)\" font-size=\"11\" text-anchor=\"middle\">" + XmlEscape(o_.y_label) +
       "</text>\n";
  // Legend, top right inside the plot.
  double ly = top_ + 14;
  for (const auto& [label, cs] : legend_) {
    const double lx = left_ + plot_w_ - 150;
    s += "<rect x=\"" + Num(lx - 4) + "\" y=\"" + Num(ly - 10) +
         "\" width=\"152\" height=\"15\" fill=\"white\" fill-opacity=\"0.8\"/>\n";
    if (cs.second == "dot") {
      s += "<circle cx=\"" + Num(lx + 9) + "\" cy=\"" + Num(ly - 3) + "\" r=\"4\" fill=\"" +
           cs.first + "\"/>\n";
    } else if (cs.second == "box") {
      s += "<rect x=\"" + Num(lx + 2) + "\" y=\"" + Num(ly - 8) +
           "\" width=\"14\" height=\"10\" fill=\"" + cs.first +
           "\" stroke=\"#888\" stroke-width=\"0.6\"/>\n";
    } else if (cs.second == "cross") {
      s += "<path d=\"M" + Num(lx + 5) + " " + Num(ly - 7) + "L" + Num(lx + 13) + " " +
           Num(ly + 1) + "M" + Num(lx + 5) + " " + Num(ly + 1) + "L" + Num(lx + 13) + " " +
           Num(ly - 7) + "\" stroke=\"" + cs.first + "\" stroke-width=\"1.5\"/>\n";
    } else {
      s += "<line x1=\"" + Num(lx) + "\" y1=\"" + Num(ly - 3) + "\" x2=\"" + Num(lx + 18) +
           "\" y2=\"" + Num(ly - 3) + "\" stroke=\"" + cs.first + "\" stroke-width=\"2\"" +
           (cs.second == "dash" ? " stroke-dasharray=\"5,3\"" : "") + "/>\n";
    }
    s += "<text x=\"" + Num(lx + 24) + "\" y=\"" + Num(ly) + "\" font-size=\"10\">" +
         XmlEscape(label) + "</text>\n";
    ly += 15;
  }
  if (colour_bar_) {
    const double bx = left_ + plot_w_ + 4, bw = 8;
    const int n = 20;
    for (int i = 0; i < n; ++i) {
      const double y0 = top_ + plot_h_ * (1.0 - static_cast<double>(i + 1) / n);
      s += "<rect x=\"" + Num(bx) + "\" y=\"" + Num(y0) + "\" width=\"" + Num(bw) + "\" height=\"" +
           Num(plot_h_ / n + 0.5) + "\" fill=\"" + Viridis((i + 0.5) / n) + "\"/>\n";
    }
    char lo[32], hi[32];
    std::snprintf(lo, sizeof(lo), "%.3g", bar_lo_);
    std::snprintf(hi, sizeof(hi), "%.3g", bar_hi_);
    s += "<text x=\"" + Num(bx) + "\" y=\"" + Num(top_ - 3) + "\" font-size=\"9\">" + hi + " " +
         XmlEscape(bar_label_) + "</text>\n";
    s += "<text x=\"" + Num(bx) + "\" y=\"" + Num(top_ + plot_h_ + 10) + "\" font-size=\"9\">" +
         lo + "</text>\n";
  }
  s += "</svg>\n";
  return s;
}

}  // namespace iloc::tools
