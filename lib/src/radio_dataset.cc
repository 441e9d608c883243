#include "iloc/radio/radio_dataset.h"

#include <unordered_map>

namespace iloc {

std::size_t RadioDataset::NumApsWithPositions() const {
  std::size_t n = 0;
  for (const auto& p : ap_xy) n += p.has_value();
  return n;
}

RadioDataset AlignAps(const RadioDataset& test, const RadioDataset& train) {
  std::unordered_map<std::string, int> index;
  for (std::size_t i = 0; i < train.ap_ids.size(); ++i) index[train.ap_ids[i]] = static_cast<int>(i);
  std::vector<int> to_train(test.ap_ids.size(), -1);
  for (std::size_t i = 0; i < test.ap_ids.size(); ++i) {
    auto it = index.find(test.ap_ids[i]);
    if (it != index.end()) to_train[i] = it->second;
  }
  RadioDataset out;
  out.name = test.name;
  out.ap_ids = train.ap_ids;
  out.ap_xy = train.ap_xy;
  out.has_floors = test.has_floors;
  out.has_buildings = test.has_buildings;
  out.samples.reserve(test.samples.size());
  for (const RadioSample& s : test.samples) {
    RadioSample r = s;
    r.rssi_dbm.assign(train.ap_ids.size(), kNotHeard);
    for (std::size_t i = 0; i < s.rssi_dbm.size(); ++i) {
      if (to_train[i] >= 0) r.rssi_dbm[to_train[i]] = s.rssi_dbm[i];
    }
    out.samples.push_back(std::move(r));
  }
  return out;
}

}  // namespace iloc
