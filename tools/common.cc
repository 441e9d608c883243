#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "commands.h"
#include "iloc/core/errors.h"
#include "iloc/core/version.h"
#include "iloc/io/file_walk.h"
#include "iloc/io/floor_plan.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {

namespace fs = std::filesystem;

namespace {

// The inputs of the other format found in the folders read (all of them, in
// the order found), for the JSON the command prints.
nlohmann::json& SkippedInputs() {
  static nlohmann::json skipped = nlohmann::json::array();
  return skipped;
}

// Says on stderr, and keeps for the JSON, that `files` under `folder` were
// left out: they are of the other format.
void NoteSkipped(const std::string& folder, const std::vector<std::string>& all,
                 const std::string& what, const std::string& flag) {
  // Each file once, however many inputs reach it (a folder given twice, or
  // with a sub-folder of its own).
  static std::set<std::string> noted;
  std::vector<std::string> files;
  for (const std::string& f : all) {
    std::error_code ec;
    if (noted.insert(fs::weakly_canonical(f, ec).string()).second) files.push_back(f);
  }
  if (files.empty()) return;
  // Kept for the JSON's warnings as well as skipped_inputs.
  Warn("iloc",
       folder + ": " + std::to_string(files.size()) + " " + what + " skipped" +
           (flag.empty() ? std::string(" (nothing reads those)") : " (" + flag + " reads those)") +
           ", e.g. " + files.front());
  nlohmann::json shown = nlohmann::json::array();
  for (std::size_t i = 0; i < files.size() && i < 10; ++i) shown.push_back(files[i]);
  SkippedInputs().push_back({{"folder", folder},
                             {"count", files.size()},
                             {"format", what},
                             {"reads_them", flag.empty() ? nlohmann::json() : nlohmann::json(flag)},
                             {"files", shown}});
}

}  // namespace

std::vector<std::string> CollectSessionFiles(const std::vector<std::string>& paths,
                                             const std::string& reads_ilc) {
  std::vector<std::string> files;
  // Files found in folders by their real path: one reached again under
  // another name (through a link from another input folder) is read once.
  // The same name twice (a folder given twice) stays twice, as a file named
  // twice does: the commands refuse that.
  std::map<std::string, std::string> walked;  // real path -> the name first found
  for (const std::string& p : paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> found, traces;
      for (const std::string& f : RegularFilesUnder(p)) {
        if (IsSessionFileName(f)) {
          found.push_back(f);
        } else if (IsIlcPathFile(f)) {
          traces.push_back(f);
        }
      }
      if (found.empty()) {
        throw UsageError(p + ": no session files (*" + kSessionSuffix + ") in it" +
                         (traces.empty()
                              ? std::string()
                              : " (" + std::to_string(traces.size()) +
                                    " ILC path file(s): " + reads_ilc + " reads those)"));
      }
      NoteSkipped(p, traces, "ILC path file(s)", reads_ilc);
      for (const std::string& f : found) {
        const auto [it, fresh] = walked.emplace(fs::weakly_canonical(f, ec).string(), f);
        if (fresh || it->second == f) files.push_back(f);
      }
    } else if (fs::exists(p, ec)) {
      files.push_back(p);
    } else {
      throw UsageError(p + ": no such file or directory");
    }
  }
  return files;
}

std::vector<std::string> FindIlcInputs(const std::string& path) {
  std::vector<std::string> sessions, other;
  std::vector<std::string> traces = FindIlcTraces(path, &sessions, &other);
  NoteSkipped(path, sessions, std::string("session file(s) (*") + kSessionSuffix + ")",
              "--format session");
  NoteSkipped(path, other,
              "*.txt file(s) that are not ILC path files (empty, or their first line neither a "
              "'#' header nor '<unix_ms>\\t<TYPE>')",
              "");
  return traces;
}

namespace {

std::vector<std::string>& SaidWarnings() {
  static std::vector<std::string> said;
  return said;
}

}  // namespace

void Warn(const std::string& who, const std::string& what, bool print) {
  if (print) std::cerr << who << ": warning: " << what << "\n";
  SaidWarnings().push_back(what);
}

void WithSaidWarnings(nlohmann::json* j) {
  nlohmann::json& w = (*j)["warnings"];
  if (!w.is_array()) w = nlohmann::json::array();
  for (const std::string& said : SaidWarnings()) {
    if (std::find(w.begin(), w.end(), said) == w.end()) w.push_back(said);
  }
}

void WarnCutShort(const IlcImportStats& stats, const std::string& who) {
  for (const std::string& f : stats.unterminated_files) {
    const bool cut =
        std::find(stats.cut_files.begin(), stats.cut_files.end(), f) != stats.cut_files.end();
    Warn(who, f + (cut ? ": the last line has no line break: the file is cut off there, and "
                         "that line (a fragment, or a value perhaps cut short) was left out"
                       : ": the last line has no line break; the file may be cut off"));
  }
  for (const std::string& f : stats.unended_files) {
    // Cut mid-line, it lacks both: said once.
    if (std::find(stats.unterminated_files.begin(), stats.unterminated_files.end(), f) !=
        stats.unterminated_files.end()) {
      continue;
    }
    Warn(who, f + ": no endTime header line (the recorder writes it last); the trace may be cut "
                  "short");
  }
}

namespace {

// A valid session that looks wrong (SessionWarnings) is said on stderr by
// every command that reads it, not only by validate.
const Session& Warned(const Session& s, const std::string& path) {
  for (const std::string& w : SessionWarnings(s)) Warn("iloc", path + ": " + w);
  return s;
}

}  // namespace

std::string RecordingKey(const Session& s) {
  // FNV-1a over the readings and the IMU samples' values.
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const void* data, std::size_t n) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  for (const WifiScan& scan : s.scans) {
    for (const WifiReading& r : scan.readings) {
      mix(r.bssid.data(), r.bssid.size());
      mix(&r.rssi_dbm, sizeof(r.rssi_dbm));
    }
  }
  for (const ImuSample& m : s.imu) mix(m.accel_mps2.data(), 3 * sizeof(double));
  std::ostringstream key;
  key << s.DeviceKey() << '|' << s.StartTime() << '|' << s.EndTime() << '|' << s.imu.size() << '|'
      << s.scans.size() << '|' << s.NumReadings() << '|' << s.marks.size() << '|' << h;
  return key.str();
}

Session ReadSessionFile(const std::string& path, const std::string& reads_ilc) {
  try {
    return ReadSession(path);
  } catch (const ParseError& e) {
    // An ILC trace given where sessions are read: say what reads it.
    if (IsIlcPathFile(path)) {
      throw ParseError(e.path(), e.line(),
                       e.reason() + " (an ILC path file: " + reads_ilc + " reads it)");
    }
    throw;
  }
}

void ForEachSession(const std::string& format, const std::vector<std::string>& inputs,
                    const std::function<void(const Session&)>& fn, const std::string& reads_ilc,
                    const std::function<void(const ParseError&)>& unreadable, bool keep_all_marks) {
  ForEachSessionFile(
      format, inputs, [&](const Session& s, const std::string&) { fn(s); }, reads_ilc, unreadable,
      keep_all_marks);
}

void ForEachSessionFile(const std::string& format, const std::vector<std::string>& inputs,
                        const std::function<void(const Session&, const std::string&)>& fn,
                        const std::string& reads_ilc,
                        const std::function<void(const ParseError&)>& unreadable,
                        bool keep_all_marks) {
  // One file read; its ParseError to `unreadable` when there is one, but
  // for a file that is no session of this build at all (its header line, an
  // ILC trace given as a session): a wrong input, not a broken recording.
  auto read = [&](const std::function<Session()>& file, bool ilc) -> std::optional<Session> {
    if (!unreadable) return file();
    try {
      return file();
    } catch (const ParseError& e) {
      if (!ilc && (e.line() == 1 || IsIlcPathFile(e.path()))) throw;
      unreadable(e);
      return std::nullopt;
    }
  };
  if (format == "ilc") {
    std::vector<std::string> traces;
    for (const std::string& input : inputs) {
      const std::vector<std::string> found = FindIlcInputs(input);
      traces.insert(traces.end(), found.begin(), found.end());
    }
    for (const std::string& t : traces) {
      IlcImportStats stats;
      std::optional<Session> s = read([&] { return ReadIlcTrace(t, {}, &stats); }, true);
      if (!s) continue;
      WarnCutShort(stats, "iloc");
      Warned(*s, t);
      if (!keep_all_marks) LeaveOutMarksOutsideImu(&*s);  // said by Warned
      fn(*s, t);
    }
  } else if (format == "session") {
    for (const std::string& f : CollectSessionFiles(inputs, reads_ilc)) {
      std::optional<Session> s = read([&] { return ReadSessionFile(f, reads_ilc); }, false);
      if (!s) continue;
      Warned(*s, f);
      if (!keep_all_marks) LeaveOutMarksOutsideImu(&*s);  // said by Warned
      fn(*s, f);
    }
  } else {
    throw UsageError("--format: '" + format + "' is not one of ilc|session");
  }
}

Stats Summarise(std::vector<double> v) {
  Stats s;
  s.n = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  for (double x : v) s.mean += x / static_cast<double>(n);
  s.max = v.back();
  s.p90 = v[std::min(n - 1, static_cast<std::size_t>(std::ceil(0.9 * n)) - 1)];
  return s;
}

void CheckFloorPlanFolder(const std::string& dir) {
  // The floor's folder, not one of its files: said before a file in it is.
  std::error_code ec;
  if (!std::filesystem::exists(dir, ec)) {
    throw UsageError("--floor-plan " + dir + ": no such folder (the floor's folder, with " +
                     "geojson_map.json and floor_info.json)");
  }
  if (!std::filesystem::is_directory(dir, ec)) {
    throw UsageError("--floor-plan " + dir + ": a file; expected the floor's folder (with " +
                     "geojson_map.json and floor_info.json)");
  }
  for (const char* file : {"floor_info.json", "geojson_map.json"}) {
    if (!std::filesystem::exists(std::filesystem::path(dir) / file, ec)) {
      throw UsageError("--floor-plan " + dir + ": no " + file + " in it (the floor's folder " +
                       "has geojson_map.json and floor_info.json)");
    }
  }
}

std::unique_ptr<WalkableGrid> LoadFloorPlan(const std::string& dir, double cell_m,
                                            std::string* floor) {
  CheckFloorPlanFolder(dir);
  try {
    const FloorPlan plan = ReadIlcFloorPlan(dir);
    if (floor != nullptr) *floor = plan.floor;
    return std::make_unique<WalkableGrid>(plan, cell_m);
  } catch (const std::invalid_argument& e) {
    throw UsageError("--floor-plan " + dir + ": " + e.what());
  }
}

bool IsIlcFloorPlanDir(const std::filesystem::path& dir) {
  std::error_code ec;
  return std::filesystem::is_regular_file(dir / "geojson_map.json", ec) &&
         std::filesystem::is_regular_file(dir / "floor_info.json", ec);
}

void CheckOutputFile(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw UsageError(path + ": is a folder, not a file to write");
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec)) {
    throw UsageError(path + ": folder " + parent.string() + " does not exist");
  }
}

void CheckTruthCovers(const GroundTruth& truth, const std::string& path,
                      const std::vector<std::string>& session_ids) {
  for (const SessionTruth& st : truth.sessions) {
    for (const std::string& id : session_ids) {
      if (st.session_id == id) return;
    }
  }
  // Up to about 120 characters of names, then how many more.
  auto list = [](const std::vector<std::string>& ids) {
    std::string text;
    std::size_t shown = 0;
    for (const std::string& id : ids) {
      if (text.size() >= 120) break;
      text += (text.empty() ? "" : ", ") + id;
      ++shown;
    }
    if (ids.empty()) return std::string("none");
    if (shown < ids.size()) text += " and " + std::to_string(ids.size() - shown) + " more";
    return text;
  };
  std::vector<std::string> theirs;
  for (const SessionTruth& st : truth.sessions) theirs.push_back(st.session_id);
  throw UsageError("--truth " + path + ": none of its " + std::to_string(theirs.size()) +
                   " session(s) (" + list(theirs) + ") is among the input's " +
                   std::to_string(session_ids.size()) + " (" + list(session_ids) +
                   "): nothing could be scored");
}

std::string CommonName(const std::vector<std::string>& names) {
  if (names.empty() || names.front().empty()) return "";
  for (const std::string& n : names) {
    if (n != names.front()) return "";
  }
  return names.front();
}

std::string OtherFloorWarning(const LandmarkMap& map, const Session& s) {
  if (!map.building.empty() && !s.building.empty() && s.building != map.building) {
    return "session '" + s.id + "' was recorded in building '" + s.building +
           "', the map in building '" + map.building + "': a map of another building?";
  }
  if (map.floor.empty() || s.floor.empty() || s.floor == map.floor) return "";
  return "session '" + s.id + "' was recorded on floor '" + s.floor + "', the map on floor '" +
         map.floor + "': a map of another floor?";
}

std::string OtherFloorPlanWarning(const std::string& dir, const std::string& plan_floor,
                                  const Session& s) {
  if (plan_floor.empty() || s.floor.empty() || s.floor == plan_floor) return "";
  return "session '" + s.id + "' was recorded on floor '" + s.floor + "', the floor plan " + dir +
         " is of floor '" + plan_floor + "': a plan of another floor?";
}

void CheckTruthOverlaps(const GroundTruth& truth, const std::string& path, const Session& s) {
  for (const SessionTruth& st : truth.sessions) {
    if (st.session_id != s.id || st.trajectory.empty()) continue;
    const TimeNs a = s.StartTime(), b = s.EndTime();
    for (const TruePose& p : st.trajectory) {
      if (p.t_ns >= a && p.t_ns <= b) return;
    }
    char span[160];
    std::snprintf(span, sizeof(span), "%.3f to %.3f s, the recording %.3f to %.3f s",
                  NsToSeconds(st.trajectory.front().t_ns), NsToSeconds(st.trajectory.back().t_ns),
                  NsToSeconds(a), NsToSeconds(b));
    throw UsageError("--truth " + path + ": session '" + s.id + "': none of its " +
                     std::to_string(st.trajectory.size()) + " true poses falls within the " +
                     "recording (the truth " + span + "): the truth of another recording?");
  }
}

void EnsureDirectory(const std::string& dir) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    throw UsageError(dir + ": cannot create the output directory: a file of that name exists");
  }
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) {
    throw UsageError(dir + ": cannot create the output directory" +
                     (ec ? ": " + ec.message() : std::string()));
  }
}

namespace {
const auto kProcessStart = std::chrono::steady_clock::now();
}  // namespace

double ElapsedSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - kProcessStart).count();
}

ProgressOutput::ProgressOutput(const Args& args)
    : command_(args.command()), every_s_(args.GetDouble("progress-every-s", 0, 1e6)) {
  const std::string m = args.GetChoice("progress", {"auto", "tty", "log", "off"});
  // --quiet silences progress too, unless --progress names a mode itself
  // (a plan's jobs: --quiet --progress log).
  if (m == "off" || (args.Flag("quiet") && !(args.Has("progress") && m != "auto"))) {
    mode_ = Mode::kOff;
  } else if (m == "tty" || (m == "auto" && ::isatty(STDERR_FILENO) == 1)) {
    mode_ = Mode::kTty;
  } else {
    mode_ = Mode::kLog;
  }
}

bool ProgressOutput::Show(const std::string& text, bool force) {
  if (mode_ == Mode::kTty) {
    std::fprintf(stderr, "\r\033[K%s", text.c_str());
    std::fflush(stderr);
    shown_ = true;
    return true;
  }
  if (mode_ == Mode::kLog) {
    const double now = ElapsedSeconds();
    if (!force && now - last_s_ < every_s_) return false;
    last_s_ = now;
    std::fprintf(stderr, "iloc %s: %.1f s: %s\n", command_.c_str(), now, text.c_str());
    std::fflush(stderr);
    return true;
  }
  return false;
}

void ProgressOutput::Clear() {
  if (mode_ == Mode::kTty && shown_) std::fprintf(stderr, "\r\033[K");
  shown_ = false;
}

Progress::Progress(const Args& args, std::string what, std::size_t total)
    : out_(args), what_(std::move(what)), total_(total), start_s_(ElapsedSeconds()) {}

void Progress::Step(const std::string& item) {
  ++done_;
  if (!out_.on()) return;
  std::string text = what_ + " " + std::to_string(done_);
  if (total_ > 0) text += "/" + std::to_string(total_);  // else the total is unknown
  out_.Show(text + " " + item, done_ == 1);
}

void Progress::Done() {
  if (finished_) return;
  finished_ = true;
  out_.Clear();
  if (out_.log() && done_ > 0) {
    out_.Show(what_ + ": " + std::to_string(done_) + " done in " +
                  Fmt("%.1f", ElapsedSeconds() - start_s_) + " s",
              true);
  }
}

void Progress::Abandon() {
  if (finished_) return;
  finished_ = true;
  out_.Clear();
}

nlohmann::json RunOptionsJson(const Args& args) {
  nlohmann::json given = nlohmann::json::object(), defaults = nlohmann::json::object();
  for (const Args::GivenFlag& f : args.Given()) {
    if (!f.takes_value) {
      given[f.name] = true;
    } else if (f.multi) {
      given[f.name] = f.values;
    } else {
      given[f.name] = f.values.back();
    }
  }
  for (const auto& [name, value] : args.Defaults()) defaults[name] = value;
  return {{"options", given}, {"option_defaults", defaults}, {"version", Version()}};
}

void PrintJson(const nlohmann::json& j) {
  // Inputs of the other format left out of a folder are part of every
  // command's answer (also said on stderr as they are found).
  const nlohmann::json* shown = &j;
  nlohmann::json with;
  if (j.is_object() && !SkippedInputs().empty() && !j.contains("skipped_inputs") &&
      !j.contains("error")) {
    with = j;
    with["skipped_inputs"] = SkippedInputs();
    shown = &with;
  }
  // So are the warnings said on stderr on the way (Warn).
  if (j.is_object() && !SaidWarnings().empty() && !j.contains("error")) {
    if (shown != &with) with = j;
    WithSaidWarnings(&with);
    shown = &with;
  }
  // Invalid UTF-8 (a file name, say) is replaced, not thrown on.
  std::cout << shown->dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
}

const nlohmann::json& SkippedInputsSoFar() { return SkippedInputs(); }

}  // namespace iloc::tools
