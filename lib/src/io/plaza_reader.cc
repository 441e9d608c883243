#include "iloc/io/plaza_reader.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"
#include "text_lines.h"

namespace iloc {
namespace {

// Whitespace-separated numbers of each non-empty line; exactly `columns`.
template <typename Row>
void ReadTable(const std::string& path, std::size_t columns, Row row) {
  const std::string text = ReadFileToString(path);
  std::vector<double> v;
  internal::ForEachLine(text, [&](std::size_t line, std::string_view s) {
    v.clear();
    std::size_t i = 0;
    while (i < s.size()) {
      while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
      if (i >= s.size()) break;
      std::size_t j = i;
      while (j < s.size() && s[j] != ' ' && s[j] != '\t') ++j;
      double x = 0;
      const auto r = std::from_chars(s.data() + i, s.data() + j, x);
      if (r.ec != std::errc() || r.ptr != s.data() + j || !std::isfinite(x)) {
        throw ParseError(path, line,
                         "'" + std::string(s.substr(i, j - i)) + "' is not a finite number");
      }
      v.push_back(x);
      i = j;
    }
    if (v.empty()) return;
    if (v.size() != columns) {
      throw ParseError(
          path, line,
          "expected " + std::to_string(columns) + " numbers, got " + std::to_string(v.size()));
    }
    row(line, v);
  });
}

}  // namespace

PlazaData ReadPlaza(const std::string& prefix) {
  PlazaData d;
  // Bounds far beyond any robot: a value outside them is a corrupt row,
  // not a measurement (1e300 m would overflow what is computed from it).
  // Times may be Unix seconds; 9e9 s is where int64 nanoseconds end.
  constexpr double kMaxTimeS = 9e9, kMaxRowM = 1e3, kMaxRangeM = 1e4, kMaxBeaconId = 1e6;
  const std::string dr = prefix + "_DR.txt";
  ReadTable(dr, 3, [&](std::size_t line, const std::vector<double>& v) {
    if (!(v[0] >= 0 && v[0] <= kMaxTimeS))
      throw ParseError(dr, line, "time outside [0, 9e9] s (nanoseconds would overflow)");
    if (std::abs(v[1]) > kMaxRowM) throw ParseError(dr, line, "distance beyond 1 km in one row");
    if (std::abs(v[2]) > 2 * 3.14159265358979323846) {
      throw ParseError(dr, line, "heading change beyond 2 pi in one row");
    }
    d.odo_t_s.push_back(v[0]);
    d.odo_distance_m.push_back(v[1]);
    d.odo_dtheta_rad.push_back(v[2]);
  });
  if (d.odo_t_s.empty()) throw ParseError(prefix + "_DR.txt", 0, "no odometry rows");
  for (std::size_t i = 1; i < d.odo_t_s.size(); ++i) {
    if (d.odo_t_s[i] < d.odo_t_s[i - 1]) {
      throw ParseError(prefix + "_DR.txt", i + 1, "odometry time goes backwards");
    }
  }
  const std::string td = prefix + "_TD.txt";
  ReadTable(td, 4, [&](std::size_t line, const std::vector<double>& v) {
    if (v[3] < 0) throw ParseError(td, line, "negative range");
    if (v[3] > kMaxRangeM) throw ParseError(td, line, "range beyond 10 km");
    if (!(v[0] >= 0 && v[0] <= kMaxTimeS))
      throw ParseError(td, line, "time outside [0, 9e9] s (nanoseconds would overflow)");
    if (v[2] < 0 || v[2] > kMaxBeaconId || v[2] != std::floor(v[2])) {
      throw ParseError(td, line, "beacon id is not a whole number in [0, 1e6]");
    }
    if (!d.ranges.empty() && v[0] < d.ranges.back().t_s) ++d.unsorted_ranges;
    d.ranges.push_back({v[0], static_cast<int>(std::lround(v[2])), v[3]});
  });
  std::stable_sort(d.ranges.begin(), d.ranges.end(),
                   [](const PlazaRange& a, const PlazaRange& b) { return a.t_s < b.t_s; });
  if (std::filesystem::exists(prefix + "_GT.txt")) {
    const std::string gt = prefix + "_GT.txt";
    ReadTable(gt, 4, [&](std::size_t line, const std::vector<double>& v) {
      if (!(v[0] >= 0 && v[0] <= kMaxTimeS))
        throw ParseError(gt, line, "time outside [0, 9e9] s (nanoseconds would overflow)");
      d.truth.push_back({SecondsToNs(v[0]), v[1], v[2], v[3]});
    });
  }
  if (std::filesystem::exists(prefix + "_TL.txt")) {
    const std::string tl = prefix + "_TL.txt";
    ReadTable(tl, 3, [&](std::size_t line, const std::vector<double>& v) {
      if (v[0] < 0 || v[0] > kMaxBeaconId || v[0] != std::floor(v[0])) {
        throw ParseError(tl, line, "beacon id is not a whole number in [0, 1e6]");
      }
      d.beacons[static_cast<int>(std::lround(v[0]))] = Eigen::Vector2d(v[1], v[2]);
    });
  }
  return d;
}

}  // namespace iloc
