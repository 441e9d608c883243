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
#include "iloc/solvers/build_outputs.h"
#include "report.h"

namespace iloc::tools {
namespace {

// Every file of one build, written into `dir` (an empty staging folder).
void WriteAll(const std::string& dir, const std::string& shown, const MapBuildResult& r,
              const std::vector<Track>& tracks, const std::map<std::string, Session>& sessions,
              const GroundTruth* truth, const nlohmann::json& summary, double grid_m,
              const std::function<void(const std::string&)>& extra) {
  WriteBuildFiles(dir, r, tracks, sessions, truth, grid_m);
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
