#pragma once
/// The radio map (fingerprint table, SPEC §3, thesis §3.2.1): reference
/// points with position, floor and building, and per AP the mean, spread
/// and count of the RSSI heard there.

#include <string>
#include <vector>

#include "iloc/radio/radio_dataset.h"

namespace iloc {

/// What stands for an AP not heard when comparing fingerprints.
enum class MissingPolicy {
  kWeakestSeen,  ///< the thesis's rule: the weakest RSSI in the training data
  kFixed,        ///< a fixed value (`missing_dbm`, e.g. -105)
};

struct ReferencePoint {
  double x_m = 0, y_m = 0;
  int floor = 0, building = 0;
  std::string location;
  std::vector<double> mean_dbm;  ///< NaN where never heard
  std::vector<double> sd_db;
  std::vector<int> count;
  int scans = 0;
};

struct RadioMap {
  std::vector<std::string> ap_ids;
  std::vector<ReferencePoint> points;
  double weakest_dbm = -100;  ///< the weakest RSSI in the data it was built from
};

/// Groups the samples by location (one reference point per location id, at
/// the mean of their positions).
RadioMap BuildRadioMap(const RadioDataset& train);

/// The value used for "not heard" under a policy.
double MissingValue(const RadioMap& map, MissingPolicy policy, double missing_dbm);

}  // namespace iloc
