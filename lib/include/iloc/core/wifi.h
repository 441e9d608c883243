#pragma once
/// WiFi scans (SPEC §3).

#include <string>
#include <vector>

#include "iloc/core/time.h"

namespace iloc {

/// One access point heard in one scan.
struct WifiReading {
  /// The AP's MAC address, lower case, "aa:bb:cc:dd:ee:ff" for real data.
  /// It is the landmark's identity everywhere in iloc.
  std::string bssid;
  /// Network name; may be empty (hidden networks).
  std::string ssid;
  /// Received signal strength (dBm).
  double rssi_dbm = 0.0;
  /// Channel centre frequency (MHz); 0 when unknown.
  int freq_mhz = 0;
  /// When the phone last actually heard this AP. Android reports cached
  /// entries: a reading whose last_seen_t_ns is well before the scan's t_ns
  /// is stale. Equal to the scan time when the recording does not say.
  TimeNs last_seen_t_ns = 0;
};

/// The readings the phone returned at one time. A BSSID occurs at most once.
struct WifiScan {
  TimeNs t_ns = 0;
  std::vector<WifiReading> readings;
};

}  // namespace iloc
