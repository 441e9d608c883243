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

/// Whether a data set's building and floor labels can be trusted, and why
/// not (TrustLabels).
struct LabelCheck {
  bool buildings_trusted = true, floors_trusted = true;
  std::vector<std::string> warnings;  ///< one per label set aside, with the counts
};

/// Checks the building and floor labels of `train` (and of `test` against
/// it) before they steer a locator, and sets aside those that cannot be
/// trusted: every sample's label of that kind becomes 0 in both sets (one
/// building, or one floor), has_buildings / has_floors false, so the
/// neighbours are chosen by position alone and no hit rate is scored.
/// - Labels that look like row numbers: more than half as many distinct
///   labels as distinct reference positions, and more than 5 of them (a
///   building or floor holds many reference points; an averaged file that
///   numbers its BuildingID row by row gives each its own).
/// - Labels the test set never matches: under half of the test samples
///   carry a label the training set has.
LabelCheck TrustLabels(RadioDataset* train, RadioDataset* test);

/// Re-expresses `test` over the APs of `train` (by id): readings of APs the
/// training set never saw are dropped, APs missing from `test` are not heard.
RadioDataset AlignAps(const RadioDataset& test, const RadioDataset& train);

}  // namespace iloc
