#pragma once
/// What changed between two maps of the same site (nightly runs, issue 7):
/// APs new, gone, and moved. Moved = the displacement is significant under
/// both maps' covariances (Mahalanobis, chi-square 2 dof) and at least
/// `min_move_m`: an AP re-estimated within its uncertainty, or by a few
/// centimetres, has not moved.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/landmark_map.h"

namespace iloc {

struct MapChangeOptions {
  double min_move_m = 3.0;
  /// Squared Mahalanobis distance of the displacement under the sum of the
  /// two covariances; 13.8 = 99.9 % for 2 dof.
  double min_mahalanobis2 = 13.8;
};

struct MovedAp {
  std::string id;
  Eigen::Vector2d from_m = Eigen::Vector2d::Zero(), to_m = Eigen::Vector2d::Zero();
  double distance_m = 0, mahalanobis2 = 0;
};

struct MapChanges {
  std::vector<MapAp> added;    ///< in the new map only
  std::vector<MapAp> removed;  ///< in the previous map only
  std::vector<MovedAp> moved;
  /// In both and not moved: displacement and its Mahalanobis distance, for
  /// the record (sorted by id).
  std::vector<MovedAp> kept;
};

MapChanges CompareMaps(const LandmarkMap& previous, const LandmarkMap& current,
                       const MapChangeOptions& options = {});

/// `iloc.changes/1` (docs/map-format.md), written atomically.
void WriteMapChanges(const std::string& path, const MapChanges& changes,
                     const std::string& previous_path, const MapChangeOptions& options);

}  // namespace iloc
