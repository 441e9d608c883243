#include "iloc/radio/radio_map.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace iloc {

RadioMap BuildRadioMap(const RadioDataset& train) {
  RadioMap map;
  map.ap_ids = train.ap_ids;
  const std::size_t n_aps = train.ap_ids.size();
  std::map<std::string, std::size_t> index;
  std::vector<std::vector<double>> sum2;
  double weakest = 0;
  bool any = false;
  for (const RadioSample& s : train.samples) {
    auto [it, inserted] = index.emplace(s.location, map.points.size());
    if (inserted) {
      ReferencePoint p;
      p.floor = s.floor;
      p.building = s.building;
      p.location = s.location;
      p.mean_dbm.assign(n_aps, 0.0);
      p.sd_db.assign(n_aps, 0.0);
      p.count.assign(n_aps, 0);
      map.points.push_back(std::move(p));
      sum2.emplace_back(n_aps, 0.0);
    }
    ReferencePoint& p = map.points[it->second];
    p.x_m += s.x_m;
    p.y_m += s.y_m;
    ++p.scans;
    for (std::size_t a = 0; a < n_aps; ++a) {
      const double v = s.rssi_dbm[a];
      if (!Heard(v)) continue;
      p.mean_dbm[a] += v;
      sum2[it->second][a] += v * v;
      ++p.count[a];
      weakest = any ? std::min(weakest, v) : v;
      any = true;
    }
  }
  for (std::size_t i = 0; i < map.points.size(); ++i) {
    ReferencePoint& p = map.points[i];
    p.x_m /= p.scans;
    p.y_m /= p.scans;
    for (std::size_t a = 0; a < n_aps; ++a) {
      if (p.count[a] == 0) {
        p.mean_dbm[a] = kNotHeard;
        continue;
      }
      const double m = p.mean_dbm[a] / p.count[a];
      p.mean_dbm[a] = m;
      p.sd_db[a] = std::sqrt(std::max(0.0, sum2[i][a] / p.count[a] - m * m));
    }
  }
  map.weakest_dbm = any ? weakest : -100.0;
  return map;
}

double MissingValue(const RadioMap& map, MissingPolicy policy, double missing_dbm) {
  return policy == MissingPolicy::kWeakestSeen ? map.weakest_dbm : missing_dbm;
}

}  // namespace iloc
