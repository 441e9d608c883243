#pragma once
/// Scoring locators (SPEC §3, thesis §4.2): mean, median and p90 error,
/// the share within 0, 1, ..., 10 m (Table 4.3), building and floor hit
/// rates, accuracy against the number of APs (Fig. 4.9), and per-location
/// errors (Fig. 4.11).

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "iloc/radio/locators.h"

namespace iloc {

struct LocateRecord {
  std::string location;
  double true_x_m = 0, true_y_m = 0;
  int true_floor = 0, true_building = 0;
  LocationEstimate estimate;
  double error_m = 0;
};

struct ErrorSummary {
  std::size_t n = 0;
  double mean_m = 0, median_m = 0, p90_m = 0, sd_m = 0;
  std::array<double, 11> within_pct{};               ///< % with error <= 0, 1, ..., 10 m
  double building_hit_pct = -1, floor_hit_pct = -1;  ///< -1: not applicable
};

/// Locates every test sample (or, with `average_per_location`, the per-AP
/// mean RSSI of each location's scans, one estimate per location).
std::vector<LocateRecord> EvaluateLocator(const Locator& locator, const RadioDataset& test,
                                          bool average_per_location);

ErrorSummary Summarise(const std::vector<LocateRecord>& records, bool has_buildings,
                       bool has_floors);

/// The per-AP mean of the heard readings of several scans (NaN where none).
std::vector<double> MeanRssi(const std::vector<const std::vector<double>*>& scans);

/// Mean error using random subsets of `n` APs (repeated `repeats` times,
/// seeded), for n = 1 .. number of APs: the thesis's Fig. 4.9. `make` builds
/// a locator from a training set restricted to the subset.
std::vector<double> ErrorByApCount(
    const RadioDataset& train, const RadioDataset& test, int repeats, unsigned seed,
    const std::function<std::unique_ptr<Locator>(const RadioDataset&)>& make,
    bool average_per_location);

/// Restricts a dataset to the given AP columns.
RadioDataset SelectAps(const RadioDataset& d, const std::vector<int>& aps);

}  // namespace iloc
