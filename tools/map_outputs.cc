#include "map_outputs.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>

#include <sys/stat.h>
#include <unistd.h>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/map_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/solvers/fingerprint_table.h"
#include "iloc/radio/path_loss.h"
#include "report.h"

namespace iloc::tools {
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

// marks.csv: every marked location, where the refinement and the dead
// reckoning put the walker then, and whether it was an anchor.
void WriteMarks(const std::string& path, const MapBuildResult& r,
                const std::map<std::string, const Track*>& tracks) {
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
void WriteReadings(const std::string& path, const MapBuildResult& r,
                   const std::map<std::string, const Track*>& tracks) {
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
void WriteConvergence(const std::string& path, const ConvergenceTrace& c) {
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

}  // namespace

void WriteTrajectory(const std::string& path, const RefinedTrack& t, const SessionTruth* truth) {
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

namespace {

// Every file of one build, written into `dir` (an empty staging folder).
void WriteAll(const std::string& dir, const std::string& shown, const MapBuildResult& r,
              const std::vector<Track>& tracks, const std::map<std::string, Session>& sessions,
              const GroundTruth* truth, const nlohmann::json& summary, double grid_m,
              const std::function<void(const std::string&)>& extra) {
  std::map<std::string, const Track*> by_id;
  for (const Track& t : tracks) by_id[t.id] = &t;
  LandmarkMap marginal = r.map;
  marginal.joint_covariance_m2.resize(0, 0);
  WriteLandmarkMap(dir + "/map.json", marginal);
  WriteLandmarkMap(dir + "/ekf_seed.json", r.map);
  EnsureDirectory(dir + "/trajectories");
  for (const RefinedTrack& t : r.tracks) {
    WriteTrajectory(dir + "/trajectories/" + t.id + ".csv", t, FindTruth(truth, t.id));
  }
  WriteMarks(dir + "/marks.csv", r, by_id);
  WriteReadings(dir + "/readings.csv", r, by_id);
  WriteConvergence(dir + "/convergence.csv", r.convergence);
  if (r.map.kind == MeasurementKind::kRssi) {
    FingerprintTableOptions fo;
    fo.grid_m = grid_m;
    WriteRadioMapFile(dir + "/radio_map.json", MakeFingerprintTable(r, sessions, fo));
  }
  if (extra) extra(dir);
  WriteStringAtomically(
      dir + "/summary.json",
      summary.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  // The report is for people: if it cannot be made, the map still stands.
  try {
    ReportOptions ro;
    ro.folder_name = shown;
    WriteReport(dir, truth, dir + "/report.html", ro);
  } catch (const std::exception& e) {
    std::cerr << "iloc build-map: warning: report.html not written: " << e.what() << "\n";
  }
}

// The files one build owns in its folder, map.json last; anything else there
// is the user's (inside trajectories/, the .csv files are the build's).
const char* const kOwnedFiles[] = {"ekf_seed.json",   "marks.csv",      "readings.csv",
                                   "convergence.csv", "radio_map.json", "changes.json",
                                   "summary.json",    "report.html",    "map.json"};

namespace fs = std::filesystem;

fs::file_status Status(const fs::path& p) {
  std::error_code ec;
  return fs::symlink_status(p, ec);
}

bool IsFileOrLink(const fs::path& p) {
  const fs::file_status st = Status(p);
  return fs::is_regular_file(st) || fs::is_symlink(st);
}

}  // namespace

void WriteMapOutputs(const std::string& dir, const MapBuildResult& r,
                     const std::vector<Track>& tracks,
                     const std::map<std::string, Session>& sessions, const GroundTruth* truth,
                     const nlohmann::json& summary, double grid_m,
                     const std::function<void(const std::string&)>& extra) {
  EnsureDirectory(dir);
  std::error_code ec;
  const fs::path trajectories = fs::path(dir) / "trajectories";
  // What would make a move fail is refused before anything is written: a
  // folder where a file goes, trajectories/ not a folder or on another
  // filesystem than DIR (a rename cannot cross one). A trajectories/ that is
  // not there yet is made only when the build moves in: a run that fails
  // while writing (a full disk) leaves no empty one behind.
  if (fs::exists(Status(trajectories)) && !fs::is_directory(trajectories, ec)) {
    throw UsageError(trajectories.string() + ": exists and is not a folder");
  }
  struct stat a {
  }, b{};
  if (::stat(dir.c_str(), &a) == 0 && ::stat(trajectories.c_str(), &b) == 0 &&
      a.st_dev != b.st_dev) {
    throw UsageError(trajectories.string() + ": is on another filesystem than " + dir +
                     " (build-map moves its files in by renaming them)");
  }
  std::vector<fs::path> names;  // map.json last
  for (const RefinedTrack& t : r.tracks)
    names.push_back(fs::path("trajectories") / (t.id + ".csv"));
  for (const char* name : kOwnedFiles) names.push_back(name);
  for (const fs::path& rel : names) {
    const fs::path p = fs::path(dir) / rel;
    if (fs::exists(Status(p)) && !IsFileOrLink(p)) {
      throw UsageError(p.string() + ": is not a file, where build-map writes one");
    }
  }
  // Staging folders of runs that died: the folder's lock is ours, so no
  // live run owns any of them (a legacy .previous-* too).
  std::vector<fs::path> leftovers;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(".staging-", 0) == 0 || n.rfind(".previous-", 0) == 0)
      leftovers.push_back(e.path());
  }
  for (const fs::path& p : leftovers) fs::remove_all(p, ec);
  // Everything is written into a staging folder first: a run that fails
  // while writing (a full disk, an unwritable file) leaves the previous
  // build's folder as it was, not half tonight's.
  const fs::path stage = dir + "/.staging-" + std::to_string(::getpid());
  EnsureDirectory(stage.string());
  try {
    WriteAll(stage.string(), dir, r, tracks, sessions, truth, summary, grid_m, extra);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
  // Then moved in, one rename per file (so every file is always there),
  // map.json last: a reader that sees the new map sees the rest of the build
  // with it. Then the previous build's files this one did not write
  // (changes.json without --prior-map, CSVs of sessions not in this run)
  // are removed: they would read as part of this map.
  std::vector<std::string> moved;
  try {
    fs::create_directory(trajectories);  // no error if it is there
    for (const fs::path& rel : names) {
      if (fs::exists(Status(stage / rel))) {
        fs::rename(stage / rel, fs::path(dir) / rel);
        moved.push_back(rel.string());
      }
    }
  } catch (const fs::filesystem_error& e) {
    fs::remove_all(stage, ec);
    std::string which;
    for (const std::string& m : moved) which += (which.empty() ? "" : ", ") + m;
    throw UsageError(dir + ": could not move the new build in (" + e.what() +
                     "); the folder is partly updated: new " + (which.empty() ? "none" : which));
  }
  for (const char* name : kOwnedFiles) {
    const fs::path p = fs::path(dir) / name;
    if (std::find(moved.begin(), moved.end(), name) == moved.end() && IsFileOrLink(p))
      fs::remove(p, ec);
  }
  for (const auto& e : fs::directory_iterator(trajectories, ec)) {
    const fs::path rel = fs::path("trajectories") / e.path().filename();
    if (e.path().extension() == ".csv" && IsFileOrLink(e.path()) &&
        std::find(moved.begin(), moved.end(), rel.string()) == moved.end()) {
      fs::remove(e.path(), ec);
    }
  }
  fs::remove_all(stage, ec);
}

}  // namespace iloc::tools
