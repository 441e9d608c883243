#include "map_outputs.h"

#include <cstdio>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/map_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/solvers/fingerprint_table.h"

namespace iloc::tools {

void WriteTrajectory(const std::string& path, const RefinedTrack& t) {
  std::string csv = "t_s,x_m,y_m\n";
  char buf[128];
  for (TimeNs tt : t.dr_t_ns) {
    if (tt < t.node_t_ns.front() || tt > t.node_t_ns.back()) continue;
    const Eigen::Vector2d p = t.PositionAt(tt);
    std::snprintf(buf, sizeof(buf), "%.3f,%.3f,%.3f\n", NsToSeconds(tt), p.x(), p.y());
    csv += buf;
  }
  WriteStringAtomically(path, csv);
}

void WriteMapOutputs(const std::string& dir, const MapBuildResult& r,
                     const std::map<std::string, Session>& sessions, double grid_m) {
  LandmarkMap marginal = r.map;
  marginal.joint_covariance_m2.resize(0, 0);
  WriteLandmarkMap(dir + "/map.json", marginal);
  WriteLandmarkMap(dir + "/ekf_seed.json", r.map);
  EnsureDirectory(dir + "/trajectories");
  for (const RefinedTrack& t : r.tracks) WriteTrajectory(dir + "/trajectories/" + t.id + ".csv", t);
  if (r.map.kind == MeasurementKind::kRssi) {
    FingerprintTableOptions fo;
    fo.grid_m = grid_m;
    WriteRadioMapFile(dir + "/radio_map.json", MakeFingerprintTable(r, sessions, fo));
  }
}

}  // namespace iloc::tools
