#pragma once
/// Locators behind one interface (SPEC §3, thesis §3.2): fingerprinting
/// (nearest prototype), fingerprint KNN and weighted KNN, the thesis's
/// K-loudest-AP centroid ("ap-knn"), and circular lateration by linear least
/// squares on the n loudest APs (eqs. 3.2.2-3.2.6). The robust nonlinear
/// lateration lives in iloc::solvers (it needs Ceres).

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/radio/path_loss.h"
#include "iloc/radio/radio_dataset.h"
#include "iloc/radio/radio_map.h"

namespace iloc {

struct LocationEstimate {
  double x_m = 0, y_m = 0;
  int floor = 0, building = 0;
  bool classified = false;  ///< floor and building were estimated
  bool valid = false;       ///< false: nothing to go on (no AP heard)
};

class Locator {
 public:
  virtual ~Locator() = default;
  /// One scan (or the per-AP mean of several at one spot), RSSI per AP of
  /// the training set, NaN = not heard.
  virtual LocationEstimate Locate(const std::vector<double>& rssi_dbm) const = 0;
};

/// How RSSI values are compared (Torres-Sospedra et al. 2015): raw dBm, or
/// "powed": ((rssi - missing) / -missing)^e, which stretches the strong
/// readings (the informative ones) and squeezes the weak.
enum class RssiRepresentation { kDbm, kPowed };
enum class SignalMetric { kEuclidean, kManhattan, kSorensen };

/// Defaults: the best measured across UJIIndoorLoc, SODIndoorLoc,
/// Mannheim and Feng (docs/radio.md).
struct KnnOptions {
  int k = 10;
  RssiRepresentation representation = RssiRepresentation::kPowed;
  SignalMetric metric = SignalMetric::kSorensen;
  bool weighted = true;  ///< weights 1 / (signal distance + 1e-6)^weight_power
  double weight_power = 1.0;
  double powed_exponent = 2.718281828459045;  ///< beta of the powed representation
  bool on_prototypes = false;                 ///< compare with reference-point means, or every scan
  /// With scans: the k nearest distinct locations (a spot's best scan), so
  /// that the scans of one spot do not fill all k places.
  bool distinct_locations = false;
  MissingPolicy missing = MissingPolicy::kFixed;
  double missing_dbm = -105;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Fingerprint KNN in signal space (Euclidean over all APs, not heard =
/// the missing value). k = 1 on prototypes is the thesis's fingerprinting.
/// With buildings and floors: the building, then the floor, by a vote of
/// the k neighbours; the position from the neighbours in that floor.
class KnnLocator : public Locator {
 public:
  /// @throws std::invalid_argument for invalid options or an empty training
  /// set.
  KnnLocator(const RadioDataset& train, const KnnOptions& options);
  LocationEstimate Locate(const std::vector<double>& rssi_dbm) const override;

 private:
  float Represent(double rssi_dbm) const;
  KnnOptions options_;
  double missing_;
  int num_aps_;
  std::vector<float> table_;  // row-major: entries x APs, missing filled
  struct Entry {
    double x, y;
    int floor, building;
    int location;  // index of the location id
  };
  std::vector<Entry> entries_;
};

/// The thesis's KNN (§3.2.2): the mean of the positions of the k loudest
/// heard APs with known positions.
class ApKnnLocator : public Locator {
 public:
  ApKnnLocator(std::vector<std::optional<Eigen::Vector2d>> ap_xy, int k);
  LocationEstimate Locate(const std::vector<double>& rssi_dbm) const override;

 private:
  std::vector<std::optional<Eigen::Vector2d>> ap_xy_;
  int k_;
};

/// Circular lateration, linear least squares relative to the loudest AP
/// (eqs. 3.2.2-3.2.6) on the n loudest heard APs with positions; distances
/// from the path-loss model (one global, or one per AP). Fewer than three
/// such APs, or a degenerate geometry: the ap-knn centroid of what is heard.
class LinearLaterationLocator : public Locator {
 public:
  /// `max_distance_m` caps the distances from the model: a weak reading
  /// with a small fitted gamma would otherwise put an AP kilometres away.
  LinearLaterationLocator(std::vector<std::optional<Eigen::Vector2d>> ap_xy,
                          std::vector<PathLossParams> params, int n,
                          double max_distance_m = std::numeric_limits<double>::infinity());
  LocationEstimate Locate(const std::vector<double>& rssi_dbm) const override;

 private:
  double Distance(const std::vector<double>& rssi, int ap) const;
  std::vector<std::optional<Eigen::Vector2d>> ap_xy_;
  std::vector<PathLossParams> params_;  // one per AP
  int n_;
  double max_distance_m_;
};

/// The indices of the heard APs with positions, loudest first.
std::vector<int> LoudestWithPositions(const std::vector<double>& rssi_dbm,
                                      const std::vector<std::optional<Eigen::Vector2d>>& ap_xy);

}  // namespace iloc
