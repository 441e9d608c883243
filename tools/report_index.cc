// The index of a night across floors: one row per floor that `iloc plan`
// planned (or per build-map folder under the root), with its status, counts,
// changes since the previous night and a thumbnail of its floor figure.

#include <algorithm>
#include <regex>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "iloc/io/map_io.h"
#include "report.h"
#include "report_html.h"
#include "svg.h"

namespace iloc::tools {
namespace {

namespace fs = std::filesystem;

// One line of a plan (as `iloc plan` quotes it for sh) split into words:
// single quotes, double quotes and backslashes as sh reads them.
std::vector<std::string> ShellWords(const std::string& line) {
  std::vector<std::string> words;
  std::string w;
  bool in_word = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (c == '\'') {
      in_word = true;
      const std::size_t end = line.find('\'', i + 1);
      w += line.substr(i + 1, (end == std::string::npos ? line.size() : end) - i - 1);
      i = end == std::string::npos ? line.size() : end;
    } else if (c == '"') {
      in_word = true;
      for (++i; i < line.size() && line[i] != '"'; ++i) {
        if (line[i] == '\\' && i + 1 < line.size()) ++i;
        w += line[i];
      }
    } else if (c == '\\' && i + 1 < line.size()) {
      in_word = true;
      w += line[++i];
    } else if (c == ' ' || c == '\t') {
      if (in_word) words.push_back(w);
      w.clear();
      in_word = false;
    } else {
      in_word = true;
      w += c;
    }
  }
  if (in_word) words.push_back(w);
  return words;
}

// A folder's path as the index compares them: absolute, normal, without a
// trailing separator ("maps/x/", "maps/./x" and "maps/x" are one folder).
std::string Norm(const std::string& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  if (ec) a = fs::path(p);
  a = a.lexically_normal();
  if (a.filename().empty() && a.has_parent_path() && a != a.root_path()) a = a.parent_path();
  return a.string();
}

std::string NameOf(const std::string& dir) { return fs::path(Norm(dir)).filename().string(); }

// At most n characters of s (a value quoted in a note).
std::string Clip(const std::string& s, std::size_t n = 160) {
  return s.size() <= n ? s : s.substr(0, n) + "...";
}

// A relative path as a URL path: each byte but the unreserved ASCII ones and
// '/' percent-encoded (%, space, #, ?, non-ASCII bytes), so that a folder
// `iloc plan` named "mall_F%202" is linked as itself, not as "mall_F 2".
std::string UrlPath(const std::string& path) {
  std::string out;
  char hex[4];
  for (unsigned char c : path) {
    const bool plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                       c == '-' || c == '.' || c == '_' || c == '~' || c == '/';
    if (plain) {
      out += static_cast<char>(c);
    } else {
      std::snprintf(hex, sizeof(hex), "%%%02X", c);
      out += hex;
    }
  }
  return out;
}

// A job of the plan: its line's --out folder and --input count.
struct Job {
  std::size_t index = 0;
  std::string out;        // "" when the line has no --out
  std::string prior_map;  // its --prior-map, if any
  long long inputs = 0;
};

Job ParseJob(std::size_t index, const std::string& line) {
  Job j;
  j.index = index;
  const std::vector<std::string> w = ShellWords(line);
  for (std::size_t i = 0; i < w.size(); ++i) {
    auto value = [&](const std::string& flag, std::string* out) {
      if (w[i] == flag && i + 1 < w.size()) {
        *out = w[i + 1];
        return true;
      }
      if (w[i].rfind(flag + "=", 0) == 0) {
        *out = w[i].substr(flag.size() + 1);
        return true;
      }
      return false;
    };
    if (value("--out", &j.out) || value("--prior-map", &j.prior_map)) continue;
    if (w[i] == "--input") {
      for (std::size_t k = i + 1; k < w.size() && w[k].rfind("--", 0) != 0; ++k) ++j.inputs;
    }
  }
  return j;
}

// What a task's log says: its JSON report (build-map prints one, also on
// an error, naming its --out) and its last error line.
struct Log {
  std::string path;
  fs::file_time_type time{};
  nlohmann::json report;   // null when none could be read
  std::string error_line;  // the last "iloc ...: ..." or error line outside the JSON
  std::string last_line;
};

Log ReadLogFile(const std::string& path) {
  Log log;
  log.path = path;
  std::ifstream in(path);
  std::string line, json;
  bool in_json = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!in_json && line == "{") {
      in_json = true;
      json.clear();
    }
    if (in_json) {
      json += line + "\n";
      if (line == "}") {
        in_json = false;
        try {
          log.report = nlohmann::json::parse(json);
        } catch (const nlohmann::json::exception&) {
          log.report = nlohmann::json();
        }
      }
      continue;
    }
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    log.last_line = line;
    std::string lower = line;
    std::transform(lower.begin(), lower.end(), lower.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    // A progress line ("iloc build-map: 12.3 s: solve 1: ...", --progress
    // log) says where the run was, not what went wrong: it may end the log
    // of a killed run, but it is no error.
    static const std::regex kProgress(R"(^iloc [a-z-]+: [0-9]+\.[0-9] s: .*)");
    if (std::regex_match(line, kProgress)) continue;
    if (line.find(": warning: ") != std::string::npos) continue;  // a warning is no error
    if (line.rfind("iloc ", 0) == 0 || lower.find("error") != std::string::npos)
      log.error_line = line;
  }
  if (!log.report.is_object()) log.report = nlohmann::json();
  return log;
}

// The log of job `job` in `dir`: of the regular files named PREFIX_K.out
// (K its index), those whose JSON names the job's --out, or, naming none
// (a run killed before it printed, an older build-map), not older than the
// plan; the newest of them. What was passed over is a note.
Log FindLog(const std::string& dir, const Job& job,
            const std::optional<fs::file_time_type>& plan_time, std::vector<std::string>* notes) {
  const std::string suffix = "_" + std::to_string(job.index) + ".out";
  const std::string out = Norm(job.out);
  std::vector<Log> logs;
  std::vector<std::string> ignored;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= suffix.size() ||
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) {
      continue;
    }
    std::error_code fe;
    if (!it->is_regular_file(fe) || fe) continue;  // a folder named 2_1.out is no log
    Log log = ReadLogFile(it->path().string());
    log.time = fs::last_write_time(it->path(), fe);
    if (log.report.contains("out") && log.report["out"].is_string()) {
      const std::string of = log.report["out"].get<std::string>();
      if (Norm(of) != out) {
        ignored.push_back(name + " (of --out " + of + ")");
        continue;
      }
    } else if (plan_time && !fe && log.time < *plan_time) {
      ignored.push_back(name + " (older than the plan, and names no --out)");
      continue;
    }
    logs.push_back(std::move(log));
  }
  std::sort(ignored.begin(), ignored.end());
  if (!ignored.empty()) {
    std::string list;
    for (const std::string& i : ignored) list += (list.empty() ? "" : ", ") + i;
    notes->push_back("not this floor's, ignored: " + list);
  }
  if (logs.empty()) {
    notes->push_back("no log of task " + std::to_string(job.index) + " in " + dir);
    return Log{};
  }
  std::size_t newest = 0;
  for (std::size_t k = 1; k < logs.size(); ++k) {
    if (logs[k].time > logs[newest].time) newest = k;
  }
  if (logs.size() > 1) {
    notes->push_back(std::to_string(logs.size()) + " logs of task " + std::to_string(job.index) +
                     ": the newest read, " + logs[newest].path);
  }
  return logs[newest];
}

// Why a run was not usable, from its JSON (the message, else the warnings).
std::string NotUsableWhy(const nlohmann::json& j) {
  if (j.contains("message") && j["message"].is_string() &&
      !j["message"].get<std::string>().empty()) {
    return j["message"].get<std::string>();
  }
  std::string why;
  if (j.contains("warnings") && j["warnings"].is_array()) {
    for (const auto& w : j["warnings"]) {
      if (w.is_string()) why += (why.empty() ? "" : "; ") + w.get<std::string>();
    }
  }
  return why.empty() ? "the solution is not usable (no reason recorded)" : why;
}

// summary.json's count `key`: a whole number from 0 to 1e15, else -1, and a
// note when it is there but not such a number.
long long CountOf(const nlohmann::json& j, const char* key, std::vector<std::string>* notes) {
  if (!j.is_object() || !j.contains(key)) return -1;
  const nlohmann::json& v = j[key];
  if (v.is_number()) {
    const double x = v.get<double>();
    if (std::isfinite(x) && x >= 0 && x <= 1e15 && x == std::floor(x))
      return static_cast<long long>(x);
  }
  notes->push_back(std::string("summary.json ") + key + " is " + Clip(v.dump()) +
                   ": not a count (a whole number from 0 to 1e15), left out");
  return -1;
}

IndexFloor ReadFloor(const std::string& dir, const Job* job, const IndexOptions& o, std::size_t row,
                     const std::optional<fs::file_time_type>& plan_time,
                     const std::string& page_dir) {
  IndexFloor f;
  f.dir = dir;
  f.name = NameOf(dir);
  if (job != nullptr) {
    f.job = static_cast<long long>(job->index);
    f.sessions_planned = job->inputs;
  }
  Log log;
  if (!o.logs_dir.empty() && job != nullptr) log = FindLog(o.logs_dir, *job, plan_time, &f.notes);
  const bool log_json = log.report.is_object();
  std::string log_error;  // the error its JSON reports
  if (log_json && log.report.contains("error")) {
    log_error = log.report["error"].is_string() ? log.report["error"].get<std::string>()
                                                : "its log's JSON has an error that is not text: " +
                                                      Clip(log.report["error"].dump());
    if (log_error.empty()) log_error = "its log's JSON has an empty error";
  }
  const bool log_not_usable =
      log_json && log.report.contains("usable") && log.report["usable"] == false;
  if (log_json && log_error.empty()) {
    const double solve = JsonNumber(log.report, "solve_seconds"),
                 cov = JsonNumber(log.report, "covariance_seconds");
    if (std::isfinite(solve) && solve >= 0)
      f.run_seconds = solve + (std::isfinite(cov) && cov >= 0 ? cov : 0.0);
  }
  std::error_code ec;
  const bool have_map = fs::is_regular_file(dir + "/map.json", ec);
  const bool have_summary = fs::exists(dir + "/summary.json", ec);
  const bool locked = fs::exists(dir + "/.iloc.lock", ec);
  nlohmann::json summary;
  std::string summary_note;
  if (have_summary) {
    std::string why;
    summary = ReadJsonObjectFile(dir + "/summary.json", &why);
    if (summary.is_null()) {
      summary_note = "summary.json could not be read (" + why +
                     "): sessions, mark error and usability not known";
    }
  } else if (have_map) {
    summary_note = "no summary.json: sessions, mark error and usability not known";
  }
  const bool summary_not_usable =
      summary.is_object() && summary.contains("usable") && summary["usable"] == false;
  // The status, and whether the map in the folder is tonight's: build-map
  // only removes a folder it created, so a run that failed, was not usable
  // or is still running leaves an earlier run's files where they were.
  bool earlier_map = false;
  if (locked) {
    f.status = "unknown";
    f.reason = dir + "/.iloc.lock is there: still running, or killed" +
               std::string(have_map ? "" : "; no map.json yet");
    earlier_map = have_map;
  } else if (!log_error.empty()) {
    f.status = "failed";
    f.reason = log_error;
    earlier_map = have_map;
  } else if (log_not_usable) {
    f.status = "not usable";
    f.reason = NotUsableWhy(log.report);
    earlier_map = have_map;
  } else if (have_map) {
    fs::file_time_type map_time = fs::last_write_time(dir + "/map.json", ec);
    if (!log.path.empty() && !log_json && !ec && log.time > map_time) {
      // A finished run prints its JSON after it wrote the map: a log newer
      // than map.json without one is of a run that did not finish.
      f.status = "unknown";
      f.reason =
          "its log has no JSON report and is newer than map.json: the run did not finish "
          "(killed, or still running)" +
          (log.last_line.empty() ? std::string() : "; the log ends: " + log.last_line);
      earlier_map = true;
    } else if (summary_not_usable) {
      f.status = "not usable";
      f.reason = NotUsableWhy(summary);
    } else {
      f.status = "built";
    }
  } else {
    f.status = "failed";
    std::string why = log.error_line;
    if (summary_not_usable) {
      f.status = "not usable";
      why = NotUsableWhy(summary);
    }
    if (why.empty() && log_json) {
      why = "no error in its log's JSON report: " + Clip(log.report.dump());
    } else if (why.empty() && !log.path.empty()) {
      why = "no error in its log" + (log.last_line.empty() ? std::string(" (an empty file)")
                                                           : ", which ends: " + log.last_line);
    }
    if (why.empty()) {
      why = fs::is_directory(dir, ec)
                ? "no map.json in " + dir
                : "nothing written: build-map removes its --out folder when it fails "
                  "(exit 1) or its solution is not usable (exit 2), if that run created it";
      if (o.logs_dir.empty()) why += "; the task's log says why (--logs)";
    }
    f.reason = why;
  }
  if (earlier_map) {
    f.notes.push_back(
        "map.json in " + dir +
        " is an earlier run's (build-map only removes a folder it "
        "created, and writes nothing when it fails or is not usable): its counts, figure and "
        "report are not shown");
    return f;
  }
  if (!summary_note.empty()) f.notes.push_back(summary_note);
  // The counts.
  if (summary.is_object()) {
    f.aps = CountOf(summary, "aps", &f.notes);
    f.sessions = CountOf(summary, "sessions", &f.notes);
    f.marks_scored = CountOf(summary, "marks_scored", &f.notes);
    f.mark_error_m = JsonNumber(summary, "mark_error_mean_m");
    f.dr_mark_error_m = JsonNumber(summary, "dr_mark_error_mean_m");
    if (summary.contains("warnings") && summary["warnings"].is_array()) {
      for (const auto& w : summary["warnings"]) {
        if (w.is_string()) f.notes.push_back("warning: " + w.get<std::string>());
      }
    }
  }
  // Changes since the previous night.
  if (fs::exists(dir + "/changes.json", ec)) {
    try {
      f.changes = ReadChangeCounts(dir + "/changes.json");
      f.has_changes = true;
    } catch (const std::exception& e) {
      f.notes.push_back(std::string("changes.json could not be read (") + e.what() + ")");
      f.changes.previous_map = "?";  // said in the row: not known
    }
  } else if (have_map && job != nullptr && !job->prior_map.empty()) {
    f.notes.push_back("planned with --prior-map " + job->prior_map + " but no changes.json");
  }
  // map.json that cannot be read: not a map, whatever the summary says.
  std::string map_error;
  if (have_map) {
    try {
      (void)ReadLandmarkMap(dir + "/map.json");
    } catch (const std::exception& e) {
      map_error = e.what();
      f.status = "failed";
      f.reason = "map.json could not be read: " + map_error;
    }
  }
  // The thumbnail (and map.json's count of APs).
  if (have_map && map_error.empty()) {
    try {
      const FloorSvg svg = MakeFloorSvg(dir, {}, "f" + std::to_string(row) + "-");
      if (f.aps >= 0 && static_cast<std::size_t>(f.aps) != svg.landmarks) {
        f.notes.push_back("summary.json says " + std::to_string(f.aps) + " APs, map.json has " +
                          std::to_string(svg.landmarks));
      }
      f.aps = static_cast<long long>(svg.landmarks);
      for (const std::string& n : svg.notes) f.notes.push_back(n);
      f.thumbnail = svg.svg;
    } catch (const std::exception& e) {
      f.notes.push_back(std::string("the floor figure could not be drawn: ") + e.what());
    }
  }
  // The link to its report.
  if (fs::exists(dir + "/report.html", ec)) {
    f.report_link = fs::path(Norm(dir + "/report.html")).lexically_relative(page_dir).string();
  } else if (have_map) {
    f.notes.push_back("no report.html in " + dir);
  }
  return f;
}

// ReadFloor, and what it could not do (a folder that cannot be listed, say)
// as the floor's status: one floor never fails the index.
IndexFloor SafeReadFloor(const std::string& dir, const Job* job, const IndexOptions& o,
                         std::size_t row, const std::optional<fs::file_time_type>& plan_time,
                         const std::string& page_dir) {
  try {
    return ReadFloor(dir, job, o, row, plan_time, page_dir);
  } catch (const std::exception& e) {
    IndexFloor f;
    f.dir = dir;
    f.name = NameOf(dir);
    if (job != nullptr) f.job = static_cast<long long>(job->index);
    f.status = "unknown";
    f.reason = std::string("could not be read: ") + e.what();
    return f;
  }
}

std::string Known(long long n) { return n < 0 ? "-" : std::to_string(n); }

// The index's own style (after kPageCss; its table is a table.rows).
const char* const kIndexStyle = R"(
table.floors { font-size: 13px; }
table.floors th, table.floors td { padding: 4px 8px; }
td.status { font-weight: bold; white-space: nowrap; }
tr.built td.status { color: #2b7a2b; }
tr.not-usable td.status { color: #b35806; }
tr.failed td.status, tr.unknown td.status { color: #c0392b; }
div.why { font-weight: normal; color: #444; white-space: normal; max-width: 320px; margin-top: 2px; }
figure.thumb { margin: 0; }
figure.thumb svg { width: 320px; height: auto; display: block; }
ul.notes { margin: 0 0 0 16px; padding: 0; color: #8a4b00; font-size: 12px; }
)";

// Checks, once loaded, that every thumbnail drew (body[data-rendered]: the
// floors whose figure did, as ilocDrawn says; body[data-thumbnails]: how
// many there are) and collects script errors (body[data-errors]).
const char* const kIndexCheck = R"(
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-errors', (document.body.getAttribute('data-errors') || '') + e.message + ';');
});
window.addEventListener('load', function () {
  var ok = [], all = document.querySelectorAll('figure[data-thumb]');
  all.forEach(function (f) {
    var s = f.querySelector('svg');
    if (s && ilocDrawn(s)) ok.push(f.getAttribute('data-thumb'));
  });
  document.body.setAttribute('data-rendered', ok.join(' '));
  document.body.setAttribute('data-thumbnails', String(all.length));
});
)";

}  // namespace

Index MakeIndex(const std::string& root, const IndexOptions& o) {
  Index index;
  const std::string page_dir = Norm(o.page_dir.empty() ? root : o.page_dir);
  std::error_code ec;
  // The floors: the plan's jobs, or the build folders under the root.
  std::vector<Job> jobs;
  std::vector<std::string> dirs;
  std::optional<fs::file_time_type> plan_time;
  if (!o.plan_file.empty()) {
    std::ifstream in(o.plan_file);
    if (!in) throw std::runtime_error("--plan: cannot open '" + o.plan_file + "'");
    const fs::file_time_type t = fs::last_write_time(o.plan_file, ec);
    if (!ec) plan_time = t;
    std::string line;
    for (std::size_t k = 0; std::getline(in, line); ++k) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      jobs.push_back(ParseJob(k, line));
    }
  } else {
    for (fs::directory_iterator it(root, ec), end; !ec && it != end; it.increment(ec)) {
      const fs::path p = it->path();
      std::error_code fe;  // a link loop or a folder that cannot be read: not a floor
      if (it->is_directory(fe) && !fe &&
          (fs::exists(p / "summary.json", fe) || fs::exists(p / "map.json", fe))) {
        dirs.push_back(p.string());
      }
    }
    std::sort(dirs.begin(), dirs.end());
    index.notes.push_back(
        "Without --plan only the floors that wrote a folder are listed: a floor "
        "whose build failed leaves none when its run created the folder, else "
        "the earlier run's files (build-map only removes a folder it created); "
        "--plan and --logs tell them apart.");
  }
  std::size_t row = 0;
  std::map<std::string, std::size_t> rows_by_out;  // normalised --out -> its row
  for (const Job& j : jobs) {
    if (j.out.empty()) {
      IndexFloor f;
      f.name = "job " + std::to_string(j.index);
      f.job = static_cast<long long>(j.index);
      f.status = "unknown";
      f.reason = "line " + std::to_string(j.index + 1) +
                 " of the plan has no --out: which floor it is "
                 "is not known";
      index.floors.push_back(f);
      continue;
    }
    const auto [seen, fresh] = rows_by_out.emplace(Norm(j.out), index.floors.size());
    if (!fresh) {
      index.floors[seen->second].notes.push_back(
          "line " + std::to_string(j.index + 1) + " of the plan (job " + std::to_string(j.index) +
          ") has the same --out (" + j.out + "): one row, of the first");
      continue;
    }
    index.floors.push_back(SafeReadFloor(j.out, &j, o, row++, plan_time, page_dir));
  }
  for (const std::string& d : dirs) {
    index.floors.push_back(SafeReadFloor(d, nullptr, o, row++, plan_time, page_dir));
  }
  // Last night's row of each floor.
  std::map<std::string, std::string> previous;  // name -> the words for it
  if (!o.prior_root.empty()) {
    for (const IndexFloor& f : index.floors) {
      const std::string prior = o.prior_root + "/" + f.name;
      std::error_code pe;
      if (!fs::is_regular_file(prior + "/map.json", pe)) {
        previous[f.name] = "no map last night";
        continue;
      }
      std::string why;
      const nlohmann::json s = ReadJsonObjectFile(prior + "/summary.json", &why);
      std::string words = "last night";
      if (s.is_object()) {
        const double aps = JsonNumber(s, "aps"), err = JsonNumber(s, "mark_error_mean_m");
        if (std::isfinite(aps) && aps >= 0 && aps <= 1e15)
          words += ": " + Fmt("%.0f", aps) + " APs";
        if (std::isfinite(err))
          words +=
              std::string(words == "last night" ? ": " : ", ") + "mark error " + Fmt("%.2f m", err);
      } else {
        words += ": a map (its summary.json " + why + ")";
      }
      previous[f.name] = words;
    }
  }
  std::size_t built = 0, not_usable = 0, failed = 0, unknown = 0;
  for (const IndexFloor& f : index.floors) {
    if (f.status == "built")
      ++built;
    else if (f.status == "not usable")
      ++not_usable;
    else if (f.status == "failed")
      ++failed;
    else
      ++unknown;
  }
  const std::string shown = Norm(root);
  std::string h =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>iloc night: " +
      XmlEscape(fs::path(shown).filename().string()) + "</title>\n<style>\n" + kPageCss +
      kIndexStyle + "</style>\n</head>\n<body>\n<h1>iloc night: " + XmlEscape(shown) + "</h1>\n";
  h += "<p class=\"lead\" data-counts=\"" + std::to_string(built) + " " +
       std::to_string(not_usable) + " " + std::to_string(failed) + " " + std::to_string(unknown) +
       "\">" + std::to_string(index.floors.size()) +
       (index.floors.size() == 1 ? " floor: " : " floors: ") + std::to_string(built) + " built, " +
       std::to_string(not_usable) + " not usable, " + std::to_string(failed) + " failed" +
       (unknown ? ", " + std::to_string(unknown) + " unknown" : "") + ".</p>\n";
  if (!o.plan_file.empty())
    h += "<p>Plan: " + XmlEscape(o.plan_file) + " (line K+1 = job K).</p>\n";
  if (o.logs_dir.empty()) {
    index.notes.push_back(
        "Run times come from the task logs (--logs): summary.json keeps no "
        "timings, so that a rerun writes the same file.");
  }
  for (const std::string& n : index.notes) h += "<p class=\"note\">" + XmlEscape(n) + "</p>\n";
  h += "<table class=\"rows floors\"><tr><th>floor "
       "figure</th><th>floor</th><th>status</th><th>APs</th>"
       "<th>sessions</th><th>scored-mark error</th><th>changes since the previous night</th>"
       "<th>run time</th></tr>\n";
  for (const IndexFloor& f : index.floors) {
    const std::string href = XmlEscape(UrlPath(f.report_link));
    std::string cls = f.status;
    std::replace(cls.begin(), cls.end(), ' ', '-');
    h += "<tr class=\"" + cls + "\" data-floor=\"" + XmlEscape(f.name) + "\">";
    h += "<td>";
    if (!f.thumbnail.empty()) {
      const std::string fig = "<figure class=\"thumb\" data-thumb=\"" + XmlEscape(f.name) + "\">" +
                              f.thumbnail + "</figure>";
      h += f.report_link.empty() ? fig : "<a href=\"" + href + "\">" + fig + "</a>";
    } else {
      h += "-";
    }
    h += "</td><td class=\"floor\">";
    h += f.report_link.empty() ? XmlEscape(f.name)
                               : "<a href=\"" + href + "\">" + XmlEscape(f.name) + "</a>";
    if (f.job >= 0) h += "<br><small>job " + std::to_string(f.job) + "</small>";
    h += "</td><td class=\"status\">" + XmlEscape(f.status);
    if (!f.reason.empty()) h += "<div class=\"why\">" + XmlEscape(f.reason) + "</div>";
    h += "</td>";
    std::string sessions = Known(f.sessions);
    if (f.sessions_planned >= 0 && f.sessions_planned != f.sessions) {
      sessions = (f.sessions < 0 ? "" : sessions + " of ") + std::to_string(f.sessions_planned) +
                 " planned";
    }
    std::string err = "-";
    if (std::isfinite(f.mark_error_m)) {
      err = Fmt("%.2f m", f.mark_error_m);
      if (std::isfinite(f.dr_mark_error_m))
        err += " (dead reckoning " + Fmt("%.2f m", f.dr_mark_error_m) + ")";
      if (f.marks_scored >= 0) err += ", " + std::to_string(f.marks_scored) + " marks";
    } else if (f.marks_scored == 0) {
      err = "no scored mark";
    }
    std::string changes = f.has_changes ? std::to_string(f.changes.added) + " new, " +
                                              std::to_string(f.changes.removed) + " gone, " +
                                              std::to_string(f.changes.moved) + " moved, " +
                                              std::to_string(f.changes.unchanged) + " unchanged"
                          : f.changes.previous_map == "?" ? "not known (changes.json, see below)"
                          : f.status == "built"           ? "no previous map"
                                                          : "-";
    if (!previous[f.name].empty()) changes += "; " + previous[f.name];
    h += Td(Known(f.aps), "aps") + Td(sessions, "sessions") + Td(err, "mark-error") +
         Td(changes, "changes");
    h += Td(std::isfinite(f.run_seconds) ? Fmt("%.1f s", f.run_seconds) : "-", "run-time");
    h += "</tr>\n";
    if (!f.notes.empty()) {
      h += "<tr class=\"notes\"><td></td><td colspan=\"7\"><ul class=\"notes\">";
      for (const std::string& n : f.notes) h += "<li>" + XmlEscape(n) + "</li>";
      h += "</ul></td></tr>\n";
    }
  }
  h += "</table>\n";
  h += std::string("<script>\n") + kDrawnJs + kIndexCheck + "</script>\n</body></html>\n";
  index.html = std::move(h);
  return index;
}

}  // namespace iloc::tools
