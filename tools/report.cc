#include "report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/csv.h"
#include "iloc/io/floor_plan.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/map_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/radio_locators.h"
#include "report_html.h"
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

struct Walk {
  std::string id;
  std::vector<double> t_s;
  std::vector<Vector2d> refined, dr, truth;  // truth empty when not known
  bool excluded = false;                     // a session summary.json says was set aside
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

// One AP of changes.json: new (`to` only), gone (`from` only) or moved.
struct ChangedAp {
  std::string kind;  // "new", "gone", "moved"
  std::string id;
  Vector2d from = Vector2d::Zero(), to = Vector2d::Zero();
  double distance_m = NAN, mahalanobis2 = NAN;  // moved only
  // The covariances at `from` (the previous map's) and `to` (tonight's),
  // when the file has them.
  std::optional<Eigen::Matrix2d> from_cov, to_cov;
  // Tonight's evidence, NaN when the file has none (written before it had):
  // readings heard and used, metres walked near `from` (gone, moved) or
  // `to` (new), and near `to` (moved).
  double readings_tonight = NAN, readings_used = NAN, walked_near_m = NAN, walked_near_to_m = NAN;
  // Gone and moved: changes.json's verdict ("confirmed" / "unconfirmed")
  // and its reason; empty in files written before them.
  std::string verdict, reason;
};

struct Changes {
  std::string previous_map;
  double min_move_m = NAN, min_mahalanobis2 = NAN;
  double near_radius_m = NAN;  // of walked_near_m, when the file has it
  // Metres walked near a gone AP that make its silence evidence:
  // thresholds.gone_walked_near_m, else (older files) near_radius_m.
  double gone_walked_near_m = NAN;
  std::vector<ChangedAp> aps;  // new, then gone, then moved (the file's order in each)
  std::size_t added = 0, removed = 0, moved = 0, unchanged = 0;
  // changes.json's "confirmed" counts, when it has them.
  std::optional<std::size_t> removed_confirmed, moved_confirmed;
  std::optional<std::size_t> added_confirmed;  // with the previous night's folder only
};

// A polygon of the floor plan with its bounding box (to skip the ones a
// zoomed panel does not show).
struct PlanShape {
  bool walkable = false;  // in the outline (else a shop or other place not entered)
  std::size_t index = 0;  // in FloorPlan::outline or ::obstacles
  Span x, y;
};

struct Data {
  LandmarkMap map;
  nlohmann::json summary;
  std::vector<std::string> notes;  // optional inputs missing parts: one line each
  std::string summary_note;        // the one of them about summary.json, if any
  std::optional<FloorPlan> plan;
  std::string plan_dir;
  std::vector<PlanShape> plan_shapes;
  std::optional<Changes> changes;  // DIR/changes.json, when there and readable
  std::string changes_note;        // why changes.json was not read (it is there)
  std::vector<Walk> walks;
  std::vector<Mark> marks;
  std::vector<Reading> readings;
  // Convergence: per iteration the cost and each landmark's position.
  std::vector<double> cost;
  std::vector<std::map<std::string, Vector2d>> conv_xy;
  std::optional<RadioDataset> radio;
  const GroundTruth* truth = nullptr;
  // The truth summary.json names (build-map --truth, or a truth.json found
  // beside the inputs) when the caller gave none; `truth` points into it.
  std::shared_ptr<const GroundTruth> named_truth;
  std::map<std::string, Vector2d> true_aps;
};

// changes.json (iloc.changes/1, docs/map-format.md), or a std::runtime_error
// naming what is wrong.
Changes ReadChanges(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(WhyCannotOpen(path));
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(std::string("not JSON: ") + e.what());
  }
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::runtime_error("field '" + field + "': " + what);
  };
  if (!j.is_object()) fail("(top)", "not an object");
  if (!j.contains("format") || j["format"] != "iloc.changes/1")
    fail("format", "not \"iloc.changes/1\"");
  auto number = [&](const nlohmann::json& v, const std::string& field) {
    // Finite and within 1e12, as CsvTable::Number: a span of +-1e308 is finite
    // at both ends but not its width.
    if (!v.is_number() || !std::isfinite(v.get<double>()) || std::abs(v.get<double>()) > 1e12) {
      fail(field, "not a finite number within 1e12");
    }
    return v.get<double>();
  };
  auto xy = [&](const nlohmann::json& v, const std::string& field) {
    if (!v.is_array() || v.size() != 2) fail(field, "not [x, y]");
    return Vector2d(number(v[0], field + "[0]"), number(v[1], field + "[1]"));
  };
  Changes c;
  if (j.contains("previous_map") && j["previous_map"].is_string()) {
    c.previous_map = j["previous_map"].get<std::string>();
  }
  if (j.contains("thresholds") && j["thresholds"].is_object()) {
    const nlohmann::json& t = j["thresholds"];
    if (t.contains("min_move_m")) c.min_move_m = number(t["min_move_m"], "thresholds.min_move_m");
    if (t.contains("min_mahalanobis2")) {
      c.min_mahalanobis2 = number(t["min_mahalanobis2"], "thresholds.min_mahalanobis2");
    }
    if (t.contains("near_radius_m"))
      c.near_radius_m = number(t["near_radius_m"], "thresholds.near_radius_m");
    c.gone_walked_near_m = t.contains("gone_walked_near_m")
                               ? number(t["gone_walked_near_m"], "thresholds.gone_walked_near_m")
                               : c.near_radius_m;
  }
  // [xx, xy, yy] (m^2), as map.json's cov_m2.
  auto cov = [&](const nlohmann::json& v, const std::string& field) {
    if (!v.is_array() || v.size() != 3) fail(field, "not [xx, xy, yy]");
    Eigen::Matrix2d m;
    m << number(v[0], field + "[0]"), number(v[1], field + "[1]"), number(v[1], field + "[1]"),
        number(v[2], field + "[2]");
    if (m(0, 0) < 0 || m(1, 1) < 0) fail(field, "a negative variance");
    return m;
  };
  // The evidence fields are optional (files written before them).
  auto evidence = [&](const nlohmann::json& e, const std::string& f, ChangedAp* a) {
    for (const auto& [k, to] :
         {std::pair<const char*, double*>{"readings_tonight", &a->readings_tonight},
          {"readings_used", &a->readings_used},
          {"walked_near_m", &a->walked_near_m},
          {"walked_near_to_m", &a->walked_near_to_m}}) {
      if (!e.contains(k)) continue;
      *to = number(e[k], f + "." + k);
      if (*to < 0) fail(f + "." + k, "negative");
    }
    for (const auto& [k, to] :
         {std::pair<const char*, std::string*>{"verdict", &a->verdict}, {"reason", &a->reason}}) {
      if (!e.contains(k)) continue;
      if (!e[k].is_string()) fail(f + "." + k, "not a string");
      *to = e[k].get<std::string>();
    }
    if (!a->verdict.empty() && a->verdict != "confirmed" && a->verdict != "unconfirmed") {
      fail(f + ".verdict", "not confirmed or unconfirmed");
    }
  };
  for (const char* key : {"added", "removed", "moved"}) {
    if (!j.contains(key) || !j[key].is_array()) fail(key, "missing or not an array");
    const nlohmann::json& list = j[key];
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string f = std::string(key) + "[" + std::to_string(i) + "]";
      const nlohmann::json& e = list[i];
      if (!e.is_object() || !e.contains("id") || !e["id"].is_string())
        fail(f + ".id", "missing or not a string");
      ChangedAp a;
      a.id = e["id"].get<std::string>();
      if (std::string(key) == "moved") {
        a.kind = "moved";
        for (const char* k : {"from_m", "to_m", "distance_m", "mahalanobis2"}) {
          if (!e.contains(k)) fail(f + "." + k, "missing");
        }
        a.from = xy(e["from_m"], f + ".from_m");
        a.to = xy(e["to_m"], f + ".to_m");
        a.distance_m = number(e["distance_m"], f + ".distance_m");
        a.mahalanobis2 = number(e["mahalanobis2"], f + ".mahalanobis2");
        if (e.contains("from_cov_m2")) a.from_cov = cov(e["from_cov_m2"], f + ".from_cov_m2");
        if (e.contains("to_cov_m2")) a.to_cov = cov(e["to_cov_m2"], f + ".to_cov_m2");
      } else {
        a.kind = std::string(key) == "added" ? "new" : "gone";
        if (!e.contains("x_m") || !e.contains("y_m")) fail(f, "no x_m, y_m");
        const Vector2d p(number(e["x_m"], f + ".x_m"), number(e["y_m"], f + ".y_m"));
        (a.kind == "new" ? a.to : a.from) = p;
        if (e.contains("cov_m2"))
          (a.kind == "new" ? a.to_cov : a.from_cov) = cov(e["cov_m2"], f + ".cov_m2");
      }
      evidence(e, f, &a);
      c.aps.push_back(a);
    }
  }
  c.added = j["added"].size();
  c.removed = j["removed"].size();
  c.moved = j["moved"].size();
  if (!j.contains("unchanged") || !j["unchanged"].is_number_unsigned())
    fail("unchanged", "not a count");
  c.unchanged = j["unchanged"].get<std::size_t>();
  if (j.contains("confirmed")) {
    const nlohmann::json& k = j["confirmed"];
    for (const auto& [key, to] :
         {std::pair<const char*, std::optional<std::size_t>*>{"removed", &c.removed_confirmed},
          {"moved", &c.moved_confirmed}}) {
      if (!k.is_object() || !k.contains(key) || !k[key].is_number_unsigned()) {
        fail(std::string("confirmed.") + key, "not a count");
      }
      *to = k[key].get<std::size_t>();
    }
    if (k.contains("added")) {
      if (!k["added"].is_number_unsigned()) fail("confirmed.added", "not a count");
      c.added_confirmed = k["added"].get<std::size_t>();
    }
  }
  return c;
}

// The floor plan named by --floor-plan or summary.json's floor_plan, if
// any; one line in d->notes when it cannot be read.
void LoadPlan(const ReportOptions& o, Data* d) {
  std::string dir = o.floor_plan, from = "--floor-plan";
  if (dir.empty() && d->summary.contains("floor_plan")) {
    from = "summary.json floor_plan";
    if (d->summary["floor_plan"].is_string() &&
        !d->summary["floor_plan"].get<std::string>().empty()) {
      dir = d->summary["floor_plan"].get<std::string>();
    } else {
      d->notes.push_back(
          "summary.json: floor_plan is not a folder name; the figures are drawn "
          "without a floor plan.");
      return;
    }
  }
  if (dir.empty() && d->summary.contains("floor_plan_beside_inputs") &&
      d->summary["floor_plan_beside_inputs"].is_string()) {
    dir = d->summary["floor_plan_beside_inputs"].get<std::string>();
    from = "summary.json floor_plan_beside_inputs";
    if (!dir.empty()) {
      d->notes.push_back("The floor plan drawn under the figures was found beside the inputs (" +
                         dir + "); the solve did not use it (build-map --floor-plan would).");
    }
  }
  if (dir.empty()) return;
  d->plan_dir = dir;
  try {
    d->plan = ReadIlcFloorPlan(dir);
  } catch (const std::exception& e) {
    d->notes.push_back("The floor plan " + dir + " (" + from + ") could not be read (" + e.what() +
                       "); the figures are drawn without it.");
    return;
  }
  // A plan of another floor than the map's: drawn as given, and said.
  if (!d->plan->floor.empty() && !d->map.floor.empty() && d->plan->floor != d->map.floor) {
    d->notes.push_back("The floor plan " + dir + " (" + from + ") is of floor '" + d->plan->floor +
                       "', the map of floor '" + d->map.floor +
                       "': a plan of another floor? It is drawn under the figures as given.");
  }
  auto add = [&](const std::vector<iloc::Polygon>& list, bool walkable) {
    for (std::size_t i = 0; i < list.size(); ++i) {
      const iloc::Polygon& poly = list[i];
      PlanShape s;
      s.index = i;
      s.walkable = walkable;
      s.x = Span::Empty();
      s.y = Span::Empty();
      for (const Ring& r : poly) {
        for (const Vector2d& p : r) {
          s.x.Include(p.x());
          s.y.Include(p.y());
        }
      }
      if (!s.x.empty()) d->plan_shapes.push_back(s);
    }
  };
  add(d->plan->outline, true);
  add(d->plan->obstacles, false);
}

// Without a truth from the caller, the simulator truth summary.json names:
// `truth` (build-map --truth) or `truth_beside_inputs` (a truth.json in an
// input folder, not used by the solve: said in d->notes). One that cannot
// be read is a note, not an error.
void LoadNamedTruth(Data* d) {
  if (d->truth != nullptr) return;
  for (const char* key : {"truth", "truth_beside_inputs"}) {
    if (!d->summary.contains(key) || !d->summary[key].is_string()) continue;
    const std::string path = d->summary[key].get<std::string>();
    if (path.empty()) continue;
    try {
      d->named_truth = std::make_shared<const GroundTruth>(ReadGroundTruth(path));
    } catch (const std::exception& e) {
      d->notes.push_back("The simulator truth " + path + " (summary.json " + key +
                         ") could not be read (" + e.what() +
                         "); the figures are drawn without it.");
      return;
    }
    d->truth = d->named_truth.get();
    if (std::string(key) == "truth_beside_inputs") {
      d->notes.push_back(
          "The walls and true AP positions drawn come from the simulator truth found "
          "beside the inputs (" +
          path +
          "); the solve did not use it (build-map "
          "--truth would score against it).");
    }
    return;
  }
}

// What build-map wrote into `dir`; `floor_only`: only what the floor figure
// draws (map.json, summary.json, trajectories/, the floor plan).
Data Load(const std::string& dir, const GroundTruth* truth, const ReportOptions& options,
          bool floor_only = false) {
  Data d;
  d.truth = truth;
  d.map = ReadLandmarkMap(dir + "/map.json");
  const std::string summary_path = dir + "/summary.json";
  if (fs::exists(summary_path)) {
    std::string why;
    d.summary = ReadJsonObjectFile(summary_path, &why);
    if (d.summary.is_null()) {
      d.summary_note = "summary.json could not be read (" + why +
                       "): the run's summary, what was set aside and summary.json's floor_plan are "
                       "not shown.";
      d.notes.push_back(d.summary_note);
    }
  }
  LoadNamedTruth(&d);
  if (fs::is_directory(dir + "/trajectories")) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir + "/trajectories")) {
      if (e.path().extension() == ".csv") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) {
      const CsvTable t = ReadCsvTable(f.string());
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
  if (!floor_only && fs::exists(dir + "/marks.csv")) {
    const CsvTable t = ReadCsvTable(dir + "/marks.csv");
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
  if (!floor_only && fs::exists(dir + "/readings.csv")) {
    const CsvTable t = ReadCsvTable(dir + "/readings.csv");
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
  if (!floor_only && fs::exists(dir + "/convergence.csv")) {
    const CsvTable t = ReadCsvTable(dir + "/convergence.csv");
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
  if (!floor_only && d.map.kind == MeasurementKind::kRssi && fs::exists(dir + "/radio_map.json")) {
    d.radio = ReadRadioMapFile(dir + "/radio_map.json");
  }
  if (d.truth != nullptr) {
    for (const TrueAp& ap : d.truth->aps) d.true_aps[ap.bssid] = {ap.x_m, ap.y_m};
  }
  // Sessions set aside or unplaced: a trajectory of one (if there) is drawn
  // in grey, not as the map's.
  std::set<std::string> aside;
  if (d.summary.contains("excluded_sessions") && d.summary["excluded_sessions"].is_array()) {
    for (const auto& e : d.summary["excluded_sessions"]) {
      if (e.is_object() && e.contains("session") && e["session"].is_string()) {
        aside.insert(e["session"].get<std::string>());
      }
    }
  }
  if (d.summary.contains("unplaced_sessions") && d.summary["unplaced_sessions"].is_array()) {
    for (const auto& e : d.summary["unplaced_sessions"]) {
      if (e.is_string()) aside.insert(e.get<std::string>());
    }
  }
  for (Walk& w : d.walks) w.excluded = aside.count(w.id) > 0;
  LoadPlan(options, &d);
  if (!floor_only && fs::exists(dir + "/changes.json")) {
    try {
      d.changes = ReadChanges(dir + "/changes.json");
    } catch (const std::exception& e) {
      d.changes_note = std::string("changes.json could not be read (") + e.what() +
                       "): what changed since the previous map is not shown.";
    }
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
  for (const PlanShape& s : d.plan_shapes) {
    if (!s.walkable) continue;
    for (double v : {s.x.lo, s.x.hi}) x->Include(v);
    for (double v : {s.y.lo, s.y.hi}) y->Include(v);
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

// Floor plan colours: the walkable area, and the shops (places a walker
// does not enter) a little darker.
const char* const kPlanArea = "#f2f0ea";
const char* const kPlanShop = "#dcd7cb";
const char* const kSetAside = "#9a9a9a";

// The floor plan under a figure in map coordinates (call first): the
// walkable area and the shops as light filled polygons with thin strokes,
// each a <path class="plan-area"> or <path class="plan-shop">. Over a heat
// map (`outline_only`), only their outlines, in white. Polygons outside the
// plot's extent are left out.
void DrawIlcPlan(const Data& d, SvgPlot* p, bool outline_only) {
  if (!d.plan) return;
  const Span& xs = p->x_span();
  const Span& ys = p->y_span();
  for (const bool walkable : {true, false}) {
    std::vector<const SvgPlot::Rings*> shown;
    for (const PlanShape& s : d.plan_shapes) {
      if (s.walkable != walkable) continue;
      if (s.x.hi < xs.lo || s.x.lo > xs.hi || s.y.hi < ys.lo || s.y.lo > ys.hi) continue;
      shown.push_back(walkable ? &d.plan->outline[s.index] : &d.plan->obstacles[s.index]);
    }
    SvgPlot::PolygonStyle st;
    st.css_class = walkable ? "plan-area" : "plan-shop";
    if (outline_only) {
      st.fill = "none";
      st.stroke = "#ffffff";
      st.stroke_opacity = 0.55;
      st.stroke_width_px = 0.6;
    } else {
      st.fill = walkable ? kPlanArea : kPlanShop;
      st.stroke = walkable ? "#aaa496" : "#b3ad9f";
      st.stroke_width_px = walkable ? 0.8 : 0.5;
    }
    p->Polygons(shown, st);
  }
}

// What a figure in map coordinates draws under its data: the ILC plan
// (DrawIlcPlan) and a simulated venue's walls (from the truth).
void DrawPlan(const Data& d, SvgPlot* p, bool outline_only = false) {
  DrawIlcPlan(d, p, outline_only);
  DrawWalls(d, p);
}

// The caption's words for the plan, or "".
std::string PlanCaption(const Data& d) {
  if (!d.plan) return "";
  return " Under it the floor plan (" + d.plan_dir + "): walkable area light, shops darker.";
}

struct Figure {
  std::string id, title, caption, svg;
};

std::string FigureHtml(const Figure& f) {
  return "<figure data-figure=\"" + f.id + "\"><h2>" + XmlEscape(f.title) + "</h2>\n" + f.svg +
         "<figcaption>" + XmlEscape(f.caption) + "</figcaption></figure>\n";
}

// Numbers the plots of one page (their clip paths), from 1 for each
// MakeReport: the same folder gives the same page. A page of several
// folders' figures (the index) gives each its own prefix.
thread_local int plot_counter = 0;
thread_local std::string plot_prefix;

SvgPlot::Options Opts(double w, double h, const std::string& title, const std::string& xl,
                      const std::string& yl, bool equal = false) {
  SvgPlot::Options o;
  o.id = plot_prefix + "plot" + std::to_string(++plot_counter);
  o.width_px = w;
  o.height_px = h;
  o.title = title;
  o.x_label = xl;
  o.y_label = yl;
  o.equal_aspect = equal;
  return o;
}

std::string Count(std::size_t n, const std::string& one, const std::string& many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

// --- The figures --------------------------------------------------------

Figure FloorFigure(const Data& d) {
  Span x, y;
  FloorSpan(d, &x, &y);
  SvgPlot p(x, y, Opts(900, 620, "", "x (m)", "y (m)", true));
  DrawPlan(d, &p);
  bool any_aside = false;
  // Over a plan's fills the walks need more contrast.
  const std::string walk_colour = d.plan ? "#e6550d" : "#f4a582";
  for (const Walk& w : d.walks) {
    if (w.excluded) {
      p.Polyline(Thin(w.refined, 1500), kSetAside, 1.0, "4,3");
      any_aside = true;
    } else {
      p.Polyline(Thin(w.refined, 1500), walk_colour, 1.0, "", d.plan ? 0.8 : 1.0);
    }
  }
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
  p.Legend("refined walks", walk_colour, "line");
  if (any_aside) p.Legend("set-aside sessions", kSetAside, "dash");
  if (!d.true_aps.empty()) p.Legend("true AP (x), error (line)", "#d62728", "line");
  if (d.plan) {
    p.Legend("walkable area (plan)", kPlanArea, "box");
    p.Legend("shops (plan)", kPlanShop, "box");
  }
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
  if (any_aside) f.caption += "; sessions set aside dashed grey";
  f.caption += "." + PlanCaption(d) + " Hover a dot for its id, sigma and readings.";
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
  bool any_truth = false, any_aside = false;
  std::size_t too_little = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const Walk& w = d.walks[k];
    Span x, y;
    WalkSpan(d, w, 20.0, &x, &y);
    SvgPlot p(x, y,
              Opts(430, 330, w.excluded ? w.id + " (set aside)" : w.id, "x (m)", "y (m)", true));
    DrawPlan(d, &p);
    if (!w.truth.empty()) {
      p.Polyline(Thin(w.truth, 1200), kTruth, 1.0);
      any_truth = true;
    }
    // A session set aside (its CSV left from elsewhere): grey, not the map's.
    if (!w.dr.empty()) p.Polyline(Thin(w.dr, 1200), w.excluded ? "#c8c8c8" : kDr, 1.2, "5,3");
    p.Polyline(Thin(w.refined, 1200), w.excluded ? kSetAside : kRefined, 1.4);
    any_aside = any_aside || w.excluded;
    // A walk with too little data (a few seconds standing still: one pose,
    // no step) would be an empty panel: it says so, at the position it has.
    double walked_m = 0;
    for (std::size_t i = 1; i < w.refined.size(); ++i)
      walked_m += (w.refined[i] - w.refined[i - 1]).norm();
    if (w.refined.size() < 2 || walked_m < 1.0) {
      if (!w.refined.empty()) p.Dot(w.refined.front(), 3.5, w.excluded ? kSetAside : kRefined);
      const double seconds = w.t_s.size() < 2 ? 0.0 : w.t_s.back() - w.t_s.front();
      p.Message("Too little data to draw a walk: " + Count(w.refined.size(), "pose", "poses") +
                " over " + Fmt("%.1f s", seconds) + ", " + Fmt("%.1f m", walked_m) + " walked");
      ++too_little;
    }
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
  f.caption =
      "Per session, zoomed to its walk: the dead reckoning alone (dashed, from the same start) and "
      "the "
      "refined walk" +
      std::string(any_truth ? ", with the true path in black (walls light grey)" : "") +
      "; marks: filled = used as anchor, ring = scored only." +
      (any_aside ? " Sessions set aside or unplaced (summary.json excluded_sessions, "
                   "unplaced_sessions) in grey."
                 : "") +
      PlanCaption(d);
  if (too_little > 0) {
    f.caption += " " + Count(too_little, "session has", "sessions have") +
                 " too little data for a walk (fewer than 2 poses or under 1 m walked): "
                 "its panel says so.";
  }
  if (d.walks.size() > n) {
    f.caption +=
        " The first " + std::to_string(n) + " of " + std::to_string(d.walks.size()) + " sessions.";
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
    if (w.truth.empty() || w.excluded) continue;
    e.from_truth = true;
    for (std::size_t i = 0; i < w.truth.size(); ++i) {
      e.refined.push_back((w.refined[i] - w.truth[i]).norm());
      if (!w.dr.empty()) e.dr.push_back((w.dr[i] - w.truth[i]).norm());
    }
  }
  if (e.from_truth) return e;
  std::set<std::string> aside;
  for (const Walk& w : d.walks) {
    if (w.excluded) aside.insert(w.id);
  }
  for (const Mark& m : d.marks) {
    if (m.anchor || aside.count(m.session)) continue;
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
  // The sessions by colour in a table under the figure, with their full
  // ids (an ILC id is 24 characters: the legend has room for fewer).
  std::string key = TableHead({"", "session", "refined, mean (m)", "dead reckoning, mean (m)"});
  auto mean_of = [](const std::vector<Vector2d>& v) {
    double s = 0;
    for (const Vector2d& x : v) s += x.y() / v.size();
    return v.empty() ? std::string("-") : Fmt("%.2f", s);
  };
  for (std::size_t k = 0; k < n; ++k) {
    const Walk& w = d.walks[k];
    if (w.excluded) continue;
    const std::string colour = kSessionColours[k % 12];
    const double t0 = w.t_s.empty() ? 0.0 : w.t_s.front();
    std::vector<Vector2d> er, ed;
    if (all.from_truth && !w.truth.empty()) {
      for (std::size_t i = 0; i < w.truth.size(); ++i) {
        er.emplace_back(w.t_s[i] - t0, (w.refined[i] - w.truth[i]).norm());
        if (!w.dr.empty()) ed.emplace_back(w.t_s[i] - t0, (w.dr[i] - w.truth[i]).norm());
      }
      p.Polyline(Thin(ed, 1000), colour, 1.0, "4,3", 0.7, w.id + ": dead reckoning");
      p.Polyline(Thin(er, 1000), colour, 1.6, "", 1.0, w.id + ": refined");
    } else {
      for (const Mark& m : d.marks) {
        if (m.session != w.id || m.anchor) continue;
        er.emplace_back(m.t_s - t0, (m.refined - m.mark).norm());
        ed.emplace_back(m.t_s - t0, (m.dr - m.mark).norm());
      }
      if (er.empty()) continue;  // no scored mark: not in the figure
      p.Polyline(ed, colour, 1.0, "4,3", 0.7, w.id + ": dead reckoning");
      p.Polyline(er, colour, 1.6, "", 1.0, w.id + ": refined");
      for (const Vector2d& v : er)
        p.Dot(v, 2.5, colour, "none", w.id + Fmt(": refined %.2f m", v.y()));
      for (const Vector2d& v : ed) {
        p.Dot(v, 2.5, "white", colour, w.id + Fmt(": dead reckoning %.2f m", v.y()));
      }
    }
    key += "<tr><td><span class=\"swatch\" style=\"background:" + colour + "\"></span></td>" +
           Td(w.id) + Td(mean_of(er)) + Td(mean_of(ed)) + "</tr>\n";
  }
  key += "</table>\n";
  p.Legend("refined", "#555555", "line");
  p.Legend("dead reckoning", "#555555", "dash");
  Figure f{"error-along", "Error along each walk", "", p.Svg() + key};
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
  f.caption = std::string(e.from_truth ? "Against the true path" : "At the scored marks") + " (" +
              std::to_string(e.refined.size()) + " points): refined mean " +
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
    SvgPlot::Options opts =
        Opts(430, 320, ap->id, "distance (m)", range ? "measured range (m)" : "RSSI (dBm)");
    opts.log_x = !range;
    if (range) x = {0, x.hi};
    SvgPlot p(x, y, opts);
    // Readings (at most 600 shown, evenly), corrected to the map's reference
    // device: the model's own curve is then comparable.
    const std::vector<const Reading*>& rs = it->second;
    const std::size_t step = std::max<std::size_t>(1, rs.size() / 600);
    for (std::size_t i = 0; i < rs.size(); i += step) {
      const double model =
          range ? d.map.range_scale * rs[i]->distance_m + d.map.range_offset_m
                : PredictRssiDbm(rs[i]->distance_m, ap->path_loss.a_dbm, ap->path_loss.gamma);
      const double offset = rs[i]->predicted - model;  // device offset (RSSI)
      p.Dot({std::max(rs[i]->distance_m, kMinDistanceM), rs[i]->value - offset}, 1.6, "#1f77b4");
    }
    std::vector<Vector2d> curve;
    for (int k = 0; k <= 60; ++k) {
      const double dd =
          range
              ? x.lo + (x.hi - x.lo) * k / 60.0
              : std::pow(10.0, std::log10(x.lo) + (std::log10(x.hi) - std::log10(x.lo)) * k / 60.0);
      curve.emplace_back(dd, range ? d.map.range_scale * dd + d.map.range_offset_m
                                   : PredictRssiDbm(dd, ap->path_loss.a_dbm, ap->path_loss.gamma));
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
    DrawPlan(d, &p, true);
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
  f.caption =
      "RSSI predicted by the map (the AP's position and path-loss model) for the most-read "
      "APs, with the cells measured along the walks as dots in the same colour scale "
      "(corrected to the reference device); red cross: the AP's estimated position." +
      std::string(d.plan ? " The floor plan's walkable area and shops outlined in white." : "");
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
  Vector2d at = d.walks.empty() || d.walks.front().refined.empty()
                    ? Vector2d(cells[0]->x_m, cells[0]->y_m)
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
  SvgPlot::Options opts =
      Opts(560, 520, "", "fingerprint (walk order)", "fingerprint (walk order)", true);
  opts.colour_bar = true;
  SvgPlot p(Span{0, static_cast<double>(n)}, Span{0, static_cast<double>(n)}, opts);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      // Bright = similar (small signal distance).
      p.Cell(i, j, i + 1.0, j + 1.0, Viridis(1.0 - dist[i * n + j] / std::max(max_d, 1e-9)));
    }
  }
  p.ColourBar(max_d, 0, "dB");
  Figure f{"similarity", "Fingerprint similarity matrix (thesis Fig. 4.8)", "", p.Svg()};
  f.caption =
      "Signal-space distance (RMS difference over the APs heard in either, not heard = "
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
  DrawPlan(d, &p);
  for (std::size_t i = 0; i < where.size(); ++i) {
    p.Dot(where[i], 3.2, Viridis(err[i] / std::max(p95, 1e-9)), "none", Fmt("%.2f m", err[i]));
  }
  for (const MapAp& ap : d.map.aps) p.Dot(ap.xy_m, 2.5, "white", kRefined, ap.id);
  p.ColourBar(0, p95, "m");
  Figure f{"knn-error", "Per-location KNN error (thesis Fig. 4.11)", "", p.Svg()};
  f.caption =
      "Weighted KNN (k = 10, the library's default) on the fingerprint cells measured "
      "along the walks (at most 3000), two folds (alternate cells of the walk order locate with "
      "the "
      "others): the error at each cell, colour capped at its 95th percentile. Mean " +
      Fmt("%.2f", mean) + " m, median " + Fmt("%.2f", sorted[sorted.size() / 2]) + " m over " +
      std::to_string(err.size()) + " cells; rings: the map's APs." + PlanCaption(d);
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
  // The final solution's extent (the floor figure's: the refined walks, the
  // map's APs, the plan): a landmark outside it at some iteration has
  // wandered off the floor, and its distance there does not set the axis; a
  // point beyond the axis is marked at the top edge instead.
  Span ex, ey;
  FloorSpan(d, &ex, &ey);
  auto inside = [&](const Vector2d& p) {
    return p.x() >= ex.lo && p.x() <= ex.hi && p.y() >= ey.lo && p.y() <= ey.hi;
  };
  struct Point {
    std::size_t landmark, iteration;
    double distance_m;
  };
  std::vector<Point> wanderers;  // outside the final extent
  std::vector<std::vector<Vector2d>> lines(ids.size());
  std::vector<Vector2d> mean;
  double hi = 0, hi_all = 0;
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
      hi_all = std::max(hi_all, e);
      if (inside(it->second)) {
        hi = std::max(hi, e);
      } else {
        wanderers.push_back({a, k, e});
      }
    }
    if (c > 0) mean.emplace_back(static_cast<double>(k), s / c);
  }
  if (!(hi > 0)) hi = std::max(hi_all, 1.0);
  const double top = hi * 1.05;
  std::size_t mean_beyond = 0;  // iterations where the wanderers pull the mean past the axis
  for (const Vector2d& v : mean) mean_beyond += v.y() > top;
  SvgPlot p(
      Span{0, static_cast<double>(d.conv_xy.size() - 1)}, Span{0, top},
      Opts(560, 380, "", "solver iteration",
           truth ? "distance to the true position (m)" : "distance to the final position (m)"));
  for (std::size_t a = 0; a < lines.size() && a < 60; ++a) {
    p.Polyline(lines[a], "#9ecae1", 0.8, "", 1.0, ids[a]);
  }
  p.Polyline(mean, "#08519c", 2.2);
  // Beyond the axis: a red marker at the edge, the full distance on hover.
  std::set<std::size_t> beyond_ids;
  std::size_t beyond = 0;
  const double edge = top - 0.018 * top;  // just inside the clip
  for (const Point& w : wanderers) {
    if (w.distance_m <= top) continue;
    ++beyond;
    beyond_ids.insert(w.landmark);
    if (beyond > 400) continue;  // the count is in the caption
    p.Dot({static_cast<double>(w.iteration), edge}, 3, "#d62728", "white",
          ids[w.landmark] + ": " + Fmt("%.0f m", w.distance_m) + " at iteration " +
              std::to_string(w.iteration) + " (off the floor; beyond the axis)");
  }
  p.Legend("mean", "#08519c", "line");
  p.Legend("each landmark", "#9ecae1", "line");
  if (beyond > 0) p.Legend("past the axis (edge)", "#d62728", "dot");  // fits the legend box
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
              "mean over the " +
              std::to_string(ids.size()) + " landmarks of the map." + costs +
              " The axis is set by the landmarks while within the final solution's extent (" +
              Fmt("%.0f", ex.hi - ex.lo) + " x " + Fmt("%.0f", ey.hi - ey.lo) + " m).";
  if (beyond > 0) {
    f.caption += " " + Count(beyond_ids.size(), "landmark wanders", "landmarks wander") +
                 " off the floor during the solve, farther than the axis (up to " +
                 Fmt("%.0f", hi_all) + " m): " + Count(beyond, "point", "points") +
                 " marked red at the top edge" + (beyond > 400 ? " (the first 400)" : "") +
                 "; hover one for its id and distance.";
    if (mean_beyond > 0) {
      f.caption += " They pull the mean past the axis too at " +
                   Count(mean_beyond, "iteration", "iterations") + ".";
    }
  }
  return f;
}

// --- The sections: what changed since the previous map, what was set aside

struct Section {
  std::string id, title, html;
};

std::string Xy(const Vector2d& p) {
  return "(" + Fmt("%.1f", p.x()) + ", " + Fmt("%.1f", p.y()) + ")";
}

// summary.json's list `key` of {id, readings, reason} (dropped, excluded_aps)
// by id; entries that are not such objects are counted in *bad.
struct LandmarkRow {
  std::string id, reason;
  double readings = NAN;
};
std::vector<LandmarkRow> LandmarkRows(const nlohmann::json& s, const char* key, std::size_t* bad) {
  std::vector<LandmarkRow> rows;
  if (!s.contains(key) || !s[key].is_array()) return rows;
  for (const auto& e : s[key]) {
    if (!e.is_object() || !e.contains("id") || !e["id"].is_string()) {
      ++*bad;
      continue;
    }
    LandmarkRow r;
    r.id = e["id"].get<std::string>();
    if (e.contains("reason") && e["reason"].is_string()) r.reason = e["reason"].get<std::string>();
    if (e.contains("readings") && e["readings"].is_number())
      r.readings = e["readings"].get<double>();
    rows.push_back(r);
  }
  return rows;
}

std::string Readings(double n) { return std::isfinite(n) ? Fmt("%.0f", n) : "-"; }

std::optional<Section> ChangesSection(const Data& d, std::vector<Figure>* figure) {
  if (!d.changes && d.changes_note.empty()) return std::nullopt;
  Section sec{"changes", "Changes since the previous map", ""};
  std::string& h = sec.html;
  if (!d.changes) {
    h = "<p class=\"lead\">" + XmlEscape(d.changes_note) + "</p>\n";
    return sec;
  }
  const Changes& c = *d.changes;
  h += "<p class=\"lead\">Since the previous map" +
       (c.previous_map.empty() ? std::string() : " (" + XmlEscape(c.previous_map) + ")") + ": " +
       std::to_string(c.added) + " new" +
       (c.added_confirmed ? " (" + std::to_string(*c.added_confirmed) + " confirmed)" : "") + ", " +
       std::to_string(c.removed) + " gone" +
       (c.removed_confirmed ? " (" + std::to_string(*c.removed_confirmed) + " confirmed)" : "") +
       ", " + std::to_string(c.moved) + " moved" +
       (c.moved_confirmed ? " (" + std::to_string(*c.moved_confirmed) + " confirmed)" : "") + ", " +
       std::to_string(c.unchanged) + " unchanged (changes.json).</p>\n";
  if (c.removed_confirmed || c.moved_confirmed) {
    h += "<p>" +
         XmlEscape(
             "Confirmed by the nights' evidence: a gone AP not heard over enough walking near "
             "it; a moved AP whose readings tonight alone place it at tonight's position "
             "rather than the previous one, and the previous night's alone at the previous "
             "one (one night's readings tell where it is, not where it was); a new AP that "
             "the previous night walked near and never heard. Both need the previous night's "
             "build folder beside its map. Unconfirmed: the data do not show it, either way "
             "(too little walking near it, heard but not mapped, readings that fit both "
             "places, or no previous night's folder); the reason says which.") +
         "</p>\n";
  }
  std::string rule = "An AP moved when its displacement is at least ";
  rule += std::isfinite(c.min_move_m) ? Fmt("%g", c.min_move_m) + " m" : "the threshold";
  rule += " and significant under both maps' covariances (squared Mahalanobis distance at least ";
  rule += std::isfinite(c.min_mahalanobis2) ? Fmt("%g", c.min_mahalanobis2) : "the threshold";
  rule += "); new = in tonight's map only, gone = in the previous map only.";
  h += "<p>" + XmlEscape(rule) + "</p>\n";
  // Evidence beyond changes.json: tonight's map, and what summary.json says
  // about an AP that is not in it.
  std::set<std::string> released;
  if (d.summary.contains("released") && d.summary["released"].is_array()) {
    for (const auto& r : d.summary["released"]) {
      if (r.is_string()) released.insert(r.get<std::string>());
    }
  }
  std::size_t bad = 0;
  std::map<std::string, LandmarkRow> dropped, excluded;
  for (const LandmarkRow& r : LandmarkRows(d.summary, "dropped", &bad)) dropped[r.id] = r;
  for (const LandmarkRow& r : LandmarkRows(d.summary, "excluded_aps", &bad)) excluded[r.id] = r;
  // The figure.
  Span x, y;
  FloorSpan(d, &x, &y);
  for (const ChangedAp& a : c.aps) {
    for (const Vector2d* p : {&a.from, &a.to}) {
      if ((p == &a.from && a.kind == "new") || (p == &a.to && a.kind == "gone")) continue;
      x.Include(p->x());
      y.Include(p->y());
    }
  }
  SvgPlot p(x, y, Opts(900, 620, "", "x (m)", "y (m)", true));
  DrawPlan(d, &p);
  std::set<std::string> changed;
  for (const ChangedAp& a : c.aps) changed.insert(a.id);
  for (const MapAp& ap : d.map.aps) {
    if (!changed.count(ap.id)) p.Dot(ap.xy_m, 2.2, "#bdbdbd", "none", ap.id + ": unchanged");
  }
  const char* const kNew = "#2ca02c";
  const char* const kGone = "#d62728";
  const char* const kMoved = "#ff7f0e";
  const bool number = c.aps.size() <= 80;
  std::unordered_map<std::string, const MapAp*> by_id;  // Find is a linear scan
  for (const MapAp& ap : d.map.aps) by_id.emplace(ap.id, &ap);
  // The 95 % ellipses under the markers: the previous map's dashed, tonight's
  // solid (from changes.json, else tonight's from map.json). A covariance
  // not computed (build-map's 1e4 m^2 placeholder) is not drawn.
  auto known = [](const std::optional<Eigen::Matrix2d>& m) {
    return m && m->allFinite() && m->diagonal().maxCoeff() < 1e4 * 0.999;
  };
  bool any_previous = false, any_tonight = false;
  for (const ChangedAp& a : c.aps) {
    const char* colour = a.kind == "new" ? kNew : a.kind == "gone" ? kGone : kMoved;
    std::optional<Eigen::Matrix2d> tonight = a.to_cov;
    const auto now = by_id.find(a.id);
    if (!tonight && a.kind != "gone" && now != by_id.end()) tonight = now->second->covariance_m2;
    if (a.kind != "new" && known(a.from_cov)) {
      p.Ellipse(a.from, *a.from_cov, kChi2Two95, colour, "4,3");
      any_previous = true;
    }
    if (a.kind != "gone" && known(tonight)) {
      p.Ellipse(a.to, *tonight, kChi2Two95, colour);
      any_tonight = true;
    }
  }
  for (std::size_t i = 0; i < c.aps.size(); ++i) {
    const ChangedAp& a = c.aps[i];
    const std::string n = std::to_string(i + 1);
    if (a.kind == "new") {
      p.Dot(a.to, 4, kNew, "white", n + ". " + a.id + ": new at " + Xy(a.to) + " m");
      if (number) p.Label(a.to, n, 10, kNew);
    } else if (a.kind == "gone") {
      p.Cross(a.from, 4, kGone);
      // Transparent, not "none": an unpainted shape gets no hover.
      p.Dot(a.from, 5, "transparent", "none", n + ". " + a.id + ": gone from " + Xy(a.from) + " m");
      if (number) p.Label(a.from, n, 10, kGone);
    } else {
      p.Dot(a.from, 3.5, "white", kMoved);
      p.Arrow(a.from, a.to, kMoved, 1.4, 8, 3.5);
      p.Dot(a.to, 3, kMoved, "none",
            n + ". " + a.id + ": moved " + Fmt("%.1f", a.distance_m) + " m, " + Xy(a.from) +
                " -> " + Xy(a.to) + " m, Mahalanobis^2 " + Fmt("%.1f", a.mahalanobis2));
      if (number) p.Label(a.to, n, 10, "#b35806");
    }
  }
  p.Legend("new", kNew, "dot");
  p.Legend("gone", kGone, "cross");
  p.Legend("moved (old -> new)", kMoved, "line");
  p.Legend("unchanged (tonight's map)", "#bdbdbd", "dot");
  Figure f{"changes", "What changed", "", p.Svg()};
  std::string ellipses;
  if (any_previous || any_tonight) {
    ellipses =
        std::string(" The 95 % ellipses: ") + (any_previous ? "the previous map's dashed" : "") +
        (any_previous && any_tonight ? ", " : "") + (any_tonight ? "tonight's solid" : "") + ".";
  }
  f.caption =
      "The APs new tonight (green), gone since the previous map (red x, at their old "
      "place) and moved (orange arrow from the previous position to tonight's), over "
      "tonight's unchanged APs (grey)" +
      std::string(number && !c.aps.empty() ? "; numbers are the rows of the table below" : "") +
      "." + ellipses + PlanCaption(d) + " Hover a marker for its id.";
  h += FigureHtml(f);
  figure->push_back(f);
  // The table.
  if (c.aps.empty()) {
    h += "<p>No AP is new, gone or moved.</p>\n";
    return sec;
  }
  const bool walked = std::isfinite(c.near_radius_m);
  const std::string within = walked ? "within " + Fmt("%g", c.near_radius_m) + " m" : "";
  if (walked) {
    h += "<p>" +
         XmlEscape("Walked near: metres of tonight's refined walks " + within +
                   " of the AP (for a moved AP near its previous / tonight's position). A gone AP "
                   "with no reading tonight over at least " +
                   Fmt("%g", c.gone_walked_near_m) +
                   " m walked that near is a strong case; with less, tonight says nothing about "
                   "it.") +
         "</p>\n";
  }
  h += TableHead({"#", "change", "AP", "previous (x, y) m", "tonight (x, y) m", "moved (m)",
                  "Mahalanobis\u00b2", "readings tonight", "walked near (m)", "sigma tonight (m)",
                  "verdict", "evidence"});
  for (std::size_t i = 0; i < c.aps.size(); ++i) {
    const ChangedAp& a = c.aps[i];
    const auto found = a.kind == "gone" ? by_id.end() : by_id.find(a.id);
    const MapAp* now = found == by_id.end() ? nullptr : found->second;
    // Tonight's walking near it (changes.json's evidence, when it has it).
    const bool near_known = walked && std::isfinite(a.walked_near_m);
    const std::string near_m = near_known ? Fmt("%.0f", a.walked_near_m) : "";
    std::string evidence;
    if (a.kind == "moved") {
      evidence = "displacement " + Fmt("%.1f", std::sqrt(std::max(0.0, a.mahalanobis2))) +
                 " sigma of both covariances";
      if (released.count(a.id)) evidence += "; its prior released and solved again (released)";
      if (near_known && std::isfinite(a.walked_near_to_m) && a.walked_near_to_m < c.near_radius_m) {
        evidence += "; weak: only " + Fmt("%.0f", a.walked_near_to_m) + " m walked " + within +
                    " of tonight's position";
      }
      if (!a.reason.empty()) evidence += "; " + a.reason;
    } else if (a.kind == "new") {
      evidence = "not in the previous map";
      if (!a.reason.empty()) evidence += "; " + a.reason;
    } else {
      std::string why;
      if (excluded.count(a.id)) {
        why = "set aside tonight: " + excluded[a.id].reason;
      } else if (dropped.count(a.id)) {
        why = "left out tonight: " + dropped[a.id].reason;
      }
      if (!a.reason.empty()) {
        evidence = a.reason + (why.empty() ? "" : "; " + why);
      } else if (!near_known || !std::isfinite(a.readings_tonight)) {
        evidence = why.empty() ? "no reading of it tonight" : why;
      } else if (a.readings_tonight > 0) {
        // Heard, and not in tonight's map: not gone.
        evidence = "not evidence: heard " + Readings(a.readings_tonight) + " times tonight, " +
                   near_m + " m walked " + within + (why.empty() ? "" : "; " + why);
      } else if (a.walked_near_m >= c.gone_walked_near_m) {
        evidence = "gone: 0 readings over " + near_m + " m walked " + within;
      } else {
        evidence = "not evidence: only " + near_m + " m walked " + within + " (0 readings)";
      }
    }
    double readings = now ? static_cast<double>(now->readings) : NAN;
    if (!now && excluded.count(a.id)) readings = excluded[a.id].readings;
    if (!now && dropped.count(a.id)) readings = dropped[a.id].readings;
    if (a.kind == "gone" && !excluded.count(a.id) && !dropped.count(a.id)) readings = 0;
    std::string readings_cell = Readings(readings);
    if (std::isfinite(a.readings_tonight)) {
      // changes.json: heard in tonight's input, and how many the solve used.
      readings_cell = Readings(a.readings_tonight);
      if (std::isfinite(a.readings_used) && a.readings_used != a.readings_tonight) {
        readings_cell += " (" + Readings(a.readings_used) + " used)";
      }
    }
    std::string near_cell = near_known ? near_m : "-";
    if (near_known && a.kind == "moved") {
      near_cell +=
          " / " + (std::isfinite(a.walked_near_to_m) ? Fmt("%.0f", a.walked_near_to_m) : "-");
    }
    h += "<tr class=\"" + a.kind + "\">" + Td(std::to_string(i + 1)) + Td(a.kind) + Td(a.id) +
         Td(a.kind == "new" ? "-" : Xy(a.from)) + Td(a.kind == "gone" ? "-" : Xy(a.to)) +
         Td(a.kind == "moved" ? Fmt("%.2f", a.distance_m) : "-") +
         Td(a.kind == "moved" ? Fmt("%.1f", a.mahalanobis2) : "-") + Td(readings_cell) +
         Td(near_cell) + Td(now ? Fmt("%.2f", std::sqrt(now->covariance_m2.trace())) : "-") +
         Td(a.verdict.empty() ? "-" : a.verdict) + Td(evidence) + "</tr>\n";
  }
  h += "</table>\n";
  return sec;
}

// A reason with its numbers replaced by N: the reasons of one kind together.
std::string ReasonKind(const std::string& reason) {
  std::string out;
  for (std::size_t i = 0; i < reason.size();) {
    const char ch = reason[i];
    const bool starts = std::isdigit(static_cast<unsigned char>(ch)) ||
                        (ch == '-' && i + 1 < reason.size() &&
                         std::isdigit(static_cast<unsigned char>(reason[i + 1])) &&
                         (i == 0 || reason[i - 1] == ' ' || reason[i - 1] == '('));
    if (!starts) {
      out += ch;
      ++i;
      continue;
    }
    ++i;
    while (i < reason.size() &&
           (std::isdigit(static_cast<unsigned char>(reason[i])) || reason[i] == '.' ||
            ((reason[i] == 'e' || reason[i] == 'E') && i + 1 < reason.size() &&
             (std::isdigit(static_cast<unsigned char>(reason[i + 1])) || reason[i + 1] == '-' ||
              reason[i + 1] == '+')) ||
            ((reason[i] == '-' || reason[i] == '+') &&
             (reason[i - 1] == 'e' || reason[i - 1] == 'E')))) {
      ++i;
    }
    if (!out.empty() && out.back() == '.') out.pop_back();  // ".5" is one number
    out += "N";
    if (i > 0 && reason[i - 1] == '.') out += '.';  // a sentence's last period
  }
  return out;
}

std::string Plural(std::size_t n, const std::string& word) {
  return std::to_string(n) + " " + word + (n == 1 ? "" : "s");
}

Section SetAsideSection(const Data& d, const ReportOptions& o) {
  Section sec{"set-aside", "Set aside, and the models chosen", ""};
  std::string& h = sec.html;
  const nlohmann::json& s = d.summary;
  if (!s.is_object()) {
    h = "<p class=\"lead\">No readable summary.json: what was set aside and which models were "
        "chosen is not known.</p>\n";
    return sec;
  }
  std::size_t bad = 0;
  auto array = [&](const char* key) -> const nlohmann::json* {
    if (!s.contains(key)) return nullptr;
    if (!s[key].is_array()) {
      ++bad;
      return nullptr;
    }
    return &s[key];
  };
  auto str = [](const nlohmann::json& e, const char* key) {
    return e.is_object() && e.contains(key) && e[key].is_string() ? e[key].get<std::string>()
                                                                  : std::string();
  };
  const auto num = JsonNumber;
  // Sessions: set aside (with the reason) and unplaced.
  struct SessionRow {
    std::string id, why;
  };
  std::vector<SessionRow> excluded, unplaced;
  if (const nlohmann::json* a = array("excluded_sessions")) {
    for (const auto& e : *a) {
      if (str(e, "session").empty()) {
        ++bad;
        continue;
      }
      excluded.push_back({str(e, "session"), str(e, "reason")});
    }
  }
  if (const nlohmann::json* a = array("unplaced_sessions")) {
    for (const auto& e : *a) {
      if (!e.is_string()) {
        ++bad;
        continue;
      }
      unplaced.push_back({e.get<std::string>(),
                          "nothing places it: no anchor, no known start and "
                          "no reading of a mapped landmark"});
    }
  }
  const std::vector<LandmarkRow> aps = LandmarkRows(s, "excluded_aps", &bad);
  const std::vector<LandmarkRow> dropped = LandmarkRows(s, "dropped", &bad);
  const nlohmann::json* loosened = array("loosened_priors");
  const nlohmann::json* models = array("models");
  // Only well-formed entries are rows and counts; the others are counted
  // in `bad` (the note at the end).
  std::vector<const nlohmann::json*> loosened_rows, model_rows;
  if (loosened) {
    for (const auto& e : *loosened) {
      if (e.is_object() && e.contains("session") && e["session"].is_string() &&
          e.contains("prior") && e["prior"].is_string()) {
        loosened_rows.push_back(&e);
      } else {
        ++bad;
      }
    }
  }
  if (models) {
    for (const auto& m : *models) {
      if (m.is_object() && m.contains("model") && m["model"].is_string() && m.contains("chosen") &&
          m["chosen"].is_string()) {
        model_rows.push_back(&m);
      } else {
        ++bad;
      }
    }
  }
  const std::size_t n_loosened = loosened_rows.size();
  const std::size_t n_models = model_rows.size();
  // By kind of reason, in order of first appearance.
  std::vector<std::string> kinds;
  std::map<std::string, std::vector<const LandmarkRow*>> by_kind;
  for (const LandmarkRow& r : dropped) {
    const std::string k = ReasonKind(r.reason.empty() ? "(no reason given)" : r.reason);
    if (by_kind[k].empty()) kinds.push_back(k);
    by_kind[k].push_back(&r);
  }
  h += "<p class=\"lead\">Set aside: " + Plural(excluded.size(), "session") + " and " +
       Plural(aps.size(), "AP") + " that did not fit; " + Plural(n_loosened, "prior") +
       " loosened; " + Plural(unplaced.size(), "session") + " unplaced; " +
       Plural(dropped.size(), "landmark") + " dropped (" + Plural(kinds.size(), "reason") + "); " +
       Plural(n_models, "model") + " chosen.</p>\n";
  std::string t;                             // the tables of the lists that have entries
  std::vector<std::string> none;             // the lists that are empty
  std::map<std::string, std::size_t> panel;  // walk id -> its index
  for (std::size_t i = 0; i < d.walks.size(); ++i) panel[d.walks[i].id] = i;
  auto trajectory = [&](const std::string& id) -> std::string {
    const auto it = panel.find(id);
    if (it == panel.end()) return "none (build-map writes no trajectory for it)";
    if (it->second >= o.max_sessions) {
      return "trajectories/" + id + ".csv, beyond the first " + std::to_string(o.max_sessions) +
             " panels (drawn grey in the floor figure)";
    }
    return "trajectories/" + id + ".csv, drawn grey in the trajectory figure";
  };
  // A list's heading, or (empty) its name in the line of those that are.
  auto heading = [&](const std::string& title, const std::string& name, bool empty) {
    if (empty) {
      none.push_back(name);
    } else {
      t += "<h3>" + XmlEscape(title) + "</h3>\n";
    }
    return !empty;
  };
  auto sessions = [&](const std::string& title, const std::string& name,
                      const std::vector<SessionRow>& rows) {
    if (!heading(title, name, rows.empty())) return;
    t += TableHead({"session", "reason", "trajectory"});
    for (const SessionRow& r : rows)
      t += "<tr>" + Td(r.id) + Td(r.why) + Td(trajectory(r.id)) + "</tr>\n";
    t += "</table>\n";
  };
  sessions("Sessions set aside (excluded_sessions)", "sessions set aside", excluded);
  if (heading("APs set aside (excluded_aps)", "APs set aside", aps.empty())) {
    t += TableHead({"AP", "readings", "reason"});
    for (const LandmarkRow& r : aps)
      t += "<tr>" + Td(r.id) + Td(Readings(r.readings)) + Td(r.reason) + "</tr>\n";
    t += "</table>\n";
  }
  if (heading("Priors loosened (loosened_priors)", "priors loosened", n_loosened == 0)) {
    t += TableHead({"session", "prior", "estimate", "out by (prior sigmas)", "prior sigma"});
    for (const nlohmann::json* row : loosened_rows) {
      const nlohmann::json& e = *row;
      const std::string what = str(e, "prior");
      const double v = num(e, "estimate"), from = num(e, "sigma_from"), to = num(e, "sigma_to");
      const bool rad = what == "heading_bias";
      auto val = [&](double x) {
        const double shown = rad ? x * 180.0 / 3.14159265358979323846 : x;
        return !std::isfinite(shown) ? std::string("-")
               : rad                 ? Fmt("%.1f deg", shown)
                                     : Fmt("%.4g", shown);
      };
      t += "<tr>" + Td(str(e, "session")) + Td(what) + Td(val(v)) +
           Td(std::isfinite(num(e, "sigmas")) ? Fmt("%.1f", num(e, "sigmas")) : "-") +
           Td(val(from) + " -> " + val(to)) + "</tr>\n";
    }
    t += "</table>\n";
  }
  sessions("Sessions unplaced (unplaced_sessions)", "sessions unplaced", unplaced);
  if (heading("Landmarks dropped, by reason (dropped)", "landmarks dropped", dropped.empty())) {
    t += TableHead({"reason (numbers as N)", "landmarks", "their readings", "for example"});
    double total_readings = 0;
    for (const std::string& k : kinds) {
      const std::vector<const LandmarkRow*>& rows = by_kind[k];
      double readings = 0;
      for (const LandmarkRow* r : rows) readings += std::isfinite(r->readings) ? r->readings : 0;
      total_readings += readings;
      std::string example;
      for (std::size_t i = 0; i < rows.size() && i < 3; ++i) {
        example += (i ? "; " : "") + rows[i]->id + ": " + rows[i]->reason;
      }
      if (rows.size() > 3) example += "; ...";
      t += "<tr>" + Td(k) + Td(std::to_string(rows.size())) + Td(Fmt("%.0f", readings)) +
           Td(example) + "</tr>\n";
    }
    t += "<tr class=\"total\">" + Td("all") + Td(std::to_string(dropped.size())) +
         Td(Fmt("%.0f", total_readings)) + Td("") + "</tr>\n</table>\n";
  }
  if (heading("Models chosen (models)", "models chosen", n_models == 0)) {
    t += TableHead({"model", "chosen", "criterion", "evidence"});
    // A refinement start kept as it is runs no solve: the sigma chosen
    // beside it weighs nothing then (cmd_build_map.cc AddRefineSettingsUsed
    // says which sigma a refinement used).
    std::string kept_as_is;
    for (const nlohmann::json* row : model_rows) {
      if (str(*row, "model") == "refine_start" && IsKeptAsIs(str(*row, "chosen"))) {
        kept_as_is = str(*row, "chosen");
      }
    }
    for (const nlohmann::json* row : model_rows) {
      const nlohmann::json& m = *row;
      const std::string chosen = str(m, "chosen");
      const std::string shown =
          str(m, "model") == "refine_rssi_sigma_db" && !kept_as_is.empty()
              ? chosen + " (not used while the start '" + kept_as_is +
                    "' is kept; a refinement solved where that start does not apply, e.g. "
                    "with --anchors all, weighs the WiFi by it, --keep-start lowest-cost by "
                    "refine's default)"
              : chosen;
      std::string ev;
      if (m.is_object() && m.contains("evidence") && m["evidence"].is_object()) {
        for (const auto& [candidate, score] : m["evidence"].items()) {
          const std::string v = score.is_number()   ? Fmt("%.6g", score.get<double>())
                                : score.is_string() ? score.get<std::string>()
                                                    : score.dump();
          const std::string one = XmlEscape(candidate + ": " + v);
          ev += (ev.empty() ? "" : "<br>") + (candidate == chosen ? "<b>" + one + "</b>" : one);
        }
      }
      t += "<tr>" + Td(str(m, "model")) + Td(shown) + Td(str(m, "criterion")) + "<td>" + ev +
           "</td></tr>\n";
    }
    t += "</table>\n";
  }
  if (!none.empty()) {
    std::string list;
    for (std::size_t i = 0; i < none.size(); ++i) {
      list += (i == 0 ? "" : i + 1 == none.size() ? " or " : ", ") + none[i];
    }
    h += "<p>No " + XmlEscape(list) + ".</p>\n";
  }
  h += t;
  if (bad > 0) {
    h += "<p class=\"note\">" + Count(bad, "entry", "entries") +
         " of summary.json could not be read (not of the expected form) and " +
         (bad == 1 ? "is" : "are") + " left out above.</p>\n";
  }
  return sec;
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
  num("median_radio_residual_sigmas", "%.2f",
      "median |radio residual| (sigmas; 0.67 if the model holds)");
  num("trajectory_rmse_aligned_m", "%.2f", "trajectory RMSE, aligned (m)");
  num("ap_error_mean_m", "%.2f", "AP error, mean (m)");
  num("landmark_rmse_aligned_m", "%.2f", "landmark RMSE, aligned (m)");
  num("landmark_rmse_similarity_m", "%.3f", "landmark RMSE, aligned with a scale (m)");
  num("similarity_scale", "%.4f", "scale of that alignment (truth / estimate)");
  num("mark_error_mean_m", "%.2f", "error at scored marks, mean (m)");
  num("dr_mark_error_mean_m", "%.2f", "dead reckoning at scored marks, mean (m)");
  num("aps_solved", "%.0f", "landmarks in the solve (those the data did not place are left out)");
  if (s.contains("aps_left_out") && s["aps_left_out"].is_object() &&
      s["aps_left_out"].value("by_reason", nlohmann::json()).is_object() &&
      s["aps_left_out"].value("total", nlohmann::json()).is_number()) {
    // The summary's own count, by reason: the same numbers as summary.json.
    std::string why;
    for (const auto& [kind, n] : s["aps_left_out"]["by_reason"].items()) {
      if (!n.is_number()) continue;
      std::string label = kind;
      std::replace(label.begin(), label.end(), '_', ' ');
      why += (why.empty() ? "" : ", ") + label + " " + Fmt("%.0f", n.get<double>());
    }
    row("landmarks left out", Fmt("%.0f", s["aps_left_out"]["total"].get<double>()) +
                                  (why.empty() ? "" : " (" + why + ")"));
  } else {
    num("aps_dropped", "%.0f",
        "landmarks left out (too few readings, too little spread, or not placed)");
  }
  if (s.contains("gauge") && s["gauge"].is_string()) row("gauge", s["gauge"].get<std::string>());
  if (d.plan) {
    row("floor plan", d.plan_dir + " (" + std::to_string(d.plan->obstacles.size()) + " shops; " +
                          Fmt("%.0f", d.plan->width_m) + " x " + Fmt("%.0f", d.plan->height_m) +
                          " m)");
  }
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
  if (s.contains("notes") && s["notes"].is_array()) {
    for (const auto& w : s["notes"]) {
      if (w.is_string()) row("note", w.get<std::string>());
    }
  }
  h += "</table>\n";
  return h;
}

// The page's own style (after kPageCss).
const char* const kStyle = R"(
h2 { font-size: 16px; margin: 4px 0; }
figure { margin: 24px 0; border-top: 1px solid #ddd; padding-top: 8px; }
figcaption { font-size: 13px; color: #444; max-width: 900px; margin-top: 4px; }
.grid { display: flex; flex-wrap: wrap; gap: 8px; }
table.summary { border-collapse: collapse; font-size: 13px; }
table.summary th { text-align: left; padding: 2px 12px 2px 0; font-weight: normal; color: #555; }
nav a { margin-right: 12px; font-size: 13px; }
section { margin: 24px 0; border-top: 1px solid #ddd; padding-top: 8px; font-size: 13px; }
section h3 { font-size: 14px; margin: 14px 0 4px; }
section figure { border-top: none; margin: 8px 0; }
table.rows tr.total td { font-weight: bold; }
span.swatch { display: inline-block; width: 18px; height: 4px; vertical-align: middle; }
figure table.rows { margin-top: 6px; }
)";

// Checks, once loaded, that every figure drew something (for people and for
// the headless-browser test): body[data-rendered] lists the figures that did,
// body[data-errors] any script error.
const char* const kCheck = R"(
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-errors', (document.body.getAttribute('data-errors') || '') + e.message + ';');
});
window.addEventListener('load', function () {
  var ok = [];
  document.querySelectorAll('figure[data-figure]').forEach(function (f) {
    var svgs = f.querySelectorAll('svg');
    var drawn = svgs.length > 0;
    svgs.forEach(function (s) { drawn = drawn && ilocDrawn(s); });
    if (drawn) ok.push(f.getAttribute('data-figure'));
  });
  document.body.setAttribute('data-rendered', ok.join(' '));
  var sections = [];
  document.querySelectorAll('section[data-section]').forEach(function (s) {
    var lead = s.querySelector('p.lead');
    if (lead && lead.textContent.length > 0 && lead.getBoundingClientRect().height > 0) {
      sections.push(s.getAttribute('data-section'));
    }
  });
  document.body.setAttribute('data-sections', sections.join(' '));
  var plan = 0;
  document.querySelectorAll('path.plan-area, path.plan-shop').forEach(function (p) {
    var b = p.getBBox();
    if (b.width > 0 && b.height > 0) ++plan;
  });
  if (plan > 0) document.body.setAttribute('data-plan-shapes', String(plan));
});
)";

}  // namespace

std::string MakeReport(const std::string& dir, const GroundTruth* truth,
                       const ReportOptions& options, std::vector<std::string>* figures) {
  const Data d = Load(dir, truth, options);
  const std::string& shown = options.folder_name.empty() ? dir : options.folder_name;
  plot_counter = 0;
  // The page's parts in order: the floor, what changed and what was set
  // aside, then the other figures. Each names itself in the navigation.
  struct Part {
    std::string id, title, html;
    std::vector<std::string> figures;  // the figures it holds
  };
  std::vector<Part> parts;
  auto add_figure = [&](const Figure& f) {
    parts.push_back({f.id, f.title, "<a id=\"" + f.id + "\"></a>" + FigureHtml(f), {f.id}});
  };
  add_figure(FloorFigure(d));
  std::vector<Figure> change_figures;
  if (const std::optional<Section> c = ChangesSection(d, &change_figures)) {
    Part part{c->id, c->title, "", {}};
    for (const Figure& f : change_figures) part.figures.push_back(f.id);
    part.html = "<section id=\"" + c->id + "\" data-section=\"" + c->id + "\"><h2>" +
                XmlEscape(c->title) + "</h2>\n" + c->html + "</section>\n";
    parts.push_back(part);
  }
  {
    const Section a = SetAsideSection(d, options);
    parts.push_back({a.id,
                     a.title,
                     "<section id=\"" + a.id + "\" data-section=\"" + a.id + "\"><h2>" +
                         XmlEscape(a.title) + "</h2>\n" + a.html + "</section>\n",
                     {}});
  }
  if (!d.walks.empty()) add_figure(TrajectoriesFigure(d, options));
  for (auto f : {ErrorAlongFigure(d, options), ErrorCdfFigure(d), PathLossFigure(d, options),
                 RadioMapFigure(d, options), SimilarityFigure(d, options), KnnErrorFigure(d),
                 ConvergenceFigure(d)}) {
    if (f) add_figure(*f);
  }
  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>iloc map "
      "report: " +
      XmlEscape(fs::path(shown).filename().string()) + "</title>\n<style>\n" + kPageCss + kStyle +
      "</style>\n</head>\n<body>\n<h1>iloc map report</h1>\n" + SummaryHtml(d, shown);
  std::vector<std::string> notes = d.notes;
  if (!d.walks.empty() && CollectErrors(d).refined.empty()) {
    // The two error figures are left out: said, not a silent gap (a new
    // user on F8 looked for the one the help promises).
    bool marks = false;
    for (const Mark& m : d.marks) marks = marks || m.anchor;
    notes.push_back(
        std::string("No position was scored: ") +
        (marks ? "every mark anchored its walk (--anchors all, build-map's default), so none is "
                 "left to score"
               : "the walks have no marks and no truth") +
        "; the error along each walk and its CDF are not drawn (build with --anchors first, or "
        "give --truth, to score them).");
  }
  for (const std::string& note : notes) html += "<p class=\"note\">" + XmlEscape(note) + "</p>\n";
  html += "<nav>";
  for (const Part& p : parts) html += "<a href=\"#" + p.id + "\">" + XmlEscape(p.title) + "</a>";
  html += "</nav>\n";
  for (const Part& p : parts) {
    html += p.html;
    if (figures) figures->insert(figures->end(), p.figures.begin(), p.figures.end());
  }
  html += std::string("<script>\n") + kDrawnJs + kCheck + "</script>\n</body></html>\n";
  return html;
}

void WriteReport(const std::string& dir, const GroundTruth* truth, const std::string& out_path,
                 const ReportOptions& options) {
  WriteStringAtomically(out_path, MakeReport(dir, truth, options));
}

FloorSvg MakeFloorSvg(const std::string& dir, const ReportOptions& options,
                      const std::string& id_prefix) {
  const Data d = Load(dir, nullptr, options, true);
  // The plots' ids start with the prefix while the figure is drawn, and
  // only then, also when drawing it throws.
  struct PrefixedIds {
    explicit PrefixedIds(const std::string& prefix) {
      plot_prefix = prefix;
      plot_counter = 0;
    }
    ~PrefixedIds() {
      plot_prefix.clear();
      plot_counter = 0;
    }
  } ids(id_prefix);
  FloorSvg out;
  out.svg = FloorFigure(d).svg;
  out.landmarks = d.map.aps.size();
  // Not the one about summary.json: the index reads that file itself.
  for (const std::string& n : d.notes) {
    if (n != d.summary_note) out.notes.push_back(n);
  }
  return out;
}

std::string Td(const std::string& text, const std::string& cls) {
  return "<td" + (cls.empty() ? std::string() : " class=\"" + cls + "\"") + ">" + XmlEscape(text) +
         "</td>";
}

std::string TableHead(const std::vector<std::string>& columns) {
  std::string h = "<table class=\"rows\"><tr>";
  for (const std::string& c : columns) h += "<th>" + XmlEscape(c) + "</th>";
  return h + "</tr>\n";
}

double JsonNumber(const nlohmann::json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}

nlohmann::json ReadJsonObjectFile(const std::string& path, std::string* why) {
  std::ifstream in(path);
  if (!in) {
    *why = WhyCannotOpen(path);
    return nlohmann::json();
  }
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    if (j.is_object()) return j;
    *why = "not a JSON object";
  } catch (const nlohmann::json::exception& e) {
    *why = std::string("not JSON: ") + e.what();
  }
  return nlohmann::json();
}

const char* const kPageCss =
    R"(body { font-family: sans-serif; margin: 24px; color: #222; max-width: 1400px; }
h1 { font-size: 22px; }
p.lead { font-size: 14px; font-weight: bold; }
p.note { font-size: 13px; color: #8a4b00; }
table.rows { border-collapse: collapse; font-size: 12px; }
table.rows th, table.rows td { border: 1px solid #ddd; padding: 2px 6px; text-align: left; vertical-align: top; }
table.rows th { background: #f4f4f4; font-weight: normal; color: #444; }
)";

const char* const kDrawnJs = R"(function ilocDrawn(s) {
  var b = s.getBBox(), r = s.getBoundingClientRect();
  var data = s.querySelectorAll('g[clip-path] circle, g[clip-path] ellipse, g[clip-path] polyline, ' +
                                'g[clip-path] polygon, g[clip-path] path, g[clip-path] rect, g[clip-path] line');
  return b.width > 0 && b.height > 0 && r.width > 0 && r.height > 0 && data.length > 0;
}
)";

ChangeCounts ReadChangeCounts(const std::string& path) {
  const Changes c = ReadChanges(path);
  ChangeCounts n;
  n.added = c.added;
  n.removed = c.removed;
  n.moved = c.moved;
  n.unchanged = c.unchanged;
  n.previous_map = c.previous_map;
  return n;
}

}  // namespace iloc::tools
