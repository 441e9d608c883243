#pragma once
// The per-record rules of iloc.session/1, shared by the reader and by
// ValidateSession (the writer). Each returns "" when the record is valid and
// otherwise a message naming the field.

#include <string>

#include "iloc/core/imu.h"
#include "iloc/core/wifi.h"

namespace iloc::internal {

/// RSSI values outside this range (dBm) are not physical readings.
constexpr double kMinRssiDbm = -150.0;
constexpr double kMaxRssiDbm = 20.0;

std::string CheckImuSample(const ImuSample& sample);
std::string CheckScan(const WifiScan& scan);

}  // namespace iloc::internal
