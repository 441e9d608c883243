#include "iloc/io/map_io.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "iloc/core/angles.h"
#include "iloc/core/errors.h"
#include "iloc/core/wifi.h"
#include "iloc/io/atomic_file.h"
#include "json_file.h"

namespace iloc {

using nlohmann::json;

namespace {

// Covariances to 10 significant digits: the sparse QR behind them can differ
// in the last bits from run to run (BLAS), and a nightly rerun on the same
// inputs should write the same file.
double Significant(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return std::strtod(buf, nullptr);
}

}  // namespace

void WriteLandmarkMap(const std::string& path, const LandmarkMap& map) {
  json j;
  j["format"] = kMapFormat;
  j["frame"] = map.frame;
  if (!map.floor.empty()) j["floor"] = map.floor;
  if (!map.building.empty()) j["building"] = map.building;
  j["kind"] = map.kind == MeasurementKind::kRssi ? "rssi" : "range";
  json lms = json::array();
  for (const MapAp& ap : map.aps) {
    const Eigen::Matrix2d& c = ap.covariance_m2;
    json l = {{"id", ap.id},
              {"x_m", ap.xy_m.x()},
              {"y_m", ap.xy_m.y()},
              {"cov_m2", {Significant(c(0, 0)), Significant(c(0, 1)), Significant(c(1, 1))}},
              {"readings", ap.readings},
              {"sessions", ap.sessions}};
    if (map.kind == MeasurementKind::kRssi) {
      l["a_dbm"] = ap.path_loss.a_dbm;
      l["gamma"] = ap.path_loss.gamma;
      if (std::isfinite(ap.a_sigma_db)) l["a_sigma_db"] = ap.a_sigma_db;
    }
    lms.push_back(l);
  }
  j["landmarks"] = lms;
  if (map.kind == MeasurementKind::kRssi) j["device_offsets_db"] = map.device_offsets_db;
  if (map.kind == MeasurementKind::kRssi && map.refine_rssi_sigma_db > 0) {
    j["refine_rssi_sigma_db"] = map.refine_rssi_sigma_db;
  }
  if (map.kind == MeasurementKind::kRssi && !map.refine_start.empty()) {
    j["refine_start"] = map.refine_start;
  }
  if (map.kind == MeasurementKind::kRssi && map.ekf_grid_rssi_sigma_db >= 0) {
    j["ekf_grid_rssi_sigma_db"] = map.ekf_grid_rssi_sigma_db;
    j["ekf_grid_with_plan"] = map.ekf_grid_with_plan;
  }
  if (map.kind == MeasurementKind::kRssi && map.refine_heading_drift_rad_per_sqrt_m >= 0) {
    // Ten significant digits: a value written in degrees reads back as written.
    char deg[32];
    std::snprintf(deg, sizeof(deg), "%.10g", map.refine_heading_drift_rad_per_sqrt_m * 180.0 / kPi);
    j["refine_heading_drift_deg_per_sqrt_m"] = std::strtod(deg, nullptr);
  }
  if (map.kind == MeasurementKind::kRange) {
    j["range_calibration"] = {{"scale", map.range_scale}, {"offset_m", map.range_offset_m}};
  }
  const Eigen::Index n = 2 * static_cast<Eigen::Index>(map.aps.size());
  if (map.joint_covariance_m2.rows() == n && map.joint_covariance_m2.cols() == n && n > 0) {
    json cov = json::array();
    for (Eigen::Index r = 0; r < n; ++r) {
      json row = json::array();
      for (Eigen::Index c = 0; c < n; ++c)
        row.push_back(Significant(map.joint_covariance_m2(r, c)));
      cov.push_back(row);
    }
    j["joint_covariance_m2"] = cov;
  }
  WriteStringAtomically(path, j.dump(1) + "\n");
}

LandmarkMap ReadLandmarkMap(const std::string& path) {
  const json j = internal::ReadJsonFile(path);
  auto fail = [&](const std::string& field, const std::string& what) {
    internal::FieldError(path, field, what);
  };
  auto number = [&](const json& obj, const char* key, const std::string& ctx) {
    if (!obj.contains(key) || !obj[key].is_number() || !std::isfinite(obj[key].get<double>())) {
      fail(ctx + key, "expected a finite number");
    }
    return obj[key].get<double>();
  };
  if (!j.is_object() || !j.contains("format") || j["format"] != kMapFormat) {
    fail("format", std::string("expected '") + kMapFormat + "'");
  }
  static const std::set<std::string> known = {"format",
                                              "frame",
                                              "floor",
                                              "building",
                                              "kind",
                                              "landmarks",
                                              "device_offsets_db",
                                              "range_calibration",
                                              "joint_covariance_m2",
                                              "refine_rssi_sigma_db",
                                              "refine_start",
                                              "refine_heading_drift_deg_per_sqrt_m",
                                              "ekf_grid_rssi_sigma_db",
                                              "ekf_grid_with_plan"};
  for (const auto& [key, value] : j.items()) {
    if (!known.count(key)) fail(key, "unknown field");
  }
  LandmarkMap map;
  map.frame = internal::OptionalString(j, "frame", "", path, "frame");
  map.floor = internal::OptionalString(j, "floor", "", path, "floor");
  map.building = internal::OptionalString(j, "building", "", path, "building");
  const std::string kind = internal::OptionalString(j, "kind", "rssi", path, "kind");
  if (kind != "rssi" && kind != "range") fail("kind", "expected 'rssi' or 'range'");
  map.kind = kind == "rssi" ? MeasurementKind::kRssi : MeasurementKind::kRange;
  if (!j.contains("landmarks") || !j["landmarks"].is_array())
    fail("landmarks", "expected an array");
  std::set<std::string> ids;
  for (std::size_t i = 0; i < j["landmarks"].size(); ++i) {
    const json& l = j["landmarks"][i];
    const std::string ctx = "landmarks[" + std::to_string(i) + "].";
    if (!l.is_object() || !l.contains("id") || !l["id"].is_string())
      fail(ctx + "id", "expected a string");
    static const std::set<std::string> landmark_keys = {
        "id", "x_m", "y_m", "cov_m2", "a_dbm", "gamma", "a_sigma_db", "readings", "sessions"};
    for (const auto& [key, value] : l.items()) {
      if (!landmark_keys.count(key)) fail(ctx + key, "unknown field");
    }
    MapAp ap;
    // An RSSI map keys its landmarks by BSSID, as the sessions do.
    ap.id = map.kind == MeasurementKind::kRssi ? NormalizedBssid(l["id"].get<std::string>())
                                               : l["id"].get<std::string>();
    if (!ids.insert(ap.id).second) fail(ctx + "id", "'" + ap.id + "' appears twice");
    ap.xy_m = Eigen::Vector2d(number(l, "x_m", ctx), number(l, "y_m", ctx));
    // Required: a missing one read as some default would be a prior of a
    // confidence nobody stated.
    if (!l.contains("cov_m2")) fail(ctx + "cov_m2", "required ([xx, xy, yy], m^2)");
    {
      const json& c = l["cov_m2"];
      if (!c.is_array() || c.size() != 3 || !c[0].is_number() || !c[1].is_number() ||
          !c[2].is_number()) {
        fail(ctx + "cov_m2", "expected [xx, xy, yy]");
      }
      ap.covariance_m2 << c[0].get<double>(), c[1].get<double>(), c[1].get<double>(),
          c[2].get<double>();
      if (!ap.covariance_m2.allFinite() || ap.covariance_m2(0, 0) <= 0 ||
          ap.covariance_m2.determinant() <= 0) {
        fail(ctx + "cov_m2", "not a positive definite covariance");
      }
    }
    // An RSSI map's landmarks carry their model: a default A or gamma read
    // in its place would be silently wrong ranges.
    if (map.kind == MeasurementKind::kRssi) {
      if (!l.contains("a_dbm")) fail(ctx + "a_dbm", "required in an RSSI map (dBm at 1 m)");
      if (!l.contains("gamma"))
        fail(ctx + "gamma", "required in an RSSI map (the path-loss exponent)");
    }
    if (l.contains("a_dbm")) ap.path_loss.a_dbm = number(l, "a_dbm", ctx);
    if (l.contains("a_sigma_db")) {
      ap.a_sigma_db = number(l, "a_sigma_db", ctx);
      if (!(ap.a_sigma_db > 0) || ap.a_sigma_db > 1000)
        fail(ctx + "a_sigma_db", "must be in (0, 1000] dB");
    }
    if (l.contains("gamma")) {
      ap.path_loss.gamma = number(l, "gamma", ctx);
      if (ap.path_loss.gamma <= 0) fail(ctx + "gamma", "must be > 0");
    }
    if (l.contains("readings")) {
      if (!l["readings"].is_number_unsigned()) fail(ctx + "readings", "expected a count");
      ap.readings = l["readings"].get<std::size_t>();
    }
    if (l.contains("sessions")) {
      if (!l["sessions"].is_array()) fail(ctx + "sessions", "expected an array of strings");
      for (const json& s : l["sessions"]) {
        if (!s.is_string()) fail(ctx + "sessions", "expected an array of strings");
        ap.sessions.push_back(s.get<std::string>());
      }
    }
    map.aps.push_back(ap);
  }
  if (j.contains("device_offsets_db")) {
    if (!j["device_offsets_db"].is_object()) fail("device_offsets_db", "expected an object");
    for (const auto& [dev, v] : j["device_offsets_db"].items()) {
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        fail("device_offsets_db." + dev, "expected a finite number");
      }
      map.device_offsets_db[dev] = v.get<double>();
    }
  }
  if (j.contains("refine_rssi_sigma_db")) {
    if (map.kind != MeasurementKind::kRssi) fail("refine_rssi_sigma_db", "only in an rssi map");
    map.refine_rssi_sigma_db = number(j, "refine_rssi_sigma_db", "");
    if (!(map.refine_rssi_sigma_db >= 0.1 && map.refine_rssi_sigma_db <= 1000)) {
      fail("refine_rssi_sigma_db", "expected a sigma in [0.1, 1000] dB");
    }
  }
  if (j.contains("refine_start")) {
    if (map.kind != MeasurementKind::kRssi) fail("refine_start", "only in an rssi map");
    map.refine_start = internal::OptionalString(j, "refine_start", "", path, "refine_start");
    // The starts ChooseRefineSettings chooses among (solvers/map_builder.h
    // IsRefineStartName, which this library module cannot include).
    const std::string& st = map.refine_start;
    if (st != "lowest-cost" && st != "particles+plan" && st != "particles+plan+wifi" &&
        st != "particles+plan as is" && st != "particles+plan+wifi as is" &&
        st != LandmarkMap::kRefineDeadReckoningAsIs) {
      fail("refine_start",
           "expected 'lowest-cost', 'particles+plan' or 'particles+plan+wifi' "
           "(the last two optionally followed by ' as is'), or '" +
               std::string(LandmarkMap::kRefineDeadReckoningAsIs) + "'");
    }
  }
  if (j.contains("refine_heading_drift_deg_per_sqrt_m")) {
    const char* key = "refine_heading_drift_deg_per_sqrt_m";
    if (map.kind != MeasurementKind::kRssi) fail(key, "only in an rssi map");
    const double deg = number(j, key, "");
    if (!(deg >= 0 && deg <= 180)) fail(key, "expected a drift in [0, 180] degrees per sqrt(m)");
    // Chosen with the sigma, and applied only with it (MapSettingsApply).
    if (!j.contains("refine_rssi_sigma_db"))
      fail(key, "needs refine_rssi_sigma_db (chosen with it)");
    map.refine_heading_drift_rad_per_sqrt_m = deg * kPi / 180.0;
  }
  if (j.contains("ekf_grid_rssi_sigma_db")) {
    const char* key = "ekf_grid_rssi_sigma_db";
    if (map.kind != MeasurementKind::kRssi) fail(key, "only in an rssi map");
    map.ekf_grid_rssi_sigma_db = number(j, key, "");
    // The bounds of track's --rssi-sigma-db.
    if (!(map.ekf_grid_rssi_sigma_db == 0 ||
          (map.ekf_grid_rssi_sigma_db >= 0.1 && map.ekf_grid_rssi_sigma_db <= 30))) {
      fail(key, "expected 0 (the WiFi not used) or a sigma in [0.1, 30] dB");
    }
    if (!j.contains("ekf_grid_with_plan") || !j["ekf_grid_with_plan"].is_boolean()) {
      fail("ekf_grid_with_plan", "expected true or false beside ekf_grid_rssi_sigma_db");
    }
    map.ekf_grid_with_plan = j["ekf_grid_with_plan"].get<bool>();
  } else if (j.contains("ekf_grid_with_plan")) {
    fail("ekf_grid_with_plan", "needs ekf_grid_rssi_sigma_db (chosen with it)");
  }
  if (j.contains("range_calibration")) {
    const json& rc = j["range_calibration"];
    if (!rc.is_object()) fail("range_calibration", "expected an object");
    map.range_scale = number(rc, "scale", "range_calibration.");
    map.range_offset_m = number(rc, "offset_m", "range_calibration.");
  }
  if (j.contains("joint_covariance_m2")) {
    const std::size_t n = 2 * map.aps.size();
    const json& cov = j["joint_covariance_m2"];
    if (!cov.is_array() || cov.size() != n) fail("joint_covariance_m2", "expected 2N rows");
    map.joint_covariance_m2 = Eigen::MatrixXd::Zero(n, n);
    for (std::size_t r = 0; r < n; ++r) {
      if (!cov[r].is_array() || cov[r].size() != n) {
        fail("joint_covariance_m2[" + std::to_string(r) + "]", "expected 2N numbers");
      }
      for (std::size_t c = 0; c < n; ++c) {
        if (!cov[r][c].is_number()) fail("joint_covariance_m2", "expected numbers");
        map.joint_covariance_m2(r, c) = cov[r][c].get<double>();
      }
    }
    const Eigen::MatrixXd& C = map.joint_covariance_m2;
    if (!C.allFinite() || (C - C.transpose()).norm() > 1e-6 * (1 + C.norm())) {
      fail("joint_covariance_m2", "not a finite symmetric matrix");
    }
    for (std::size_t a = 0; a + 1 < n; a += 2) {
      const Eigen::Matrix2d b = C.block<2, 2>(a, a);
      if (b(0, 0) <= 0 || b.determinant() <= 0) {
        fail("joint_covariance_m2", "the block of landmark " + std::to_string(a / 2) +
                                        " is not a positive definite covariance");
      }
    }
  }
  return map;
}

}  // namespace iloc
