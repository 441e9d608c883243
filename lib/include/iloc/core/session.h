#pragma once
/// A Session is one recording: one device carried by one walker on one floor
/// (SPEC §6). Ground truth is kept apart, in ground_truth.h.

#include <string>
#include <vector>

#include "iloc/core/imu.h"
#include "iloc/core/time.h"
#include "iloc/core/wifi.h"

namespace iloc {

/// A location the walker marked: the tracking app's button press at a known
/// point (thesis), an ILC waypoint. Map frame (m).
struct MarkedLocation {
  TimeNs t_ns = 0;
  double x_m = 0.0;
  double y_m = 0.0;
};

/// The phone that recorded a session. RSSI offsets between devices are
/// estimated per `id`.
struct DeviceInfo {
  std::string id;     ///< stable identifier, e.g. "OPPO PBCM10" or "sim-dev-2"
  std::string model;  ///< human-readable model name
};

/// One recording. The streams are sorted by time; `imu` is strictly
/// increasing in t_ns.
struct Session {
  std::string id;  ///< unique within a data set (ILC: the trace id)
  DeviceInfo device;
  std::string building;  ///< site / building name; may be empty
  std::string floor;     ///< floor name, e.g. "F3"; may be empty
  std::string source;    ///< provenance, e.g. "ilc:5dd38ffd....txt"
  std::vector<ImuSample> imu;
  std::vector<WifiScan> scans;
  std::vector<MarkedLocation> marks;

  bool empty() const { return imu.empty() && scans.empty() && marks.empty(); }
  /// First and last timestamp over all streams (0, 0 when empty).
  TimeNs StartTime() const;
  TimeNs EndTime() const;
  /// Total number of WiFi readings over all scans.
  std::size_t NumReadings() const;
  /// The key of this session's phone in a map's device offsets: its id, or
  /// "unknown" when it has none.
  std::string DeviceKey() const { return device.id.empty() ? "unknown" : device.id; }
};

}  // namespace iloc
