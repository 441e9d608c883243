#pragma once
/// The files of a build that the library writes (docs/map-format.md,
/// "Output folder"): map.json, ekf_seed.json, trajectories/SESSION.csv,
/// marks.csv, readings.csv, convergence.csv and, for RSSI maps,
/// radio_map.json. Each is written atomically. `iloc build-map` adds its
/// summary.json and report.html and moves the folder in (tools/).

#include <map>
#include <string>
#include <vector>

#include "iloc/core/ground_truth.h"
#include "iloc/core/session.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/track.h"

namespace iloc {

/// A refined trajectory as CSV at the dead reckoning's rate: t_s, x_m, y_m
/// (refined), dr_x_m, dr_y_m (dead reckoning alone from the same start) and,
/// when `truth` is given, true_x_m, true_y_m.
void WriteTrajectoryCsv(const std::string& path, const RefinedTrack& track,
                        const SessionTruth* truth = nullptr);

/// marks.csv: every marked location, where the refinement and the dead
/// reckoning put the walker then, and whether it was an anchor.
void WriteMarksCsv(const std::string& path, const MapBuildResult& result,
                   const std::vector<Track>& tracks);

/// readings.csv: every reading of a mapped landmark, where it was heard (the
/// refined node plus its lever), its distance to the landmark, and what the
/// map predicts (device offset or range calibration included).
void WriteReadingsCsv(const std::string& path, const MapBuildResult& result,
                      const std::vector<Track>& tracks);

/// convergence.csv: each landmark's position after every solver iteration.
void WriteConvergenceCsv(const std::string& path, const ConvergenceTrace& trace);

/// summary.json's part that the build makes (docs/map-format.md): the
/// counts, costs and iterations, what was left out and why (dropped,
/// aps_left_out, excluded_sessions, excluded_aps, loosened_priors), the
/// models chosen with their evidence, the device offsets or range
/// calibration, and a row per session; as one JSON object's text (the
/// command adds its options, version and scores).
std::string BuildSummaryJson(const MapBuildResult& result);

/// The files above (not summary.json) into `dir` (which must exist): map.json (marginal
/// covariances), ekf_seed.json (joint), trajectories/ (made), marks.csv,
/// readings.csv, convergence.csv, and radio_map.json on a `grid_m` grid for
/// an RSSI map. `truth` (may be null) adds true positions to the
/// trajectories.
void WriteBuildFiles(const std::string& dir, const MapBuildResult& result,
                     const std::vector<Track>& tracks,
                     const std::map<std::string, Session>& sessions, const GroundTruth* truth,
                     double grid_m);

}  // namespace iloc
