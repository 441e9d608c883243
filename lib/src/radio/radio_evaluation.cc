#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>

#include "iloc/radio/evaluation.h"

namespace iloc {

std::vector<double> MeanRssi(const std::vector<const std::vector<double>*>& scans) {
  if (scans.empty()) return {};
  const std::size_t n = scans.front()->size();
  std::vector<double> sum(n, 0.0);
  std::vector<int> count(n, 0);
  for (const auto* s : scans) {
    for (std::size_t a = 0; a < n; ++a) {
      if (Heard((*s)[a])) {
        sum[a] += (*s)[a];
        ++count[a];
      }
    }
  }
  for (std::size_t a = 0; a < n; ++a) sum[a] = count[a] > 0 ? sum[a] / count[a] : kNotHeard;
  return sum;
}

std::vector<LocateRecord> EvaluateLocator(const Locator& locator, const RadioDataset& test,
                                          bool average) {
  std::vector<LocateRecord> out;
  auto record = [&](const RadioSample& s, const std::vector<double>& rssi) {
    LocateRecord r;
    r.location = s.location;
    r.true_x_m = s.x_m;
    r.true_y_m = s.y_m;
    r.true_floor = s.floor;
    r.true_building = s.building;
    r.estimate = locator.Locate(rssi);
    r.error_m = r.estimate.valid ? std::hypot(r.estimate.x_m - s.x_m, r.estimate.y_m - s.y_m)
                                 : std::nan("");
    out.push_back(r);
  };
  if (!average) {
    for (const RadioSample& s : test.samples) record(s, s.rssi_dbm);
    return out;
  }
  std::map<std::string, std::vector<const RadioSample*>> groups;
  std::vector<std::string> order;
  for (const RadioSample& s : test.samples) {
    auto& g = groups[s.location];
    if (g.empty()) order.push_back(s.location);
    g.push_back(&s);
  }
  for (const std::string& loc : order) {
    std::vector<const std::vector<double>*> scans;
    for (const RadioSample* s : groups[loc]) scans.push_back(&s->rssi_dbm);
    record(*groups[loc].front(), MeanRssi(scans));
  }
  return out;
}

ErrorSummary Summarise(const std::vector<LocateRecord>& records, bool has_buildings,
                       bool has_floors) {
  ErrorSummary s;
  std::vector<double> e;
  std::size_t building_hits = 0, floor_hits = 0;
  bool classified = !records.empty();
  for (const LocateRecord& r : records) {
    classified = classified && (!r.estimate.valid || r.estimate.classified);
    // An estimate with nothing to go on counts as a miss at infinity: it
    // is not dropped from the statistics silently.
    e.push_back(std::isnan(r.error_m) ? std::numeric_limits<double>::infinity() : r.error_m);
    building_hits += r.estimate.valid && r.estimate.building == r.true_building;
    floor_hits += r.estimate.valid && r.estimate.building == r.true_building &&
                  r.estimate.floor == r.true_floor;
  }
  s.n = e.size();
  if (e.empty()) return s;
  std::sort(e.begin(), e.end());
  const std::size_t n = e.size();
  s.median_m = n % 2 ? e[n / 2] : 0.5 * (e[n / 2 - 1] + e[n / 2]);
  s.p90_m = e[std::min(n - 1, static_cast<std::size_t>(std::ceil(0.9 * n)) - 1)];
  double sum = 0, sum2 = 0;
  for (double v : e) {
    sum += v;
    sum2 += v * v;
  }
  s.mean_m = sum / n;
  s.sd_m = std::sqrt(std::max(0.0, sum2 / n - s.mean_m * s.mean_m));
  for (int r = 0; r <= 10; ++r) {
    s.within_pct[r] =
        100.0 * static_cast<double>(std::upper_bound(e.begin(), e.end(), r + 1e-9) - e.begin()) / n;
  }
  // Hit rates only for locators that classify (KNN); not for lateration.
  if (has_buildings && classified) s.building_hit_pct = 100.0 * building_hits / n;
  if (has_floors && classified) s.floor_hit_pct = 100.0 * floor_hits / n;
  return s;
}

RadioDataset SelectAps(const RadioDataset& d, const std::vector<int>& aps) {
  RadioDataset out;
  out.name = d.name;
  out.has_floors = d.has_floors;
  out.has_buildings = d.has_buildings;
  for (int a : aps) {
    out.ap_ids.push_back(d.ap_ids[a]);
    out.ap_xy.push_back(d.ap_xy[a]);
  }
  out.samples.reserve(d.samples.size());
  for (const RadioSample& s : d.samples) {
    RadioSample r = s;
    r.rssi_dbm.clear();
    for (int a : aps) r.rssi_dbm.push_back(s.rssi_dbm[a]);
    out.samples.push_back(std::move(r));
  }
  return out;
}

std::vector<double> ErrorByApCount(
    const RadioDataset& train, const RadioDataset& test, int repeats, unsigned seed,
    const std::function<std::unique_ptr<Locator>(const RadioDataset&)>& make, bool average) {
  std::mt19937 rng(seed);
  const int n_aps = static_cast<int>(train.ap_ids.size());
  std::vector<double> mean_error(n_aps + 1, std::nan(""));
  std::vector<int> all(n_aps);
  std::iota(all.begin(), all.end(), 0);
  for (int n = 1; n <= n_aps; ++n) {
    double sum = 0;
    int count = 0;
    for (int r = 0; r < (n == n_aps ? 1 : repeats); ++r) {
      std::shuffle(all.begin(), all.end(), rng);
      std::vector<int> subset(all.begin(), all.begin() + n);
      std::sort(subset.begin(), subset.end());
      const RadioDataset tr = SelectAps(train, subset);
      const RadioDataset te = SelectAps(test, subset);
      const auto locator = make(tr);
      for (const LocateRecord& rec : EvaluateLocator(*locator, te, average)) {
        if (std::isnan(rec.error_m)) continue;
        sum += rec.error_m;
        ++count;
      }
    }
    mean_error[n] = count > 0 ? sum / count : std::nan("");
  }
  return mean_error;
}

}  // namespace iloc
