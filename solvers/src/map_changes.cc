#include "iloc/solvers/map_changes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/csv.h"
#include "iloc/radio/path_loss.h"

namespace iloc {

bool MapChangeOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "MapChangeOptions: " + what;
    return false;
  };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!nonneg(min_move_m)) return fail("min_move_m must be finite and >= 0");
  if (!nonneg(min_mahalanobis2)) return fail("min_mahalanobis2 must be finite and >= 0");
  for (const auto& [name, v] : {std::pair<const char*, double>{"near_radius_m", near_radius_m},
                                {"gone_walked_near_m", gone_walked_near_m},
                                {"confirm_block_s", confirm_block_s},
                                {"confirm_z", confirm_z}}) {
    if (!(std::isfinite(v) && v > 0)) return fail(std::string(name) + " must be finite and > 0");
  }
  if (confirm_min_blocks < 1) return fail("confirm_min_blocks must be at least 1");
  return true;
}

MapChanges CompareMaps(const LandmarkMap& previous, const LandmarkMap& current,
                       const MapChangeOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  MapChanges c;
  for (const MapAp& ap : current.aps) {
    const MapAp* before = previous.Find(ap.id);
    if (before == nullptr) {
      c.added.push_back({ap, {}});
      continue;
    }
    MovedAp m;
    m.id = ap.id;
    m.from_m = before->xy_m;
    m.to_m = ap.xy_m;
    m.from_cov_m2 = before->covariance_m2;
    m.to_cov_m2 = ap.covariance_m2;
    const Eigen::Vector2d d = ap.xy_m - before->xy_m;
    m.distance_m = d.norm();
    const Eigen::Matrix2d S = ap.covariance_m2 + before->covariance_m2;
    m.mahalanobis2 = S.determinant() > 0 ? d.dot(S.inverse() * d) : 0.0;
    const bool moved = m.distance_m >= o.min_move_m && m.mahalanobis2 >= o.min_mahalanobis2;
    (moved ? c.moved : c.kept).push_back(m);
  }
  for (const MapAp& ap : previous.aps) {
    if (current.Find(ap.id) == nullptr) c.removed.push_back({ap, {}});
  }
  return c;
}

double LengthWithin(const std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& centre,
                    double radius_m) {
  double length = 0;
  for (std::size_t i = 1; i < path.size(); ++i) {
    // p + t d for t in [0, 1] against |x - centre| = r: a t^2 + b t + c = 0.
    const Eigen::Vector2d p = path[i - 1] - centre, d = path[i] - path[i - 1];
    const double a = d.squaredNorm();
    if (!(a > 0)) continue;
    const double b = 2 * d.dot(p), c = p.squaredNorm() - radius_m * radius_m;
    const double disc = b * b - 4 * a * c;
    if (!(disc > 0)) continue;
    const double s = std::sqrt(disc);
    const double t0 = std::max(0.0, (-b - s) / (2 * a)), t1 = std::min(1.0, (-b + s) / (2 * a));
    if (t1 > t0) length += (t1 - t0) * std::sqrt(a);
  }
  return length;
}

namespace {

// One of a night's readings of an AP where its refined walk puts it (as the
// solve placed it: the node plus the reading's lever), the device's offset
// taken off an RSSI.
struct PlacedReading {
  Eigen::Vector2d xy_m;
  double value = 0;
  std::pair<std::size_t, long long> block;  // (session, confirm_block_s window)
};

// The readings-alone test (MapChangeOptions::confirm_*): readings of one AP
// where a night's refined walks put them (the node plus the reading's
// lever), the device's offset taken off an RSSI, in blocks of
// (session, confirm_block_s window).
struct BlockTest {
  std::size_t blocks = 0;
  double gain = 0;  // mean per block of SS(worse) - SS(better)
  double z = 0;     // Wilcoxon's signed-rank z of the per-block gains
};

// A night's model of its readings: RSSI (A profiled, the AP's gamma) or
// ranges (that night's calibration, nothing profiled).
struct NightModel {
  bool range = false;
  double gamma = 3.0, range_scale = 1.0, range_offset_m = 0.0;
};

BlockTest TestPositions(const std::vector<PlacedReading>& readings, const NightModel& model,
                        const Eigen::Vector2d& better, const Eigen::Vector2d& worse) {
  BlockTest t;
  const bool range = model.range;
  const double gamma = model.gamma;
  // Squared residuals at a position. RSSI: A profiled (the mean of rssi +
  // 10 gamma log10 d); ranges: the map's calibration, nothing profiled.
  auto residuals = [&](const Eigen::Vector2d& at, std::vector<double>* r) {
    r->clear();
    double a = 0;
    for (const PlacedReading& x : readings) {
      const double d = (x.xy_m - at).norm();
      r->push_back(range ? x.value - (model.range_scale * d + model.range_offset_m)
                         : x.value + 10.0 * gamma * std::log10(std::max(d, 1.0)));
      a += r->back();
    }
    a = range ? 0.0 : a / static_cast<double>(readings.size());
    for (double& v : *r) v = (v - a) * (v - a);
  };
  std::vector<double> at_worse, at_better;
  if (!readings.empty()) {
    residuals(worse, &at_worse);
    residuals(better, &at_better);
  }
  std::map<std::pair<std::size_t, long long>, double> gain;  // per block
  for (std::size_t i = 0; i < readings.size(); ++i) {
    gain[readings[i].block] += at_worse[i] - at_better[i];
  }
  t.blocks = gain.size();
  // Wilcoxon's signed-rank test on the per-block gains (normal
  // approximation): one block near the AP gains far more than the others,
  // so a mean's standard error would hide a real move; ranks do not.
  std::vector<double> g;
  double total = 0;
  for (const auto& [b, v] : gain) {
    total += v;
    if (v != 0) g.push_back(v);
  }
  t.gain = gain.empty() ? 0.0 : total / static_cast<double>(gain.size());
  std::vector<std::size_t> order(g.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return std::abs(g[a]) < std::abs(g[b]); });
  double w_plus = 0;
  for (std::size_t k = 0; k < order.size();) {
    std::size_t l = k;
    while (l + 1 < order.size() && std::abs(g[order[l + 1]]) == std::abs(g[order[k]])) ++l;
    const double rank = 0.5 * static_cast<double>(k + l) + 1.0;  // ties: their mean rank
    for (std::size_t q = k; q <= l; ++q) {
      if (g[order[q]] > 0) w_plus += rank;
    }
    k = l + 1;
  }
  const double n = static_cast<double>(g.size());
  const double sd = std::sqrt(n * (n + 1) * (2 * n + 1) / 24.0);
  t.z = sd > 0 ? (w_plus - n * (n + 1) / 4.0) / sd : 0.0;
  return t;
}

// A moved AP: tonight's readings alone must place it at tonight's position
// rather than the previous one; and, when the previous night's readings are
// at hand (`previous`, its own gamma), those alone must place it at the
// previous position rather than tonight's. A move is two places each
// night's own readings tell apart; an AP the previous map placed badly
// fails the second half (its readings fit tonight's position as well).
void TestMove(const std::vector<PlacedReading>& readings, const NightModel& tonight,
              const std::vector<PlacedReading>* previous, const NightModel& before,
              const MapChangeOptions& o, MovedAp* m) {
  ChangeEvidence& e = m->evidence;
  const char* unit = tonight.range ? "m^2" : "dB^2";
  const BlockTest t = TestPositions(readings, tonight, m->to_m, m->from_m);
  e.test_blocks = t.blocks;
  e.test_gain_db2 = t.gain;
  e.test_z = t.z;
  char buf[300];
  if (static_cast<int>(t.blocks) < o.confirm_min_blocks) {
    e.verdict = "unconfirmed";
    std::snprintf(
        buf, sizeof buf,
        "tonight's readings alone cannot tell: %zu readings in %zu blocks of %.0f s (%d needed)",
        readings.size(), t.blocks, o.confirm_block_s, o.confirm_min_blocks);
    e.reason = buf;
    return;
  }
  if (t.z < o.confirm_z) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf,
                  "tonight's readings alone do not tell tonight's position from the previous one: "
                  "z %.2f (%.1f needed) over %zu blocks",
                  t.z, o.confirm_z, t.blocks);
    e.reason = buf;
    return;
  }
  std::snprintf(buf, sizeof buf,
                "tonight's readings alone place it at tonight's position: %.1f %s better per "
                "block than at the previous one, z %.1f over %zu blocks",
                t.gain, unit, t.z, t.blocks);
  e.reason = buf;
  if (previous == nullptr || previous->empty()) {
    // Tonight's readings say where it is, not where it was: a previous
    // estimate that was off looks the same.
    e.verdict = "unconfirmed";
    e.reason +=
        "; but there are no readings of it from the previous night (its build folder's "
        "readings.csv) to show it was at the previous position";
    return;
  }
  const BlockTest p = TestPositions(*previous, before, m->from_m, m->to_m);
  e.previous_tested = true;
  e.previous_test_blocks = p.blocks;
  e.previous_test_gain_db2 = p.gain;
  e.previous_test_z = p.z;
  if (static_cast<int>(p.blocks) >= o.confirm_min_blocks && p.z >= o.confirm_z) {
    e.verdict = "confirmed";
    std::snprintf(buf, sizeof buf,
                  "; and the previous night's alone at the previous one: z %.1f over %zu blocks",
                  p.z, p.blocks);
  } else if (static_cast<int>(p.blocks) < o.confirm_min_blocks) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf,
                  "; but the previous night's readings of it are too few to tell: %zu blocks of "
                  "%.0f s (%d needed)",
                  p.blocks, o.confirm_block_s, o.confirm_min_blocks);
  } else {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf,
                  "; but the previous night's readings alone do not place it at the previous "
                  "position (z %.2f over %zu blocks, %.1f needed): the previous map may have "
                  "placed it badly",
                  p.z, p.blocks, o.confirm_z);
  }
  e.reason += buf;
}

std::string Times(std::size_t n) {
  return n == 1 ? std::string("once") : std::to_string(n) + " times";
}

void JudgeRemoved(const MapChangeOptions& o, ChangedMapAp* ap) {
  ChangeEvidence& e = ap->evidence;
  char buf[200];
  if (e.readings_heard > 0) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf, "heard %s tonight but not mapped",
                  Times(e.readings_heard).c_str());
  } else if (e.walked_near_m < o.gone_walked_near_m) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf,
                  "not heard, but only %.1f m walked within %.0f m (%.0f m needed)",
                  e.walked_near_m, o.near_radius_m, o.gone_walked_near_m);
  } else {
    e.verdict = "confirmed";
    std::snprintf(buf, sizeof buf, "no reading tonight over %.1f m walked within %.0f m",
                  e.walked_near_m, o.near_radius_m);
  }
  e.reason = buf;
}

// An added AP is new when the previous night walked near tonight's position
// and did not hear it (the mirror of a gone AP's verdict).
void JudgeAdded(const MapChangeOptions& o, const PreviousNight& previous, ChangedMapAp* ap) {
  ChangeEvidence& e = ap->evidence;
  const auto heard = previous.heard.find(ap->id);
  e.readings_previous = heard == previous.heard.end() ? 0 : heard->second;
  e.walked_near_previous_m = 0;
  for (const std::vector<Eigen::Vector2d>& walk : previous.walks) {
    e.walked_near_previous_m += LengthWithin(walk, ap->xy_m, o.near_radius_m);
  }
  char buf[200];
  if (e.readings_previous > 0) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf, "not new: the previous night heard it %s and did not map it",
                  Times(e.readings_previous).c_str());
  } else if (e.walked_near_previous_m < o.gone_walked_near_m) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf,
                  "the previous night did not hear it, but walked only %.1f m within %.0f m "
                  "(%.0f m needed)",
                  e.walked_near_previous_m, o.near_radius_m, o.gone_walked_near_m);
  } else {
    e.verdict = "confirmed";
    std::snprintf(buf, sizeof buf,
                  "the previous night walked %.1f m within %.0f m and never heard it",
                  e.walked_near_previous_m, o.near_radius_m);
  }
  e.reason = buf;
}

}  // namespace

PreviousNight ReadPreviousNight(const std::string& map_path, const LandmarkMap& previous_map,
                                const std::set<std::string>& readings_of) {
  namespace fs = std::filesystem;
  PreviousNight p;
  // Beside the map itself (a link to a night's map.json names that night).
  std::error_code link_ec;
  fs::path resolved = fs::weakly_canonical(fs::absolute(map_path), link_ec);
  if (link_ec) resolved = map_path;
  const fs::path dir = resolved.parent_path();
  const fs::path summary = dir / "summary.json", walks = dir / "trajectories";
  std::error_code ec;
  if (!fs::is_regular_file(summary, ec) || !fs::is_directory(walks, ec)) {
    p.missing = "no build folder beside " + map_path + " (summary.json and trajectories/)";
    return p;
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFileToString(summary.string()));
  } catch (const nlohmann::json::exception& e) {
    throw ParseError(summary.string(), 0, std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_object()) throw ParseError(summary.string(), 0, "expected a JSON object");
  if (!j.contains("heard")) {
    p.missing = summary.string() + " does not say what that night heard (a build before 'heard')";
    return p;
  }
  const nlohmann::json& heard = j["heard"];
  if (!heard.is_object())
    throw ParseError(summary.string(), 0, "field 'heard': expected an object");
  for (const auto& [bssid, n] : heard.items()) {
    if (!n.is_number_unsigned()) {
      throw ParseError(summary.string(), 0, "field 'heard." + bssid + "': expected a count");
    }
    p.heard[bssid] = n.get<std::size_t>();
  }
  std::vector<fs::path> files;
  for (const fs::directory_entry& f : fs::directory_iterator(walks, ec)) {
    if (f.path().extension() == ".csv") files.push_back(f.path());
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& f : files) {
    const CsvTable t = ReadCsvTable(f.string());
    const int x = t.Column("x_m"), y = t.Column("y_m");
    std::vector<Eigen::Vector2d> walk;
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      walk.emplace_back(t.Number(r, x), t.Number(r, y));
    }
    p.walks.push_back(std::move(walk));
  }
  p.range_scale = previous_map.range_scale;
  p.range_offset_m = previous_map.range_offset_m;
  for (const MapAp& ap : previous_map.aps) p.gamma[ap.id] = ap.path_loss.gamma;
  const fs::path readings = dir / "readings.csv";
  p.present = true;
  if (readings_of.empty()) return p;
  // Its readings, line by line, keeping the rows of readings_of only (the
  // file has every reading of that night: a million at scale). A file that
  // cannot be read costs the moves their confirmation, not the rest.
  const std::string path = readings.string();
  std::ifstream in(path, std::ios::binary);
  if (!fs::is_regular_file(readings, ec) || !in) {
    p.readings_note = "no " + path + ": no move can be confirmed";
    return p;
  }
  try {
    std::string line;
    std::vector<std::string> f;
    std::size_t line_no = 0, fields = 0;
    int session = -1, time = -1, id = -1, value = -1, x = -1, y = -1, distance = -1, predicted = -1;
    const bool range = previous_map.kind == MeasurementKind::kRange;
    auto number = [&](int col, const char* name) {
      const std::string& v = f[static_cast<std::size_t>(col)];
      char* end = nullptr;
      const double d = std::strtod(v.c_str(), &end);
      if (v.empty() || end != v.c_str() + v.size() || !std::isfinite(d) || std::abs(d) > 1e12) {
        throw ParseError(
            path, line_no,
            std::string("column '") + name + "': '" + v + "' is not a finite number within 1e12");
      }
      return d;
    };
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty()) continue;
      if (session >= 0) {
        // The landmark is the third field: skip other APs' rows unsplit
        // when no quote comes before it.
        const std::size_t c1 = line.find(','),
                          c2 = c1 == std::string::npos ? std::string::npos : line.find(',', c1 + 1);
        if (id == 2 && c2 != std::string::npos && line.find('"') > c2) {
          const std::size_t c3 = line.find(',', c2 + 1);
          const std::string bssid =
              line.substr(c2 + 1, (c3 == std::string::npos ? line.size() : c3) - c2 - 1);
          if (!readings_of.count(bssid)) continue;
        }
      }
      if (!SplitCsvLine(line, &f)) throw ParseError(path, line_no, "a quote is not closed");
      if (session < 0) {  // the header
        auto col = [&](const char* name) {
          const auto it = std::find(f.begin(), f.end(), name);
          if (it == f.end()) {
            throw ParseError(path, line_no, std::string("no column '") + name + "'");
          }
          return static_cast<int>(it - f.begin());
        };
        session = col("session"), time = col("t_s"), id = col("landmark"), value = col("value"),
        x = col("x_m"), y = col("y_m"), distance = col("distance_m"), predicted = col("predicted");
        fields = f.size();
        continue;
      }
      if (f.size() != fields) {
        throw ParseError(
            path, line_no,
            std::to_string(f.size()) + " fields, the header has " + std::to_string(fields));
      }
      const std::string& bssid = f[static_cast<std::size_t>(id)];
      if (!readings_of.count(bssid)) continue;
      const MapAp* ap = previous_map.Find(bssid);
      if (ap == nullptr) continue;  // not in that map: no position to test against
      PreviousNight::Reading rd;
      rd.session = f[static_cast<std::size_t>(session)];
      rd.t_s = number(time, "t_s");
      rd.xy_m = {number(x, "x_m"), number(y, "y_m")};
      rd.value = number(value, "value");
      if (!range) {
        // predicted = the law at distance_m + the device's offset.
        rd.value -= number(predicted, "predicted") - PredictRssiDbm(number(distance, "distance_m"),
                                                                    ap->path_loss.a_dbm,
                                                                    ap->path_loss.gamma);
      }
      p.readings[bssid].push_back(std::move(rd));
    }
    if (session < 0) throw ParseError(path, 0, "empty file (no header row)");
  } catch (const ParseError& e) {
    p.readings.clear();
    p.readings_note = std::string(e.what()) + ": no move can be confirmed";
  }
  return p;
}

void AddChangeEvidence(const std::vector<Track>& tonight, const std::vector<RefinedTrack>& refined,
                       const LandmarkMap& current, const MapChangeOptions& o, MapChanges* c,
                       const std::map<std::string, std::size_t>* heard_raw,
                       const PreviousNight* previous) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  std::map<std::string, std::size_t> heard;
  if (heard_raw != nullptr) {
    heard = *heard_raw;
  } else {
    for (const Track& t : tonight) {
      for (const TrackReading& r : t.readings) ++heard[r.landmark];
    }
  }
  auto evidence = [&](const std::string& id, const Eigen::Vector2d& at) {
    ChangeEvidence e;
    const auto h = heard.find(id);
    e.readings_heard = h == heard.end() ? 0 : h->second;
    const MapAp* now = current.Find(id);
    e.readings_used = now == nullptr ? 0 : now->readings;
    for (const RefinedTrack& t : refined)
      e.walked_near_m += LengthWithin(t.node_xy_m, at, o.near_radius_m);
    return e;
  };
  for (ChangedMapAp& a : c->added) {
    a.evidence = evidence(a.id, a.xy_m);
    if (previous != nullptr && previous->present) JudgeAdded(o, *previous, &a);
  }
  c->previous_night = previous != nullptr && previous->present;
  for (ChangedMapAp& a : c->removed) {
    a.evidence = evidence(a.id, a.xy_m);
    JudgeRemoved(o, &a);
  }
  // Tonight's readings of each moved AP where the refined walks put them.
  std::map<std::string, std::vector<PlacedReading>> placed;
  for (const MovedAp& m : c->moved) placed[m.id];
  std::map<std::string, const RefinedTrack*> by_id;
  for (const RefinedTrack& t : refined) by_id[t.id] = &t;
  std::size_t session = 0;
  const double block_ns = o.confirm_block_s * 1e9;
  for (const Track& t : tonight) {
    ++session;
    const auto rt = by_id.find(t.id);
    if (rt == by_id.end()) continue;  // not placed tonight
    const RefinedTrack& r = *rt->second;
    if (r.node_xy_m.empty() || t.node_t_ns.empty()) continue;
    double offset = 0;  // the device's RSSI offset, as the solve took it off
    if (current.kind == MeasurementKind::kRssi) {
      const auto off = current.device_offsets_db.find(t.device);
      if (off != current.device_offsets_db.end()) offset = off->second;
    }
    for (const TrackReading& x : t.readings) {
      const auto p = placed.find(x.landmark);
      if (p == placed.end() || x.node < 0 ||
          static_cast<std::size_t>(x.node) >= r.node_xy_m.size() ||
          static_cast<std::size_t>(x.node) >= t.node_t_ns.size() || !std::isfinite(x.value)) {
        continue;
      }
      const std::size_t node = static_cast<std::size_t>(x.node);
      // Where the solve put the reading (its radio factors: node + lever).
      const Eigen::Vector2d at = r.node_xy_m[node] + x.lever_m;
      const double since = static_cast<double>(t.node_t_ns[node] - t.node_t_ns.front());
      if (!at.allFinite() || !(since >= 0)) continue;
      p->second.push_back(
          {at, x.value - offset, {session, static_cast<long long>(std::floor(since / block_ns))}});
    }
  }
  // The previous night's readings of each moved AP, in blocks of
  // confirm_block_s from the first of them in each session (readings.csv
  // has the readings' times, not the sessions' starts).
  std::map<std::string, std::vector<PlacedReading>> previous_placed;
  if (previous != nullptr && previous->present) {
    for (const MovedAp& m : c->moved) {
      const auto r = previous->readings.find(m.id);
      if (r == previous->readings.end() || r->second.empty()) continue;
      std::map<std::string, std::pair<std::size_t, double>> sessions;  // index, first t_s
      for (const PreviousNight::Reading& x : r->second) {
        auto [it, added] = sessions.emplace(x.session, std::make_pair(sessions.size(), x.t_s));
        if (!added) it->second.second = std::min(it->second.second, x.t_s);
      }
      std::vector<PlacedReading>& out = previous_placed[m.id];
      for (const PreviousNight::Reading& x : r->second) {
        const auto& [index, first] = sessions.at(x.session);
        if (!x.xy_m.allFinite() || !std::isfinite(x.value) || !std::isfinite(x.t_s - first)) {
          continue;
        }
        out.push_back(
            {x.xy_m,
             x.value,
             {index, static_cast<long long>(std::floor((x.t_s - first) / o.confirm_block_s))}});
      }
    }
  }
  for (MovedAp& m : c->moved) {
    m.evidence = evidence(m.id, m.from_m);
    m.evidence.walked_near_to_m = evidence(m.id, m.to_m).walked_near_m;
    const MapAp* now = current.Find(m.id);
    const std::vector<PlacedReading>* before = nullptr;
    const auto pr = previous_placed.find(m.id);
    if (pr != previous_placed.end()) before = &pr->second;
    NightModel model_tonight, model_before;
    model_tonight.range = model_before.range = current.kind == MeasurementKind::kRange;
    model_tonight.gamma = now != nullptr ? now->path_loss.gamma : 3.0;
    model_tonight.range_scale = current.range_scale;
    model_tonight.range_offset_m = current.range_offset_m;
    if (before != nullptr) {
      const auto g = previous->gamma.find(m.id);
      if (g != previous->gamma.end()) model_before.gamma = g->second;
      model_before.range_scale = previous->range_scale;
      model_before.range_offset_m = previous->range_offset_m;
    }
    TestMove(placed[m.id], model_tonight, before, model_before, o, &m);
  }
  c->has_evidence = true;
}

void WriteMapChanges(const std::string& path, const MapChanges& c, const std::string& previous_path,
                     const MapChangeOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  using nlohmann::json;
  // As map.json's cov_m2: [xx, xy, yy].
  auto cov_json = [](const Eigen::Matrix2d& s) { return json{s(0, 0), s(0, 1), s(1, 1)}; };
  auto add_evidence = [&](const ChangeEvidence& e, json* j) {
    if (!c.has_evidence) return;
    (*j)["readings_tonight"] = e.readings_heard;
    (*j)["readings_used"] = e.readings_used;
    (*j)["walked_near_m"] = e.walked_near_m;
    if (!e.verdict.empty()) {
      (*j)["verdict"] = e.verdict;
      (*j)["reason"] = e.reason;
    }
  };
  auto ap_json = [&](const ChangedMapAp& ap, bool added) {
    json j{{"id", ap.id},
           {"x_m", ap.xy_m.x()},
           {"y_m", ap.xy_m.y()},
           {"cov_m2", cov_json(ap.covariance_m2)}};
    add_evidence(ap.evidence, &j);
    if (added && c.has_evidence && !ap.evidence.verdict.empty()) {
      j["readings_previous_night"] = ap.evidence.readings_previous;
      j["walked_near_previous_night_m"] = ap.evidence.walked_near_previous_m;
    }
    return j;
  };
  auto move_json = [&](const MovedAp& m) {
    json j{{"id", m.id},
           {"from_m", {m.from_m.x(), m.from_m.y()}},
           {"to_m", {m.to_m.x(), m.to_m.y()}},
           {"from_cov_m2", cov_json(m.from_cov_m2)},
           {"to_cov_m2", cov_json(m.to_cov_m2)},
           {"distance_m", m.distance_m},
           {"mahalanobis2", m.mahalanobis2}};
    add_evidence(m.evidence, &j);
    if (c.has_evidence) {
      j["walked_near_to_m"] = m.evidence.walked_near_to_m;
      j["test_blocks"] = m.evidence.test_blocks;
      j["test_gain_db2"] = m.evidence.test_gain_db2;
      j["test_z"] = m.evidence.test_z;
      if (m.evidence.previous_tested) {
        j["previous_test_blocks"] = m.evidence.previous_test_blocks;
        j["previous_test_gain_db2"] = m.evidence.previous_test_gain_db2;
        j["previous_test_z"] = m.evidence.previous_test_z;
      }
    }
    return j;
  };
  json j;
  j["format"] = "iloc.changes/1";
  j["previous_map"] = previous_path;
  j["thresholds"] = {{"min_move_m", o.min_move_m}, {"min_mahalanobis2", o.min_mahalanobis2}};
  if (c.has_evidence) {
    j["thresholds"]["near_radius_m"] = o.near_radius_m;
    j["thresholds"]["gone_walked_near_m"] = o.gone_walked_near_m;
    j["thresholds"]["confirm_block_s"] = o.confirm_block_s;
    j["thresholds"]["confirm_min_blocks"] = o.confirm_min_blocks;
    j["thresholds"]["confirm_z"] = o.confirm_z;
  }
  j["added"] = json::array();
  j["removed"] = json::array();
  j["moved"] = json::array();
  for (const ChangedMapAp& ap : c.added) j["added"].push_back(ap_json(ap, true));
  for (const ChangedMapAp& ap : c.removed) j["removed"].push_back(ap_json(ap, false));
  for (const MovedAp& m : c.moved) j["moved"].push_back(move_json(m));
  j["unchanged"] = c.kept.size();
  // What an operator should check: the changes tonight's evidence confirms.
  if (c.has_evidence) {
    j["confirmed"] = {{"removed", CountConfirmed(c.removed)}, {"moved", CountConfirmed(c.moved)}};
    // Added APs have verdicts only when the previous night's folder was read.
    if (c.previous_night) j["confirmed"]["added"] = CountConfirmed(c.added);
  }
  WriteStringAtomically(path, j.dump(1) + "\n");
}

}  // namespace iloc
