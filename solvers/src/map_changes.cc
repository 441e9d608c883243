#include "iloc/solvers/map_changes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "iloc/io/atomic_file.h"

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

// One of tonight's readings of an AP where tonight's refined walk puts it
// (as the solve placed it: the node plus the reading's lever), the device's
// offset taken off an RSSI.
struct PlacedReading {
  Eigen::Vector2d xy_m;
  double value = 0;
  std::pair<std::size_t, long long> block;  // (session, confirm_block_s window)
};

// The readings-alone test of a moved AP (MapChangeOptions::confirm_*).
void TestMove(const std::vector<PlacedReading>& readings, const LandmarkMap& current, double gamma,
              const MapChangeOptions& o, MovedAp* m) {
  ChangeEvidence& e = m->evidence;
  const bool range = current.kind == MeasurementKind::kRange;
  // Squared residuals at a position. RSSI: A profiled (the mean of rssi +
  // 10 gamma log10 d); ranges: the map's calibration, nothing profiled.
  auto residuals = [&](const Eigen::Vector2d& at, std::vector<double>* r) {
    r->clear();
    double a = 0;
    for (const PlacedReading& x : readings) {
      const double d = (x.xy_m - at).norm();
      r->push_back(range ? x.value - (current.range_scale * d + current.range_offset_m)
                         : x.value + 10.0 * gamma * std::log10(std::max(d, 1.0)));
      a += r->back();
    }
    a = range ? 0.0 : a / static_cast<double>(readings.size());
    for (double& v : *r) v = (v - a) * (v - a);
  };
  std::vector<double> from, to;
  if (!readings.empty()) {
    residuals(m->from_m, &from);
    residuals(m->to_m, &to);
  }
  std::map<std::pair<std::size_t, long long>, double>
      gain;  // per block: SS(previous) - SS(tonight)
  for (std::size_t i = 0; i < readings.size(); ++i) gain[readings[i].block] += from[i] - to[i];
  e.test_blocks = gain.size();
  // Wilcoxon's signed-rank test on the per-block gains (normal
  // approximation): one block near the AP gains far more than the others,
  // so a mean's standard error would hide a real move; ranks do not.
  std::vector<double> g;
  double total = 0;
  for (const auto& [b, v] : gain) {
    total += v;
    if (v != 0) g.push_back(v);
  }
  e.test_gain_db2 = gain.empty() ? 0.0 : total / static_cast<double>(gain.size());
  std::vector<std::size_t> order(g.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return std::abs(g[a]) < std::abs(g[b]); });
  double w_plus = 0;
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j + 1 < order.size() && std::abs(g[order[j + 1]]) == std::abs(g[order[i]])) ++j;
    const double rank = 0.5 * static_cast<double>(i + j) + 1.0;  // ties: their mean rank
    for (std::size_t k = i; k <= j; ++k) {
      if (g[order[k]] > 0) w_plus += rank;
    }
    i = j + 1;
  }
  const double n = static_cast<double>(g.size());
  const double sd = std::sqrt(n * (n + 1) * (2 * n + 1) / 24.0);
  e.test_z = sd > 0 ? (w_plus - n * (n + 1) / 4.0) / sd : 0.0;
  char buf[200];
  if (static_cast<int>(gain.size()) < o.confirm_min_blocks) {
    e.verdict = "unconfirmed";
    std::snprintf(
        buf, sizeof buf,
        "tonight's readings alone cannot tell: %zu readings in %zu blocks of %.0f s (%d needed)",
        readings.size(), gain.size(), o.confirm_block_s, o.confirm_min_blocks);
  } else if (e.test_z >= o.confirm_z) {
    e.verdict = "confirmed";
    std::snprintf(buf, sizeof buf,
                  "tonight's readings alone place it at tonight's position: %.1f %s better per "
                  "block than at the previous one, z %.1f over %zu blocks",
                  e.test_gain_db2, range ? "m^2" : "dB^2", e.test_z, gain.size());
  } else {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf,
                  "tonight's readings alone do not tell tonight's position from the previous one: "
                  "z %.1f (%.1f needed) over %zu blocks",
                  e.test_z, o.confirm_z, gain.size());
  }
  e.reason = buf;
}

void JudgeRemoved(const MapChangeOptions& o, ChangedMapAp* ap) {
  ChangeEvidence& e = ap->evidence;
  char buf[200];
  if (e.readings_heard > 0) {
    e.verdict = "unconfirmed";
    std::snprintf(buf, sizeof buf, "heard %zu times tonight but not mapped", e.readings_heard);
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

}  // namespace

void AddChangeEvidence(const std::vector<Track>& tonight, const std::vector<RefinedTrack>& refined,
                       const LandmarkMap& current, const MapChangeOptions& o, MapChanges* c,
                       const std::map<std::string, std::size_t>* heard_raw) {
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
  for (ChangedMapAp& a : c->added) a.evidence = evidence(a.id, a.xy_m);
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
  for (MovedAp& m : c->moved) {
    m.evidence = evidence(m.id, m.from_m);
    m.evidence.walked_near_to_m = evidence(m.id, m.to_m).walked_near_m;
    const MapAp* now = current.Find(m.id);
    TestMove(placed[m.id], current, now != nullptr ? now->path_loss.gamma : 3.0, o, &m);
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
  auto ap_json = [&](const ChangedMapAp& ap) {
    json j{{"id", ap.id},
           {"x_m", ap.xy_m.x()},
           {"y_m", ap.xy_m.y()},
           {"cov_m2", cov_json(ap.covariance_m2)}};
    add_evidence(ap.evidence, &j);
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
  for (const ChangedMapAp& ap : c.added) j["added"].push_back(ap_json(ap));
  for (const ChangedMapAp& ap : c.removed) j["removed"].push_back(ap_json(ap));
  for (const MovedAp& m : c.moved) j["moved"].push_back(move_json(m));
  j["unchanged"] = c.kept.size();
  // What an operator should check: the changes tonight's evidence confirms.
  if (c.has_evidence) {
    j["confirmed"] = {{"removed", CountConfirmed(c.removed)}, {"moved", CountConfirmed(c.moved)}};
  }
  WriteStringAtomically(path, j.dump(1) + "\n");
}

}  // namespace iloc
