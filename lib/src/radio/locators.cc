#include "iloc/radio/locators.h"
#include "iloc/radio/path_loss.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

#include <Eigen/SVD>

namespace iloc {

std::vector<int> LoudestWithPositions(const std::vector<double>& rssi,
                                      const std::vector<std::optional<Eigen::Vector2d>>& ap_xy) {
  std::vector<int> idx;
  for (std::size_t i = 0; i < rssi.size() && i < ap_xy.size(); ++i) {
    if (Heard(rssi[i]) && ap_xy[i].has_value()) idx.push_back(static_cast<int>(i));
  }
  std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return rssi[a] > rssi[b]; });
  return idx;
}

bool KnnOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "KnnOptions: " + what;
    return false;
  };
  if (k < 1) return fail("k must be at least 1");
  if (!(std::isfinite(weight_power) && weight_power >= 0)) {
    return fail("weight_power must be finite and >= 0");
  }
  if (!(std::isfinite(powed_exponent) && powed_exponent > 0)) {
    return fail("powed_exponent must be finite and > 0");
  }
  if (missing == MissingPolicy::kFixed && !(std::isfinite(missing_dbm) && missing_dbm < 0)) {
    return fail("missing_dbm must be finite and < 0 (with MissingPolicy::kFixed)");
  }
  return true;
}

KnnLocator::KnnLocator(const RadioDataset& train, const KnnOptions& options)
    : options_(options), num_aps_(static_cast<int>(train.ap_ids.size())) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const RadioMap map = BuildRadioMap(train);
  missing_ = MissingValue(map, options.missing, options.missing_dbm);
  std::map<std::string, int> locations;
  auto add = [&](const std::vector<double>& rssi, double x, double y, int floor, int building,
                 const std::string& location) {
    for (double v : rssi) table_.push_back(Represent(v));
    const int loc = locations.emplace(location, static_cast<int>(locations.size())).first->second;
    entries_.push_back({x, y, floor, building, loc});
  };
  if (options.on_prototypes) {
    for (const ReferencePoint& p : map.points) {
      add(p.mean_dbm, p.x_m, p.y_m, p.floor, p.building, p.location);
    }
  } else {
    for (const RadioSample& s : train.samples) {
      add(s.rssi_dbm, s.x_m, s.y_m, s.floor, s.building, s.location);
    }
  }
  if (entries_.empty()) throw std::invalid_argument("KnnLocator: empty training set");
}

float KnnLocator::Represent(double rssi) const {
  const double v = Heard(rssi) ? std::max(rssi, missing_) : missing_;
  if (options_.representation == RssiRepresentation::kDbm) {
    // Sorensen needs non-negative values: shift by the missing value.
    return static_cast<float>(options_.metric == SignalMetric::kSorensen ? v - missing_ : v);
  }
  return static_cast<float>(std::pow((v - missing_) / -missing_, options_.powed_exponent));
}

LocationEstimate KnnLocator::Locate(const std::vector<double>& rssi) const {
  LocationEstimate est;
  if (std::none_of(rssi.begin(), rssi.end(), Heard)) return est;
  std::vector<float> q(num_aps_);
  for (int a = 0; a < num_aps_; ++a) q[a] = Represent(rssi[a]);
  const std::size_t n = entries_.size();
  std::vector<std::pair<float, std::size_t>> d(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float* row = &table_[i * num_aps_];
    float s = 0, total = 0;
    switch (options_.metric) {
      case SignalMetric::kEuclidean:
        for (int a = 0; a < num_aps_; ++a) {
          const float diff = row[a] - q[a];
          s += diff * diff;
        }
        s = std::sqrt(s);
        break;
      case SignalMetric::kManhattan:
        for (int a = 0; a < num_aps_; ++a) s += std::abs(row[a] - q[a]);
        break;
      case SignalMetric::kSorensen:  // on non-negative representations
        for (int a = 0; a < num_aps_; ++a) {
          s += std::abs(row[a] - q[a]);
          total += row[a] + q[a];
        }
        s = total > 0 ? s / total : 0.0f;
        break;
    }
    d[i] = {s, i};
  }
  std::size_t k = std::min<std::size_t>(options_.k, n);
  // Sorted far enough to find k neighbours on the voted floor.
  const std::size_t depth = std::min(n, std::max<std::size_t>(50, 20 * k));
  if (options_.on_prototypes || !options_.distinct_locations) {
    std::partial_sort(d.begin(), d.begin() + depth, d.end());
  } else {
    // The k nearest distinct locations: sort, keep each location's first.
    std::sort(d.begin(), d.end());
    std::vector<char> seen(entries_.size(), 0);
    std::size_t kept = 0;
    for (std::size_t i = 0; i < n && kept < k; ++i) {
      const int loc = entries_[d[i].second].location;
      if (seen[loc]) continue;
      seen[loc] = 1;
      d[kept++] = d[i];
    }
    k = kept;
  }
  auto weight = [&](std::size_t j) {
    return options_.weighted
               ? 1.0 / std::pow(static_cast<double>(d[j].first) + 1e-6, options_.weight_power)
               : 1.0;
  };
  // Building, then floor, by weighted vote of the k neighbours.
  std::map<int, double> building_votes;
  for (std::size_t j = 0; j < k; ++j) building_votes[entries_[d[j].second].building] += weight(j);
  est.building =
      std::max_element(building_votes.begin(), building_votes.end(), [](auto& a, auto& b) {
        return a.second < b.second;
      })->first;
  std::map<int, double> floor_votes;
  for (std::size_t j = 0; j < k; ++j) {
    const Entry& e = entries_[d[j].second];
    if (e.building == est.building) floor_votes[e.floor] += weight(j);
  }
  est.floor = std::max_element(floor_votes.begin(), floor_votes.end(), [](auto& a, auto& b) {
                return a.second < b.second;
              })->first;
  // The position from the k nearest on the voted building and floor.
  double wsum = 0;
  std::size_t used = 0;
  const std::size_t searched = options_.on_prototypes || !options_.distinct_locations ? depth : k;
  for (std::size_t j = 0; j < searched && used < k; ++j) {
    const Entry& e = entries_[d[j].second];
    if (e.building != est.building || e.floor != est.floor) continue;
    const double w = weight(j);
    est.x_m += w * e.x;
    est.y_m += w * e.y;
    wsum += w;
    ++used;
  }
  est.x_m /= wsum;
  est.y_m /= wsum;
  est.classified = true;
  est.valid = true;
  return est;
}

ApKnnLocator::ApKnnLocator(std::vector<std::optional<Eigen::Vector2d>> ap_xy, int k)
    : ap_xy_(std::move(ap_xy)), k_(k) {
  if (k < 1) throw std::invalid_argument("ApKnnLocator: k must be >= 1");
}

LocationEstimate ApKnnLocator::Locate(const std::vector<double>& rssi) const {
  LocationEstimate est;
  const std::vector<int> loud = LoudestWithPositions(rssi, ap_xy_);
  const std::size_t k = std::min<std::size_t>(k_, loud.size());
  if (k == 0) return est;
  for (std::size_t j = 0; j < k; ++j) {
    est.x_m += ap_xy_[loud[j]]->x() / k;
    est.y_m += ap_xy_[loud[j]]->y() / k;
  }
  est.valid = true;
  return est;
}

LinearLaterationLocator::LinearLaterationLocator(std::vector<std::optional<Eigen::Vector2d>> ap_xy,
                                                 std::vector<PathLossParams> params, int n,
                                                 double max_distance_m)
    : ap_xy_(std::move(ap_xy)), params_(std::move(params)), n_(n), max_distance_m_(max_distance_m) {
  if (n < 3) throw std::invalid_argument("LinearLaterationLocator: n must be >= 3");
  if (params_.size() == 1) params_.resize(ap_xy_.size(), params_[0]);
  if (params_.size() != ap_xy_.size()) {
    throw std::invalid_argument("LinearLaterationLocator: one path-loss model, or one per AP");
  }
}

double LinearLaterationLocator::Distance(const std::vector<double>& rssi, int ap) const {
  return std::min(max_distance_m_, DistanceFromRssiM(rssi[ap], params_[ap]));
}

LocationEstimate LinearLaterationLocator::Locate(const std::vector<double>& rssi) const {
  const std::vector<int> loud = LoudestWithPositions(rssi, ap_xy_);
  const std::size_t m = std::min<std::size_t>(n_, loud.size());
  if (m < 3) return ApKnnLocator(ap_xy_, 3).Locate(rssi);
  // Relative to the loudest AP (index 0): for i = 1..m-1,
  // 2 (x_i - x_0) x + 2 (y_i - y_0) y = d_0^2 - d_i^2 + |p_i|^2 - |p_0|^2.
  const Eigen::Vector2d p0 = *ap_xy_[loud[0]];
  const double d0 = Distance(rssi, loud[0]);
  Eigen::MatrixXd H(m - 1, 2);
  Eigen::VectorXd b(m - 1);
  for (std::size_t i = 1; i < m; ++i) {
    const Eigen::Vector2d pi = *ap_xy_[loud[i]];
    const double di = Distance(rssi, loud[i]);
    H.row(i - 1) = 2.0 * (pi - p0).transpose();
    b(i - 1) = d0 * d0 - di * di + pi.squaredNorm() - p0.squaredNorm();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(H, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  if (sv.size() < 2 || sv(1) < 1e-6 * std::max(1.0, sv(0))) {
    return ApKnnLocator(ap_xy_, 3).Locate(rssi);  // collinear APs
  }
  const Eigen::Vector2d x = svd.solve(b);
  // An ill-conditioned system can put the answer far outside every circle:
  // then the centroid of the loudest APs is the better guess.
  if (!x.allFinite() ||
      (x - p0).norm() >
          std::max(d0, 1.0) + (std::isfinite(max_distance_m_) ? max_distance_m_ : 1e9)) {
    return ApKnnLocator(ap_xy_, 3).Locate(rssi);
  }
  LocationEstimate est;
  est.x_m = x.x();
  est.y_m = x.y();
  est.valid = x.allFinite();
  return est;
}

}  // namespace iloc
