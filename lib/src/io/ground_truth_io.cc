#include "iloc/io/ground_truth_io.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/core/wifi.h"
#include "iloc/io/atomic_file.h"
#include "json_file.h"

namespace iloc {
namespace {

using nlohmann::json;

// Reads fields of one JSON object, naming "path: field 'ctx.key'" on errors.
class Fields {
 public:
  Fields(const json& obj, const std::string& path, std::string ctx)
      : obj_(obj), path_(path), ctx_(std::move(ctx)) {
    if (!obj.is_object()) Fail(ctx_, "expected an object");
  }
  const json& Get(const char* key) const {
    auto it = obj_.find(key);
    if (it == obj_.end()) Fail(Name(key), "missing");
    return *it;
  }
  double Number(const char* key) const {
    const json& v = Get(key);
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      Fail(Name(key), "expected a finite number");
    }
    return v.get<double>();
  }
  std::int64_t Integer(const char* key) const {
    const json& v = Get(key);
    if (!v.is_number_integer()) Fail(Name(key), "expected an integer");
    return v.get<std::int64_t>();
  }
  std::string String(const char* key) const {
    const json& v = Get(key);
    if (!v.is_string()) Fail(Name(key), "expected a string");
    return v.get<std::string>();
  }
  const json& Array(const char* key) const {
    const json& v = Get(key);
    if (!v.is_array()) Fail(Name(key), "expected an array");
    return v;
  }
  std::string Name(const std::string& key) const { return ctx_.empty() ? key : ctx_ + "." + key; }
  [[noreturn]] void Fail(const std::string& field, const std::string& what) const {
    throw ParseError(path_, 0, "field '" + field + "': " + what);
  }

 private:
  const json& obj_;
  const std::string& path_;
  std::string ctx_;
};

}  // namespace

void WriteGroundTruth(const std::string& path, const GroundTruth& truth) {
  json j;
  j["format"] = kTruthFormat;
  j["scenario"] = truth.scenario;
  j["seed"] = truth.seed;
  j["shadowing_sigma_db"] = truth.shadowing_sigma_db;
  const Building& b = truth.building;
  json walls = json::array();
  for (const Wall& w : b.walls) {
    walls.push_back({w.x0_m, w.y0_m, w.x1_m, w.y1_m, w.attenuation_db});
  }
  j["building"] = {{"name", b.name},       {"min_x_m", b.min_x_m}, {"min_y_m", b.min_y_m},
                   {"max_x_m", b.max_x_m}, {"max_y_m", b.max_y_m}, {"walls", walls}};
  json aps = json::array();
  for (const TrueAp& ap : truth.aps) {
    aps.push_back({{"bssid", ap.bssid},
                   {"ssid", ap.ssid},
                   {"x_m", ap.x_m},
                   {"y_m", ap.y_m},
                   {"a_dbm", ap.a_dbm},
                   {"gamma", ap.gamma},
                   {"freq_mhz", ap.freq_mhz}});
  }
  j["aps"] = aps;
  j["device_offsets_db"] = truth.device_offsets_db;
  json sessions = json::array();
  for (const SessionTruth& s : truth.sessions) {
    json traj = json::array();
    for (const TruePose& p : s.trajectory) {
      traj.push_back({p.t_ns, p.x_m, p.y_m, p.yaw_radians});
    }
    sessions.push_back({{"session_id", s.session_id},
                        {"walker_id", s.walker_id},
                        {"step_length_m", s.step_length_m},
                        {"step_t_ns", s.step_t_ns},
                        {"trajectory", traj}});
  }
  j["sessions"] = sessions;
  WriteStringAtomically(path, j.dump(1) + "\n");
}

GroundTruth ReadGroundTruth(const std::string& path) {
  const json j = internal::ReadJsonFile(path);
  const Fields top(j, path, "");
  if (top.String("format") != kTruthFormat) {
    top.Fail("format", "expected '" + std::string(kTruthFormat) + "'");
  }
  GroundTruth t;
  t.scenario = top.String("scenario");
  t.seed = static_cast<unsigned long long>(top.Integer("seed"));
  t.shadowing_sigma_db = top.Number("shadowing_sigma_db");
  const Fields b(top.Get("building"), path, "building");
  t.building.name = b.String("name");
  t.building.min_x_m = b.Number("min_x_m");
  t.building.min_y_m = b.Number("min_y_m");
  t.building.max_x_m = b.Number("max_x_m");
  t.building.max_y_m = b.Number("max_y_m");
  const json& walls = b.Array("walls");
  for (std::size_t i = 0; i < walls.size(); ++i) {
    const json& w = walls[i];
    if (!w.is_array() || w.size() != 5) {
      b.Fail("walls[" + std::to_string(i) + "]", "expected [x0, y0, x1, y1, attenuation_db]");
    }
    t.building.walls.push_back({w[0].get<double>(), w[1].get<double>(), w[2].get<double>(),
                                w[3].get<double>(), w[4].get<double>()});
  }
  const json& aps = top.Array("aps");
  for (std::size_t i = 0; i < aps.size(); ++i) {
    const Fields a(aps[i], path, "aps[" + std::to_string(i) + "]");
    TrueAp ap;
    ap.bssid = NormalizedBssid(a.String("bssid"));  // as sessions and maps key it
    ap.ssid = a.String("ssid");
    ap.x_m = a.Number("x_m");
    ap.y_m = a.Number("y_m");
    ap.a_dbm = a.Number("a_dbm");
    ap.gamma = a.Number("gamma");
    ap.freq_mhz = static_cast<int>(a.Integer("freq_mhz"));
    t.aps.push_back(ap);
  }
  const json& offsets = top.Get("device_offsets_db");
  if (!offsets.is_object()) top.Fail("device_offsets_db", "expected an object");
  for (auto it = offsets.begin(); it != offsets.end(); ++it) {
    if (!it->is_number()) top.Fail("device_offsets_db." + it.key(), "expected a number");
    t.device_offsets_db[it.key()] = it->get<double>();
  }
  const json& sessions = top.Array("sessions");
  for (std::size_t i = 0; i < sessions.size(); ++i) {
    const Fields s(sessions[i], path, "sessions[" + std::to_string(i) + "]");
    SessionTruth st;
    st.session_id = s.String("session_id");
    st.walker_id = s.String("walker_id");
    st.step_length_m = s.Number("step_length_m");
    for (const json& v : s.Array("step_t_ns")) {
      if (!v.is_number_integer()) s.Fail("step_t_ns", "expected integers");
      st.step_t_ns.push_back(v.get<TimeNs>());
    }
    for (const json& p : s.Array("trajectory")) {
      if (!p.is_array() || p.size() != 4 || !p[0].is_number_integer()) {
        s.Fail("trajectory", "expected [t_ns, x_m, y_m, yaw_radians] rows");
      }
      st.trajectory.push_back(
          {p[0].get<TimeNs>(), p[1].get<double>(), p[2].get<double>(), p[3].get<double>()});
    }
    t.sessions.push_back(std::move(st));
  }
  return t;
}

}  // namespace iloc
