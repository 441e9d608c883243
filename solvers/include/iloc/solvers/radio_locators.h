#pragma once
/// Building any locator by name from a training set, with the defaults
/// measured across the datasets (docs/radio.md). Shared by `iloc locate`
/// and library users.

#include <memory>
#include <string>

#include "iloc/radio/locators.h"

namespace iloc {

struct LocatorSpec {
  /// fingerprint | knn | wknn | ap-knn | lateration | lateration-avg |
  /// lateration-robust (lateration-avg is lateration; averaging the test
  /// scans is the caller's, see EvaluateLocator).
  std::string method = "wknn";
  int k = 0;       ///< 0: 10 for knn/wknn, 3 for ap-knn
  int n_aps = 4;   ///< lateration: the n loudest APs
  KnnOptions knn;  ///< knn/wknn settings (k and weighting set from the above)
};

/// The method names MakeLocator accepts.
std::vector<std::string> LocatorMethods();

/// Lateration fits one path-loss model per AP (Huber least squares, the
/// global model for APs with few readings) on `train`, and caps the model's
/// distances at 1.5 x the farthest training reading.
/// @throws std::invalid_argument for an unknown method, or a method that
/// needs AP positions when `train` has none.
std::unique_ptr<Locator> MakeLocator(const LocatorSpec& spec, const RadioDataset& train);

}  // namespace iloc
