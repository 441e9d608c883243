// The index of a night across floors: one row per floor that `iloc plan`
// planned (or per build-map folder under the root), with its status, counts,
// changes since the previous night and a thumbnail of its floor figure.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "iloc/io/map_io.h"
#include "report.h"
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
// an error) and its last error line.
struct Log {
  std::string path;
  std::size_t candidates = 0;  // logs of this task (several jobs): the newest is read
  nlohmann::json report;       // null when none could be read
  std::string error_line;      // the last "iloc ...: ..." or error line outside the JSON
  std::string last_line;
};

// The newest log of task `index` in `dir`: files named PREFIX_K.out.
Log ReadLog(const std::string& dir, std::size_t index) {
  Log log;
  const std::string suffix = "_" + std::to_string(index) + ".out";
  fs::file_time_type newest{};
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) {
      continue;
    }
    ++log.candidates;
    const fs::file_time_type t = fs::last_write_time(it->path(), ec);
    if (log.path.empty() || t > newest) {
      newest = t;
      log.path = it->path().string();
    }
  }
  if (log.path.empty()) return log;
  std::ifstream in(log.path);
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
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
    if (line.rfind("iloc ", 0) == 0 || lower.find("error") != std::string::npos) log.error_line = line;
  }
  if (!log.report.is_object()) log.report = nlohmann::json();
  return log;
}

// summary.json (or a note): null when missing or unreadable.
nlohmann::json ReadJsonObject(const std::string& path, std::string* note) {
  std::ifstream in(path);
  if (!in) {
    *note = "cannot open";
    return nlohmann::json();
  }
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    if (j.is_object()) return j;
    *note = "not a JSON object";
  } catch (const nlohmann::json::exception& e) {
    *note = std::string("not JSON: ") + e.what();
  }
  return nlohmann::json();
}

double Number(const nlohmann::json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}

// Why a run was not usable, from its JSON (the message, else the warnings).
std::string NotUsableWhy(const nlohmann::json& j) {
  if (j.contains("message") && j["message"].is_string() && !j["message"].get<std::string>().empty()) {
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

std::string Path(const fs::path& p) { return fs::absolute(p).lexically_normal().string(); }

IndexFloor ReadFloor(const std::string& dir, const Job* job, const IndexOptions& o, std::size_t row) {
  IndexFloor f;
  f.dir = dir;
  f.name = fs::path(dir).lexically_normal().filename().string();
  if (f.name.empty()) f.name = fs::path(dir).lexically_normal().parent_path().filename().string();
  if (job != nullptr) {
    f.job = static_cast<long long>(job->index);
    f.sessions_planned = job->inputs;
  }
  Log log;
  if (!o.logs_dir.empty() && job != nullptr) {
    log = ReadLog(o.logs_dir, job->index);
    if (log.path.empty()) {
      f.notes.push_back("no log of task " + std::to_string(job->index) + " in " + o.logs_dir);
    } else if (log.candidates > 1) {
      f.notes.push_back(std::to_string(log.candidates) + " logs of task " + std::to_string(job->index) +
                        ": the newest read, " + log.path);
    }
  }
  if (log.report.is_object()) {
    const double solve = Number(log.report, "solve_seconds"), cov = Number(log.report, "covariance_seconds");
    if (std::isfinite(solve)) f.run_seconds = solve + (std::isfinite(cov) ? cov : 0.0);
  }
  const bool have_map = fs::is_regular_file(dir + "/map.json");
  const bool have_summary = fs::exists(dir + "/summary.json");
  nlohmann::json summary;
  if (have_summary) {
    std::string note;
    summary = ReadJsonObject(dir + "/summary.json", &note);
    if (summary.is_null()) {
      f.notes.push_back("summary.json could not be read (" + note +
                        "): sessions, mark error and usability not known");
    }
  } else if (have_map) {
    f.notes.push_back("no summary.json: sessions, mark error and usability not known");
  }
  // The status.
  if (!have_map) {
    std::string why;
    f.status = "failed";
    if (log.report.is_object() && log.report.contains("error") && log.report["error"].is_string()) {
      why = log.report["error"].get<std::string>();
    } else if (log.report.is_object() && log.report.contains("usable") &&
               log.report["usable"] == false) {
      f.status = "not usable";
      why = NotUsableWhy(log.report);
    } else if (!log.error_line.empty()) {
      why = log.error_line;
    }
    if (summary.is_object() && summary.contains("usable") && summary["usable"] == false) {
      f.status = "not usable";
      why = NotUsableWhy(summary);
    }
    if (why.empty() && fs::exists(dir + "/.iloc.lock")) {
      f.status = "unknown";
      why = "no map.json yet; " + dir + "/.iloc.lock is there: still running, or killed";
    }
    if (why.empty() && !log.path.empty()) {
      why = "no error in its log" +
            (log.last_line.empty() ? std::string(" (empty)") : ", which ends: " + log.last_line);
    }
    if (why.empty()) {
      why = fs::is_directory(dir) ? "no map.json in " + dir
                                  : "nothing written: build-map removes its folder when it fails "
                                    "(exit 1) or its solution is not usable (exit 2)";
      if (o.logs_dir.empty()) why += "; the task's log says why (--logs)";
    }
    f.reason = why;
  } else if (summary.is_object() && summary.contains("usable") && summary["usable"] == false) {
    f.status = "not usable";
    f.reason = NotUsableWhy(summary);
  } else {
    f.status = "built";
  }
  // The counts.
  if (summary.is_object()) {
    const double aps = Number(summary, "aps"), sessions = Number(summary, "sessions");
    if (std::isfinite(aps)) f.aps = static_cast<long long>(aps);
    if (std::isfinite(sessions)) f.sessions = static_cast<long long>(sessions);
    f.mark_error_m = Number(summary, "mark_error_mean_m");
    f.dr_mark_error_m = Number(summary, "dr_mark_error_mean_m");
    const double scored = Number(summary, "marks_scored");
    if (std::isfinite(scored)) f.marks_scored = static_cast<long long>(scored);
    if (summary.contains("warnings") && summary["warnings"].is_array()) {
      for (const auto& w : summary["warnings"]) {
        if (w.is_string()) f.notes.push_back("warning: " + w.get<std::string>());
      }
    }
  }
  // Changes since the previous night.
  if (fs::exists(dir + "/changes.json")) {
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
  return f;
}

// ReadFloor, and what it could not do (a folder that cannot be listed, say)
// as the floor's status: one floor never fails the index.
IndexFloor SafeReadFloor(const std::string& dir, const Job* job, const IndexOptions& o,
                         std::size_t row) {
  try {
    return ReadFloor(dir, job, o, row);
  } catch (const std::exception& e) {
    IndexFloor f;
    f.dir = dir;
    f.name = fs::path(dir).lexically_normal().filename().string();
    if (job != nullptr) f.job = static_cast<long long>(job->index);
    f.status = "unknown";
    f.reason = std::string("could not be read: ") + e.what();
    return f;
  }
}

std::string Td(const std::string& text, const std::string& cls = "") {
  return "<td" + (cls.empty() ? std::string() : " class=\"" + cls + "\"") + ">" + XmlEscape(text) + "</td>";
}

std::string Known(long long n) { return n < 0 ? "-" : std::to_string(n); }

const char* const kIndexStyle = R"(<style>
body { font-family: sans-serif; margin: 24px; color: #222; max-width: 1400px; }
h1 { font-size: 22px; }
p.lead { font-size: 15px; font-weight: bold; }
p.note { font-size: 13px; color: #8a4b00; }
table.floors { border-collapse: collapse; font-size: 13px; }
table.floors th, table.floors td { border: 1px solid #ddd; padding: 4px 8px; text-align: left; vertical-align: top; }
table.floors th { background: #f4f4f4; font-weight: normal; color: #444; }
td.status { font-weight: bold; white-space: nowrap; }
tr.built td.status { color: #2b7a2b; }
tr.not-usable td.status { color: #b35806; }
tr.failed td.status, tr.unknown td.status { color: #c0392b; }
div.why { font-weight: normal; color: #444; white-space: normal; max-width: 320px; margin-top: 2px; }
figure.thumb { margin: 0; }
figure.thumb svg { width: 320px; height: auto; display: block; }
ul.notes { margin: 0 0 0 16px; padding: 0; color: #8a4b00; font-size: 12px; }
</style>
)";

// Checks, once loaded, that every thumbnail drew (body[data-rendered]: the
// floors whose figure did; body[data-thumbnails]: how many there are) and
// collects script errors (body[data-errors]).
const char* const kIndexCheck = R"(<script>
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-errors', (document.body.getAttribute('data-errors') || '') + e.message + ';');
});
window.addEventListener('load', function () {
  var ok = [], all = document.querySelectorAll('figure[data-thumb]');
  all.forEach(function (f) {
    var s = f.querySelector('svg');
    if (!s) return;
    var b = s.getBBox(), r = s.getBoundingClientRect();
    if (b.width > 0 && b.height > 0 && r.width > 0 && r.height > 0 &&
        s.querySelectorAll('circle,polyline,rect,ellipse,path,line').length > 5) {
      ok.push(f.getAttribute('data-thumb'));
    }
  });
  document.body.setAttribute('data-rendered', ok.join(' '));
  document.body.setAttribute('data-thumbnails', String(all.length));
});
</script>
)";

}  // namespace

Index MakeIndex(const std::string& root, const IndexOptions& o) {
  Index index;
  const std::string page_dir = Path(o.page_dir.empty() ? root : o.page_dir);
  // The floors: the plan's jobs, or the build folders under the root.
  std::vector<Job> jobs;
  std::vector<std::string> dirs;
  if (!o.plan_file.empty()) {
    std::ifstream in(o.plan_file);
    if (!in) throw std::runtime_error("--plan: cannot open '" + o.plan_file + "'");
    std::string line;
    for (std::size_t k = 0; std::getline(in, line); ++k) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      jobs.push_back(ParseJob(k, line));
    }
  } else {
    std::error_code ec;
    for (fs::directory_iterator it(root, ec), end; !ec && it != end; it.increment(ec)) {
      const fs::path p = it->path();
      if (it->is_directory() && (fs::exists(p / "summary.json") || fs::exists(p / "map.json"))) {
        dirs.push_back(p.string());
      }
    }
    std::sort(dirs.begin(), dirs.end());
    index.notes.push_back("Without --plan only the floors that wrote a folder are listed: a floor "
                          "whose build failed leaves none (build-map removes it).");
  }
  std::size_t row = 0;
  for (const Job& j : jobs) {
    if (j.out.empty()) {
      IndexFloor f;
      f.name = "job " + std::to_string(j.index);
      f.job = static_cast<long long>(j.index);
      f.status = "unknown";
      f.reason = "line " + std::to_string(j.index + 1) + " of the plan has no --out: which floor it is "
                 "is not known";
      index.floors.push_back(f);
      continue;
    }
    index.floors.push_back(SafeReadFloor(j.out, &j, o, row++));
  }
  for (const std::string& d : dirs) index.floors.push_back(SafeReadFloor(d, nullptr, o, row++));
  // Last night's row of each floor.
  std::map<std::string, std::string> previous;  // name -> the words for it
  if (!o.prior_root.empty()) {
    for (const IndexFloor& f : index.floors) {
      const std::string prior = o.prior_root + "/" + f.name;
      if (!fs::exists(prior + "/map.json")) {
        previous[f.name] = "no map last night";
        continue;
      }
      std::string note;
      const nlohmann::json s = ReadJsonObject(prior + "/summary.json", &note);
      std::string words = "last night";
      if (s.is_object()) {
        if (std::isfinite(Number(s, "aps"))) words += ": " + Fmt("%.0f", Number(s, "aps")) + " APs";
        if (std::isfinite(Number(s, "mark_error_mean_m"))) {
          words += ", mark error " + Fmt("%.2f m", Number(s, "mark_error_mean_m"));
        }
      } else {
        words += ": a map (its summary.json " + note + ")";
      }
      previous[f.name] = words;
    }
  }
  std::size_t built = 0, not_usable = 0, failed = 0, unknown = 0;
  for (const IndexFloor& f : index.floors) {
    if (f.status == "built") ++built;
    else if (f.status == "not usable") ++not_usable;
    else if (f.status == "failed") ++failed;
    else ++unknown;
  }
  const std::string shown = Path(root);
  std::string h = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>iloc night: " +
                  XmlEscape(fs::path(shown).filename().string()) + "</title>\n" + kIndexStyle +
                  "</head>\n<body>\n<h1>iloc night: " + XmlEscape(shown) + "</h1>\n";
  h += "<p class=\"lead\" data-counts=\"" + std::to_string(built) + " " + std::to_string(not_usable) + " " +
       std::to_string(failed) + "\">" + std::to_string(index.floors.size()) +
       (index.floors.size() == 1 ? " floor: " : " floors: ") + std::to_string(built) + " built, " +
       std::to_string(not_usable) + " not usable, " + std::to_string(failed) + " failed" +
       (unknown ? ", " + std::to_string(unknown) + " unknown" : "") + ".</p>\n";
  if (!o.plan_file.empty()) h += "<p>Plan: " + XmlEscape(o.plan_file) + " (line K+1 = job K).</p>\n";
  if (o.logs_dir.empty()) {
    index.notes.push_back("Run times come from the task logs (--logs): summary.json keeps no "
                          "timings, so that a rerun writes the same file.");
  }
  for (const std::string& n : index.notes) h += "<p class=\"note\">" + XmlEscape(n) + "</p>\n";
  h += "<table class=\"floors\"><tr><th>floor figure</th><th>floor</th><th>status</th><th>APs</th>"
       "<th>sessions</th><th>scored-mark error</th><th>changes since the previous night</th>"
       "<th>run time</th></tr>\n";
  for (IndexFloor& f : index.floors) {
    if (!f.dir.empty() && fs::exists(f.dir + "/report.html")) {
      f.report_link = fs::path(Path(f.dir + "/report.html")).lexically_relative(page_dir).string();
    } else if (!f.dir.empty() && fs::exists(f.dir + "/map.json")) {
      f.notes.push_back("no report.html in " + f.dir);
    }
    std::string cls = f.status;
    std::replace(cls.begin(), cls.end(), ' ', '-');
    h += "<tr class=\"" + cls + "\" data-floor=\"" + XmlEscape(f.name) + "\">";
    h += "<td>";
    if (!f.thumbnail.empty()) {
      const std::string fig = "<figure class=\"thumb\" data-thumb=\"" + XmlEscape(f.name) + "\">" + f.thumbnail +
                              "</figure>";
      h += f.report_link.empty() ? fig : "<a href=\"" + XmlEscape(f.report_link) + "\">" + fig + "</a>";
    } else {
      h += "-";
    }
    h += "</td><td class=\"floor\">";
    h += f.report_link.empty() ? XmlEscape(f.name)
                               : "<a href=\"" + XmlEscape(f.report_link) + "\">" + XmlEscape(f.name) + "</a>";
    if (f.job >= 0) h += "<br><small>job " + std::to_string(f.job) + "</small>";
    h += "</td><td class=\"status\">" + XmlEscape(f.status);
    if (!f.reason.empty()) h += "<div class=\"why\">" + XmlEscape(f.reason) + "</div>";
    h += "</td>";
    std::string sessions = Known(f.sessions);
    if (f.sessions_planned >= 0 && f.sessions_planned != f.sessions) {
      sessions = (f.sessions < 0 ? "" : sessions + " of ") + std::to_string(f.sessions_planned) + " planned";
    }
    std::string err = "-";
    if (std::isfinite(f.mark_error_m)) {
      err = Fmt("%.2f m", f.mark_error_m);
      if (std::isfinite(f.dr_mark_error_m)) err += " (dead reckoning " + Fmt("%.2f m", f.dr_mark_error_m) + ")";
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
  h += std::string(kIndexCheck) + "</body></html>\n";
  index.html = std::move(h);
  return index;
}

}  // namespace iloc::tools
