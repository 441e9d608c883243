#include "map_outputs.h"

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <memory>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <set>

#include <unistd.h>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/map_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/solvers/fingerprint_table.h"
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

// A text field of a CSV row, quoted (RFC 4180) when it has to be.
std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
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
              : PredictRssiDbm(d, ap->second->path_loss.a_dbm, ap->second->path_loss.gamma) + offset;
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
  std::string csv = truth ? "t_s,x_m,y_m,dr_x_m,dr_y_m,true_x_m,true_y_m\n"
                          : "t_s,x_m,y_m,dr_x_m,dr_y_m\n";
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
void WriteAll(const std::string& dir, const std::string& shown, const MapBuildResult& r, const std::vector<Track>& tracks,
              const std::map<std::string, Session>& sessions, const GroundTruth* truth,
              const nlohmann::json& summary, double grid_m,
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
  WriteStringAtomically(dir + "/summary.json",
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
const char* const kOwnedFiles[] = {"ekf_seed.json", "marks.csv",      "readings.csv",
                                   "convergence.csv", "radio_map.json", "changes.json",
                                   "summary.json",  "report.html",    "map.json"};

namespace fs = std::filesystem;

bool Exists(const fs::path& p) {
  std::error_code ec;
  return fs::exists(fs::symlink_status(p, ec));
}

// A journal of one move-in: each replaced or removed file's previous version
// is hard-linked (else copied) into `backup` first, so a failure part way can
// put the previous build back, file by file. Every path in DIR exists
// throughout (each replacement is one rename).
class MoveIn {
 public:
  MoveIn(fs::path dir, fs::path backup) : dir_(std::move(dir)), backup_(std::move(backup)) {
    fs::create_directories(backup_ / "trajectories");
  }
  // rel (relative to DIR) gets `from`'s contents; from == "" removes it.
  void Put(const fs::path& rel, const fs::path& from) {
    const fs::path to = dir_ / rel;
    const bool had = Exists(to);
    if (had) {
      std::error_code ec;
      fs::create_hard_link(to, backup_ / rel, ec);
      if (ec) fs::copy_file(to, backup_ / rel, fs::copy_options::overwrite_existing);
    }
    done_.push_back({rel, had});
    if (from.empty()) {
      fs::remove(to);
    } else {
      fs::rename(from, to);
    }
  }
  // Puts the previous build back; false if some file could not be.
  bool Undo() {
    bool all = true;
    for (auto it = done_.rbegin(); it != done_.rend(); ++it) {
      std::error_code ec;
      if (it->second) {
        fs::rename(backup_ / it->first, dir_ / it->first, ec);
      } else {
        fs::remove(dir_ / it->first, ec);
      }
      all = all && !ec;
    }
    return all;
  }

 private:
  fs::path dir_, backup_;
  std::vector<std::pair<fs::path, bool>> done_;  // (file, had a previous version)
};

// Staging and backup folders left in `dir` by runs that died (pid not alive).
// One that died while moving in (its staged map.json not yet moved) had
// replaced part of the previous build: its backups are put back first.
void RecoverDeadRuns(const fs::path& dir) {
  std::error_code ec;
  std::vector<fs::path> found;
  for (const auto& e : fs::directory_iterator(dir, ec)) found.push_back(e.path());
  for (const fs::path& p : found) {
    const std::string n = p.filename().string();
    const bool staging = n.rfind(".staging-", 0) == 0, backup = n.rfind(".previous-", 0) == 0;
    if (!staging && !backup) continue;
    const long pid = std::atol(n.substr(n.find('-') + 1).c_str());
    if (pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM)) continue;  // live
    if (backup && Exists(dir / (".staging-" + std::to_string(pid)) / "map.json")) {
      for (const auto& e : fs::recursive_directory_iterator(p, ec)) {
        if (!e.is_regular_file(ec)) continue;
        fs::rename(e.path(), dir / fs::relative(e.path(), p, ec), ec);
      }
    }
  }
  for (const fs::path& p : found) {
    const std::string n = p.filename().string();
    if (n.rfind(".staging-", 0) != 0 && n.rfind(".previous-", 0) != 0) continue;
    const long pid = std::atol(n.substr(n.find('-') + 1).c_str());
    if (pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM)) continue;
    fs::remove_all(p, ec);
  }
}

}  // namespace

void WriteMapOutputs(const std::string& dir, const MapBuildResult& r,
                     const std::vector<Track>& tracks,
                     const std::map<std::string, Session>& sessions, const GroundTruth* truth,
                     const nlohmann::json& summary, double grid_m,
                     const std::function<void(const std::string&)>& extra) {
  EnsureDirectory(dir);
  std::error_code ec;
  // What would make a move fail is refused before anything is written.
  if (Exists(dir + "/trajectories") && !fs::is_directory(dir + "/trajectories", ec)) {
    throw UsageError(dir + "/trajectories: exists and is not a folder");
  }
  EnsureDirectory(dir + "/trajectories");
  std::vector<fs::path> names;  // map.json last
  for (const RefinedTrack& t : r.tracks) names.push_back(fs::path("trajectories") / (t.id + ".csv"));
  for (const char* name : kOwnedFiles) names.push_back(name);
  std::vector<fs::path> stale;  // session CSVs of an earlier build
  for (const auto& e : fs::directory_iterator(dir + "/trajectories", ec)) {
    const fs::path rel = fs::path("trajectories") / e.path().filename();
    if (e.path().extension() == ".csv" && std::find(names.begin(), names.end(), rel) == names.end()) {
      stale.push_back(rel);
    }
  }
  for (const fs::path& rel : names) {
    const fs::path p = fs::path(dir) / rel;
    if (Exists(p) && !fs::is_regular_file(fs::symlink_status(p, ec)) && !fs::is_symlink(fs::symlink_status(p, ec))) {
      throw UsageError(p.string() + ": is not a file, where build-map writes one");
    }
  }
  RecoverDeadRuns(dir);
  // Everything is written into a staging folder first: a run that fails
  // part way (a full disk, a file in the way) leaves the previous build's
  // folder as it was, not half tonight's.
  const std::string pid = std::to_string(::getpid());
  const fs::path stage = dir + "/.staging-" + pid, backup = dir + "/.previous-" + pid;
  EnsureDirectory(stage.string());
  try {
    WriteAll(stage.string(), dir, r, tracks, sessions, truth, summary, grid_m, extra);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
  // Then moved in, one rename per file, map.json last: a reader always finds
  // every file, and one that sees the new map sees the rest of the build
  // with it. Files of the previous build this one did not write
  // (changes.json without --prior-map, CSVs of sessions not in this run) are
  // removed: they would read as part of this map.
  std::unique_ptr<MoveIn> move;
  try {
    move = std::make_unique<MoveIn>(dir, backup);
    for (const fs::path& rel : stale) move->Put(rel, "");
    for (const fs::path& rel : names) {
      const bool made = Exists(stage / rel);
      if (made || Exists(fs::path(dir) / rel)) move->Put(rel, made ? stage / rel : fs::path());
    }
  } catch (const std::exception& e) {
    const bool restored = move == nullptr || move->Undo();
    fs::remove_all(stage, ec);
    if (restored) fs::remove_all(backup, ec);
    throw UsageError(dir + ": could not move the new build into place (" + e.what() + "); " +
                     (restored ? std::string("the previous build is kept")
                               : "the previous build's files are in " + backup.string()));
  }
  fs::remove_all(backup, ec);
  fs::remove_all(stage, ec);
}

}  // namespace iloc::tools
