#include "report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/map_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/radio_locators.h"
#include "svg.h"

namespace iloc::tools {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector2d;

constexpr double kChi2Two95 = 5.991;  // 95 % of a 2-D Gaussian
const char* const kRefined = "#1f77b4";
const char* const kDr = "#ff7f0e";
const char* const kTruth = "#111111";
const char* const kSessionColours[] = {"#1f77b4", "#2ca02c", "#d62728", "#9467bd",
                                       "#8c564b", "#e377c2", "#17becf", "#bcbd22",
                                       "#7f7f7f", "#ff7f0e", "#393b79", "#637939"};

// A CSV file with a header row, as build-map writes them.
struct Table {
  std::string path;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<std::size_t> lines;  // each row's line number in the file

  int Column(const std::string& name, bool required = true) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return static_cast<int>(i);
    }
    if (required) throw ParseError(path, 1, "no column '" + name + "'");
    return -1;
  }
  double Number(std::size_t row, int col) const {
    const std::string& s = rows[row][static_cast<std::size_t>(col)];
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    // Positions, times and costs of a real run stay far inside 1e12: beyond,
    // distances between them would overflow.
    if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v) || std::abs(v) > 1e12) {
      throw ParseError(path, lines[row], "column '" + header[static_cast<std::size_t>(col)] +
                                             "': not a finite number within 1e12: '" + s + "'");
    }
    return v;
  }
};

// One CSV line (RFC 4180 quoting: "a,b" and "" inside quotes), or false
// when a quote is not closed.
bool SplitCsv(const std::string& line, std::vector<std::string>* out) {
  out->clear();
  std::string field;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out->push_back(field);
      field.clear();
    } else {
      field += c;
    }
  }
  out->push_back(field);
  return !quoted;
}

Table ReadTable(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ParseError(path, 0, "cannot open");
  Table t;
  t.path = path;
  std::string line;
  if (!std::getline(in, line)) throw ParseError(path, 1, "empty file (no header row)");
  if (!SplitCsv(line, &t.header)) throw ParseError(path, 1, "a quote is not closed");
  std::size_t n = 1;
  std::vector<std::string> f;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    if (!SplitCsv(line, &f)) throw ParseError(path, n, "a quote is not closed");
    if (f.size() != t.header.size()) {
      throw ParseError(path, n, std::to_string(f.size()) + " fields, the header has " +
                                    std::to_string(t.header.size()));
    }
    t.rows.push_back(f);
    t.lines.push_back(n);
  }
  return t;
}

struct Walk {
  std::string id;
  std::vector<double> t_s;
  std::vector<Vector2d> refined, dr, truth;  // truth empty when not known
};

struct Mark {
  std::string session;
  double t_s = 0;
  Vector2d mark, refined, dr;
  bool anchor = false;
};

struct Reading {
  std::string session, landmark;
  double value = 0, distance_m = 0, predicted = 0;
  Vector2d xy;
};

struct Data {
  LandmarkMap map;
  nlohmann::json summary;
  std::vector<Walk> walks;
  std::vector<Mark> marks;
  std::vector<Reading> readings;
  // Convergence: per iteration the cost and each landmark's position.
  std::vector<double> cost;
  std::vector<std::map<std::string, Vector2d>> conv_xy;
  std::optional<RadioDataset> radio;
  const GroundTruth* truth = nullptr;
  std::map<std::string, Vector2d> true_aps;
};

Data Load(const std::string& dir, const GroundTruth* truth) {
  Data d;
  d.truth = truth;
  d.map = ReadLandmarkMap(dir + "/map.json");
  const std::string summary_path = dir + "/summary.json";
  if (fs::exists(summary_path)) {
    std::ifstream in(summary_path);
    try {
      d.summary = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw ParseError(summary_path, 0, std::string("not JSON: ") + e.what());
    }
  }
  if (fs::is_directory(dir + "/trajectories")) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir + "/trajectories")) {
      if (e.path().extension() == ".csv") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) {
      const Table t = ReadTable(f.string());
      Walk w;
      w.id = f.stem().string();
      const int ct = t.Column("t_s"), cx = t.Column("x_m"), cy = t.Column("y_m");
      const int dx = t.Column("dr_x_m", false), dy = t.Column("dr_y_m", false);
      const int gx = t.Column("true_x_m", false), gy = t.Column("true_y_m", false);
      for (std::size_t r = 0; r < t.rows.size(); ++r) {
        w.t_s.push_back(t.Number(r, ct));
        w.refined.emplace_back(t.Number(r, cx), t.Number(r, cy));
        if (dx >= 0 && dy >= 0) w.dr.emplace_back(t.Number(r, dx), t.Number(r, dy));
        if (gx >= 0 && gy >= 0) w.truth.emplace_back(t.Number(r, gx), t.Number(r, gy));
      }
      d.walks.push_back(std::move(w));
    }
  }
  if (fs::exists(dir + "/marks.csv")) {
    const Table t = ReadTable(dir + "/marks.csv");
    const int cs = t.Column("session"), ct = t.Column("t_s"), mx = t.Column("mark_x_m"),
              my = t.Column("mark_y_m"), cx = t.Column("x_m"), cy = t.Column("y_m"),
              dx = t.Column("dr_x_m"), dy = t.Column("dr_y_m"), ca = t.Column("anchor");
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      Mark m;
      m.session = t.rows[r][cs];
      m.t_s = t.Number(r, ct);
      m.mark = {t.Number(r, mx), t.Number(r, my)};
      m.refined = {t.Number(r, cx), t.Number(r, cy)};
      m.dr = {t.Number(r, dx), t.Number(r, dy)};
      m.anchor = t.Number(r, ca) != 0;
      d.marks.push_back(m);
    }
  }
  if (fs::exists(dir + "/readings.csv")) {
    const Table t = ReadTable(dir + "/readings.csv");
    const int cs = t.Column("session"), cl = t.Column("landmark"), cv = t.Column("value"),
              cx = t.Column("x_m"), cy = t.Column("y_m"), cd = t.Column("distance_m"),
              cp = t.Column("predicted");
    d.readings.reserve(t.rows.size());
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      Reading rd;
      rd.session = t.rows[r][cs];
      rd.landmark = t.rows[r][cl];
      rd.value = t.Number(r, cv);
      rd.xy = {t.Number(r, cx), t.Number(r, cy)};
      rd.distance_m = t.Number(r, cd);
      rd.predicted = t.Number(r, cp);
      d.readings.push_back(rd);
    }
  }
  if (fs::exists(dir + "/convergence.csv")) {
    const Table t = ReadTable(dir + "/convergence.csv");
    const int ci = t.Column("iteration"), cc = t.Column("cost"), cl = t.Column("landmark"),
              cx = t.Column("x_m"), cy = t.Column("y_m");
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      const double it = t.Number(r, ci);
      if (!(it >= 0) || it > 1e6 || it != std::floor(it)) {
        throw ParseError(t.path, t.lines[r], "column 'iteration': not a count");
      }
      const std::size_t k = static_cast<std::size_t>(it);
      if (k >= d.cost.size()) {
        d.cost.resize(k + 1, 0.0);
        d.conv_xy.resize(k + 1);
      }
      d.cost[k] = t.Number(r, cc);
      d.conv_xy[k][t.rows[r][cl]] = {t.Number(r, cx), t.Number(r, cy)};
    }
  }
  if (d.map.kind == MeasurementKind::kRssi && fs::exists(dir + "/radio_map.json")) {
    d.radio = ReadRadioMapFile(dir + "/radio_map.json");
  }
  if (truth != nullptr) {
    for (const TrueAp& ap : truth->aps) d.true_aps[ap.bssid] = {ap.x_m, ap.y_m};
  }
  return d;
}

// Keeps at most n points, evenly spaced (first and last kept).
std::vector<Vector2d> Thin(const std::vector<Vector2d>& p, std::size_t n) {
  if (p.size() <= n || n < 2) return p;
  std::vector<Vector2d> out;
  for (std::size_t k = 0; k < n; ++k) out.push_back(p[k * (p.size() - 1) / (n - 1)]);
  return out;
}

// The floor's extent: the building when known, else everything drawn.
void FloorSpan(const Data& d, Span* x, Span* y) {
  *x = Span::Empty();
  *y = Span::Empty();
  if (d.truth != nullptr && d.truth->building.max_x_m > d.truth->building.min_x_m) {
    x->Include(d.truth->building.min_x_m);
    x->Include(d.truth->building.max_x_m);
    y->Include(d.truth->building.min_y_m);
    y->Include(d.truth->building.max_y_m);
  }
  for (const Walk& w : d.walks) {
    for (const Vector2d& p : w.refined) {
      x->Include(p.x());
      y->Include(p.y());
    }
  }
  for (const MapAp& ap : d.map.aps) {
    x->Include(ap.xy_m.x());
    y->Include(ap.xy_m.y());
  }
  *x = x->Padded(0.04);
  *y = y->Padded(0.04);
}

void DrawWalls(const Data& d, SvgPlot* p) {
  if (d.truth == nullptr) return;
  for (const Wall& w : d.truth->building.walls) {
    p->Segment({w.x0_m, w.y0_m}, {w.x1_m, w.y1_m}, "#cccccc", 1.5);
  }
}

struct Figure {
  std::string id, title, caption, svg;
};

std::string FigureHtml(const Figure& f) {
  return "<figure data-figure=\"" + f.id + "\"><h2>" + XmlEscape(f.title) + "</h2>\n" + f.svg +
         "<figcaption>" + XmlEscape(f.caption) + "</figcaption></figure>\n";
}

// Numbers the plots of one page (their clip paths), from 1 for each
// MakeReport: the same folder gives the same page.
thread_local int plot_counter = 0;

SvgPlot::Options Opts(double w, double h, const std::string& title, const std::string& xl,
                      const std::string& yl, bool equal = false) {
  SvgPlot::Options o;
  o.id = "plot" + std::to_string(++plot_counter);
  o.width_px = w;
  o.height_px = h;
  o.title = title;
  o.x_label = xl;
  o.y_label = yl;
  o.equal_aspect = equal;
  return o;
}

// --- The figures --------------------------------------------------------

Figure FloorFigure(const Data& d) {
  Span x, y;
  FloorSpan(d, &x, &y);
  SvgPlot p(x, y, Opts(900, 620, "", "x (m)", "y (m)", true));
  DrawWalls(d, &p);
  for (const Walk& w : d.walks) p.Polyline(Thin(w.refined, 1500), "#f4a582", 1.0);
  std::size_t with_truth = 0;
  double err = 0;
  for (const MapAp& ap : d.map.aps) {
    p.Ellipse(ap.xy_m, ap.covariance_m2, kChi2Two95, kRefined);
    const auto t = d.true_aps.find(ap.id);
    if (t != d.true_aps.end()) {
      p.Segment(ap.xy_m, t->second, "#d62728", 0.8);
      err += (ap.xy_m - t->second).norm();
      ++with_truth;
    }
    const double sigma = std::sqrt(ap.covariance_m2.trace());
    p.Dot(ap.xy_m, 3, kRefined, "white",
          ap.id + ": (" + Fmt("%.1f", ap.xy_m.x()) + ", " + Fmt("%.1f", ap.xy_m.y()) +
              ") m, sigma " + Fmt("%.2f", sigma) + " m, " + std::to_string(ap.readings) +
              " readings");
  }
  for (const auto& [id, xy] : d.true_aps) p.Cross(xy, 3.5, "#d62728");
  p.Legend("estimated AP, 95 % ellipse", kRefined, "dot");
  p.Legend("refined walks", "#f4a582", "line");
  if (!d.true_aps.empty()) p.Legend("true AP (x), error (line)", "#d62728", "line");
  Figure f{"floor", "The floor: access points and their 95 % ellipses", "", p.Svg()};
  f.caption = std::to_string(d.map.aps.size()) + " " +
              (d.map.kind == MeasurementKind::kRange ? "beacons" : "APs") +
              " with the 95 % ellipse of their marginal covariance (ceres::Covariance), over the "
              "refined walks";
  if (with_truth > 0) {
    f.caption += "; mean distance to the true position " + Fmt("%.2f", err / with_truth) +
                 " m over " + std::to_string(with_truth);
  }
  if (d.truth != nullptr && !d.truth->building.walls.empty()) f.caption += "; walls in light grey";
  f.caption += ". Hover a dot for its id, sigma and readings.";
  return f;
}

// A panel's extent: the walk itself (refined, dead reckoning, truth,
// marks), at least `min_m` across.
void WalkSpan(const Data& d, const Walk& w, double min_m, Span* x, Span* y) {
  *x = Span::Empty();
  *y = Span::Empty();
  for (const auto* path : {&w.refined, &w.dr, &w.truth}) {
    for (const Vector2d& p : *path) {
      x->Include(p.x());
      y->Include(p.y());
    }
  }
  for (const Mark& m : d.marks) {
    if (m.session != w.id) continue;
    x->Include(m.mark.x());
    y->Include(m.mark.y());
  }
  for (Span* s : {x, y}) {
    *s = s->Padded(0.06);
    const double grow = std::max(0.0, min_m - (s->hi - s->lo)) / 2;
    s->lo -= grow;
    s->hi += grow;
  }
}

Figure TrajectoriesFigure(const Data& d, const ReportOptions& o) {
  std::string svgs = "<div class=\"grid\">";
  const std::size_t n = std::min(o.max_sessions, d.walks.size());
  bool any_truth = false;
  for (std::size_t k = 0; k < n; ++k) {
    const Walk& w = d.walks[k];
    Span x, y;
    WalkSpan(d, w, 20.0, &x, &y);
    SvgPlot p(x, y, Opts(430, 330, w.id, "x (m)", "y (m)", true));
    DrawWalls(d, &p);
    if (!w.truth.empty()) {
      p.Polyline(Thin(w.truth, 1200), kTruth, 1.0);
      any_truth = true;
    }
    if (!w.dr.empty()) p.Polyline(Thin(w.dr, 1200), kDr, 1.2, "5,3");
    p.Polyline(Thin(w.refined, 1200), kRefined, 1.4);
    for (const Mark& m : d.marks) {
      if (m.session != w.id) continue;
      p.Dot(m.mark, m.anchor ? 2.5 : 3.0, m.anchor ? "#000" : "none", "#000",
            (m.anchor ? "anchor" : "scored mark") + std::string(" at ") + Fmt("%.1f s", m.t_s));
    }
    if (k == 0) {
      p.Legend("refined", kRefined, "line");
      p.Legend("dead reckoning", kDr, "dash");
      if (!w.truth.empty()) p.Legend("truth", kTruth, "line");
    }
    svgs += p.Svg();
  }
  svgs += "</div>";
  Figure f{"trajectories", "Trajectories: dead reckoning beside refined", "", svgs};
  f.caption = "Per session, zoomed to its walk: the dead reckoning alone (dashed, from the same start) and the "
              "refined walk" + std::string(any_truth ? ", with the true path in black (walls light grey)" : "") +
              "; marks: filled = used as anchor, ring = scored only.";
  if (d.walks.size() > n) {
    f.caption += " The first " + std::to_string(n) + " of " + std::to_string(d.walks.size()) +
                 " sessions.";
  }
  return f;
}

// Errors of refined and dead reckoning: against the true path where known,
// else at the marks not used as anchors.
struct Errors {
  bool from_truth = false;
  std::vector<double> refined, dr;
};

Errors CollectErrors(const Data& d) {
  Errors e;
  for (const Walk& w : d.walks) {
    if (w.truth.empty()) continue;
    e.from_truth = true;
    for (std::size_t i = 0; i < w.truth.size(); ++i) {
      e.refined.push_back((w.refined[i] - w.truth[i]).norm());
      if (!w.dr.empty()) e.dr.push_back((w.dr[i] - w.truth[i]).norm());
    }
  }
  if (e.from_truth) return e;
  for (const Mark& m : d.marks) {
    if (m.anchor) continue;
    e.refined.push_back((m.refined - m.mark).norm());
    e.dr.push_back((m.dr - m.mark).norm());
  }
  return e;
}

std::optional<Figure> ErrorAlongFigure(const Data& d, const ReportOptions& o) {
  const Errors all = CollectErrors(d);
  if (all.refined.empty()) return std::nullopt;
  Span t = Span::Empty(), e = Span::Empty();
  e.Include(0);
  const std::size_t n = std::min(o.max_sessions, d.walks.size());
  // Time since each session's start: sessions recorded hours apart share
  // one axis.
  for (std::size_t k = 0; k < n; ++k) {
    if (!d.walks[k].t_s.empty()) t.Include(d.walks[k].t_s.back() - d.walks[k].t_s.front());
  }
  t.Include(0);
  for (double v : all.refined) e.Include(v);
  for (double v : all.dr) e.Include(v);
  SvgPlot p(t.Padded(0.01), Span{0, e.hi * 1.05},
            Opts(900, 380, "", "time since the session's start (s)", "position error (m)"));
  for (std::size_t k = 0; k < n; ++k) {
    const Walk& w = d.walks[k];
    const std::string colour = kSessionColours[k % 12];
    const double t0 = w.t_s.empty() ? 0.0 : w.t_s.front();
    if (all.from_truth && !w.truth.empty()) {
      std::vector<Vector2d> er, ed;
      for (std::size_t i = 0; i < w.truth.size(); ++i) {
        er.emplace_back(w.t_s[i] - t0, (w.refined[i] - w.truth[i]).norm());
        if (!w.dr.empty()) ed.emplace_back(w.t_s[i] - t0, (w.dr[i] - w.truth[i]).norm());
      }
      p.Polyline(Thin(ed, 1000), colour, 1.0, "4,3", 0.7);
      p.Polyline(Thin(er, 1000), colour, 1.6);
    } else {
      std::vector<Vector2d> er, ed;
      for (const Mark& m : d.marks) {
        if (m.session != w.id || m.anchor) continue;
        er.emplace_back(m.t_s - t0, (m.refined - m.mark).norm());
        ed.emplace_back(m.t_s - t0, (m.dr - m.mark).norm());
      }
      p.Polyline(ed, colour, 1.0, "4,3", 0.7);
      p.Polyline(er, colour, 1.6);
      for (const Vector2d& v : er) p.Dot(v, 2.5, colour);
      for (const Vector2d& v : ed) p.Dot(v, 2.5, "white", colour);
    }
    const std::string& id = d.walks[k].id;
    p.Legend(id.size() > 22 ? id.substr(0, 21) + "~" : id, colour, "line");
  }
  Figure f{"error-along", "Error along each walk", "", p.Svg()};
  f.caption = std::string(all.from_truth ? "Distance to the true position"
                                         : "Distance to the marked position at each mark not "
                                           "used as an anchor") +
              " over time, per session: refined (solid) and dead reckoning alone (dashed).";
  return f;
}

std::optional<Figure> ErrorCdfFigure(const Data& d) {
  Errors e = CollectErrors(d);
  if (e.refined.empty()) return std::nullopt;
  std::sort(e.refined.begin(), e.refined.end());
  std::sort(e.dr.begin(), e.dr.end());
  const double hi = std::max(e.refined.back(), e.dr.empty() ? 0.0 : e.dr.back());
  SvgPlot p(Span{0, hi * 1.02}, Span{0, 1}, Opts(560, 380, "", "error (m)", "fraction"));
  auto cdf = [](const std::vector<double>& v) {
    std::vector<Vector2d> c;
    for (std::size_t i = 0; i < v.size(); ++i) {
      c.emplace_back(v[i], static_cast<double>(i) / v.size());
      c.emplace_back(v[i], static_cast<double>(i + 1) / v.size());
    }
    return c;
  };
  p.Polyline(Thin(cdf(e.dr), 2000), kDr, 1.6, "5,3");
  p.Polyline(Thin(cdf(e.refined), 2000), kRefined, 1.8);
  p.Legend("refined", kRefined, "line");
  p.Legend("dead reckoning", kDr, "dash");
  auto q = [](const std::vector<double>& v, double f) {
    return v.empty() ? 0.0 : v[std::min(v.size() - 1, static_cast<std::size_t>(f * v.size()))];
  };
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / v.size();
  };
  Figure f{"error-cdf", "Error CDF", "", p.Svg()};
  f.caption = std::string(e.from_truth ? "Against the true path" : "At the scored marks") +
              " (" + std::to_string(e.refined.size()) + " points): refined mean " +
              Fmt("%.2f", mean(e.refined)) + " m, median " + Fmt("%.2f", q(e.refined, 0.5)) +
              " m, 90 % " + Fmt("%.2f", q(e.refined, 0.9)) + " m; dead reckoning mean " +
              Fmt("%.2f", mean(e.dr)) + " m, median " + Fmt("%.2f", q(e.dr, 0.5)) + " m, 90 % " +
              Fmt("%.2f", q(e.dr, 0.9)) + " m.";
  return f;
}

// The landmarks with the most readings, most first (ties by id).
std::vector<const MapAp*> MostRead(const Data& d, std::size_t n) {
  std::vector<const MapAp*> aps;
  for (const MapAp& ap : d.map.aps) aps.push_back(&ap);
  std::stable_sort(aps.begin(), aps.end(),
                   [](const MapAp* a, const MapAp* b) { return a->readings > b->readings; });
  if (aps.size() > n) aps.resize(n);
  return aps;
}

std::optional<Figure> PathLossFigure(const Data& d, const ReportOptions& o) {
  if (d.readings.empty()) return std::nullopt;
  const bool range = d.map.kind == MeasurementKind::kRange;
  std::map<std::string, std::vector<const Reading*>> by_ap;
  for (const Reading& r : d.readings) by_ap[r.landmark].push_back(&r);
  std::string svgs = "<div class=\"grid\">";
  std::size_t panels = 0;
  for (const MapAp* ap : MostRead(d, std::min<std::size_t>(o.max_ap_panels, 6))) {
    const auto it = by_ap.find(ap->id);
    if (it == by_ap.end()) continue;
    Span x = Span::Empty(), y = Span::Empty();
    for (const Reading* r : it->second) {
      x.Include(std::max(r->distance_m, kMinDistanceM));
      y.Include(r->value);
    }
    x = {std::max(kMinDistanceM, x.lo * 0.8), x.hi * 1.2};
    y = y.Padded(0.08);
    SvgPlot::Options opts = Opts(430, 320, ap->id, "distance (m)",
                                 range ? "measured range (m)" : "RSSI (dBm)");
    opts.log_x = !range;
    if (range) x = {0, x.hi};
    SvgPlot p(x, y, opts);
    // Readings (at most 600 shown, evenly), corrected to the map's reference
    // device: the model's own curve is then comparable.
    const std::vector<const Reading*>& rs = it->second;
    const std::size_t step = std::max<std::size_t>(1, rs.size() / 600);
    for (std::size_t i = 0; i < rs.size(); i += step) {
      const double model = range ? d.map.range_scale * rs[i]->distance_m + d.map.range_offset_m
                                 : PredictRssiDbm(rs[i]->distance_m, ap->path_loss.a_dbm,
                                                  ap->path_loss.gamma);
      const double offset = rs[i]->predicted - model;  // device offset (RSSI)
      p.Dot({std::max(rs[i]->distance_m, kMinDistanceM), rs[i]->value - offset}, 1.6,
            "#1f77b4");
    }
    std::vector<Vector2d> curve;
    for (int k = 0; k <= 60; ++k) {
      const double dd = range ? x.lo + (x.hi - x.lo) * k / 60.0
                              : std::pow(10.0, std::log10(x.lo) +
                                                   (std::log10(x.hi) - std::log10(x.lo)) * k /
                                                       60.0);
      curve.emplace_back(dd, range ? d.map.range_scale * dd + d.map.range_offset_m
                                   : PredictRssiDbm(dd, ap->path_loss.a_dbm,
                                                    ap->path_loss.gamma));
    }
    p.Polyline(curve, "#d62728", 2.0);
    p.Legend(range ? "scale " + Fmt("%.3f", d.map.range_scale) + ", offset " +
                         Fmt("%.2f m", d.map.range_offset_m)
                   : "A " + Fmt("%.1f", ap->path_loss.a_dbm) + " dBm, gamma " +
                         Fmt("%.2f", ap->path_loss.gamma),
             "#d62728", "line");
    svgs += p.Svg();
    ++panels;
  }
  svgs += "</div>";
  if (panels == 0) return std::nullopt;
  Figure f{"path-loss", range ? "Range calibration fit" : "Path-loss fit (thesis Fig. 4.7)", "",
           svgs};
  f.caption = range ? "Measured range against the refined distance for the most-read beacons, "
                      "with the estimated calibration (measured = scale d + offset)."
                    : "RSSI against the refined distance (log scale) for the most-read APs, each "
                      "reading corrected by its device's estimated offset, with the fitted "
                      "log-distance model A - 10 gamma log10(d).";
  return f;
}

std::optional<Figure> RadioMapFigure(const Data& d, const ReportOptions& o) {
  if (d.map.kind != MeasurementKind::kRssi || d.map.aps.empty()) return std::nullopt;
  Span x, y;
  FloorSpan(d, &x, &y);
  const double lo = -100, hi = -30;
  // About 45 cells across, square.
  const double cell = std::max(x.hi - x.lo, y.hi - y.lo) / 45.0;
  const int nx = static_cast<int>(std::min(60.0, std::ceil((x.hi - x.lo) / cell)));
  const int ny = static_cast<int>(std::min(60.0, std::ceil((y.hi - y.lo) / cell)));
  std::string svgs = "<div class=\"grid\">";
  for (const MapAp* ap : MostRead(d, o.max_ap_panels)) {
    SvgPlot::Options opts = Opts(430, 320, ap->id, "x (m)", "y (m)", true);
    opts.colour_bar = true;
    SvgPlot p(x, y, opts);
    for (int i = 0; i < nx; ++i) {
      for (int j = 0; j < ny; ++j) {
        const double cx = x.lo + i * cell, cy = y.lo + j * cell;
        const Vector2d c(cx + cell / 2, cy + cell / 2);
        const double rssi =
            PredictRssiDbm((c - ap->xy_m).norm(), ap->path_loss.a_dbm, ap->path_loss.gamma);
        p.Cell(cx, cy, cx + cell, cy + cell, Viridis((rssi - lo) / (hi - lo)));
      }
    }
    DrawWalls(d, &p);
    // The measured cells along the walks, in the same colours.
    if (d.radio) {
      std::size_t col = d.radio->ap_ids.size();
      for (std::size_t a = 0; a < d.radio->ap_ids.size(); ++a) {
        if (d.radio->ap_ids[a] == ap->id) col = a;
      }
      for (const RadioSample& s : d.radio->samples) {
        if (col >= s.rssi_dbm.size() || s.location.rfind("walk:", 0) != 0 ||
            !Heard(s.rssi_dbm[col])) {
          continue;
        }
        p.Dot({s.x_m, s.y_m}, 2.8, Viridis((s.rssi_dbm[col] - lo) / (hi - lo)), "#000");
      }
    }
    p.Cross(ap->xy_m, 4, "#d62728");
    p.ColourBar(lo, hi, "dBm");
    svgs += p.Svg();
  }
  svgs += "</div>";
  Figure f{"radio-map", "Radio map per AP", "", svgs};
  f.caption = "RSSI predicted by the map (the AP's position and path-loss model) for the most-read "
              "APs, with the cells measured along the walks as dots in the same colour scale "
              "(corrected to the reference device); red cross: the AP's estimated position.";
  return f;
}

// The measured fingerprint cells, ordered as a walk: a nearest-neighbour
// chain from the cell nearest to the first session's start.
std::vector<const RadioSample*> WalkCells(const Data& d, std::size_t max_cells) {
  std::vector<const RadioSample*> cells;
  if (!d.radio) return cells;
  for (const RadioSample& s : d.radio->samples) {
    if (s.location.rfind("walk:", 0) == 0) cells.push_back(&s);
  }
  if (cells.size() > max_cells) {
    std::vector<const RadioSample*> thin;
    for (std::size_t k = 0; k < max_cells; ++k) thin.push_back(cells[k * cells.size() / max_cells]);
    cells = thin;
  }
  if (cells.empty()) return cells;
  Vector2d at = d.walks.empty() || d.walks.front().refined.empty() ? Vector2d(cells[0]->x_m, cells[0]->y_m)
                                                                   : d.walks.front().refined.front();
  std::vector<const RadioSample*> order;
  std::vector<bool> used(cells.size(), false);
  for (std::size_t n = 0; n < cells.size(); ++n) {
    std::size_t best = 0;
    double best_d = 1e300;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const double dd = (Vector2d(cells[i]->x_m, cells[i]->y_m) - at).squaredNorm();
      if (!used[i] && dd < best_d) {
        best_d = dd;
        best = i;
      }
    }
    used[best] = true;
    order.push_back(cells[best]);
    at = {cells[best]->x_m, cells[best]->y_m};
  }
  return order;
}

std::optional<Figure> SimilarityFigure(const Data& d, const ReportOptions& o) {
  const std::vector<const RadioSample*> cells = WalkCells(d, o.max_cells);
  if (cells.size() < 3) return std::nullopt;
  const std::size_t n = cells.size();
  // Euclidean distance in dBm over all APs, not heard = -100 dBm.
  std::vector<double> dist(n * n, 0.0);
  double max_d = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      // RMS over the APs heard in either cell: on a floor with hundreds of
      // APs a plain sum would only count how many each cell hears.
      double s = 0;
      std::size_t c = 0;
      for (std::size_t a = 0; a < cells[i]->rssi_dbm.size(); ++a) {
        if (!Heard(cells[i]->rssi_dbm[a]) && !Heard(cells[j]->rssi_dbm[a])) continue;
        const double u = Heard(cells[i]->rssi_dbm[a]) ? cells[i]->rssi_dbm[a] : -100;
        const double v = Heard(cells[j]->rssi_dbm[a]) ? cells[j]->rssi_dbm[a] : -100;
        s += (u - v) * (u - v);
        ++c;
      }
      const double rms = c == 0 ? 0.0 : std::sqrt(s / c);
      dist[i * n + j] = dist[j * n + i] = rms;
      max_d = std::max(max_d, rms);
    }
  }
  SvgPlot::Options opts = Opts(560, 520, "", "fingerprint (walk order)", "fingerprint (walk order)",
                               true);
  opts.colour_bar = true;
  SvgPlot p(Span{0, static_cast<double>(n)}, Span{0, static_cast<double>(n)}, opts);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      // Bright = similar (small signal distance).
      p.Cell(i, j, i + 1.0, j + 1.0,
             Viridis(1.0 - dist[i * n + j] / std::max(max_d, 1e-9)));
    }
  }
  p.ColourBar(max_d, 0, "dB");
  Figure f{"similarity", "Fingerprint similarity matrix (thesis Fig. 4.8)", "", p.Svg()};
  f.caption = "Signal-space distance (RMS difference over the APs heard in either, not heard = "
              "-100 dBm) between " +
              std::to_string(n) +
              " fingerprint cells measured along the walks, ordered as a nearest-neighbour walk "
              "through the floor: a bright band along the diagonal means nearby places sound "
              "alike; bright spots far from it are places that could be confused.";
  return f;
}

std::optional<Figure> KnnErrorFigure(const Data& d) {
  if (!d.radio) return std::nullopt;
  // At most 3000 cells (evenly thinned): the walk ordering is quadratic.
  std::vector<const RadioSample*> cells = WalkCells(d, 3000);
  if (cells.size() < 20) return std::nullopt;
  // Two folds: alternate cells of the walk order locate with the others.
  std::vector<Vector2d> where;
  std::vector<double> err;
  for (int fold = 0; fold < 2; ++fold) {
    RadioDataset train;
    train.ap_ids = d.radio->ap_ids;
    train.ap_xy = d.radio->ap_xy;
    std::vector<const RadioSample*> test;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (static_cast<int>(i % 2) == fold) {
        test.push_back(cells[i]);
      } else {
        train.samples.push_back(*cells[i]);
      }
    }
    LocatorSpec spec;
    spec.method = "wknn";
    const auto locator = MakeLocator(spec, train);
    for (const RadioSample* s : test) {
      const LocationEstimate e = locator->Locate(s->rssi_dbm);
      where.emplace_back(s->x_m, s->y_m);
      err.push_back(std::hypot(e.x_m - s->x_m, e.y_m - s->y_m));
    }
  }
  std::vector<double> sorted = err;
  std::sort(sorted.begin(), sorted.end());
  const double p95 = sorted[static_cast<std::size_t>(0.95 * (sorted.size() - 1))];
  double mean = 0;
  for (double e : err) mean += e / err.size();
  Span x, y;
  FloorSpan(d, &x, &y);
  SvgPlot::Options opts = Opts(900, 620, "", "x (m)", "y (m)", true);
  opts.colour_bar = true;
  SvgPlot p(x, y, opts);
  DrawWalls(d, &p);
  for (std::size_t i = 0; i < where.size(); ++i) {
    p.Dot(where[i], 3.2, Viridis(err[i] / std::max(p95, 1e-9)), "none",
          Fmt("%.2f m", err[i]));
  }
  for (const MapAp& ap : d.map.aps) p.Dot(ap.xy_m, 2.5, "white", kRefined, ap.id);
  p.ColourBar(0, p95, "m");
  Figure f{"knn-error", "Per-location KNN error (thesis Fig. 4.11)", "", p.Svg()};
  f.caption = "Weighted KNN (k = 10, the library's default) on the fingerprint cells measured "
              "along the walks (at most 3000), two folds (alternate cells of the walk order locate with the "
              "others): the error at each cell, colour capped at its 95th percentile. Mean " +
              Fmt("%.2f", mean) + " m, median " + Fmt("%.2f", sorted[sorted.size() / 2]) +
              " m over " + std::to_string(err.size()) + " cells; rings: the map's APs.";
  return f;
}

std::optional<Figure> ConvergenceFigure(const Data& d) {
  if (d.conv_xy.size() < 2) return std::nullopt;
  const std::map<std::string, Vector2d>& last = d.conv_xy.back();
  const bool truth = !d.true_aps.empty();
  // Per iteration: each landmark's distance to the truth (or to where it
  // ended), and the mean.
  // The landmarks of the map: those the data did not place (left out for
  // their sigma) wander far and would set the scale.
  std::set<std::string> mapped;
  for (const MapAp& ap : d.map.aps) mapped.insert(ap.id);
  std::vector<std::string> ids;
  for (const auto& [id, xy] : last) {
    if (mapped.count(id) && (!truth || d.true_aps.count(id))) ids.push_back(id);
  }
  if (ids.empty()) return std::nullopt;
  std::vector<std::vector<Vector2d>> lines(ids.size());
  std::vector<Vector2d> mean;
  double hi = 0;
  for (std::size_t k = 0; k < d.conv_xy.size(); ++k) {
    double s = 0;
    std::size_t c = 0;
    for (std::size_t a = 0; a < ids.size(); ++a) {
      const auto it = d.conv_xy[k].find(ids[a]);
      if (it == d.conv_xy[k].end()) continue;
      const Vector2d ref = truth ? d.true_aps.at(ids[a]) : last.at(ids[a]);
      const double e = (it->second - ref).norm();
      lines[a].emplace_back(static_cast<double>(k), e);
      s += e;
      ++c;
      hi = std::max(hi, e);
    }
    if (c > 0) mean.emplace_back(static_cast<double>(k), s / c);
  }
  // A landmark that wanders far for a few iterations (a weakly fixed
  // direction) would flatten the rest: the axis stops at the 95th
  // percentile of all the distances (or 3x the mean's largest), say so.
  std::vector<double> all;
  double mean_hi = 0;
  for (const auto& l : lines) {
    for (const Vector2d& v : l) all.push_back(v.y());
  }
  for (const Vector2d& v : mean) mean_hi = std::max(mean_hi, v.y());
  std::sort(all.begin(), all.end());
  const double cap = all.empty() ? hi
                                 : std::max(3 * mean_hi, all[static_cast<std::size_t>(0.95 * (all.size() - 1))]);
  const bool clipped = hi > 1.05 * cap;
  if (clipped) hi = cap;
  SvgPlot p(Span{0, static_cast<double>(d.conv_xy.size() - 1)}, Span{0, hi * 1.05},
            Opts(560, 380, "", "solver iteration",
                 truth ? "distance to the true position (m)" : "distance to the final position (m)"));
  for (std::size_t a = 0; a < lines.size() && a < 60; ++a) p.Polyline(lines[a], "#9ecae1", 0.8);
  p.Polyline(mean, "#08519c", 2.2);
  p.Legend("mean", "#08519c", "line");
  p.Legend("each landmark", "#9ecae1", "line");
  std::string costs;
  if (!d.cost.empty()) {
    costs = " Cost " + Fmt("%.6g", d.cost.front()) + " -> " + Fmt("%.6g", d.cost.back()) + ".";
  }
  Figure f{"convergence", "Landmark convergence (thesis Fig. 4.15)", "", p.Svg()};
  f.caption = std::string("Each landmark's distance ") +
              (truth ? "to its true position" : "to its final position") +
              " after every Levenberg-Marquardt iteration of the final solve (iteration 0: the "
              "multi-start trilateration guess, or the previous map's positions; in a nightly run "
              "that released moved APs, the solve that follows continues the count); dark: the "
              "mean over the " + std::to_string(ids.size()) + " landmarks of the map." + costs +
              (clipped ? " The axis stops at " + Fmt("%.0f", hi) +
                             " m: some landmarks wander farther during the solve (clipped)."
                       : "");
  return f;
}

std::string SummaryHtml(const Data& d, const std::string& dir) {
  std::string h = "<table class=\"summary\">";
  auto row = [&](const std::string& k, const std::string& v) {
    h += "<tr><th>" + XmlEscape(k) + "</th><td>" + XmlEscape(v) + "</td></tr>";
  };
  row("output folder", dir);
  row("frame", d.map.frame);
  row("landmarks", std::to_string(d.map.aps.size()) +
                       (d.map.kind == MeasurementKind::kRange ? " range beacons" : " WiFi APs"));
  const nlohmann::json& s = d.summary;
  auto num = [&](const char* key, const char* format, const std::string& label) {
    if (s.contains(key) && s[key].is_number()) row(label, Fmt(format, s[key].get<double>()));
  };
  num("sessions", "%.0f", "sessions");
  num("poses", "%.0f", "poses");
  num("residuals", "%.0f", "residuals");
  num("iterations", "%.0f", "iterations");
  num("initial_cost", "%.6g", "initial cost");
  num("final_cost", "%.6g", "final cost");
  num("solve_seconds", "%.2f", "solve time (s)");
  num("median_radio_residual_sigmas", "%.2f", "median |radio residual| (sigmas; 0.67 if the model holds)");
  num("trajectory_rmse_aligned_m", "%.2f", "trajectory RMSE, aligned (m)");
  num("ap_error_mean_m", "%.2f", "AP error, mean (m)");
  num("landmark_rmse_aligned_m", "%.2f", "landmark RMSE, aligned (m)");
  num("landmark_rmse_similarity_m", "%.3f", "landmark RMSE, aligned with a scale (m)");
  num("similarity_scale", "%.4f", "scale of that alignment (truth / estimate)");
  num("mark_error_mean_m", "%.2f", "error at scored marks, mean (m)");
  num("dr_mark_error_mean_m", "%.2f", "dead reckoning at scored marks, mean (m)");
  num("aps_solved", "%.0f", "landmarks in the solve (those the data did not place are left out)");
  num("aps_dropped", "%.0f", "landmarks left out (too few readings, too little spread, or not placed)");
  if (s.contains("gauge") && s["gauge"].is_string()) row("gauge", s["gauge"].get<std::string>());
  if (s.contains("usable") && s["usable"].is_boolean()) {
    row("usable", s["usable"].get<bool>() ? "yes" : "NO");
  }
  if (!d.map.device_offsets_db.empty()) {
    std::string offs;
    for (const auto& [dev, off] : d.map.device_offsets_db) {
      offs += (offs.empty() ? "" : ", ") + dev + " " + Fmt("%+.1f dB", off);
    }
    row("device offsets", offs);
  }
  if (d.map.kind == MeasurementKind::kRange) {
    row("range calibration", "scale " + Fmt("%.4f", d.map.range_scale) + ", offset " +
                                 Fmt("%.3f m", d.map.range_offset_m));
  }
  if (s.contains("warnings") && s["warnings"].is_array()) {
    for (const auto& w : s["warnings"]) {
      if (w.is_string()) row("warning", w.get<std::string>());
    }
  }
  h += "</table>\n";
  return h;
}

const char* const kStyle = R"(<style>
body { font-family: sans-serif; margin: 24px; color: #222; max-width: 1400px; }
h1 { font-size: 22px; } h2 { font-size: 16px; margin: 4px 0; }
figure { margin: 24px 0; border-top: 1px solid #ddd; padding-top: 8px; }
figcaption { font-size: 13px; color: #444; max-width: 900px; margin-top: 4px; }
.grid { display: flex; flex-wrap: wrap; gap: 8px; }
table.summary { border-collapse: collapse; font-size: 13px; }
table.summary th { text-align: left; padding: 2px 12px 2px 0; font-weight: normal; color: #555; }
nav a { margin-right: 12px; font-size: 13px; }
</style>
)";

// Checks, once loaded, that every figure drew something (for people and for
// the headless-browser test): body[data-rendered] lists the figures that did,
// body[data-errors] any script error.
const char* const kCheck = R"(<script>
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-errors', (document.body.getAttribute('data-errors') || '') + e.message + ';');
});
window.addEventListener('load', function () {
  var ok = [];
  document.querySelectorAll('figure[data-figure]').forEach(function (f) {
    var svgs = f.querySelectorAll('svg');
    var drawn = svgs.length > 0;
    svgs.forEach(function (s) {
      var b = s.getBBox();
      drawn = drawn && b.width > 0 && b.height > 0 && s.querySelectorAll('circle,polyline,rect,ellipse,path,line').length > 5;
    });
    if (drawn) ok.push(f.getAttribute('data-figure'));
  });
  document.body.setAttribute('data-rendered', ok.join(' '));
});
</script>
)";

}  // namespace

std::string MakeReport(const std::string& dir, const GroundTruth* truth,
                       const ReportOptions& options, std::vector<std::string>* figures) {
  const Data d = Load(dir, truth);
  const std::string& shown = options.folder_name.empty() ? dir : options.folder_name;
  plot_counter = 0;
  std::vector<Figure> figs;
  figs.push_back(FloorFigure(d));
  if (!d.walks.empty()) figs.push_back(TrajectoriesFigure(d, options));
  for (auto f : {ErrorAlongFigure(d, options), ErrorCdfFigure(d), PathLossFigure(d, options),
                 RadioMapFigure(d, options), SimilarityFigure(d, options), KnnErrorFigure(d),
                 ConvergenceFigure(d)}) {
    if (f) figs.push_back(std::move(*f));
  }
  std::string html = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>iloc map report: " +
                     XmlEscape(fs::path(shown).filename().string()) + "</title>\n" + kStyle +
                     "</head>\n<body>\n<h1>iloc map report</h1>\n" + SummaryHtml(d, shown) + "<nav>";
  for (const Figure& f : figs) html += "<a href=\"#" + f.id + "\">" + XmlEscape(f.title) + "</a>";
  html += "</nav>\n";
  for (const Figure& f : figs) {
    html += "<a id=\"" + f.id + "\"></a>" + FigureHtml(f);
    if (figures) figures->push_back(f.id);
  }
  html += std::string(kCheck) + "</body></html>\n";
  return html;
}

void WriteReport(const std::string& dir, const GroundTruth* truth, const std::string& out_path,
                 const ReportOptions& options) {
  WriteStringAtomically(out_path, MakeReport(dir, truth, options));
}

}  // namespace iloc::tools
