// iloc report: the HTML report of a build-map output folder.

#include <filesystem>
#include <iostream>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ground_truth_io.h"
#include "report.h"

namespace iloc::tools {
namespace {

int RunReport(const Args& args) {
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
  // The plan drawn under the figures; without it, the one summary.json names
  // (a plan that cannot be read is said on the page, not an error).
  if (args.Has("floor-plan")) o.floor_plan = args.Get("floor-plan");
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
  c.summary = "HTML report (SVG figures) of a build-map output folder";
  c.usage =
      "Writes one self-contained HTML page (inline SVG, no external files) from what\n"
      "build-map wrote into --map DIR: the floor with the APs and their 95 % ellipses,\n"
      "trajectories (dead reckoning beside refined), error along each walk and its CDF,\n"
      "the path-loss fit, a radio-map heat map per AP, the fingerprint similarity matrix,\n"
      "the per-location KNN error and landmark convergence; what changed since the previous\n"
      "map (changes.json), and what was set aside and the models chosen (summary.json).\n"
      "With a floor plan (--floor-plan, else summary.json's floor_plan) it is drawn under\n"
      "every figure in map coordinates (docs/report.md).\n"
      "build-map writes the same report to DIR/report.html.";
  c.flags = {{"map", "DIR", "build-map output folder", "", true},
             {"out", "FILE", "the HTML file to write", "", true},
             {"truth", "FILE", "iloc.truth/1 (simulator): walls, true APs and errors"},
             {"max-sessions", "N", "trajectory panels and error lines shown", "12"},
             {"max-aps", "N", "radio-map heat maps shown (the most-read APs)", "12"},
             {"max-cells", "N", "fingerprint cells in the similarity matrix", "150"},
             {"floor-plan", "DIR", "an ILC floor folder (geojson_map.json, floor_info.json) drawn "
                                   "under the figures (default: summary.json's floor_plan, which "
                                   "build-map --floor-plan records)"}};
  c.run = RunReport;
  return c;
}

}  // namespace iloc::tools
