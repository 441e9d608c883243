#include "session_rules.h"

#include <cmath>
#include <unordered_set>

namespace iloc::internal {

std::string CheckImuSample(const ImuSample& s) {
  if (s.fields == 0) {
    return "imu record has no sensor field (acc, gyr, mag, lin, rot, ...)";
  }
  struct Field {
    const char* key;
    ImuField flag;
    const Eigen::Vector3d& v;
  };
  const Field fields[] = {{"acc", kImuAccel, s.accel_mps2},
                          {"gyr", kImuGyro, s.gyro_radps},
                          {"mag", kImuMag, s.mag_ut},
                          {"lin", kImuLinearAccel, s.linear_accel_mps2},
                          {"acc_raw", kImuAccelRaw, s.accel_raw_mps2},
                          {"gyr_raw", kImuGyroRaw, s.gyro_raw_radps},
                          {"mag_raw", kImuMagRaw, s.mag_raw_ut}};
  for (const Field& f : fields) {
    if (s.Has(f.flag) && !f.v.allFinite()) {
      return std::string("field '") + f.key + "': not a finite number";
    }
  }
  if (s.Has(kImuRotation)) {
    const double norm = s.rotation.coeffs().norm();
    if (!std::isfinite(norm) || std::abs(norm - 1.0) > 0.01) {
      return "field 'rot': quaternion norm " + std::to_string(norm) + " is not 1";
    }
  }
  return "";
}

std::string CheckScan(const WifiScan& scan) {
  std::unordered_set<std::string> seen;
  seen.reserve(scan.readings.size() * 2);
  for (std::size_t i = 0; i < scan.readings.size(); ++i) {
    const WifiReading& r = scan.readings[i];
    const std::string ctx = "readings[" + std::to_string(i) + "]";
    if (r.bssid.empty()) return ctx + ": field 'bssid' is empty";
    if (!std::isfinite(r.rssi_dbm)) {
      return ctx + ": field 'rssi_dbm': not a finite number";
    }
    if (r.rssi_dbm < kMinRssiDbm || r.rssi_dbm > kMaxRssiDbm) {
      return ctx + ": field 'rssi_dbm': " + std::to_string(r.rssi_dbm) +
             " dBm is outside [-150, 20]";
    }
    if (r.freq_mhz < 0) return ctx + ": field 'freq_mhz' is negative";
    if (!seen.insert(r.bssid).second) {
      return ctx + ": BSSID " + r.bssid + " occurs twice in one scan";
    }
  }
  return "";
}

std::string CheckSessionId(const std::string& id) {
  if (id.empty()) return "field 'id': must not be empty";
  if (id.size() > 200) return "field 'id': longer than 200 bytes";
  if (id == "." || id == "..") return "field 'id': '" + id + "' is not a usable name";
  for (unsigned char c : id) {
    if (c < 0x20 || c == 0x7f || c == '/' || c == '\\') {
      return "field 'id': must not contain '/', '\\' or control characters (it names files)";
    }
  }
  return "";
}

std::string CheckMark(const MarkedLocation& m) {
  if (!std::isfinite(m.x_m) || !std::isfinite(m.y_m)) return "mark: x_m or y_m is not finite";
  if (std::abs(m.x_m) > kMaxCoordinateM || std::abs(m.y_m) > kMaxCoordinateM) {
    return "mark: x_m or y_m is more than 1000 km from the origin (m)";
  }
  return "";
}

}  // namespace iloc::internal
