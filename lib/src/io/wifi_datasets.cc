#include "iloc/io/wifi_datasets.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "iloc/core/errors.h"
#include "iloc/core/wifi.h"
#include "iloc/io/atomic_file.h"
#include "text_lines.h"

namespace iloc {
namespace {

namespace fs = std::filesystem;

// Calls fn(line_no, line) for each non-empty line.
template <typename Fn>
void ForEachLine(const std::string& text, Fn fn) {
  internal::ForEachLine(text, [&](std::size_t line_no, std::string_view line) {
    if (!line.empty()) fn(line_no, line);
  });
}

std::vector<std::string_view> Split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  internal::SplitFields(s, sep, " \"", &out);
  return out;
}

double Number(std::string_view s, const std::string& path, std::size_t line,
              const std::string& what) {
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) {
    throw ParseError(path, line, what + ": '" + std::string(s) + "' is not a finite number");
  }
  return v;
}

int Column(const std::vector<std::string_view>& header, std::string_view name,
           const std::string& path) {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return static_cast<int>(i);
  }
  throw ParseError(path, 1, "no column '" + std::string(name) + "' in the header");
}

std::string Key(double x, double y) {
  std::ostringstream k;
  k.precision(10);
  k << x << "," << y;
  return k.str();
}

// Fingerprint CSVs with AP columns first (UJI, SOD).
RadioDataset ReadApColumnsCsv(const std::string& path, const std::string& ap_prefix,
                              const char* x_col, const char* y_col, const char* floor_col,
                              const char* building_col, bool (*missing)(double)) {
  const std::string text = ReadFileToString(path);
  RadioDataset d;
  d.name = fs::path(path).stem().string();
  std::vector<std::string_view> header;
  int ix = -1, iy = -1, ifloor = -1, ibuilding = -1;
  std::size_t n_aps = 0;
  ForEachLine(text, [&](std::size_t line, std::string_view s) {
    const std::vector<std::string_view> f = Split(s, ',');
    if (header.empty()) {
      header = f;
      while (n_aps < header.size() && header[n_aps].substr(0, ap_prefix.size()) == ap_prefix)
        ++n_aps;
      if (n_aps == 0) throw ParseError(path, 1, "no " + ap_prefix + "* columns: not this format");
      for (std::size_t i = 0; i < n_aps; ++i) d.ap_ids.emplace_back(header[i]);
      d.ap_xy.assign(n_aps, std::nullopt);
      ix = Column(header, x_col, path);
      iy = Column(header, y_col, path);
      ifloor = Column(header, floor_col, path);
      ibuilding = Column(header, building_col, path);
      return;
    }
    if (f.size() != header.size()) {
      throw ParseError(path, line,
                       "expected " + std::to_string(header.size()) + " columns, got " +
                           std::to_string(f.size()));
    }
    RadioSample r;
    r.rssi_dbm.resize(n_aps);
    for (std::size_t a = 0; a < n_aps; ++a) {
      const double v = Number(f[a], path, line, std::string(header[a]));
      r.rssi_dbm[a] = missing(v) ? kNotHeard : v;
      if (Heard(r.rssi_dbm[a]) && (v > 20 || v < -150)) {
        throw ParseError(path, line,
                         std::string(header[a]) + ": RSSI " + std::string(f[a]) +
                             " dBm is not a reading or a not-heard marker");
      }
    }
    r.x_m = Number(f[ix], path, line, x_col);
    r.y_m = Number(f[iy], path, line, y_col);
    r.floor = static_cast<int>(Number(f[ifloor], path, line, floor_col));
    r.building = static_cast<int>(Number(f[ibuilding], path, line, building_col));
    r.location =
        std::to_string(r.building) + "/" + std::to_string(r.floor) + "/" + Key(r.x_m, r.y_m);
    d.samples.push_back(std::move(r));
  });
  if (d.samples.empty()) throw ParseError(path, 0, "no data rows");
  d.has_floors = d.has_buildings = true;
  return d;
}

}  // namespace

RadioDataset ReadUjiIndoorLoc(const std::string& path) {
  return ReadApColumnsCsv(path, "WAP", "LONGITUDE", "LATITUDE", "FLOOR", "BUILDINGID",
                          [](double v) { return v == 100.0; });
}

RadioDataset ReadSodIndoorLoc(const std::string& path, const std::string& ap_positions,
                              const std::string& building_name) {
  RadioDataset d = ReadApColumnsCsv(path, "MAC", "ECoord", "NCoord", "FloorID", "BuildingID",
                                    [](double v) { return v == 100.0 || v <= -105.0; });
  if (ap_positions.empty()) return d;
  const std::string building =
      building_name.empty() ? fs::path(path).parent_path().filename().string() : building_name;
  const std::string text = ReadFileToString(ap_positions);
  std::vector<std::string_view> header;
  std::unordered_map<std::string, int> index;
  for (std::size_t i = 0; i < d.ap_ids.size(); ++i) index[d.ap_ids[i]] = static_cast<int>(i);
  std::size_t matched = 0;
  ForEachLine(text, [&](std::size_t line, std::string_view s) {
    const std::vector<std::string_view> f = Split(s, ',');
    if (header.empty()) {
      header = f;
      return;
    }
    if (f.size() != header.size()) throw ParseError(ap_positions, line, "wrong number of columns");
    if (f[Column(header, "Building", ap_positions)] != building) return;
    const double e =
        Number(f[Column(header, "ECoord", ap_positions)], ap_positions, line, "ECoord");
    const double n =
        Number(f[Column(header, "NCoord", ap_positions)], ap_positions, line, "NCoord");
    for (const char* col : {"MAC_2.4", "MAC_5"}) {
      auto it = index.find(std::string(f[Column(header, col, ap_positions)]));
      if (it != index.end()) {
        d.ap_xy[it->second] = Eigen::Vector2d(e, n);
        ++matched;
      }
    }
  });
  if (matched == 0) {
    throw ParseError(ap_positions, 0,
                     "no AP of building '" + building + "' matches a column of " + path);
  }
  return d;
}

RadioDataset ReadMannheim(const std::string& path, const std::string& ap_locations) {
  const std::string text = ReadFileToString(path);
  RadioDataset d;
  d.name = fs::path(path).stem().string();
  std::unordered_map<std::string, int> index;
  ForEachLine(text, [&](std::size_t line, std::string_view s) {
    if (s.front() == '#') return;
    RadioSample r;
    bool have_pos = false;
    std::map<int, std::pair<double, int>> readings;  // AP -> sum, count
    for (std::string_view field : Split(s, ';')) {
      const std::size_t eq = field.find('=');
      if (eq == std::string_view::npos)
        throw ParseError(path, line, "field without '=': '" + std::string(field) + "'");
      const std::string_view key = field.substr(0, eq), value = field.substr(eq + 1);
      if (key == "t" || key == "id" || key == "degree") continue;
      if (key == "pos") {
        const auto xyz = Split(value, ',');
        if (xyz.size() != 3) throw ParseError(path, line, "pos: expected x,y,z");
        r.x_m = Number(xyz[0], path, line, "pos x");
        r.y_m = Number(xyz[1], path, line, "pos y");
        have_pos = true;
        continue;
      }
      const auto parts = Split(value, ',');
      if (parts.size() != 3)
        throw ParseError(path, line, std::string(key) + ": expected rssi,freq,mode");
      const double rssi = Number(parts[0], path, line, std::string(key) + " rssi");
      if (parts[2] != "3") continue;  // ad-hoc devices are not APs
      std::string mac(key);
      for (char& c : mac) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      mac = NormalizedBssid(std::move(mac));  // as sessions and maps key it
      auto [it, inserted] = index.emplace(mac, static_cast<int>(d.ap_ids.size()));
      if (inserted) d.ap_ids.push_back(mac);
      auto& acc = readings[it->second];
      acc.first += rssi;
      ++acc.second;
    }
    if (!have_pos) throw ParseError(path, line, "no pos= field");
    r.location = Key(r.x_m, r.y_m);
    r.rssi_dbm.assign(index.size(), kNotHeard);
    for (const auto& [ap, acc] : readings) r.rssi_dbm[ap] = acc.first / acc.second;
    d.samples.push_back(std::move(r));
  });
  if (d.samples.empty()) throw ParseError(path, 0, "no scans");
  for (RadioSample& r : d.samples) r.rssi_dbm.resize(d.ap_ids.size(), kNotHeard);
  d.ap_xy.assign(d.ap_ids.size(), std::nullopt);
  if (!ap_locations.empty()) {
    const std::string aps = ReadFileToString(ap_locations);
    ForEachLine(aps, [&](std::size_t line, std::string_view s) {
      std::istringstream in{std::string(s)};
      std::string mac, xs, ys;
      in >> mac >> xs >> ys;
      if (mac == "Macs") return;  // header
      if (ys.empty()) throw ParseError(ap_locations, line, "expected 'MAC x y'");
      const double x = Number(xs, ap_locations, line, "x"), y = Number(ys, ap_locations, line, "y");
      for (char& c : mac) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      mac = NormalizedBssid(std::move(mac));  // as sessions and maps key it
      auto it = index.find(mac);
      if (it == index.end()) {  // an AP never heard here: add it, unheard
        index[mac] = static_cast<int>(d.ap_ids.size());
        d.ap_ids.push_back(mac);
        d.ap_xy.emplace_back(Eigen::Vector2d(x, y));
        for (RadioSample& r : d.samples) r.rssi_dbm.push_back(kNotHeard);
      } else {
        d.ap_xy[it->second] = Eigen::Vector2d(x, y);
      }
    });
  }
  return d;
}

RadioDataset ReadFeng(const std::string& path, const std::string& ap_positions) {
  constexpr double kGridM = 0.6;
  const std::string text = ReadFileToString(path);
  const std::string file = fs::path(path).filename().string();
  std::string scene;
  for (const char* s : {"lecture_theatre", "office", "corridor"}) {
    if (file.find(s) != std::string::npos) scene = s;
  }
  RadioDataset d;
  d.name = fs::path(path).stem().string();
  for (int a = 1; a <= 5; ++a) d.ap_ids.push_back("AP" + std::to_string(a));
  d.ap_xy.assign(5, std::nullopt);
  bool header = true;
  ForEachLine(text, [&](std::size_t line, std::string_view s) {
    const std::vector<std::string_view> f = Split(s, ',');
    if (header) {
      if (f.size() < 12 || f[0] != "X" || f[7] != "AP1 RSS(dBm)") {
        throw ParseError(path, line, "not a Feng et al. CSV header");
      }
      header = false;
      return;
    }
    if (f.size() < 12) throw ParseError(path, line, "expected at least 12 columns");
    RadioSample r;
    r.x_m = kGridM * Number(f[0], path, line, "X");
    r.y_m = kGridM * Number(f[1], path, line, "Y");
    r.location = Key(r.x_m, r.y_m);
    for (int a = 0; a < 5; ++a) {
      if (f[7 + a].empty()) {
        r.rssi_dbm.push_back(kNotHeard);
        continue;
      }
      const double v = Number(f[7 + a], path, line, "AP" + std::to_string(a + 1) + " RSS");
      r.rssi_dbm.push_back(v <= -200 ? kNotHeard : v);
    }
    d.samples.push_back(std::move(r));
  });
  if (d.samples.empty()) throw ParseError(path, 0, "no data rows");
  if (ap_positions.empty()) return d;
  if (scene.empty()) throw ParseError(path, 0, "cannot tell the scene from the file name");
  const std::string aps = ReadFileToString(ap_positions);
  const std::string want = scene == "lecture_theatre" ? "lecture theatre" : scene;
  bool in_scene = false;
  std::vector<double> xs, ys;
  ForEachLine(aps, [&](std::size_t line, std::string_view s) {
    const std::string t(s);
    if (t.rfind("AP X:", 0) == 0 || t.rfind("AP Y:", 0) == 0) {
      if (!in_scene) return;
      std::vector<double>& out = t[3] == 'X' ? xs : ys;
      for (std::string_view v : Split(std::string_view(t).substr(5), ',')) {
        out.push_back(kGridM * Number(v, ap_positions, line, "AP coordinate"));
      }
      return;
    }
    in_scene = t == want;
  });
  if (xs.empty() || xs.size() != ys.size()) {
    throw ParseError(ap_positions, 0, "no AP positions for scene '" + want + "'");
  }
  const std::size_t first = scene == "corridor" ? 1 : 0;  // corridor: AP2..AP5
  for (std::size_t i = 0; i < xs.size() && first + i < 5; ++i) {
    d.ap_xy[first + i] = Eigen::Vector2d(xs[i], ys[i]);
  }
  return d;
}

RadioDataset RadioDatasetFromSessions(const std::vector<Session>& sessions,
                                      const GroundTruth* truth) {
  RadioDataset d;
  std::unordered_map<std::string, int> index;
  for (const Session& s : sessions) {
    d.name = d.name.empty() ? s.id : d.name;
    std::size_t m = 0;
    for (const WifiScan& scan : s.scans) {
      while (m < s.marks.size() && s.marks[m].t_ns <= scan.t_ns) ++m;
      if (m == 0) continue;  // before the first mark: position unknown
      const MarkedLocation& mark = s.marks[m - 1];
      RadioSample r;
      r.x_m = mark.x_m;
      r.y_m = mark.y_m;
      r.location = Key(mark.x_m, mark.y_m);
      std::vector<std::pair<int, double>> readings;
      for (const WifiReading& w : scan.readings) {
        auto [it, inserted] = index.emplace(w.bssid, static_cast<int>(d.ap_ids.size()));
        if (inserted) d.ap_ids.push_back(w.bssid);
        readings.emplace_back(it->second, w.rssi_dbm);
      }
      r.rssi_dbm.assign(d.ap_ids.size(), kNotHeard);
      for (const auto& [a, v] : readings) r.rssi_dbm[a] = v;
      d.samples.push_back(std::move(r));
    }
  }
  for (RadioSample& r : d.samples) r.rssi_dbm.resize(d.ap_ids.size(), kNotHeard);
  d.ap_xy.assign(d.ap_ids.size(), std::nullopt);
  if (truth != nullptr) {
    for (const TrueAp& ap : truth->aps) {
      auto it = index.find(ap.bssid);
      if (it != index.end()) d.ap_xy[it->second] = Eigen::Vector2d(ap.x_m, ap.y_m);
    }
  }
  return d;
}

}  // namespace iloc
