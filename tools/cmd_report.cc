// iloc report: the HTML report of a build-map output folder.

#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ground_truth_io.h"
#include "report.h"

namespace iloc::tools {
namespace {

// --plan-root DIR: the index page of a night across floors.
int RunIndex(const Args& args) {
  const std::string root = args.Get("plan-root");
  if (!std::filesystem::is_directory(root)) {
    throw UsageError("--plan-root: '" + root + "' is not a folder (give iloc plan's --out-root)");
  }
  const std::string out = args.Get("out");
  CheckOutputFile(out);
  IndexOptions o;
  if (args.Has("plan")) {
    o.plan_file = args.Get("plan");
    if (!std::filesystem::is_regular_file(o.plan_file)) {
      throw UsageError("--plan: '" + o.plan_file + "' is not a file (give iloc plan's --out)");
    }
  }
  if (args.Has("logs")) {
    o.logs_dir = args.Get("logs");
    if (!std::filesystem::is_directory(o.logs_dir)) {
      throw UsageError("--logs: '" + o.logs_dir + "' is not a folder");
    }
  }
  if (args.Has("prior-root")) {
    o.prior_root = args.Get("prior-root");
    if (!std::filesystem::is_directory(o.prior_root)) {
      throw UsageError("--prior-root: '" + o.prior_root + "' is not a folder");
    }
  }
  o.page_dir = std::filesystem::absolute(out).parent_path().string();
  Index index;
  try {
    index = MakeIndex(root, o);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
  if (index.floors.empty()) {
    throw UsageError(o.plan_file.empty()
                         ? "--plan-root: no floor under '" + root +
                               "' (no sub-folder holds summary.json or map.json); give --plan to "
                               "list the floors that failed"
                         : "--plan: '" + o.plan_file + "' has no job");
  }
  WriteStringAtomically(out, index.html);
  std::map<std::string, std::size_t> counts;
  for (const IndexFloor& f : index.floors) ++counts[f.status];
  if (args.Flag("json")) {
    nlohmann::json floors = nlohmann::json::array();
    for (const IndexFloor& f : index.floors) {
      nlohmann::json j = {{"floor", f.name}, {"dir", f.dir}, {"status", f.status}};
      if (!f.reason.empty()) j["reason"] = f.reason;
      if (f.job >= 0) j["job"] = f.job;
      if (f.aps >= 0) j["aps"] = f.aps;
      if (f.sessions >= 0) j["sessions"] = f.sessions;
      if (std::isfinite(f.mark_error_m)) j["mark_error_mean_m"] = f.mark_error_m;
      if (f.has_changes) {
        j["changes"] = {{"added", f.changes.added},
                        {"removed", f.changes.removed},
                        {"moved", f.changes.moved},
                        {"unchanged", f.changes.unchanged}};
      }
      if (std::isfinite(f.run_seconds)) j["run_seconds"] = f.run_seconds;
      if (!f.report_link.empty()) j["report"] = f.report_link;
      j["thumbnail"] = !f.thumbnail.empty();
      j["notes"] = f.notes;
      floors.push_back(j);
    }
    PrintJson({{"out", out},
               {"floors", floors},
               {"built", counts["built"]},
               {"not_usable", counts["not usable"]},
               {"failed", counts["failed"]},
               {"unknown", counts["unknown"]},
               {"bytes", index.html.size()}});
  } else {
    std::cout << out << ": " << index.floors.size() << " floors (" << counts["built"] << " built, "
              << counts["not usable"] << " not usable, " << counts["failed"] << " failed"
              << (counts["unknown"] ? ", " + std::to_string(counts["unknown"]) + " unknown" : "")
              << ")\n";
  }
  return 0;
}

int RunReport(const Args& args) {
  if (args.Has("map") && args.Has("plan-root")) {
    throw UsageError(
        "--map and --plan-root exclude each other: --map DIR reports one build-map "
        "folder, --plan-root DIR indexes a night's floors");
  }
  if (!args.Has("map") && !args.Has("plan-root")) {
    throw UsageError(
        "give --map DIR (one build-map folder) or --plan-root DIR (the index of a "
        "night across floors)");
  }
  if (args.Has("plan-root")) {
    for (const char* f : {"truth", "floor-plan", "max-sessions", "max-aps", "max-cells"}) {
      if (args.Has(f))
        throw UsageError(std::string("--") + f + " applies to --map, not to --plan-root");
    }
    return RunIndex(args);
  }
  for (const char* f : {"plan", "logs", "prior-root"}) {
    if (args.Has(f))
      throw UsageError(std::string("--") + f + " applies to --plan-root, not to --map");
  }
  const std::string dir = args.Get("map");
  if (!std::filesystem::is_directory(dir)) {
    throw UsageError("--map: '" + dir + "' is not a folder (give build-map's --out folder)");
  }
  CheckOutputFile(args.Get("out"));
  GroundTruth truth;
  const bool have_truth = args.Has("truth");
  if (have_truth) truth = ReadGroundTruth(args.Get("truth"));
  ReportOptions o;
  o.max_sessions = static_cast<std::size_t>(args.GetInt("max-sessions", 1, 1000));
  o.max_ap_panels = static_cast<std::size_t>(args.GetInt("max-aps", 1, 1000));
  o.max_cells = static_cast<std::size_t>(args.GetInt("max-cells", 3, 2000));
  // The plan drawn under the figures. One given here must be a floor's
  // folder, as for every command; without it, the one summary.json names
  // (which, moved or unreadable since, is said on the page, not an error).
  if (args.Has("floor-plan")) {
    o.floor_plan = args.Get("floor-plan");
    CheckFloorPlanFolder(o.floor_plan);
  }
  std::vector<std::string> figures;
  const std::string html = MakeReport(dir, have_truth ? &truth : nullptr, o, &figures);
  const std::string out = args.Get("out");
  WriteStringAtomically(out, html);
  if (args.Flag("json")) {
    PrintJson({{"out", out}, {"figures", figures}, {"bytes", html.size()}});
  } else {
    std::cout << out << ": " << figures.size() << " figures (";
    for (std::size_t i = 0; i < figures.size(); ++i) std::cout << (i ? ", " : "") << figures[i];
    std::cout << ")\n";
  }
  return 0;
}

}  // namespace

Command MakeReportCommand() {
  Command c;
  c.name = "report";
  c.summary = "HTML report (SVG figures) of a build-map output folder, or a night's index";
  c.usage =
      "Writes one self-contained HTML page (inline SVG, no external files) from what\n"
      "build-map wrote into --map DIR: the floor with the APs and their 95 % ellipses,\n"
      "trajectories (dead reckoning beside refined), error along each walk and its CDF,\n"
      "the path-loss fit, a radio-map heat map per AP, the fingerprint similarity matrix,\n"
      "the per-location KNN error and landmark convergence; what changed since the previous\n"
      "map (changes.json), and what was set aside and the models chosen (summary.json).\n"
      "With a floor plan (--floor-plan, else summary.json's floor_plan) it is drawn under\n"
      "every figure in map coordinates (docs/report.md).\n"
      "build-map writes the same report to DIR/report.html.\n"
      "\n"
      "With --plan-root DIR instead (iloc plan's --out-root, after its build-map lines ran):\n"
      "one self-contained index page for the night across floors. Per floor: built, not\n"
      "usable or failed and why, APs (map.json), sessions, the scored-mark error, the\n"
      "changes since the previous night (changes.json), the run time (from --logs), a\n"
      "thumbnail of its floor figure and a link to its report.html. With --plan (iloc\n"
      "plan's --out) every job is a row, also the floors that wrote nothing, and a\n"
      "run that failed over an earlier run's folder (build-map only removes a folder\n"
      "it created) is failed, from its log; without it, the sub-folders of DIR that\n"
      "hold summary.json or map.json. A floor's missing or malformed files are notes on\n"
      "its row. Exit 1 only for the arguments: DIR not a folder, --plan not a file,\n"
      "--logs or --prior-root not a folder, or no floor to list.";
  c.flags = {{"map", "DIR", "build-map output folder (or --plan-root)"},
             {"plan-root", "DIR", "the index of a night: iloc plan's --out-root (or --map)"},
             {"out", "FILE", "the HTML file to write", "", true},
             {"truth", "FILE",
              "iloc.truth/1 (simulator): walls, true APs and errors (default: the one summary.json "
              "names)"},
             {"max-sessions", "N", "trajectory panels and error lines shown", "12"},
             {"max-aps", "N", "radio-map heat maps shown (the most-read APs)", "12"},
             {"max-cells", "N", "fingerprint cells in the similarity matrix", "150"},
             {"floor-plan", "DIR",
              "an ILC floor folder (geojson_map.json, floor_info.json) drawn "
              "under the figures; no such folder is an error (default: summary.json's "
              "floor_plan, which build-map --floor-plan records; gone since, the page says so)"},
             {"plan", "FILE",
              "with --plan-root: iloc plan's --out (line K+1 = job K; floors that "
              "built nothing are listed as failed)"},
             {"logs", "DIR",
              "with --plan-root: Slurm logs named JOBID_K.out (a failed job's "
              "error, each job's solve time)"},
             {"prior-root", "DIR",
              "with --plan-root: last night's --out-root (each floor's APs "
              "and mark error then)"}};
  c.run = RunReport;
  return c;
}

}  // namespace iloc::tools
