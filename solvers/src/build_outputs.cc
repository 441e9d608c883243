#include "iloc/solvers/build_outputs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include <nlohmann/json.hpp>

#include "iloc/core/angles.h"
#include "iloc/core/time.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/csv.h"
#include "iloc/io/map_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/fingerprint_table.h"

namespace iloc {
namespace {

// The true position at t, linearly between the truth's samples (held
// outside them).
Eigen::Vector2d TrueAt(const SessionTruth& truth, TimeNs t) {
  const std::vector<TruePose>& tr = truth.trajectory;
  auto it = std::lower_bound(tr.begin(), tr.end(), t,
                             [](const TruePose& p, TimeNs v) { return p.t_ns < v; });
  if (it == tr.begin()) return {tr.front().x_m, tr.front().y_m};
  if (it == tr.end()) return {tr.back().x_m, tr.back().y_m};
  const TruePose& b = *it;
  const TruePose& a = *(it - 1);
  const double w = b.t_ns == a.t_ns ? 0.0 : static_cast<double>(t - a.t_ns) / (b.t_ns - a.t_ns);
  return {a.x_m + w * (b.x_m - a.x_m), a.y_m + w * (b.y_m - a.y_m)};
}

const SessionTruth* FindTruth(const GroundTruth* truth, const std::string& id) {
  if (truth == nullptr) return nullptr;
  for (const SessionTruth& s : truth->sessions) {
    if (s.session_id == id && !s.trajectory.empty()) return &s;
  }
  return nullptr;
}

std::map<std::string, const Track*> ById(const std::vector<Track>& tracks) {
  std::map<std::string, const Track*> by_id;
  for (const Track& t : tracks) by_id[t.id] = &t;
  return by_id;
}

}  // namespace

// marks.csv: every marked location, where the refinement and the dead
// reckoning put the walker then, and whether it was an anchor.
void WriteMarksCsv(const std::string& path, const MapBuildResult& r,
                   const std::vector<Track>& track_list) {
  const std::map<std::string, const Track*> tracks = ById(track_list);
  std::string csv = "session,t_s,mark_x_m,mark_y_m,x_m,y_m,dr_x_m,dr_y_m,anchor\n";
  char buf[256];
  for (const RefinedTrack& rt : r.tracks) {
    const Track& t = *tracks.at(rt.id);
    for (std::size_t m = 0; m < t.marks.size(); ++m) {
      const TimeNs tm = t.node_t_ns[t.marks[m].node];
      const Eigen::Vector2d p = rt.PositionAt(tm), d = rt.DeadReckoningAt(tm);
      const bool anchor =
          std::find(rt.anchor_marks.begin(), rt.anchor_marks.end(), m) != rt.anchor_marks.end();
      std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d\n", NsToSeconds(tm),
                    t.marks[m].xy_m.x(), t.marks[m].xy_m.y(), p.x(), p.y(), d.x(), d.y(),
                    anchor ? 1 : 0);
      csv += CsvField(rt.id) + buf;
    }
  }
  WriteStringAtomically(path, csv);
}

// readings.csv: every reading of a mapped landmark, where it was heard (the
// refined node plus its lever), its distance to the landmark, and what the
// map predicts (device offset or range calibration included).
void WriteReadingsCsv(const std::string& path, const MapBuildResult& r,
                      const std::vector<Track>& track_list) {
  const std::map<std::string, const Track*> tracks = ById(track_list);
  std::map<std::string, const MapAp*> aps;
  for (const MapAp& ap : r.map.aps) aps[ap.id] = &ap;
  std::string csv = "session,t_s,landmark,value,x_m,y_m,distance_m,predicted\n";
  char buf[256];
  for (const RefinedTrack& rt : r.tracks) {
    const Track& t = *tracks.at(rt.id);
    const auto off = r.map.device_offsets_db.find(t.device);
    const double offset = off == r.map.device_offsets_db.end() ? 0.0 : off->second;
    for (const TrackReading& rd : t.readings) {
      const auto ap = aps.find(rd.landmark);
      if (ap == aps.end()) continue;
      const Eigen::Vector2d p = rt.node_xy_m[rd.node] + rd.lever_m;
      const double d = (p - ap->second->xy_m).norm();
      const double predicted =
          r.map.kind == MeasurementKind::kRange
              ? r.map.range_scale * d + r.map.range_offset_m
              : PredictRssiDbm(d, ap->second->path_loss.a_dbm, ap->second->path_loss.gamma) +
                    offset;
      csv += CsvField(rt.id);
      std::snprintf(buf, sizeof(buf), ",%.3f,", NsToSeconds(rt.node_t_ns[rd.node]));
      csv += buf;
      csv += CsvField(rd.landmark);
      std::snprintf(buf, sizeof(buf), ",%.2f,%.3f,%.3f,%.3f,%.2f\n", rd.value, p.x(), p.y(), d,
                    predicted);
      csv += buf;
    }
  }
  WriteStringAtomically(path, csv);
}

// convergence.csv: each landmark's position after every solver iteration.
void WriteConvergenceCsv(const std::string& path, const ConvergenceTrace& c) {
  std::string csv = "iteration,cost,landmark,x_m,y_m\n";
  char buf[256];
  for (std::size_t k = 0; k < c.ap_xy_m.size(); ++k) {
    for (std::size_t a = 0; a < c.ids.size(); ++a) {
      std::snprintf(buf, sizeof(buf), "%zu,%.10g,", k, c.cost[k]);
      csv += buf + CsvField(c.ids[a]);
      std::snprintf(buf, sizeof(buf), ",%.4f,%.4f\n", c.ap_xy_m[k][a].x(), c.ap_xy_m[k][a].y());
      csv += buf;
    }
  }
  WriteStringAtomically(path, csv);
}

void WriteTrajectoryCsv(const std::string& path, const RefinedTrack& t, const SessionTruth* truth) {
  std::string csv =
      truth ? "t_s,x_m,y_m,dr_x_m,dr_y_m,true_x_m,true_y_m\n" : "t_s,x_m,y_m,dr_x_m,dr_y_m\n";
  char buf[192];
  for (TimeNs tt : t.dr_t_ns) {
    if (tt < t.node_t_ns.front() || tt > t.node_t_ns.back()) continue;
    const Eigen::Vector2d p = t.PositionAt(tt), d = t.DeadReckoningAt(tt);
    std::snprintf(buf, sizeof(buf), "%.3f,%.3f,%.3f,%.3f,%.3f", NsToSeconds(tt), p.x(), p.y(),
                  d.x(), d.y());
    csv += buf;
    if (truth) {
      const Eigen::Vector2d g = TrueAt(*truth, tt);
      std::snprintf(buf, sizeof(buf), ",%.3f,%.3f", g.x(), g.y());
      csv += buf;
    }
    csv += "\n";
  }
  WriteStringAtomically(path, csv);
}

std::string BuildSummaryJson(const MapBuildResult& r) {
  const MapBuildSummary& s = r.summary;
  nlohmann::json j = {{"sessions", s.sessions},
                      // One count of the map's APs, the same as map.json's
                      // and the report's; the solve's (placed or not) apart.
                      {"aps", r.map.aps.size()},
                      {"aps_solved", s.aps},
                      {"poses", s.poses},
                      {"residuals", s.residuals},
                      {"radio_residuals", s.rssi_residuals},
                      {"map_readings", s.map_readings},
                      {"odometry_residuals", s.odometry_residuals},
                      {"walkable_residuals", s.walkable_residuals},
                      {"starts_tried", s.starts_tried},
                      {"start_kept", s.start_kept},
                      {"start_kept_how", s.start_kept_how},
                      {"initial_cost", s.initial_cost},
                      {"final_cost", s.final_cost},
                      {"iterations", s.iterations()},
                      {"start_kept_unsolved", s.start_kept_unsolved},
                      {"solve_seconds", s.solve_seconds},
                      {"covariance_seconds", s.covariance_seconds},
                      {"gauge", s.gauge},
                      {"covariance", s.covariance},
                      {"aps_trilaterated", s.aps_trilaterated},
                      {"aps_centroid", s.aps_centroid},
                      {"aps_reseeded", s.aps_reseeded},
                      {"reseed_solves", s.reseed_solves},
                      {"aps_unplaced", s.aps_unplaced},
                      {"median_radio_residual_sigmas", s.median_radio_residual_sigmas},
                      {"converged", s.converged},
                      {"rounds", s.rounds},
                      {"usable", s.IsSolutionUsable()}};
  if (!s.message.empty()) j["message"] = s.message;
  if (!s.warnings.empty()) j["warnings"] = s.warnings;
  if (!s.notes.empty()) j["notes"] = s.notes;
  if (!s.agreement_m.empty()) j["agreement_m"] = s.agreement_m;
  auto landmark_rows = [](const std::vector<DroppedLandmark>& list) {
    nlohmann::json rows = nlohmann::json::array();
    for (const DroppedLandmark& d : list) {
      rows.push_back(
          {{"id", d.id}, {"readings", d.readings}, {"reason", d.reason}, {"kind", d.kind}});
    }
    return rows;
  };
  const nlohmann::json dropped = landmark_rows(r.dropped);
  j["aps_dropped"] = r.dropped.size();
  // Every AP heard is in the map (aps) or here, counted by why.
  nlohmann::json by_kind = nlohmann::json::object();
  for (const auto* list : {&r.dropped, &r.excluded_aps}) {
    for (const DroppedLandmark& d : *list) {
      by_kind[d.kind] = by_kind.value(d.kind, 0) + 1;
    }
  }
  j["aps_left_out"] = {{"total", r.dropped.size() + r.excluded_aps.size()}, {"by_reason", by_kind}};
  j["readings_dropped"] = s.readings_dropped;
  j["dropped"] = dropped;
  if (!r.unplaced_sessions.empty()) j["unplaced_sessions"] = r.unplaced_sessions;
  // Set aside because they did not fit: the map is built from the rest.
  nlohmann::json excluded_sessions = nlohmann::json::array();
  for (const ExcludedSession& e : r.excluded_sessions) {
    excluded_sessions.push_back({{"session", e.id}, {"reason", e.reason}});
  }
  j["excluded_sessions"] = excluded_sessions;
  j["excluded_aps"] = landmark_rows(r.excluded_aps);
  nlohmann::json loosened = nlohmann::json::array();
  for (const LoosenedPrior& l : r.loosened) {
    loosened.push_back({{"session", l.session},
                        {"prior", l.what},
                        {"estimate", l.value},
                        {"sigmas", l.sigmas},
                        {"sigma_from", l.sigma_from},
                        {"sigma_to", l.sigma_to}});
  }
  j["loosened_priors"] = loosened;
  nlohmann::json models = nlohmann::json::array();
  for (const ModelChoice& m : s.models) {
    nlohmann::json evidence = nlohmann::json::object();
    for (const auto& [candidate, score] : m.evidence) {
      // Counts (blocks, readings, sessions, marks, ...) as integers.
      const bool count =
          candidate == "blocks" || candidate == "readings" || candidate == "devices" ||
          candidate == "marks" || candidate == "sessions" || candidate == "fold_maps" ||
          candidate.rfind("failed ", 0) == 0 || candidate.rfind("sessions_", 0) == 0 ||
          candidate.rfind("held_out_solves", 0) == 0;
      if (!std::isfinite(score)) {
        evidence[candidate] = "not usable";
      } else if (count && score == std::floor(score) && std::abs(score) < 1e15) {
        evidence[candidate] = static_cast<long long>(score);
      } else {
        evidence[candidate] = score;
      }
    }
    models.push_back({{"model", m.model},
                      {"chosen", m.chosen},
                      {"criterion", m.criterion},
                      {"evidence", evidence}});
  }
  j["models"] = models;
  if (!r.released.empty()) j["released"] = r.released;  // moved since the prior map
  if (r.map.kind == MeasurementKind::kRange) {
    j["range_scale"] = r.map.range_scale;
    j["range_offset_m"] = r.map.range_offset_m;
  } else {
    j["device_offsets_db"] = r.map.device_offsets_db;
  }
  nlohmann::json rows = nlohmann::json::array();
  for (const RefinedTrack& t : r.tracks) {
    nlohmann::json row = {{"session", t.id},
                          {"poses", t.node_t_ns.size()},
                          {"heading_bias_deg", t.heading_bias_radians * 180.0 / kPi},
                          {"step_scale", t.step_scale},
                          {"radio_readings", t.radio_readings},
                          {"median_radio_residual_sigmas", t.median_radio_residual_sigmas},
                          {"anchors", t.anchor_marks.size()}};
    if (!t.heading_error_from.empty()) {
      // The measured error's sigma and length only where measured; the
      // per-step sigma always (the floor beside a measured error, else the
      // whole model).
      row["heading_error_from"] = t.heading_error_from;
      if (t.heading_error_from == "measured") {
        row["heading_error_sigma_deg"] = t.heading_error_sigma_rad * 180.0 / kPi;
        row["heading_error_length_m"] = t.heading_error_length_m;
      }
      row["heading_sigma_per_step_deg"] = t.heading_sigma_per_step_rad * 180.0 / kPi;
    }
    rows.push_back(row);
  }
  j["per_session"] = rows;
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void WriteBuildFiles(const std::string& dir, const MapBuildResult& r,
                     const std::vector<Track>& tracks,
                     const std::map<std::string, Session>& sessions, const GroundTruth* truth,
                     double grid_m) {
  LandmarkMap marginal = r.map;
  marginal.joint_covariance_m2.resize(0, 0);
  WriteLandmarkMap(dir + "/map.json", marginal);
  WriteLandmarkMap(dir + "/ekf_seed.json", r.map);
  std::error_code ec;
  std::filesystem::create_directories(dir + "/trajectories", ec);
  if (!std::filesystem::is_directory(dir + "/trajectories")) {
    throw std::runtime_error(dir + "/trajectories: cannot create the folder" +
                             (ec ? ": " + ec.message() : std::string()));
  }
  for (const RefinedTrack& t : r.tracks) {
    WriteTrajectoryCsv(dir + "/trajectories/" + t.id + ".csv", t, FindTruth(truth, t.id));
  }
  WriteMarksCsv(dir + "/marks.csv", r, tracks);
  WriteReadingsCsv(dir + "/readings.csv", r, tracks);
  WriteConvergenceCsv(dir + "/convergence.csv", r.convergence);
  if (r.map.kind == MeasurementKind::kRssi) {
    FingerprintTableOptions fo;
    fo.grid_m = grid_m;
    WriteRadioMapFile(dir + "/radio_map.json", MakeFingerprintTable(r, sessions, fo));
  }
}

}  // namespace iloc
