#pragma once
/// Refinement, global then local (docs/offline-solver.md): the Ceres smoother
/// finds the nearest minimum of its cost, and map matching has many (the
/// walk fits another corridor). A global search, the particle map matcher
/// over the floor plan (and over the plan with the map's WiFi), gives the
/// smoother starts in other basins; BuildMap's multi-start refinement solves
/// from each and keeps the lowest cost, so a start the model's cost does not
/// prefer is never kept.
///
/// Use:
///   Track t = TrackFromSession(session, track_options);
///   AddParticleStarts(grid, &map, {}, &t);   // before BuildMap(..., prior)

#include <string>

#include <Eigen/Core>

#include "iloc/core/landmark_map.h"
#include "iloc/filters/particle_map_matcher.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/solvers/map_builder.h"

namespace iloc {

struct ParticleStartOptions {
  ParticleMapMatcherOptions matcher;  ///< its documented defaults
  /// Also a start from the particles weighed by the map's WiFi (needs a map).
  bool with_wifi = true;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Adds to `track` (Track::starts) one start from the particles over `plan`
/// and, with a map and options.with_wifi, one from the particles over the
/// plan and the map's WiFi. The particles start at the track's first mark;
/// they follow the steps and scans of Track::particle_input when the track
/// kept it (what `iloc track --method particle` reads), else the track's
/// full-rate dead reckoning and its readings grouped by node. Returns the
/// number of starts added (0 without a mark or with fewer than two steps).
/// @throws std::invalid_argument for invalid matcher options.
std::size_t AddParticleStarts(const WalkableGrid& plan, const LandmarkMap* map,
                              const ParticleStartOptions& options, Track* track);

}  // namespace iloc
