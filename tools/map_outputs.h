#pragma once
// The files `iloc build-map` writes into its output folder.

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "iloc/core/ground_truth.h"
#include "iloc/core/session.h"
#include "iloc/solvers/map_builder.h"

namespace iloc::tools {

/// Everything build-map writes (docs/map-format.md, "Output folder"):
/// map.json, ekf_seed.json, trajectories/SESSION.csv, marks.csv,
/// readings.csv, convergence.csv, radio_map.json (RSSI maps), summary.json
/// (`summary`) and report.html. `truth` (may be null) adds true positions
/// to the trajectories and the report; `extra` (may be empty) writes more
/// files (changes.json) into the folder it is given. Everything is written
/// into a staging folder inside `dir` first and moved in, one rename per
/// file (map.json last), only when all of it was written, so a failed run
/// leaves the previous build as it was; what would make a rename fail is
/// refused first; the previous build's changes.json and session CSVs that
/// this one does not write are removed after (docs/map-format.md).
/// @throws UsageError.
void WriteMapOutputs(const std::string& dir, const MapBuildResult& result,
                     const std::vector<Track>& tracks,
                     const std::map<std::string, Session>& sessions, const GroundTruth* truth,
                     const nlohmann::json& summary, double grid_m,
                     const std::function<void(const std::string&)>& extra = {});

}  // namespace iloc::tools
