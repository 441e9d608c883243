#pragma once
// The files `iloc build-map` writes into its output folder.

#include <map>
#include <string>

#include "iloc/core/session.h"
#include "iloc/solvers/map_builder.h"

namespace iloc::tools {

/// A refined trajectory as CSV (t_s,x_m,y_m at the dead reckoning's rate),
/// written atomically.
void WriteTrajectory(const std::string& path, const RefinedTrack& track);

/// DIR/map.json (marginal covariances), DIR/ekf_seed.json (the same with the
/// joint AP covariance), DIR/trajectories/SESSION.csv, DIR/radio_map.json.
void WriteMapOutputs(const std::string& dir, const MapBuildResult& result,
                     const std::map<std::string, Session>& sessions, double grid_m);

}  // namespace iloc::tools
