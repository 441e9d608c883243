#pragma once
// The per-record rules of iloc.session/1, shared by the reader and by
// ValidateSession (the writer). Each returns "" when the record is valid and
// otherwise a message naming the field.

#include <string>

#include "iloc/core/imu.h"
#include "iloc/core/session.h"
#include "iloc/core/wifi.h"

namespace iloc::internal {

/// RSSI values outside this range (dBm) are not physical readings.
constexpr double kMinRssiDbm = -150.0;
constexpr double kMaxRssiDbm = 20.0;

std::string CheckImuSample(const ImuSample& sample);
std::string CheckScan(const WifiScan& scan);
/// A session id names files (build-map writes trajectories/ID.csv): not
/// empty, at most 200 bytes, printable, no '/' or '\\', not "." or "..".
std::string CheckSessionId(const std::string& id);
/// Marked locations lie within kMaxCoordinateM of the origin (m).
constexpr double kMaxCoordinateM = 1e6;
std::string CheckMark(const MarkedLocation& mark);

}  // namespace iloc::internal
