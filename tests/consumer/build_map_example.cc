// The library as another C++ program uses it: load the sessions of a folder,
// build a map with the offline solver, query it, and refine one session
// against it (what `iloc refine` runs).
//
//   build_map_example DIR   (DIR holds *.session.jsonl files)

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <iloc/io/session_io.h>
#include <iloc/solvers/map_builder.h>
#include <iloc/solvers/refine.h>
#include <iloc/solvers/track_builder.h>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: build_map_example DIR\n");
    return 2;
  }
  std::vector<iloc::Session> sessions;
  std::vector<iloc::Track> tracks;
  for (const auto& entry : std::filesystem::directory_iterator(argv[1])) {
    const std::string name = entry.path().string();
    if (name.size() < 14 || name.compare(name.size() - 14, 14, ".session.jsonl") != 0) continue;
    sessions.push_back(iloc::ReadSession(name));
    tracks.push_back(iloc::TrackFromSession(sessions.back()));  // PDR, nodes, readings
  }
  iloc::MapBuilderOptions options;                     // documented defaults
  options.anchors = iloc::AnchorPolicy::Parse("all");  // every mark fixes the walk
  const iloc::MapBuildResult result = iloc::BuildMap(tracks, options);
  std::printf("%s\n", result.summary.BriefReport().c_str());
  if (!result.summary.IsSolutionUsable() || result.map.aps.empty()) return 1;
  // Query: where is an AP, how sure, and how loud at 1 m.
  const iloc::MapAp& ap = result.map.aps.front();
  const iloc::MapAp* found = result.map.Find(ap.id);
  std::printf("AP %s at (%.1f, %.1f) m, sigma %.2f m, A %.1f dBm, gamma %.2f\n", ap.id.c_str(),
              found->xy_m.x(), found->xy_m.y(), std::sqrt(found->covariance_m2.trace()),
              found->path_loss.a_dbm, found->path_loss.gamma);
  // Refine: one session against the map held, from its first mark, as
  // `iloc refine` does with its defaults (and the map's RSSI sigma when it
  // records one).
  const iloc::MapBuildResult refined = iloc::RefineSession(sessions.front(), result.map);
  if (!refined.summary.IsSolutionUsable() || refined.tracks.size() != 1) return 1;
  const iloc::RefinedTrack& walk = refined.tracks.front();
  std::printf("refined %s: %zu nodes, step scale %.2f, RSSI sigma %.0f dB\n", walk.id.c_str(),
              walk.node_xy_m.size(), walk.step_scale,
              iloc::RefineRssiSigmaDb(result.map, iloc::RefineOptions()));
  std::printf("build_map_example: ok (%zu APs from %zu sessions)\n", result.map.aps.size(),
              tracks.size());
  return 0;
}
