#include "iloc/solvers/map_changes.h"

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
      c.added.push_back(ap);
      continue;
    }
    MovedAp m;
    m.id = ap.id;
    m.from_m = before->xy_m;
    m.to_m = ap.xy_m;
    const Eigen::Vector2d d = ap.xy_m - before->xy_m;
    m.distance_m = d.norm();
    const Eigen::Matrix2d S = ap.covariance_m2 + before->covariance_m2;
    m.mahalanobis2 = S.determinant() > 0 ? d.dot(S.inverse() * d) : 0.0;
    const bool moved = m.distance_m >= o.min_move_m && m.mahalanobis2 >= o.min_mahalanobis2;
    (moved ? c.moved : c.kept).push_back(m);
  }
  for (const MapAp& ap : previous.aps) {
    if (current.Find(ap.id) == nullptr) c.removed.push_back(ap);
  }
  return c;
}

void WriteMapChanges(const std::string& path, const MapChanges& c,
                     const std::string& previous_path, const MapChangeOptions& o) {
  using nlohmann::json;
  auto ap_json = [](const MapAp& ap) {
    return json{{"id", ap.id}, {"x_m", ap.xy_m.x()}, {"y_m", ap.xy_m.y()}};
  };
  auto move_json = [](const MovedAp& m) {
    return json{{"id", m.id},
                {"from_m", {m.from_m.x(), m.from_m.y()}},
                {"to_m", {m.to_m.x(), m.to_m.y()}},
                {"distance_m", m.distance_m},
                {"mahalanobis2", m.mahalanobis2}};
  };
  json j;
  j["format"] = "iloc.changes/1";
  j["previous_map"] = previous_path;
  j["thresholds"] = {{"min_move_m", o.min_move_m}, {"min_mahalanobis2", o.min_mahalanobis2}};
  j["added"] = json::array();
  j["removed"] = json::array();
  j["moved"] = json::array();
  for (const MapAp& ap : c.added) j["added"].push_back(ap_json(ap));
  for (const MapAp& ap : c.removed) j["removed"].push_back(ap_json(ap));
  for (const MovedAp& m : c.moved) j["moved"].push_back(move_json(m));
  j["unchanged"] = c.kept.size();
  WriteStringAtomically(path, j.dump(1) + "\n");
}

}  // namespace iloc
