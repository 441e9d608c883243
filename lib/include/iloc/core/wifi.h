#pragma once
/// WiFi scans (SPEC §3).

#include <cctype>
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

/// A BSSID as iloc keys it: a MAC address (six hex pairs joined by ':' or
/// '-') comes out lower case and ':'-joined, so "AA-BB-CC-00-11-22" and
/// "aa:bb:cc:00:11:22" are one AP; any other identity is kept as it is.
inline std::string NormalizedBssid(std::string id) {
  if (id.size() != 17) return id;
  for (std::size_t i = 0; i < 17; ++i) {
    const unsigned char c = static_cast<unsigned char>(id[i]);
    if (i % 3 == 2 ? (c != ':' && c != '-') : !std::isxdigit(c)) return id;
  }
  for (std::size_t i = 0; i < 17; ++i) {
    id[i] = i % 3 == 2 ? ':' : static_cast<char>(std::tolower(static_cast<unsigned char>(id[i])));
  }
  return id;
}

/// The readings the phone returned at one time. A BSSID occurs at most once.
struct WifiScan {
  TimeNs t_ns = 0;
  std::vector<WifiReading> readings;
};

/// A reading heard at most 1 s before its scan completed: the filters and
/// the particles read only these (an older one is Android's cache repeating
/// an old spot; the offline solver has its own, longer, age limit:
/// TrackFromSessionOptions::max_reading_age_s).
inline bool IsFreshReading(const WifiScan& scan, const WifiReading& reading) {
  return scan.t_ns - reading.last_seen_t_ns <= kNsPerSecond;
}

}  // namespace iloc
