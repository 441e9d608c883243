#include "iloc/io/ilc_reader.h"

#include <glog/logging.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string_view>

#include "iloc/core/errors.h"
#include "iloc/core/wifi.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/file_walk.h"
#include "iloc/io/session_io.h"
#include "text_lines.h"

namespace iloc {
namespace {

// Unix times in ms (to the year 2096) whose nanoseconds, and the difference
// of two of them, fit an int64.
constexpr std::int64_t kMaxUnixMs = 4000000000000;

namespace fs = std::filesystem;

constexpr TimeNs kStaleAfterNs = 2 * kNsPerSecond;

bool ParseInt64(std::string_view s, std::int64_t* out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool ParseDouble(std::string_view s, double* out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(*out);
}

// The IMU line types and where they go. `min_fields` counts the timestamp
// and the type; the trailing accuracy / bias columns are not kept.
struct ImuType {
  std::string_view name;
  ImuField flag;
  std::size_t min_fields;
};
constexpr ImuType kImuTypes[] = {
    {"TYPE_ACCELEROMETER", kImuAccel, 5},
    {"TYPE_GYROSCOPE", kImuGyro, 5},
    {"TYPE_MAGNETIC_FIELD", kImuMag, 5},
    {"TYPE_ROTATION_VECTOR", kImuRotation, 5},
    {"TYPE_LINEAR_ACCELERATION", kImuLinearAccel, 5},
    {"TYPE_ACCELEROMETER_UNCALIBRATED", kImuAccelRaw, 5},
    {"TYPE_GYROSCOPE_UNCALIBRATED", kImuGyroRaw, 5},
    {"TYPE_MAGNETIC_FIELD_UNCALIBRATED", kImuMagRaw, 5},
};

Eigen::Vector3d* Slot(ImuSample* s, ImuField flag) {
  switch (flag) {
    case kImuAccel:
      return &s->accel_mps2;
    case kImuGyro:
      return &s->gyro_radps;
    case kImuMag:
      return &s->mag_ut;
    case kImuLinearAccel:
      return &s->linear_accel_mps2;
    case kImuAccelRaw:
      return &s->accel_raw_mps2;
    case kImuGyroRaw:
      return &s->gyro_raw_radps;
    case kImuMagRaw:
      return &s->mag_raw_ut;
    default:
      return nullptr;
  }
}

std::string HeaderValue(std::string_view token, std::string_view key) {
  if (token.size() > key.size() && token.substr(0, key.size()) == key && token[key.size()] == ':') {
    return std::string(token.substr(key.size() + 1));
  }
  return "";
}

}  // namespace

IlcImportStats& IlcImportStats::operator+=(const IlcImportStats& o) {
  traces += o.traces;
  lines += o.lines;
  imu_samples += o.imu_samples;
  scans += o.scans;
  readings += o.readings;
  marks += o.marks;
  skipped_lines += o.skipped_lines;
  for (const auto& [type, n] : o.skipped_by_type) skipped_by_type[type] += n;
  malformed_lines += o.malformed_lines;
  duplicate_readings += o.duplicate_readings;
  stale_readings += o.stale_readings;
  out_of_order_lines += o.out_of_order_lines;
  unterminated_files.insert(unterminated_files.end(), o.unterminated_files.begin(),
                            o.unterminated_files.end());
  unended_files.insert(unended_files.end(), o.unended_files.begin(), o.unended_files.end());
  cut_files.insert(cut_files.end(), o.cut_files.begin(), o.cut_files.end());
  return *this;
}

bool IlcImportOptions::IsValid(std::string* /*error*/) const {
  // skip_malformed is a bool: either setting is valid. Here for settings to
  // come, and so that ReadIlcTrace checks its options as every entry point does.
  return true;
}

Session ReadIlcTrace(const std::string& path, const IlcImportOptions& options,
                     IlcImportStats* stats_out) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const std::string text = ReadFileToString(path);
  IlcImportStats stats;
  stats.traces = 1;
  const bool unterminated = !text.empty() && text.back() != '\n';
  if (unterminated) stats.unterminated_files.push_back(path);
  // A file cut off (the recorder ends every line, and writes endTime last):
  // its last data line may be a fragment, or parse with a value cut short
  // (a waypoint's y, which would anchor the walk wrong). It is left out and
  // said (the warning on unterminated files), not an error that would lose
  // the whole trace; a header line is read.
  const std::size_t cut_line =
      unterminated ? static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1 : 0;
  Session session;
  session.id = fs::path(path).stem().string();
  session.source = "ilc:" + fs::path(path).filename().string();

  std::map<TimeNs, ImuSample> imu;
  std::map<TimeNs, WifiScan> scans;
  std::vector<MarkedLocation> marks;  // in line order; stable-sorted by time below
  std::string brand, model;
  bool started = false, ended = false;  // the startTime / endTime header lines
  std::vector<std::string_view> f;
  TimeNs last_t = std::numeric_limits<TimeNs>::min();

  internal::ForEachLine(text, [&](std::size_t line_no, std::string_view line) {
    ++stats.lines;
    if (line.empty()) return;
    internal::SplitFields(line, '\t', "", &f);
    if (line_no == cut_line && line[0] != '#') {
      stats.cut_files.push_back(path);
      return;
    }
    if (line[0] == '#') {
      for (std::string_view token : f) {
        std::string v;
        if (!(v = HeaderValue(token, "SiteID")).empty()) session.building = v;
        if (!(v = HeaderValue(token, "FloorName")).empty()) session.floor = v;
        if (!(v = HeaderValue(token, "Brand")).empty()) brand = v;
        if (!(v = HeaderValue(token, "Model")).empty()) model = v;
        if (!HeaderValue(token, "startTime").empty()) started = true;
        if (!HeaderValue(token, "endTime").empty()) ended = true;
      }
      return;
    }
    // A malformed line either throws or is skipped, as the options say.
    auto malformed = [&](const std::string& what) {
      if (!options.skip_malformed) throw ParseError(path, line_no, what);
      LOG(WARNING) << path << ":" << line_no << ": " << what << " (skipped)";
      ++stats.malformed_lines;
    };
    std::int64_t t_ms = 0;
    if (f.size() < 2 || !ParseInt64(f[0], &t_ms)) {
      malformed("expected '<unix_ms>\\t<TYPE>\\t...', got '" + std::string(line.substr(0, 60)) +
                "'");
      return;
    }
    // In nanoseconds it must fit an int64 (found by the fuzzer: a time of
    // 5e13 ms overflowed).
    if (t_ms > kMaxUnixMs || t_ms < -kMaxUnixMs) {
      malformed("time " + std::string(f[0]) + " ms is out of range (|t| <= 4e12 ms)");
      return;
    }
    const TimeNs t = t_ms * kNsPerMillisecond;
    const std::string_view type = f[1];
    auto number = [&](std::size_t i, double* out) {
      if (ParseDouble(f[i], out)) return true;
      malformed(std::string(type) + ": field " + std::to_string(i + 1) + " '" + std::string(f[i]) +
                "' is not a finite number");
      return false;
    };
    auto need_fields = [&](std::size_t n) {
      if (f.size() >= n) return true;
      malformed(std::string(type) + ": expected at least " + std::to_string(n) +
                " tab-separated fields, got " + std::to_string(f.size()));
      return false;
    };

    const ImuType* imu_type = nullptr;
    for (const ImuType& it : kImuTypes) {
      if (it.name == type) imu_type = &it;
    }
    bool imported = false;
    if (imu_type != nullptr) {
      double v[3];
      if (!need_fields(imu_type->min_fields) || !number(2, &v[0]) || !number(3, &v[1]) ||
          !number(4, &v[2])) {
        return;
      }
      ImuSample& s = imu[t];
      s.t_ns = t;
      if (imu_type->flag == kImuRotation) {
        // Android's rotation vector is (x, y, z) of a unit quaternion with
        // w >= 0 implied; it rotates device vectors into the earth frame.
        const double w2 = 1.0 - v[0] * v[0] - v[1] * v[1] - v[2] * v[2];
        s.rotation = Eigen::Quaterniond(std::sqrt(std::max(0.0, w2)), v[0], v[1], v[2]);
        s.rotation.normalize();
      } else {
        *Slot(&s, imu_type->flag) = Eigen::Vector3d(v[0], v[1], v[2]);
      }
      s.fields |= imu_type->flag;
      imported = true;
    } else if (type == "TYPE_WIFI") {
      // ssid bssid rssi freq last_seen
      std::int64_t freq = 0, last_seen_ms = 0;
      double rssi = 0;
      if (!need_fields(7) || !number(4, &rssi)) return;
      if (!ParseInt64(f[5], &freq) || freq < 0 || freq > 1000000) {
        malformed("TYPE_WIFI: frequency '" + std::string(f[5]) +
                  "' is not an integer in [0, 1000000] (MHz)");
        return;
      }
      if (!ParseInt64(f[6], &last_seen_ms) || last_seen_ms > kMaxUnixMs ||
          last_seen_ms < -kMaxUnixMs) {
        malformed("TYPE_WIFI: last-seen time '" + std::string(f[6]) +
                  "' is not an integer (ms) within |t| <= 4e12");
        return;
      }
      if (f[3].empty()) {
        malformed("TYPE_WIFI: empty BSSID");
        return;
      }
      WifiReading r;
      r.ssid = std::string(f[2]);
      r.bssid = std::string(f[3]);
      std::transform(r.bssid.begin(), r.bssid.end(), r.bssid.begin(),
                     [](unsigned char c) { return std::tolower(c); });
      r.bssid = NormalizedBssid(std::move(r.bssid));
      r.rssi_dbm = rssi;
      r.freq_mhz = static_cast<int>(freq);
      r.last_seen_t_ns = last_seen_ms * kNsPerMillisecond;
      WifiScan& scan = scans[t];
      scan.t_ns = t;
      auto dup = std::find_if(scan.readings.begin(), scan.readings.end(),
                              [&](const WifiReading& o) { return o.bssid == r.bssid; });
      if (dup == scan.readings.end()) {
        scan.readings.push_back(std::move(r));
      } else {
        ++stats.duplicate_readings;
        if (r.last_seen_t_ns > dup->last_seen_t_ns ||
            (r.last_seen_t_ns == dup->last_seen_t_ns && r.rssi_dbm > dup->rssi_dbm)) {
          *dup = std::move(r);
        }
      }
      imported = true;
    } else if (type == "TYPE_WAYPOINT") {
      MarkedLocation m;
      m.t_ns = t;
      if (!need_fields(4) || !number(2, &m.x_m) || !number(3, &m.y_m)) {
        return;
      }
      marks.push_back(m);
      imported = true;
    }
    if (!imported) {
      ++stats.skipped_lines;
      ++stats.skipped_by_type[std::string(type)];
      return;
    }
    if (t < last_t) ++stats.out_of_order_lines;
    last_t = std::max(last_t, t);
  });

  session.device.model = brand.empty() ? model : brand + " " + model;
  session.device.id = session.device.model;
  session.imu.reserve(imu.size());
  for (auto& [t, s] : imu) session.imu.push_back(std::move(s));
  session.scans.reserve(scans.size());
  for (auto& [t, scan] : scans) {
    for (const WifiReading& r : scan.readings) {
      if (scan.t_ns - r.last_seen_t_ns > kStaleAfterNs) ++stats.stale_readings;
    }
    session.scans.push_back(std::move(scan));
  }
  std::stable_sort(
      marks.begin(), marks.end(),
      [](const MarkedLocation& a, const MarkedLocation& b) { return a.t_ns < b.t_ns; });
  session.marks = std::move(marks);

  if (session.empty()) {
    throw ParseError(path, 0,
                     "no sensor, WiFi or waypoint lines: not an ILC path file "
                     "or an empty trace");
  }
  stats.imu_samples = session.imu.size();
  stats.scans = session.scans.size();
  stats.readings = session.NumReadings();
  stats.marks = session.marks.size();
  if (started && !ended) stats.unended_files.push_back(path);
  if (stats_out != nullptr) *stats_out += stats;
  return session;
}

bool IsIlcPathFile(const std::string& path) {
  if (fs::path(path).extension() != ".txt") return false;
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);
  std::size_t digits = 0;
  while (digits < first.size() && std::isdigit(static_cast<unsigned char>(first[digits]))) {
    ++digits;
  }
  const bool header = first.rfind("#", 0) == 0;
  const bool data = digits > 0 && digits < first.size() && first[digits] == '\t';
  return header || data;
}

std::vector<std::string> FindIlcTraces(const std::string& path,
                                       std::vector<std::string>* session_files,
                                       std::vector<std::string>* other_txt) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw ParseError(path, 0, "no such file or directory");
  std::vector<std::string> files;
  if (!fs::is_directory(path, ec)) {
    files.push_back(path);
    return files;
  }
  std::vector<std::string> sessions;
  for (const std::string& f : RegularFilesUnder(path)) {
    if (IsIlcPathFile(f)) {
      files.push_back(f);
    } else if (IsSessionFileName(f)) {
      sessions.push_back(f);
    } else {
      VLOG(1) << f << ": not an ILC path file, skipped";
      if (other_txt != nullptr && fs::path(f).extension() == ".txt") other_txt->push_back(f);
    }
  }
  if (files.empty()) {
    throw ParseError(
        path, 0,
        "no ILC path files (*.txt) found" +
            (sessions.empty()
                 ? std::string()
                 : " (" + std::to_string(sessions.size()) + " session file(s) " + kSessionSuffix +
                       ": already sessions, read as --format session; no import "
                       "needed)"));
  }
  if (session_files != nullptr) {
    session_files->insert(session_files->end(), sessions.begin(), sessions.end());
  }
  return files;
}

}  // namespace iloc
