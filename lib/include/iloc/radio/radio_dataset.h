#pragma once
/// Labelled WiFi scans as the radio methods use them (SPEC §3): a fixed list
/// of APs, and per scan one RSSI per AP (NaN = not heard) with its true
/// position, floor and building.

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace iloc {

inline constexpr double kNotHeard = std::numeric_limits<double>::quiet_NaN();
inline bool Heard(double rssi_dbm) { return !std::isnan(rssi_dbm); }

struct RadioSample {
  double x_m = 0, y_m = 0;
  int floor = 0;
  int building = 0;
  /// Scans at one spot share a location id (for prototypes and averaging).
  std::string location;
  std::vector<double> rssi_dbm;  ///< one per AP of the dataset
};

struct RadioDataset {
  std::string name;
  std::vector<std::string> ap_ids;
  /// Per AP its position when known (map frame, m).
  std::vector<std::optional<Eigen::Vector2d>> ap_xy;
  std::vector<RadioSample> samples;
  bool has_floors = false, has_buildings = false;

  std::size_t NumAps() const { return ap_ids.size(); }
  std::size_t NumApsWithPositions() const;
};

/// Re-expresses `test` over the APs of `train` (by id): readings of APs the
/// training set never saw are dropped, APs missing from `test` are not heard.
RadioDataset AlignAps(const RadioDataset& test, const RadioDataset& train);

}  // namespace iloc
