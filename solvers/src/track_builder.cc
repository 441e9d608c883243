// Sessions and Plaza recordings -> tracks for the offline solver.

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "iloc/solvers/track_builder.h"

#include "iloc/core/angles.h"
#include "iloc/solvers/map_builder.h"
#include "piecewise_path.h"

namespace iloc {
namespace {
// Two marks at one time this close are one place marked twice.
constexpr double kMaxSameTimeMarksApartM = 1.0;

using internal::PathAt;

// Adds one step's noise, J diag(sL^2, sT^2) J^T with J = d(displacement) /
// d(length, heading), to `cov`.
void AddStepNoise(double length_m, double yaw, double sigma_length_m, double sigma_yaw,
                  Eigen::Matrix2d* cov) {
  Eigen::Matrix2d J;
  J << std::cos(yaw), -length_m * std::sin(yaw), std::sin(yaw), length_m * std::cos(yaw);
  const Eigen::Vector2d var(sigma_length_m * sigma_length_m, sigma_yaw * sigma_yaw);
  *cov += J * var.asDiagonal() * J.transpose();
}

}  // namespace

bool TrackFromSessionOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = "TrackFromSessionOptions: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  // Times become nanoseconds (int64): bounded well inside them.
  if (!(max_reading_age_s >= 0 && max_reading_age_s <= 86400)) {
    return fail("max_reading_age_s must be in [0, 86400] s");
  }
  if (!(node_merge_s >= 0 && node_merge_s <= 3600)) {
    return fail("node_merge_s must be in [0, 3600] s");
  }
  if (!(node_every_s >= 0 && node_every_s <= 3600))
    return fail("node_every_s must be in [0, 3600] s");
  if (!std::isfinite(min_rssi_dbm)) return fail("min_rssi_dbm must be finite");
  if (!std::isfinite(particle_min_rssi_dbm)) return fail("particle_min_rssi_dbm must be finite");
  if (!positive(step_length_sigma_m)) return fail("step_length_sigma_m must be > 0");
  if (!positive(heading_sigma_radians)) return fail("heading_sigma_radians must be > 0");
  if (!positive(measured_heading_floor_radians)) {
    return fail("measured_heading_floor_radians must be > 0");
  }
  std::string inner;
  if (!heading_error.IsValid(&inner)) return fail("heading_error: " + inner);
  if (!positive(min_sigma_m)) return fail("min_sigma_m must be > 0");
  return true;
}

bool TrackFromPlazaOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = "TrackFromPlazaOptions: " + what;
    return false;
  };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!nonneg(distance_sigma_m) || !nonneg(distance_sigma_fraction) ||
      !nonneg(heading_sigma_per_m)) {
    return fail(
        "distance_sigma_m, distance_sigma_fraction and heading_sigma_per_m must be finite and >= "
        "0");
  }
  if (!(std::isfinite(min_sigma_m) && min_sigma_m > 0)) return fail("min_sigma_m must be > 0");
  return true;
}

ParticleInput ParticleInputFromSession(const Session& s, const PdrTrajectory& pdr,
                                       double min_rssi_dbm) {
  if (s.marks.empty()) {
    throw std::invalid_argument("session '" + s.id +
                                "' has no marks: the particles' start is unknown");
  }
  ParticleInput in;
  in.start_t_ns = s.marks.front().t_ns;
  in.start_xy_m = {s.marks.front().x_m, s.marks.front().y_m};
  in.steps.reserve(pdr.steps.size());
  for (const PdrStep& st : pdr.steps) in.steps.push_back({st.t_ns, st.length_m, st.yaw_radians});
  for (const WifiScan& w : s.scans) {
    if (w.t_ns < in.start_t_ns) continue;  // heard before the start, not at it
    ParticleInput::Scan scan{w.t_ns, {}};
    for (const WifiReading& r : w.readings) {
      if (!IsFreshReading(w, r) || !std::isfinite(r.rssi_dbm) || r.rssi_dbm < min_rssi_dbm) {
        continue;
      }
      scan.readings.push_back({r.bssid, r.rssi_dbm});
    }
    if (!scan.readings.empty()) in.scans.push_back(std::move(scan));
  }
  return in;
}

Track TrackFromSession(const Session& s, const TrackFromSessionOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  if (s.imu.empty()) {
    throw std::invalid_argument("session '" + s.id + "': no IMU samples, no dead reckoning");
  }
  PdrOptions pdr_options = o.pdr;
  pdr_options.heading.source = DefaultHeadingSource(s.imu);
  const TimeNs t0 = s.StartTime();
  PdrTrajectory pdr = RunPdr(s, pdr_options, t0, 0.0, 0.0);
  // Place the walk so that it passes through the first mark.
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  if (!s.marks.empty()) {
    shift = Eigen::Vector2d(s.marks.front().x_m, s.marks.front().y_m) -
            pdr.PositionAt(s.marks.front().t_ns);
  }
  Track tr;
  tr.id = s.id;
  tr.device = s.DeviceKey();
  tr.kind = MeasurementKind::kRssi;
  tr.dr_t_ns.push_back(t0);
  tr.dr_path_xy_m.push_back(shift);
  for (const PdrStep& st : pdr.steps) {
    tr.dr_t_ns.push_back(st.t_ns);
    tr.dr_path_xy_m.push_back(Eigen::Vector2d(st.x_m, st.y_m) + shift);
  }
  // Readings: each (BSSID, last-seen) once, at its own last-seen time (a
  // scan repeats cached readings; a reading was taken when the AP was last
  // heard, up to seconds before the scan completed).
  const TimeNs max_age = static_cast<TimeNs>(o.max_reading_age_s * kNsPerSecond);
  struct Timed {
    TimeNs t;
    const WifiReading* r;
  };
  std::vector<Timed> readings;
  std::set<std::pair<std::string, TimeNs>> seen;
  for (const WifiScan& w : s.scans) {
    std::vector<const WifiReading*> kept;
    for (const WifiReading& r : w.readings) {
      const TimeNs heard = std::min(w.t_ns, r.last_seen_t_ns);
      if (!seen.insert({r.bssid, r.last_seen_t_ns}).second) continue;  // cached repeat
      if (w.t_ns - heard > max_age || !std::isfinite(r.rssi_dbm) || r.rssi_dbm < o.min_rssi_dbm ||
          heard < t0) {
        continue;
      }
      kept.push_back(&r);
    }
    if (o.max_readings_per_scan > 0 && kept.size() > o.max_readings_per_scan) {
      std::stable_sort(kept.begin(), kept.end(), [](const WifiReading* a, const WifiReading* b) {
        return a->rssi_dbm > b->rssi_dbm;
      });
      kept.resize(o.max_readings_per_scan);
    }
    for (const WifiReading* r : kept) readings.push_back({std::min(w.t_ns, r->last_seen_t_ns), r});
  }
  // Two marks at one time share a node; far apart, one of them is wrong.
  for (std::size_t first = 0, i = 1; i < s.marks.size(); ++i) {
    if (s.marks[i].t_ns != s.marks[first].t_ns) {
      first = i;
      continue;
    }
    const MarkedLocation &a = s.marks[first], &b = s.marks[i];
    const double apart = std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
    if (apart > kMaxSameTimeMarksApartM) {
      throw std::invalid_argument("session '" + s.id + "': marks " + std::to_string(first) +
                                  " and " + std::to_string(i) + " are at one time (t_ns " +
                                  std::to_string(a.t_ns) + ") but " + std::to_string(apart) +
                                  " m apart: one of them is wrong");
    }
  }
  // Nodes: reading times merged within node_merge_s, and every mark (a
  // cluster holding a mark sits at the mark's time).
  std::vector<std::pair<TimeNs, bool>> events;  // time, is a mark
  for (const Timed& r : readings) events.push_back({r.t, false});
  for (const MarkedLocation& m : s.marks) events.push_back({m.t_ns, true});
  if (o.node_every_s > 0) {
    const TimeNs every = std::max<TimeNs>(1, static_cast<TimeNs>(o.node_every_s * kNsPerSecond));
    for (TimeNs t = t0; t <= s.EndTime(); t += every) events.push_back({t, false});
  }
  std::sort(events.begin(), events.end());
  const TimeNs merge = static_cast<TimeNs>(o.node_merge_s * kNsPerSecond);
  std::vector<TimeNs> times, cluster_start;
  for (std::size_t i = 0; i < events.size();) {
    std::size_t j = i;
    TimeNs at = events[i].first;
    bool mark = false;
    double sum = 0;  // of offsets from the cluster's start
    while (j < events.size() && events[j].first - events[i].first <= merge) {
      if (events[j].second && !mark) {
        at = events[j].first;
        mark = true;
      } else if (events[j].second && events[j].first != at) {
        break;  // two marks never share a node, unless marked at one time
      }
      sum += static_cast<double>(events[j].first - events[i].first);
      ++j;
    }
    // The node sits at its mark, else at the mean time of its readings.
    if (!mark) at = events[i].first + static_cast<TimeNs>(sum / static_cast<double>(j - i));
    times.push_back(at);
    cluster_start.push_back(events[i].first);
    i = j;
  }
  // Cluster times cannot collide: a cluster ends before the next mark, and
  // marks at one time share their node.
  tr.node_t_ns = times;
  for (TimeNs t : times) tr.dr_xy_m.push_back(PathAt(tr.dr_t_ns, tr.dr_path_xy_m, t));
  auto node_of = [&](TimeNs t) {
    // The cluster t fell into: the last cluster starting at or before t.
    return static_cast<int>(std::upper_bound(cluster_start.begin(), cluster_start.end(), t) -
                            cluster_start.begin()) -
           1;
  };
  // The heading's error, measured (TrackFromSessionOptions::
  // measure_heading_error): not without a gyroscope or with too few steps.
  HeadingErrorEstimate he;
  tr.heading_error_from = "off";
  if (o.measure_heading_error) {
    tr.heading_error_from = "not measured";
    he = EstimateHeadingError(s.imu, pdr, o.heading_error);
    if (he.valid) {
      tr.heading_error_from = "measured";
      // Within the small angles the covariance is linearised for, as the
      // EKF bounds it.
      he.sigma_rad = std::min(he.sigma_rad, kPi / 2);
      tr.heading_error_sigma_rad = he.sigma_rad;
      tr.heading_error_length_m = he.length_m;
    }
  }
  tr.heading_sigma_per_step_rad =
      he.valid ? o.measured_heading_floor_radians : o.heading_sigma_radians;
  // Odometry covariance: the steps between consecutive nodes. The measured
  // error between steps i and j of one displacement, sigma^2 exp(-|s_i -
  // s_j| / length) a_i a_j^T (a = d displacement / d heading), summed in
  // O(n) by the kernel's recursion: S_i = a_i + r_i S_{i-1} with r_i =
  // exp(-(s_i - s_{i-1}) / length) holds sum_{j <= i} of a_j's weights, and
  // the double sum is sum_i (a_i S_i^T + S_i a_i^T - a_i a_i^T).
  std::size_t step = 0;
  while (step < pdr.steps.size() && !times.empty() && pdr.steps[step].t_ns <= times.front()) ++step;
  for (std::size_t k = 0; k + 1 < times.size(); ++k) {
    Eigen::Matrix2d cov = o.min_sigma_m * o.min_sigma_m * Eigen::Matrix2d::Identity();
    Eigen::Matrix2d correlated = Eigen::Matrix2d::Zero();
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();  // S_0 = 0
    for (; step < pdr.steps.size() && pdr.steps[step].t_ns <= times[k + 1]; ++step) {
      const PdrStep& st = pdr.steps[step];
      AddStepNoise(st.length_m, st.yaw_radians, o.step_length_sigma_m,
                   tr.heading_sigma_per_step_rad, &cov);
      if (!he.valid) continue;
      const Eigen::Vector2d a =
          st.length_m * Eigen::Vector2d(-std::sin(st.yaw_radians), std::cos(st.yaw_radians));
      sum = a + std::exp(-st.length_m / he.length_m) * sum;
      correlated += a * sum.transpose() + sum * a.transpose() - a * a.transpose();
    }
    tr.delta_covariance_m2.push_back(cov + he.sigma_rad * he.sigma_rad * correlated);
  }
  for (const Timed& r : readings) {
    const int node = node_of(r.t);
    const Eigen::Vector2d lever =
        PathAt(tr.dr_t_ns, tr.dr_path_xy_m, r.t) - tr.dr_xy_m[static_cast<std::size_t>(node)];
    tr.readings.push_back({node, r.r->bssid, r.r->rssi_dbm, lever});
  }
  for (const MarkedLocation& m : s.marks) {
    const int node =
        static_cast<int>(std::lower_bound(times.begin(), times.end(), m.t_ns) - times.begin());
    tr.marks.push_back({node, Eigen::Vector2d(m.x_m, m.y_m)});
  }
  if (o.keep_particle_input && !s.marks.empty()) {
    // PDR from the first mark, as `iloc track --method particle` runs it
    // (its steps start there).
    const MarkedLocation& m = s.marks.front();
    tr.particle_input = ParticleInputFromSession(s, RunPdr(s, pdr_options, m.t_ns, m.x_m, m.y_m),
                                                 o.particle_min_rssi_dbm);
  }
  return tr;
}

Track TrackFromPlaza(const PlazaData& d, const std::string& id, const TrackFromPlazaOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  if (d.odo_t_s.empty()) throw std::invalid_argument("plaza '" + id + "': no odometry rows");
  Track tr;
  tr.id = id;
  tr.device = "plaza";
  tr.kind = MeasurementKind::kRange;
  double x = 0, y = 0, th = 0;
  TimeNs t_start = SecondsToNs(d.odo_t_s.front()) - 1;
  if (!d.truth.empty()) {
    x = d.truth.front().x_m;
    y = d.truth.front().y_m;
    th = d.truth.front().yaw_radians;
    t_start = std::min(t_start, d.truth.front().t_ns);
    tr.known_start_xy_m = Eigen::Vector2d(x, y);
    tr.known_start_heading = true;
  }
  // Full-rate dead reckoning: row k moves along the heading, then turns, and
  // ends at odo_t[k]; each row's noise is kept for the node covariances.
  tr.dr_t_ns.push_back(t_start);
  tr.dr_path_xy_m.push_back({x, y});
  std::vector<Eigen::Matrix2d> row_cov;
  for (std::size_t k = 0; k < d.odo_t_s.size(); ++k) {
    const double dist = d.odo_distance_m[k];
    Eigen::Matrix2d c = Eigen::Matrix2d::Zero();
    AddStepNoise(dist, th, o.distance_sigma_m + o.distance_sigma_fraction * std::abs(dist),
                 o.heading_sigma_per_m * std::abs(dist) + 1e-4, &c);
    x += dist * std::cos(th);
    y += dist * std::sin(th);
    th += d.odo_dtheta_rad[k];
    const TimeNs t = SecondsToNs(d.odo_t_s[k]);
    if (t <= tr.dr_t_ns.back()) continue;  // repeated time: merged
    tr.dr_t_ns.push_back(t);
    tr.dr_path_xy_m.push_back({x, y});
    row_cov.push_back(c);
  }
  std::vector<TimeNs> times = {t_start};
  for (const PlazaRange& r : d.ranges) times.push_back(SecondsToNs(r.t_s));
  std::sort(times.begin(), times.end());
  times.erase(std::unique(times.begin(), times.end()), times.end());
  tr.node_t_ns = times;
  for (TimeNs t : times) tr.dr_xy_m.push_back(PathAt(tr.dr_t_ns, tr.dr_path_xy_m, t));
  std::size_t row = 0;
  for (std::size_t k = 0; k + 1 < times.size(); ++k) {
    Eigen::Matrix2d cov = o.min_sigma_m * o.min_sigma_m * Eigen::Matrix2d::Identity();
    for (; row < row_cov.size() && tr.dr_t_ns[row + 1] <= times[k + 1]; ++row) cov += row_cov[row];
    tr.delta_covariance_m2.push_back(cov);
  }
  for (const PlazaRange& r : d.ranges) {
    const int node = static_cast<int>(
        std::lower_bound(times.begin(), times.end(), SecondsToNs(r.t_s)) - times.begin());
    tr.readings.push_back({node, std::to_string(r.beacon), r.range_m});
  }
  return tr;
}

}  // namespace iloc
