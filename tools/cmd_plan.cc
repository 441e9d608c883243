// iloc plan: one build-map command per floor (or building), for a job array.

#include <filesystem>
#include <iostream>
#include <cctype>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {
namespace {

// Single-quoted for sh unless it is plainly safe ('=' is not: a first
// word with one is an environment assignment).
std::string ShellQuote(const std::string& s) {
  const bool safe = !s.empty() && s.find_first_not_of(
                                      "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                      "0123456789_-./:,+@%") == std::string::npos;
  if (safe) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// A folder name for a building or floor name, one-to-one: letters, digits
// and '-' stay, every other byte becomes %XX ('_', which joins building and
// floor, and '.', so that no name is "." or ".."). Empty: "unknown".
std::string Slug(const std::string& s) {
  if (s.empty()) return "unknown";
  std::string out;
  char hex[4];
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-') {
      out += static_cast<char>(c);
    } else {
      std::snprintf(hex, sizeof(hex), "%%%02X", c);
      out += hex;
    }
  }
  return out;
}

// The files the plan reads: session files, or ILC traces.
std::vector<std::string> PlanInputs(const Args& args, const std::string& format) {
  if (format != "ilc") return CollectSessionFiles(args.GetAll("input"));
  std::vector<std::string> files;
  for (const std::string& in : args.GetAll("input")) {
    for (const std::string& t : FindIlcInputs(in)) files.push_back(t);
  }
  if (files.empty()) throw UsageError("--input: no ILC traces found");
  return files;
}

// The sessions grouped by (building, floor), or building: every file is
// read in full, so a bad one fails the plan, not a job on the cluster
// hours later.
struct PlanGroups {
  std::map<std::string, std::vector<std::string>> inputs;            // key -> absolute paths
  std::map<std::string, std::pair<std::string, std::string>> names;  // key -> building, floor
};

PlanGroups GroupSessions(const Args& args, const std::vector<std::string>& files,
                         const std::string& format, const std::string& by) {
  PlanGroups g;
  std::map<std::string, std::string> ids;  // session id -> file
  std::set<std::string> seen_files;
  Progress progress(args, "reading", files.size());
  for (const std::string& f : files) {
    progress.Step(f);
    // One job per line: a path with a line break would split its job.
    if (f.find_first_of("\r\n") != std::string::npos) {
      throw UsageError("--input: a path with a line break cannot go into a plan: '" + f + "'");
    }
    // The same file named twice (a folder and a file in it) is one input.
    if (!seen_files.insert(std::filesystem::weakly_canonical(f).string()).second) continue;
    const Session s = format == "ilc" ? ReadIlcTrace(f) : ReadSession(f);
    const auto [it, fresh] = ids.emplace(s.id, f);
    if (!fresh) {
      throw UsageError("session '" + s.id + "' is in both " + it->second + " and " + f +
                       ": build-map would refuse the job");
    }
    const std::string key =
        by == "floor" ? Slug(s.building) + "_" + Slug(s.floor) : Slug(s.building);
    // Absolute: a job runs from wherever the scheduler starts it.
    g.inputs[key].push_back(std::filesystem::absolute(f).lexically_normal().string());
    g.names[key] = {s.building, by == "floor" ? s.floor : ""};
  }
  progress.Done();
  return g;
}

// A floor's plan (an ILC floor folder): ROOT/BUILDING/FLOOR, else
// ROOT/FLOOR; "" when there is none.
std::string FloorPlanFor(const Args& args, const std::pair<std::string, std::string>& name) {
  const std::filesystem::path plans = std::filesystem::absolute(args.Get("floor-plans"));
  auto plain = [](const std::string& n) {
    return n.find('/') == std::string::npos && n.find('\\') == std::string::npos && n != "." &&
           n != "..";
  };
  for (const std::filesystem::path& dir : {plans / name.first / name.second, plans / name.second}) {
    if (!name.second.empty() && plain(name.second) && plain(name.first) && IsIlcFloorPlanDir(dir)) {
      return dir.lexically_normal().string();
    }
  }
  return "";
}

// One job's build-map command.
std::vector<std::string> JobArgv(const Args& args, const std::string& format, const std::string& by,
                                 const std::string& key, const std::string& out,
                                 const PlanGroups& g) {
  const std::vector<std::string>& inputs = g.inputs.at(key);
  std::vector<std::string> argv = {args.Get("iloc"), "build-map", "--format", format,
                                   "--out",          out,         "--input"};
  argv.insert(argv.end(), inputs.begin(), inputs.end());
  if (args.Has("prior-root")) {
    // Nightly runs: warm-start from last night's map of the same floor.
    const std::string prior = (std::filesystem::absolute(args.Get("prior-root")) / key / "map.json")
                                  .lexically_normal()
                                  .string();
    if (std::filesystem::exists(prior)) {
      argv.push_back("--prior-map");
      argv.push_back(prior);
    }
  }
  if (args.Has("floor-plans") && by == "floor") {
    const std::string plan = FloorPlanFor(args, g.names.at(key));
    if (!plan.empty()) {
      argv.push_back("--floor-plan");
      argv.push_back(plan);
    }
  }
  bool quiet = false, progress_given = false;
  for (const std::string& e :
       args.Has("build-flags") ? args.GetAll("build-flags") : std::vector<std::string>{}) {
    std::istringstream words(e);
    std::string w;
    while (words >> w) {
      quiet = quiet || w == "--quiet";
      progress_given = progress_given || w == "--progress" || w.rfind("--progress=", 0) == 0;
      argv.push_back(w);
    }
  }
  // A job's log gets a progress line per stage (and every 10 s while one
  // runs), each with its elapsed time; no warnings (--quiet). Unless the
  // build flags say otherwise: a flag given twice would fail every job.
  if (!quiet) argv.push_back("--quiet");
  if (!progress_given) {
    argv.push_back("--progress");
    argv.push_back("log");
  }
  return argv;
}

int RunPlan(const Args& args) {
  const std::string format = args.GetChoice("format", {"session", "ilc"});
  const std::string by = args.GetChoice("by", {"floor", "building"});
  const std::string root =
      std::filesystem::absolute(args.Get("out-root")).lexically_normal().string();
  if (args.Has("out")) CheckOutputFile(args.Get("out"));
  const PlanGroups groups = GroupSessions(args, PlanInputs(args, format), format, by);
  std::string text;
  nlohmann::json jobs = nlohmann::json::array();
  std::size_t index = 0;
  for (const auto& [key, inputs] : groups.inputs) {
    const std::string out = (std::filesystem::path(root) / key).string();
    const std::vector<std::string> argv = JobArgv(args, format, by, key, out, groups);
    std::string line;
    for (const std::string& a : argv) line += (line.empty() ? "" : " ") + ShellQuote(a);
    text += line + "\n";
    jobs.push_back({{"index", index++},
                    {"building", groups.names.at(key).first},
                    {"floor", groups.names.at(key).second},
                    {"sessions", inputs.size()},
                    {"out", out},
                    {"argv", argv}});
  }
  if (args.Has("out")) WriteStringAtomically(args.Get("out"), text);
  if (args.Flag("json")) {
    PrintJson({{"jobs", jobs}, {"count", jobs.size()}});
  } else if (!args.Has("out")) {
    std::cout << text;
  } else {
    std::cout << args.Get("out") << ": " << jobs.size() << " build-map commands, one per " << by
              << "\n";
  }
  return 0;
}

}  // namespace

Command MakePlanCommand() {
  Command c;
  c.name = "plan";
  c.summary = "one build-map command per floor (or building), for a job array";
  c.usage =
      "A venue's floors are independent problems. Reads every input (a bad file fails\n"
      "here, not on the cluster), groups the sessions by building and floor, and\n"
      "writes one `iloc build-map` command per group, one per line (line K+1 = job\n"
      "index K), to --out or stdout. Run them as a Slurm job array or a Kubernetes\n"
      "Indexed Job (docs/scaling-out.md); iloc does no scheduling of its own.";
  c.flags = {{"input", "PATH", "sessions, ILC traces or folders", "", true, true},
             {"format", "FORMAT", "session|ilc", "session"},
             {"by", "WHAT", "floor (building and floor) | building", "floor"},
             {"out-root", "DIR", "each job writes OUT-ROOT/BUILDING_FLOOR", "", true},
             {"prior-root", "DIR",
              "last night's OUT-ROOT: a job warm-starts from its floor's "
              "map.json there when it exists (--prior-map)"},
             {"floor-plans", "DIR",
              "floor plans (ILC floor folders): a floor's job gets "
              "--floor-plan DIR/BUILDING/FLOOR or DIR/FLOOR when it exists"},
             {"build-flags", "FLAGS",
              "more build-map flags for every job, in the = form: "
              "--build-flags='--anchors every:2' (repeatable; split at "
              "spaces, no quoting inside)",
              "", false, true},
             {"iloc", "PATH", "the iloc executable the jobs run", "iloc"},
             {"out", "FILE", "write the commands here (atomically) instead of stdout"}};
  c.run = RunPlan;
  return c;
}

}  // namespace iloc::tools
