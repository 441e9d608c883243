#include "iloc/radio/radio_dataset.h"

#include <cmath>
#include <set>
#include <unordered_map>
#include <utility>

namespace iloc {

std::size_t RadioDataset::NumApsWithPositions() const {
  std::size_t n = 0;
  for (const auto& p : ap_xy) n += p.has_value();
  return n;
}

RadioDataset AlignAps(const RadioDataset& test, const RadioDataset& train) {
  std::unordered_map<std::string, int> index;
  for (std::size_t i = 0; i < train.ap_ids.size(); ++i)
    index[train.ap_ids[i]] = static_cast<int>(i);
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

namespace {

// The label of kind `building` (else floor) of a sample.
int& Label(RadioSample& s, bool building) { return building ? s.building : s.floor; }

// Why the labels of one kind cannot be trusted, or "".
std::string Distrust(RadioDataset& train, const RadioDataset* test, bool building) {
  const char* what = building ? "building" : "floor";
  std::set<int> labels;
  std::set<std::pair<long long, long long>> positions;  // to the centimetre
  for (RadioSample& s : train.samples) {
    labels.insert(Label(s, building));
    positions.insert({std::llround(s.x_m * 100), std::llround(s.y_m * 100)});
  }
  if (labels.size() > 5 && 2 * labels.size() > positions.size()) {
    return std::to_string(labels.size()) + " distinct " + what + " labels for " +
           std::to_string(positions.size()) + " reference positions in " + train.name +
           ": they look like row numbers, not " + what + "s";
  }
  if (test != nullptr && !test->samples.empty() &&
      (building ? test->has_buildings : test->has_floors)) {
    std::size_t matched = 0;
    for (const RadioSample& s : test->samples) {
      matched += labels.count(building ? s.building : s.floor);
    }
    if (2 * matched < test->samples.size()) {
      return std::to_string(test->samples.size() - matched) + " of " +
             std::to_string(test->samples.size()) + " test samples (" + test->name + ") carry a " +
             what + " label the training set (" + train.name + ") never has";
    }
  }
  return "";
}

// Every sample's label of that kind set to 0 (the location ids that begin
// with the building, "B/F/xy", follow).
void SetAside(RadioDataset* d, bool building) {
  if (d == nullptr) return;
  for (RadioSample& s : d->samples) {
    int& label = Label(s, building);
    // "B/F/xy": the label's field becomes 0 (the first field for a
    // building, the second for a floor).
    const std::size_t first = s.location.find('/');
    const std::size_t begin = building ? 0 : first + 1;
    const std::size_t end =
        building ? first : (first == std::string::npos ? first : s.location.find('/', first + 1));
    if (first != std::string::npos && end != std::string::npos &&
        s.location.compare(begin, end - begin, std::to_string(label)) == 0) {
      s.location.replace(begin, end - begin, "0");
    }
    label = 0;
  }
  (building ? d->has_buildings : d->has_floors) = false;
}

}  // namespace

LabelCheck TrustLabels(RadioDataset* train, RadioDataset* test) {
  LabelCheck check;
  for (const bool building : {true, false}) {
    if (!(building ? train->has_buildings : train->has_floors)) continue;
    const std::string why = Distrust(*train, test, building);
    if (why.empty()) continue;
    (building ? check.buildings_trusted : check.floors_trusted) = false;
    check.warnings.push_back(why + std::string("; the ") + (building ? "building" : "floor") +
                             " labels are set aside: neighbours by position alone, no " +
                             (building ? "building" : "floor") + " hit rate");
    SetAside(train, building);
    SetAside(test, building);
  }
  return check;
}

}  // namespace iloc
