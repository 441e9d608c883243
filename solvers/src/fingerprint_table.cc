#include "iloc/solvers/fingerprint_table.h"
#include "iloc/radio/path_loss.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>

namespace iloc {

bool FingerprintTableOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = "FingerprintTableOptions: " + what;
    return false;
  };
  if (!(std::isfinite(grid_m) && grid_m > 0)) return fail("grid_m must be finite and > 0");
  if (!(std::isfinite(margin_m) && margin_m >= 0)) return fail("margin_m must be finite and >= 0");
  if (!std::isfinite(min_rssi_dbm)) return fail("min_rssi_dbm must be finite");
  if (!(max_reading_age_s >= 0)) return fail("max_reading_age_s must be >= 0");
  return true;
}

double FingerprintGridValues(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, std::size_t aps,
                             const FingerprintTableOptions& o) {
  const double cols = std::ceil((hi.x() - lo.x() + 2 * o.margin_m) / o.grid_m);
  const double rows = std::ceil((hi.y() - lo.y() + 2 * o.margin_m) / o.grid_m);
  return cols * rows * static_cast<double>(aps);
}

RadioDataset MakeFingerprintTable(const MapBuildResult& r,
                                  const std::map<std::string, Session>& sessions,
                                  const FingerprintTableOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  RadioDataset t;
  t.name = "iloc build-map radio map";
  std::map<std::string, std::size_t> col;
  for (const MapAp& ap : r.map.aps) {
    col[ap.id] = t.ap_ids.size();
    t.ap_ids.push_back(ap.id);
    t.ap_xy.push_back(ap.xy_m);
  }
  const std::size_t n = t.ap_ids.size();
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (const RefinedTrack& tr : r.tracks) {
    for (const Eigen::Vector2d& p : tr.node_xy_m) {
      x0 = std::min(x0, p.x());
      y0 = std::min(y0, p.y());
      x1 = std::max(x1, p.x());
      y1 = std::max(y1, p.y());
    }
  }
  if (n == 0 || !(x0 <= x1)) return t;
  x0 -= o.margin_m;
  y0 -= o.margin_m;
  const double cols = std::ceil((x1 + o.margin_m - x0) / o.grid_m);
  const double rows = std::ceil((y1 + o.margin_m - y0) / o.grid_m);
  const double values = FingerprintGridValues({x0 + o.margin_m, y0 + o.margin_m}, {x1, y1}, n, o);
  if (!(values <= kMaxFingerprintValues) || !(cols * rows <= kMaxFingerprintCells)) {
    throw std::invalid_argument("radio map: " + std::to_string(cols * rows) + " cells x " +
                                std::to_string(n) +
                                " APs is more than 4e6 cells or 5e7 values: use a coarser grid");
  }
  const int nx = static_cast<int>(cols), ny = static_cast<int>(rows);
  auto centre = [&](int i, int j) {
    return Eigen::Vector2d(x0 + (i + 0.5) * o.grid_m, y0 + (j + 0.5) * o.grid_m);
  };
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) {
      RadioSample s;
      const Eigen::Vector2d c = centre(i, j);
      s.x_m = c.x();
      s.y_m = c.y();
      s.location = "grid:" + std::to_string(i) + "," + std::to_string(j);
      s.rssi_dbm.assign(n, kNotHeard);
      bool any = false;
      for (std::size_t a = 0; a < n; ++a) {
        const MapAp& ap = r.map.aps[a];
        const double v =
            PredictRssiDbm((c - ap.xy_m).norm(), ap.path_loss.a_dbm, ap.path_loss.gamma);
        if (v >= o.min_rssi_dbm) {
          s.rssi_dbm[a] = v;
          any = true;
        }
      }
      if (any) t.samples.push_back(std::move(s));
    }
  }
  // Empirical cells: mean RSSI (offset removed) of the readings taken there.
  struct Cell {
    std::vector<double> sum;
    std::vector<int> count;
  };
  std::map<std::pair<int, int>, Cell> cells;
  const TimeNs max_age = static_cast<TimeNs>(o.max_reading_age_s * kNsPerSecond);
  for (const RefinedTrack& tr : r.tracks) {
    const auto it = sessions.find(tr.id);
    if (it == sessions.end()) continue;
    const Session& s = it->second;
    const auto off = r.map.device_offsets_db.find(s.DeviceKey());
    const double offset = off == r.map.device_offsets_db.end() ? 0.0 : off->second;
    std::set<std::pair<std::string, TimeNs>> seen;  // cached repeats count once
    for (const WifiScan& w : s.scans) {
      for (const WifiReading& rd : w.readings) {
        const auto c = col.find(rd.bssid);
        const TimeNs heard = std::min(w.t_ns, rd.last_seen_t_ns);
        if (c == col.end() || w.t_ns - heard > max_age) continue;
        if (!seen.insert({rd.bssid, rd.last_seen_t_ns}).second) continue;
        if (heard < tr.node_t_ns.front() || heard > tr.node_t_ns.back()) continue;
        const Eigen::Vector2d p = tr.PositionAt(heard);  // where it was heard
        const std::pair<int, int> key{static_cast<int>(std::floor((p.x() - x0) / o.grid_m)),
                                      static_cast<int>(std::floor((p.y() - y0) / o.grid_m))};
        Cell& cell = cells[key];
        if (cell.sum.empty()) {
          cell.sum.assign(n, 0.0);
          cell.count.assign(n, 0);
        }
        cell.sum[c->second] += rd.rssi_dbm - offset;
        ++cell.count[c->second];
      }
    }
  }
  for (const auto& [key, cell] : cells) {
    RadioSample s;
    const Eigen::Vector2d c = centre(key.first, key.second);
    s.x_m = c.x();
    s.y_m = c.y();
    s.location = "walk:" + std::to_string(key.first) + "," + std::to_string(key.second);
    s.rssi_dbm.assign(n, kNotHeard);
    bool any = false;
    for (std::size_t a = 0; a < n; ++a) {
      if (cell.count[a] > 0) {
        s.rssi_dbm[a] = cell.sum[a] / cell.count[a];
        any = true;
      }
    }
    if (any) t.samples.push_back(std::move(s));
  }
  return t;
}

std::size_t AddFingerprintFixes(const Session& s, const RadioDataset& table, const Locator& locator,
                                const LandmarkMap& map, double sigma_m, Track* track,
                                double max_reading_age_s) {
  std::map<std::string, std::size_t> col;
  for (std::size_t i = 0; i < table.ap_ids.size(); ++i) col[table.ap_ids[i]] = i;
  const auto off = map.device_offsets_db.find(track->device);
  const double offset = off == map.device_offsets_db.end() ? 0.0 : off->second;
  const TimeNs max_age = static_cast<TimeNs>(max_reading_age_s * kNsPerSecond);
  std::size_t added = 0;
  const std::vector<TimeNs>& nodes = track->node_t_ns;
  for (const WifiScan& w : s.scans) {
    std::vector<double> rssi(table.ap_ids.size(), kNotHeard);
    bool any = false;
    double heard = 0;  // mean last-seen time, relative to the scan
    int n = 0;
    for (const WifiReading& r : w.readings) {
      const auto c = col.find(r.bssid);
      if (c == col.end() || w.t_ns - r.last_seen_t_ns > max_age) continue;
      rssi[c->second] = r.rssi_dbm - offset;
      heard += static_cast<double>(std::min(w.t_ns, r.last_seen_t_ns) - w.t_ns);
      ++n;
      any = true;
    }
    if (!any) continue;
    // The node nearest to when the readings were taken, within 1 s.
    const TimeNs at = w.t_ns + static_cast<TimeNs>(heard / n);
    const auto it = std::lower_bound(nodes.begin(), nodes.end(), at);
    std::size_t best = nodes.size();
    TimeNs gap = kNsPerSecond + 1;
    for (auto c : {it, it == nodes.begin() ? it : it - 1}) {
      if (c == nodes.end()) continue;
      const TimeNs g = std::abs(*c - at);
      if (g < gap) {
        gap = g;
        best = static_cast<std::size_t>(c - nodes.begin());
      }
    }
    if (best == nodes.size()) continue;
    const LocationEstimate e = locator.Locate(rssi);
    if (!e.valid) continue;
    track->fixes.push_back({static_cast<int>(best), Eigen::Vector2d(e.x_m, e.y_m), sigma_m});
    ++added;
  }
  return added;
}

}  // namespace iloc
