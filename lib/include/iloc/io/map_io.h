#pragma once
/// The map file `iloc.map/1` (docs/map-format.md): landmarks (APs or
/// beacons) by id with positions and covariances, and the joint covariance
/// of the EKF map part. One format for the multi-user EKF and (later) the
/// offline solver's refined maps.

#include <string>

#include "iloc/filters/range_slam.h"

namespace iloc {

inline constexpr const char* kMapFormat = "iloc.map/1";

/// Writes atomically.
void WriteSlamMap(const std::string& path, const SlamMap& map, const std::string& frame);

/// @throws ParseError naming the file and field.
SlamMap ReadSlamMap(const std::string& path);

}  // namespace iloc
