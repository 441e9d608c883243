#include "iloc/io/map_io.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"

namespace iloc {

using nlohmann::json;

void WriteSlamMap(const std::string& path, const SlamMap& map, const std::string& frame) {
  json j;
  j["format"] = kMapFormat;
  j["frame"] = frame;
  json lms = json::array();
  const int n = static_cast<int>(map.landmarks.size());
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix2d c = map.covariance.block<2, 2>(2 * i, 2 * i);
    lms.push_back({{"id", map.landmarks[i].id},
                   {"x_m", map.landmarks[i].xy_m.x()},
                   {"y_m", map.landmarks[i].xy_m.y()},
                   {"cov_m2", {c(0, 0), c(0, 1), c(1, 1)}}});
  }
  j["landmarks"] = lms;
  json cov = json::array();
  for (int r = 0; r < 2 * n; ++r) {
    json row = json::array();
    for (int c = 0; c < 2 * n; ++c) row.push_back(map.covariance(r, c));
    cov.push_back(row);
  }
  j["joint_covariance_m2"] = cov;
  WriteStringAtomically(path, j.dump(1) + "\n");
}

SlamMap ReadSlamMap(const std::string& path) {
  json j;
  try {
    j = json::parse(ReadFileToString(path));
  } catch (const json::exception& e) {
    throw ParseError(path, 0, std::string("malformed JSON: ") + e.what());
  }
  auto fail = [&](const std::string& field, const std::string& what) {
    throw ParseError(path, 0, "field '" + field + "': " + what);
  };
  if (!j.is_object() || !j.contains("format") || j["format"] != kMapFormat) {
    fail("format", std::string("expected '") + kMapFormat + "'");
  }
  if (!j.contains("landmarks") || !j["landmarks"].is_array()) fail("landmarks", "expected an array");
  SlamMap map;
  for (std::size_t i = 0; i < j["landmarks"].size(); ++i) {
    const json& l = j["landmarks"][i];
    const std::string ctx = "landmarks[" + std::to_string(i) + "]";
    if (!l.is_object() || !l.contains("id") || !l["id"].is_string()) fail(ctx + ".id", "expected a string");
    for (const char* k : {"x_m", "y_m"}) {
      if (!l.contains(k) || !l[k].is_number() || !std::isfinite(l[k].get<double>())) {
        fail(ctx + "." + k, "expected a finite number");
      }
    }
    map.landmarks.push_back({l["id"].get<std::string>(), Eigen::Vector2d(l["x_m"], l["y_m"])});
  }
  const int n = static_cast<int>(map.landmarks.size());
  map.covariance = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  const json& cov = j.value("joint_covariance_m2", json::array());
  if (cov.size() != static_cast<std::size_t>(2 * n)) fail("joint_covariance_m2", "expected 2N rows");
  for (int r = 0; r < 2 * n; ++r) {
    if (!cov[r].is_array() || cov[r].size() != static_cast<std::size_t>(2 * n)) {
      fail("joint_covariance_m2[" + std::to_string(r) + "]", "expected 2N numbers");
    }
    for (int c = 0; c < 2 * n; ++c) {
      if (!cov[r][c].is_number()) fail("joint_covariance_m2", "expected numbers");
      map.covariance(r, c) = cov[r][c].get<double>();
    }
  }
  if (!map.covariance.allFinite() || (map.covariance - map.covariance.transpose()).norm() > 1e-6 * (1 + map.covariance.norm())) {
    fail("joint_covariance_m2", "not a finite symmetric matrix");
  }
  return map;
}

}  // namespace iloc
