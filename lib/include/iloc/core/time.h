#pragma once
/// Timestamps (SPEC §1).
///
/// Every timestamp in iloc is a `TimeNs`: a signed 64-bit count of nanoseconds.
/// For imported recordings the epoch is the Unix epoch (ILC path files give
/// Unix milliseconds, which become `ms * 1'000'000`). Simulated sessions use an
/// arbitrary epoch (the simulator starts at 0). Only differences between
/// timestamps of the same recording carry meaning; int64 nanoseconds keep
/// sub-microsecond resolution for about 292 years either side of the epoch,
/// which a double in seconds would not at Unix-epoch magnitudes.

#include <cstdint>

namespace iloc {

/// Nanoseconds since the recording's epoch (Unix epoch for real data).
using TimeNs = std::int64_t;

constexpr TimeNs kNsPerSecond = 1'000'000'000;
constexpr TimeNs kNsPerMillisecond = 1'000'000;

/// Converts a timestamp or a duration to seconds.
constexpr double NsToSeconds(TimeNs t_ns) { return static_cast<double>(t_ns) * 1e-9; }

/// Converts seconds to the nearest nanosecond.
constexpr TimeNs SecondsToNs(double t_s) {
  return static_cast<TimeNs>(t_s * 1e9 + (t_s >= 0 ? 0.5 : -0.5));
}

}  // namespace iloc
