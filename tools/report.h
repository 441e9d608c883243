#pragma once
// The build-map report: one self-contained HTML page (inline SVG, no
// external files or scripts) made from what build-map wrote into its
// output folder (docs/report.md lists the figures).

#include <string>
#include <vector>

#include "iloc/core/ground_truth.h"

namespace iloc::tools {

struct ReportOptions {
  std::size_t max_sessions = 12;   ///< trajectory panels and error lines
  std::size_t max_ap_panels = 12;  ///< radio-map heat maps and path-loss fits
  std::size_t max_cells = 150;     ///< fingerprint similarity matrix size
  std::string folder_name;         ///< the folder it names (default: `dir`)
};

/// The report's HTML for build-map output folder `dir` (map.json,
/// summary.json, trajectories/, marks.csv, readings.csv, convergence.csv,
/// radio_map.json; the last four optional). `truth` (may be null) adds the
/// walls, true AP positions and errors against them. `figures` (may be
/// null) receives the ids of the figures it drew.
/// @throws iloc::ParseError naming the file (and line) for unreadable input.
std::string MakeReport(const std::string& dir, const GroundTruth* truth,
                       const ReportOptions& options = {},
                       std::vector<std::string>* figures = nullptr);

/// MakeReport written atomically to `out_path`.
void WriteReport(const std::string& dir, const GroundTruth* truth, const std::string& out_path,
                 const ReportOptions& options = {});

}  // namespace iloc::tools
