#include "iloc/io/radio_map_io.h"

#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/core/wifi.h"
#include "iloc/io/atomic_file.h"
#include "json_file.h"

namespace iloc {

using nlohmann::json;

void WriteRadioMapFile(const std::string& path, const RadioDataset& t) {
  json j;
  j["format"] = kRadioMapFormat;
  j["name"] = t.name;
  j["ap_ids"] = t.ap_ids;
  json xy = json::array();
  for (const auto& p : t.ap_xy) xy.push_back(p ? json{p->x(), p->y()} : json(nullptr));
  j["ap_xy_m"] = xy;
  json points = json::array();
  for (const RadioSample& s : t.samples) {
    json rssi = json::array();
    for (double v : s.rssi_dbm)
      rssi.push_back(Heard(v) ? json(std::round(v * 10) / 10) : json(nullptr));
    points.push_back({{"name", s.location}, {"x_m", s.x_m}, {"y_m", s.y_m}, {"rssi_dbm", rssi}});
  }
  j["points"] = points;
  WriteStringAtomically(path, j.dump() + "\n");
}

RadioDataset ReadRadioMapFile(const std::string& path) {
  const json j = internal::ReadJsonFile(path);
  auto fail = [&](const std::string& field, const std::string& what) {
    internal::FieldError(path, field, what);
  };
  if (!j.is_object() ||
      internal::OptionalString(j, "format", "", path, "format") != kRadioMapFormat) {
    fail("format", std::string("expected '") + kRadioMapFormat + "'");
  }
  RadioDataset t;
  t.name = internal::OptionalString(j, "name", path, path, "name");
  if (!j.contains("ap_ids") || !j["ap_ids"].is_array()) fail("ap_ids", "expected an array");
  std::set<std::string> seen;
  for (const json& id : j["ap_ids"]) {
    if (!id.is_string()) fail("ap_ids", "expected strings");
    t.ap_ids.push_back(NormalizedBssid(id.get<std::string>()));  // as sessions key them
    if (!seen.insert(t.ap_ids.back()).second)
      fail("ap_ids", "'" + t.ap_ids.back() + "' appears twice");
  }
  const std::size_t n = t.ap_ids.size();
  t.ap_xy.assign(n, std::nullopt);
  if (j.contains("ap_xy_m")) {
    const json& xy = j["ap_xy_m"];
    if (!xy.is_array() || xy.size() != n) fail("ap_xy_m", "expected one entry per AP");
    for (std::size_t i = 0; i < n; ++i) {
      if (xy[i].is_null()) continue;
      if (!xy[i].is_array() || xy[i].size() != 2 || !xy[i][0].is_number() ||
          !xy[i][1].is_number()) {
        fail("ap_xy_m[" + std::to_string(i) + "]", "expected [x, y] or null");
      }
      t.ap_xy[i] = Eigen::Vector2d(xy[i][0].get<double>(), xy[i][1].get<double>());
    }
  }
  if (!j.contains("points") || !j["points"].is_array()) fail("points", "expected an array");
  for (std::size_t k = 0; k < j["points"].size(); ++k) {
    const json& p = j["points"][k];
    const std::string ctx = "points[" + std::to_string(k) + "]";
    if (!p.is_object()) fail(ctx, "expected an object");
    RadioSample s;
    for (const char* key : {"x_m", "y_m"}) {
      if (!p.contains(key) || !p[key].is_number() || !std::isfinite(p[key].get<double>())) {
        fail(ctx + "." + key, "expected a finite number");
      }
    }
    s.x_m = p["x_m"].get<double>();
    s.y_m = p["y_m"].get<double>();
    s.location = internal::OptionalString(p, "name", ctx, path, ctx + ".name");
    if (!p.contains("rssi_dbm") || !p["rssi_dbm"].is_array() || p["rssi_dbm"].size() != n) {
      fail(ctx + ".rssi_dbm", "expected one value (or null) per AP");
    }
    for (const json& v : p["rssi_dbm"]) {
      if (v.is_null()) {
        s.rssi_dbm.push_back(kNotHeard);
      } else if (v.is_number() && std::isfinite(v.get<double>())) {
        s.rssi_dbm.push_back(v.get<double>());
      } else {
        fail(ctx + ".rssi_dbm", "expected numbers or null");
      }
    }
    t.samples.push_back(std::move(s));
  }
  return t;
}

}  // namespace iloc
