#pragma once
/// Fitting the path-loss model to labelled readings (SPEC §3, thesis §4.2.2).
/// The least-squares fit with Ceres lives in iloc::solvers
/// (path_loss_fit_ls.h); this is the data and the thesis's brute force.

#include <string>
#include <vector>

#include "iloc/radio/path_loss.h"
#include "iloc/radio/radio_dataset.h"

namespace iloc {

/// One reading at a known distance from its AP.
struct RangeSample {
  int ap = 0;  ///< AP index in the dataset
  double distance_m = 0;
  double rssi_dbm = 0;
};

/// Every heard reading of an AP with a known position.
std::vector<RangeSample> RangeSamples(const RadioDataset& d);

/// Distance error (estimated - true, m) of a model on samples.
struct DistanceErrorStats {
  double mean_m = 0, sd_m = 0;
  std::size_t n = 0;
};
DistanceErrorStats DistanceErrors(const std::vector<RangeSample>& samples,
                                  const std::vector<PathLossParams>& per_ap,
                                  double max_range_m = 0);

struct PathLossFit {
  PathLossParams global;
  std::vector<PathLossParams> per_ap;  ///< empty unless fitted per AP
  double sigma_db = 0;                 ///< RMS of the RSSI residuals
  DistanceErrorStats distance;
  std::size_t samples = 0;
};

struct GridFitOptions {
  double gamma_min = 1.5, gamma_max = 6.0, gamma_step = 0.05;
  double a_min_dbm = -80, a_max_dbm = 0, a_step_db = 0.5;
  /// Readings whose estimated distance exceeds this are left out of the
  /// spread (the thesis's "maximum range delimiter"); 0 = none.
  double max_range_m = 0;
  /// The thesis stopped "as soon as the mean error started to increase" (its
  /// fit had a mean of 0.09 m): fits are only taken when the mean distance
  /// error stays within this (m). Without it the spread alone drifts to the
  /// grid's edge.
  double max_abs_mean_m = 0.5;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// The thesis's brute force: the (A, gamma) that minimises the spread (SD)
/// of the distance error. @throws std::invalid_argument with no samples or
/// invalid options.
PathLossFit FitPathLossGrid(const std::vector<RangeSample>& samples,
                            const GridFitOptions& options = {});

/// RMS of rssi - predicted over the samples.
double RssiResidualRms(const std::vector<RangeSample>& samples,
                       const std::vector<PathLossParams>& per_ap);

}  // namespace iloc
