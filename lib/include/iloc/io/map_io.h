#pragma once
/// The map file `iloc.map/1` (docs/map-format.md): landmarks (APs or
/// beacons) by id with positions, marginal covariances, path-loss
/// parameters; device offsets; optionally the joint covariance of all
/// landmarks. One format for the offline solver's refined maps and the
/// multi-user EKF's saved maps (ToSlamMap and FromSlamMap,
/// filters/range_slam.h, convert them to and from the EKF's own).

#include <string>

#include "iloc/core/landmark_map.h"

namespace iloc {

inline constexpr const char* kMapFormat = "iloc.map/1";

/// Writes atomically (temporary file + rename).
void WriteLandmarkMap(const std::string& path, const LandmarkMap& map);

/// @throws ParseError naming the file and the field.
LandmarkMap ReadLandmarkMap(const std::string& path);

}  // namespace iloc
