#include "iloc/solvers/map_changes.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "iloc/io/atomic_file.h"

namespace iloc {

MapChanges CompareMaps(const LandmarkMap& previous, const LandmarkMap& current,
                       const MapChangeOptions& o) {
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

void AddChangeEvidence(const std::vector<Track>& tonight, const std::vector<RefinedTrack>& refined,
                       const LandmarkMap& current, const MapChangeOptions& o, MapChanges* c) {
  std::map<std::string, std::size_t> heard;
  for (const Track& t : tonight) {
    for (const TrackReading& r : t.readings) ++heard[r.landmark];
  }
  auto evidence = [&](const std::string& id, const Eigen::Vector2d& at) {
    ChangeEvidence e;
    const auto h = heard.find(id);
    e.readings_heard = h == heard.end() ? 0 : h->second;
    const MapAp* now = current.Find(id);
    e.readings_used = now == nullptr ? 0 : now->readings;
    for (const RefinedTrack& t : refined) e.walked_near_m += LengthWithin(t.node_xy_m, at, o.near_radius_m);
    return e;
  };
  for (ChangedMapAp& a : c->added) a.evidence = evidence(a.id, a.xy_m);
  for (ChangedMapAp& a : c->removed) a.evidence = evidence(a.id, a.xy_m);
  for (MovedAp& m : c->moved) {
    m.evidence = evidence(m.id, m.from_m);
    m.evidence.walked_near_to_m = evidence(m.id, m.to_m).walked_near_m;
  }
  c->has_evidence = true;
}

void WriteMapChanges(const std::string& path, const MapChanges& c,
                     const std::string& previous_path, const MapChangeOptions& o) {
  using nlohmann::json;
  // As map.json's cov_m2: [xx, xy, yy].
  auto cov_json = [](const Eigen::Matrix2d& s) { return json{s(0, 0), s(0, 1), s(1, 1)}; };
  auto add_evidence = [&](const ChangeEvidence& e, json* j) {
    if (!c.has_evidence) return;
    (*j)["readings_tonight"] = e.readings_heard;
    (*j)["readings_used"] = e.readings_used;
    (*j)["walked_near_m"] = e.walked_near_m;
  };
  auto ap_json = [&](const ChangedMapAp& ap) {
    json j{{"id", ap.id}, {"x_m", ap.xy_m.x()}, {"y_m", ap.xy_m.y()}, {"cov_m2", cov_json(ap.covariance_m2)}};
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
    if (c.has_evidence) j["walked_near_to_m"] = m.evidence.walked_near_to_m;
    return j;
  };
  json j;
  j["format"] = "iloc.changes/1";
  j["previous_map"] = previous_path;
  j["thresholds"] = {{"min_move_m", o.min_move_m}, {"min_mahalanobis2", o.min_mahalanobis2}};
  if (c.has_evidence) j["thresholds"]["near_radius_m"] = o.near_radius_m;
  j["added"] = json::array();
  j["removed"] = json::array();
  j["moved"] = json::array();
  for (const ChangedMapAp& ap : c.added) j["added"].push_back(ap_json(ap));
  for (const ChangedMapAp& ap : c.removed) j["removed"].push_back(ap_json(ap));
  for (const MovedAp& m : c.moved) j["moved"].push_back(move_json(m));
  j["unchanged"] = c.kept.size();
  WriteStringAtomically(path, j.dump(1) + "\n");
}

}  // namespace iloc
