#include "iloc/core/session.h"

#include <algorithm>
#include <limits>

namespace iloc {

TimeNs Session::StartTime() const {
  TimeNs t = std::numeric_limits<TimeNs>::max();
  if (!imu.empty()) t = std::min(t, imu.front().t_ns);
  if (!scans.empty()) t = std::min(t, scans.front().t_ns);
  if (!marks.empty()) t = std::min(t, marks.front().t_ns);
  return empty() ? 0 : t;
}

TimeNs Session::EndTime() const {
  TimeNs t = std::numeric_limits<TimeNs>::min();
  if (!imu.empty()) t = std::max(t, imu.back().t_ns);
  if (!scans.empty()) t = std::max(t, scans.back().t_ns);
  if (!marks.empty()) t = std::max(t, marks.back().t_ns);
  return empty() ? 0 : t;
}

std::size_t Session::NumReadings() const {
  std::size_t n = 0;
  for (const WifiScan& scan : scans) n += scan.readings.size();
  return n;
}

}  // namespace iloc
