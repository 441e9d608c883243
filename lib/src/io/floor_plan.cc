#include "iloc/io/floor_plan.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "json_file.h"

namespace iloc {
namespace {

using internal::FieldError;
using nlohmann::json;

// A geojson position list -> a ring in lon/lat.
Ring ReadRing(const json& coords, const std::string& path, const std::string& field) {
  if (!coords.is_array() || coords.size() < 3)
    FieldError(path, field, "expected a ring of >= 3 positions");
  Ring r;
  for (const json& c : coords) {
    if (!c.is_array() || c.size() < 2 || !c[0].is_number() || !c[1].is_number()) {
      FieldError(path, field, "expected [lon, lat] positions");
    }
    const Eigen::Vector2d p(c[0].get<double>(), c[1].get<double>());
    if (!p.allFinite()) FieldError(path, field, "a position is not finite");
    r.push_back(p);
  }
  return r;
}

// Polygon or MultiPolygon geometry -> polygons (rings in lon/lat).
std::vector<Polygon> ReadGeometry(const json& g, const std::string& path,
                                  const std::string& field) {
  if (!g.is_object() || !g.contains("type") || !g["type"].is_string() ||
      !g.contains("coordinates")) {
    FieldError(path, field, "expected a geometry with 'type' and 'coordinates'");
  }
  const std::string type = g["type"].get<std::string>();
  const json& c = g["coordinates"];
  std::vector<Polygon> out;
  auto polygon = [&](const json& rings, const std::string& f) {
    if (!rings.is_array() || rings.empty()) FieldError(path, f, "expected an array of rings");
    Polygon p;
    for (std::size_t i = 0; i < rings.size(); ++i) p.push_back(ReadRing(rings[i], path, f));
    out.push_back(p);
  };
  if (type == "Polygon") {
    polygon(c, field + ".coordinates");
  } else if (type == "MultiPolygon") {
    if (!c.is_array()) FieldError(path, field + ".coordinates", "expected an array of polygons");
    for (std::size_t i = 0; i < c.size(); ++i) {
      polygon(c[i], field + ".coordinates[" + std::to_string(i) + "]");
    }
  } else {
    FieldError(path, field + ".type", "'" + type + "' is not Polygon or MultiPolygon");
  }
  return out;
}

double RingArea(const Ring& r) {
  double a = 0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    const Eigen::Vector2d& p = r[i];
    const Eigen::Vector2d& q = r[(i + 1) % r.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return std::abs(a) / 2;
}

}  // namespace

FloorPlan ReadIlcFloorPlan(const std::string& dir) {
  FloorPlan plan;
  const std::string info_path = dir + "/floor_info.json";
  const json info = internal::ReadJsonFile(info_path);
  if (!info.is_object() || !info.contains("map_info") || !info["map_info"].is_object()) {
    FieldError(info_path, "map_info", "expected an object with width and height");
  }
  const json& mi = info["map_info"];
  for (const char* k : {"width", "height"}) {
    if (!mi.contains(k) || !mi[k].is_number() || !(mi[k].get<double>() > 0) ||
        !std::isfinite(mi[k].get<double>()) || mi[k].get<double>() > 1e5) {
      FieldError(info_path, std::string("map_info.") + k, "expected a size in metres in (0, 1e5]");
    }
  }
  plan.width_m = mi["width"].get<double>();
  plan.height_m = mi["height"].get<double>();
  const std::string geo_path = dir + "/geojson_map.json";
  const json g = internal::ReadJsonFile(geo_path);
  if (!g.is_object() || !g.contains("features") || !g["features"].is_array() ||
      g["features"].empty()) {
    FieldError(geo_path, "features", "expected a non-empty array");
  }
  std::vector<std::vector<Polygon>> features;
  // The floor its features name: one name, or none when two differ.
  std::vector<std::string> floors;
  for (std::size_t i = 0; i < g["features"].size(); ++i) {
    const std::string field = "features[" + std::to_string(i) + "].geometry";
    const json& f = g["features"][i];
    if (!f.is_object() || !f.contains("geometry")) FieldError(geo_path, field, "missing");
    features.push_back(ReadGeometry(f["geometry"], geo_path, field));
    if (f.contains("properties") && f["properties"].is_object() &&
        f["properties"].contains("floor") && f["properties"]["floor"].is_string() &&
        !f["properties"]["floor"].get<std::string>().empty()) {
      floors.push_back(f["properties"]["floor"].get<std::string>());
    }
  }
  if (!floors.empty() && std::all_of(floors.begin(), floors.end(),
                                     [&](const std::string& f) { return f == floors.front(); })) {
    plan.floor = floors.front();
  }
  // The outline: the largest feature. The transform: its bounding box (and
  // every feature's) onto [0, width] x [0, height].
  std::size_t outline = 0;
  double best = -1;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (std::size_t i = 0; i < features.size(); ++i) {
    double area = 0;
    for (const Polygon& p : features[i]) {
      area += RingArea(p.front());
      for (const Ring& r : p) {
        for (const Eigen::Vector2d& q : r) {
          lo = lo.cwiseMin(q);
          hi = hi.cwiseMax(q);
        }
      }
    }
    if (area > best) {
      best = area;
      outline = i;
    }
  }
  if (!(hi.x() > lo.x()) || !(hi.y() > lo.y())) {
    FieldError(geo_path, "features", "the plan has no extent");
  }
  const Eigen::Vector2d scale(plan.width_m / (hi.x() - lo.x()), plan.height_m / (hi.y() - lo.y()));
  for (std::size_t i = 0; i < features.size(); ++i) {
    for (Polygon p : features[i]) {
      for (Ring& r : p) {
        for (Eigen::Vector2d& q : r) q = (q - lo).cwiseProduct(scale);
      }
      (i == outline ? plan.outline : plan.obstacles).push_back(p);
    }
  }
  return plan;
}

}  // namespace iloc
