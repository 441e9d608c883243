#pragma once
// The build-map report: one self-contained HTML page (inline SVG, no
// external files or scripts) made from what build-map wrote into its
// output folder (docs/report.md lists the figures).

#include <cmath>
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

/// The report's floor figure of build-map output folder `dir` alone (from
/// map.json, summary.json, trajectories/ and the floor plan), as drawn on
/// its page: for the night's index (MakeIndex), scaled there.
struct FloorSvg {
  std::string svg;                 ///< one <svg> element
  std::size_t landmarks = 0;       ///< in map.json
  std::vector<std::string> notes;  ///< optional inputs that could not be read
};
/// `id_prefix` starts the ids of its plots (unique within a page of several
/// floors). @throws iloc::ParseError as MakeReport.
FloorSvg MakeFloorSvg(const std::string& dir, const ReportOptions& options,
                      const std::string& id_prefix);

/// The counts of changes.json (iloc.changes/1), or std::runtime_error
/// naming what is wrong (as the report's changes section reads it).
struct ChangeCounts {
  std::size_t added = 0, removed = 0, moved = 0, unchanged = 0;
  std::string previous_map;
};
ChangeCounts ReadChangeCounts(const std::string& path);

/// The index of a night across floors (`iloc plan --out-root ROOT`, then
/// each of its build-map lines): docs/report.md.
struct IndexOptions {
  /// The plan `iloc plan --out` wrote: line K+1 is job K, its --out folder
  /// the floor (a floor that built nothing is listed as failed). Empty: the
  /// sub-folders of the root that hold summary.json or map.json.
  std::string plan_file;
  /// Slurm logs named JOBID_K.out (`--output=logs/%A_%a.out`), optional:
  /// job K's error, its JSON report and solve time.
  std::string logs_dir;
  /// Last night's --out-root, optional: each floor's previous APs and mark
  /// error beside tonight's.
  std::string prior_root;
  /// The folder the page is written to: the links are relative to it
  /// (empty: the root).
  std::string page_dir;
};

/// One floor's row of the index.
struct IndexFloor {
  std::string name;                ///< the folder's name (BUILDING_FLOOR)
  std::string dir;                 ///< the floor's build-map --out
  std::string status;              ///< "built", "not usable", "failed" or "unknown"
  std::string reason;              ///< why not built ("" when built)
  std::vector<std::string> notes;  ///< inputs of this floor missing or malformed
  long long job = -1;              ///< the plan's job index, -1 without a plan
  long long aps = -1, sessions = -1, sessions_planned = -1;  ///< -1: not known
  double mark_error_m = NAN, dr_mark_error_m = NAN;
  long long marks_scored = -1;
  bool has_changes = false;  ///< changes.json read: the counts below
  ChangeCounts changes;
  double run_seconds = NAN;  ///< solve + covariance, from the task's log
  std::string report_link;   ///< relative to IndexOptions::page_dir; "" when none
  std::string thumbnail;     ///< its floor figure (<svg>), "" when it could not be drawn
};

struct Index {
  std::string html;
  std::vector<IndexFloor> floors;
  std::vector<std::string> notes;  ///< about the night as a whole
};

/// The index page of the floors under `root` (a folder), per floor its
/// status, APs, sessions, scored-mark error, changes since the previous
/// night, run time, a thumbnail of its floor figure and a link to its
/// report. A floor's missing or malformed inputs are notes on its row;
/// nothing here throws for them. `floors` is empty when nothing could be
/// listed. @throws std::runtime_error when the plan file cannot be read.
Index MakeIndex(const std::string& root, const IndexOptions& options);

}  // namespace iloc::tools
