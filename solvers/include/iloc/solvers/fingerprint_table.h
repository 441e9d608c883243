#pragma once
/// The fingerprint table (radio map) a refined map yields (SPEC §5): cells
/// on a grid whose RSSI is predicted by the map's path-loss model, plus the
/// empirical cells along the refined walks (the readings binned by where the
/// solver put the walker). Usable by every locator of radio/locators.h.

#include <map>
#include <string>

#include "iloc/core/session.h"
#include "iloc/radio/locators.h"
#include "iloc/radio/radio_dataset.h"
#include "iloc/solvers/map_builder.h"

namespace iloc {

struct FingerprintTableOptions {
  double grid_m = 2.0;          ///< cell size (m)
  double margin_m = 5.0;        ///< grid extends this far beyond the walks
  double min_rssi_dbm = -95.0;  ///< weaker predictions count as not heard
  /// Readings count once per (BSSID, last-seen), where they were heard.
  double max_reading_age_s = 5.0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Predicted cells ("grid:i,j") and empirical cells ("walk:i,j"), RSSI in the
/// reference device's scale (device offsets removed). AP positions are the
/// map's. `sessions` by id: the recordings behind `result.tracks` (cells
/// along the walks only for those given).
/// The predicted grid's size for walks within the box [lo, hi] (m): cells x
/// APs values, each a double. Above kMaxFingerprintValues (400 MB) the table
/// is refused: build-map checks it on the dead reckoning before solving.
constexpr double kMaxFingerprintValues = 5e7;
constexpr double kMaxFingerprintCells = 4e6;  ///< each a sample with a name, whatever the APs
double FingerprintGridValues(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, std::size_t aps,
                             const FingerprintTableOptions& options);

/// @throws std::invalid_argument for invalid options or a grid of more than
/// kMaxFingerprintCells cells or kMaxFingerprintValues values.
RadioDataset MakeFingerprintTable(const MapBuildResult& result,
                                  const std::map<std::string, Session>& sessions,
                                  const FingerprintTableOptions& options = {});

/// Adds a fix at every scan node of `track` (made from `session`) where
/// `locator` (built on `table`) finds a position: the scan's fresh readings
/// over the table's APs, with the map's device offset removed. Returns the
/// number of fixes added.
std::size_t AddFingerprintFixes(const Session& session, const RadioDataset& table,
                                const Locator& locator, const LandmarkMap& map, double sigma_m,
                                Track* track, double max_reading_age_s = 5.0);

}  // namespace iloc
