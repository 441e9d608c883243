#pragma once
/// The ground-truth file `iloc.truth/1` (docs/ground-truth-format.md): one
/// JSON object with the building, the true APs and path-loss parameters,
/// device RSSI offsets, and per session the true steps and trajectory.

#include <string>

#include "iloc/core/ground_truth.h"

namespace iloc {

inline constexpr const char* kTruthFormat = "iloc.truth/1";

/// Writes atomically. @throws std::runtime_error on I/O failure.
void WriteGroundTruth(const std::string& path, const GroundTruth& truth);

/// Reads and validates. @throws ParseError naming the file and field.
GroundTruth ReadGroundTruth(const std::string& path);

}  // namespace iloc
