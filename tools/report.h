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
  /// An ILC floor folder (geojson_map.json, floor_info.json) drawn under
  /// the figures in map coordinates; empty: summary.json's "floor_plan"
  /// (build-map records its --floor-plan there), if any.
  std::string floor_plan;
};

/// The report's HTML for build-map output folder `dir` (map.json,
/// summary.json, trajectories/, marks.csv, readings.csv, convergence.csv,
/// radio_map.json, changes.json; all but map.json optional). `truth` (may
/// be null) adds the walls, true AP positions and errors against them.
/// `figures` (may be null) receives the ids of the figures it drew.
/// summary.json, changes.json and the floor plan are read leniently: one
/// that is missing parts or cannot be read is said in one line of the page
/// and left out.
/// @throws iloc::ParseError naming the file (and line) for unreadable
/// map.json or CSV files.
std::string MakeReport(const std::string& dir, const GroundTruth* truth,
                       const ReportOptions& options = {},
                       std::vector<std::string>* figures = nullptr);

/// MakeReport written atomically to `out_path`.
void WriteReport(const std::string& dir, const GroundTruth* truth, const std::string& out_path,
                 const ReportOptions& options = {});

}  // namespace iloc::tools
