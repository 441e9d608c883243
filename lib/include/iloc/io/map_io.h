#pragma once
/// The map file `iloc.map/1` (docs/map-format.md): landmarks (APs or
/// beacons) by id with positions, marginal covariances, path-loss
/// parameters; device offsets; optionally the joint covariance of all
/// landmarks. One format for the offline solver's refined maps and the
/// multi-user EKF's saved maps.

#include <string>

#include "iloc/core/landmark_map.h"
#include "iloc/filters/range_slam.h"

namespace iloc {

inline constexpr const char* kMapFormat = "iloc.map/1";

/// Writes atomically (temporary file + rename).
void WriteLandmarkMap(const std::string& path, const LandmarkMap& map);

/// @throws ParseError naming the file and the field.
LandmarkMap ReadLandmarkMap(const std::string& path);

/// The EKF's view: landmark means and a 2N x 2N covariance (the joint one
/// when the map has it, else block-diagonal from the marginals).
SlamMap ToSlamMap(const LandmarkMap& map);
/// An EKF map part as a map (marginals from the joint covariance).
LandmarkMap FromSlamMap(const SlamMap& slam, const std::string& frame, MeasurementKind kind);

}  // namespace iloc
