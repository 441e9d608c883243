// The simulator (iloc/sim/simulator.h). Each session is simulated in two
// passes: kinematics (position, heading, gait phase per IMU tick), then the
// sensors read off those states. Every session draws from its own random
// stream, so adding a session does not change the others.

#include "iloc/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "iloc/core/angles.h"
#include "iloc/radio/path_loss.h"
#include "internal/random.h"

namespace iloc {
namespace {

using internal::Rng;

// Per-AP spatially correlated shadowing as random Fourier features:
// s(p) = sigma sqrt(2/M) sum cos(k_i . p + b_i), k_i ~ N(0, I / l^2), whose
// covariance is sigma^2 exp(-|dp|^2 / (2 l^2)).
class ShadowingField {
 public:
  static constexpr int kFeatures = 64;
  ShadowingField(double sigma_db, double correlation_m, Rng* rng) : sigma_db_(sigma_db) {
    if (correlation_m <= 0.0) return;
    for (int i = 0; i < kFeatures; ++i) {
      kx_[i] = rng->Normal() / correlation_m;
      ky_[i] = rng->Normal() / correlation_m;
      b_[i] = rng->Uniform(0.0, 2.0 * kPi);
    }
    correlated_ = true;
  }
  // The static shadowing at (x, y); independent draws when uncorrelated.
  double At(double x, double y, Rng* rng) const {
    if (!correlated_) return sigma_db_ * rng->Normal();
    double s = 0.0;
    for (int i = 0; i < kFeatures; ++i) {
      s += std::cos(kx_[i] * x + ky_[i] * y + b_[i]);
    }
    return sigma_db_ * std::sqrt(2.0 / kFeatures) * s;
  }

 private:
  double sigma_db_;
  bool correlated_ = false;
  double kx_[kFeatures] = {}, ky_[kFeatures] = {}, b_[kFeatures] = {};
};

bool SegmentsCross(double ax, double ay, double bx, double by, const Wall& w) {
  auto orient = [](double px, double py, double qx, double qy, double rx, double ry) {
    return (qx - px) * (ry - py) - (qy - py) * (rx - px);
  };
  const double d1 = orient(w.x0_m, w.y0_m, w.x1_m, w.y1_m, ax, ay);
  const double d2 = orient(w.x0_m, w.y0_m, w.x1_m, w.y1_m, bx, by);
  const double d3 = orient(ax, ay, bx, by, w.x0_m, w.y0_m);
  const double d4 = orient(ax, ay, bx, by, w.x1_m, w.y1_m);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0));
}

// Rounds to a multiple of `step` (a power of ten), as a sensor's resolution
// does; dividing by the exact inverse keeps the decimal short in the file.
double Quantize(double v, double step) {
  const double inverse = std::round(1.0 / step);
  return std::round(v * inverse) / inverse;
}

Eigen::Vector3d Quantize(const Eigen::Vector3d& v, double step) {
  return Eigen::Vector3d(Quantize(v.x(), step), Quantize(v.y(), step), Quantize(v.z(), step));
}

// One IMU tick of the walker's motion.
struct KinematicState {
  double t_s;
  double x, y;
  double yaw;       // walking direction, map angle
  double yaw_rate;  // rad/s
  double speed;     // m/s
  double phase;     // gait phase (rad); a step at every multiple of 2 pi
  double gait;      // 0..1 gait amplitude (ramps at start and stop)
};

// The walker's own acceleration over a stride (m/s^2): vertical bounce
// (amplitude `vertical`), fore-aft surge and sideways sway (scaled by the
// gait's 0..1 intensity), at gait phase `phase` (a step every 2 pi).
Eigen::Vector3d GaitAcceleration(double vertical, double gait, double phase) {
  return {vertical * (0.75 * std::cos(phase) + 0.25 * std::cos(2 * phase)),
          0.35 * vertical * std::sin(phase), gait * 0.4 * std::sin(phase / 2)};
}

// The low-pass a phone's step counter smooths its activity with before it
// reads a stride's extremes (motion/step_detector.h's default time
// constant). Weinberg's k is published for filtered accelerations, so the
// walker's relation holds for the activity as the counter measures it.
constexpr double kCounterSmoothingS = 0.045;

// The range over a stride of the activity |a - g| (the norm of
// GaitAcceleration) of steady walking with vertical amplitude `vertical` at
// `cadence_hz`, sampled at `rate_hz` and smoothed by the counter's low-pass
// (kCounterSmoothingS): the extremes over the last two steps of eight,
// once the filter has settled (the norm repeats every step).
double MeasuredActivityRange(double vertical, double cadence_hz, double rate_hz) {
  const double dt = 1.0 / rate_hz;
  const double gain = 1.0 - std::exp(-dt / kCounterSmoothingS);
  const int per_step = std::max(4, static_cast<int>(std::ceil(rate_hz / cadence_hz)));
  double smoothed = GaitAcceleration(vertical, 1.0, 0.0).norm();
  double lo = 1e300, hi = 0;
  for (int i = 0; i < 8 * per_step; ++i) {
    const double phase = 2 * 3.14159265358979323846 * cadence_hz * dt * i;
    smoothed += gain * (GaitAcceleration(vertical, 1.0, phase).norm() - smoothed);
    if (i >= 6 * per_step) {
      lo = std::min(lo, smoothed);
      hi = std::max(hi, smoothed);
    }
  }
  return hi - lo;
}

// The vertical amplitude whose steady walking gives a measured activity
// range (MeasuredActivityRange) of `range_mps2`. Above about 0.5 m/s^2 the
// range grows monotonically with the amplitude (below, the fixed sway
// dominates); the targets are at least 2 m/s^2, so bisection over
// [0, 8 range + 1] finds it (the low-pass takes about a quarter off the
// range at 50 Hz).
double GaitAmplitudeForActivityRange(double range_mps2, double cadence_hz, double rate_hz) {
  double a = 0.0, b = 8.0 * range_mps2 + 1.0;
  for (int it = 0; it < 60; ++it) {
    const double m = 0.5 * (a + b);
    (MeasuredActivityRange(m, cadence_hz, rate_hz) < range_mps2 ? a : b) = m;
  }
  return 0.5 * (a + b);
}

struct WalkResult {
  std::vector<KinematicState> states;
  std::vector<double> step_times_s;
  std::vector<MarkedLocation> marks;
};

// Pass 1: the walker follows the route with a bounded turn rate.
WalkResult SimulateWalk(const WalkPlan& plan, double rate_hz, Rng* rng) {
  const std::size_t n_points = plan.route_xy_m.size() / 2;
  if (plan.route_xy_m.size() % 2 != 0 || n_points < 2) {
    throw std::invalid_argument("walk " + plan.session_id +
                                ": route needs at least two (x, y) points");
  }
  if (!plan.mark_at.empty() && plan.mark_at.size() != n_points) {
    throw std::invalid_argument("walk " + plan.session_id +
                                ": mark_at must have one entry per waypoint");
  }
  if (plan.step_length_m <= 0 || plan.cadence_hz <= 0) {
    throw std::invalid_argument("walk " + plan.session_id +
                                ": step length and cadence must be positive");
  }
  auto px = [&](std::size_t i) { return plan.route_xy_m[2 * i]; };
  auto py = [&](std::size_t i) { return plan.route_xy_m[2 * i + 1]; };
  auto marked = [&](std::size_t i) { return plan.mark_at.empty() || plan.mark_at[i]; };

  const double dt = 1.0 / rate_hz;
  constexpr double kTurnGain = 3.0;                     // 1/s
  const double kMaxTurnRate = DegreesToRadians(100.0);  // rad/s
  constexpr double kReachedM = 0.35;
  constexpr double kRampS = 0.8;

  WalkResult out;
  KinematicState s{};
  s.t_s = plan.start_time_s;
  s.x = px(0);
  s.y = py(0);
  s.yaw = std::atan2(py(1) - py(0), px(1) - px(0));
  s.phase = kPi;  // the first step comes half a cycle after setting off
  double cadence = plan.cadence_hz;
  double step_length = plan.step_length_m;
  if (marked(0)) out.marks.push_back({SecondsToNs(s.t_s), s.x, s.y});

  auto push = [&]() {
    out.states.push_back(s);
    s.t_s += dt;
  };
  // Standing still at the start.
  for (double t = 0; t < plan.stand_s; t += dt) push();

  std::size_t target = 1;
  double walked_s = 0.0;
  double stop_ramp = 1.0;
  bool stopping = false;
  const double max_walk_s = 100000.0;
  while (walked_s < max_walk_s) {
    const double dx = px(target) - s.x, dy = py(target) - s.y;
    const double dist = std::hypot(dx, dy);
    const double err = NormalizeAngle(std::atan2(dy, dx) - s.yaw);
    const bool last = target + 1 == n_points;
    if (dist < kReachedM || (dist < 1.0 && std::abs(err) > kPi / 2)) {
      if (marked(target)) {
        out.marks.push_back({SecondsToNs(s.t_s), s.x, s.y});
      }
      if (last) break;
      ++target;
      continue;
    }
    // Slow down into the final waypoint.
    if (last && dist < 1.2 * step_length) stopping = true;
    const double ramp_up = std::min(1.0, walked_s / kRampS);
    if (stopping) stop_ramp = std::max(0.35, stop_ramp - dt / kRampS);
    s.gait = ramp_up * stop_ramp;
    s.yaw_rate = std::clamp(kTurnGain * err, -kMaxTurnRate, kMaxTurnRate);
    s.speed = step_length * cadence * std::max(0.2, s.gait);
    s.yaw = NormalizeAngle(s.yaw + s.yaw_rate * dt);
    s.x += s.speed * dt * std::cos(s.yaw);
    s.y += s.speed * dt * std::sin(s.yaw);
    const double before = s.phase;
    s.phase += 2.0 * kPi * cadence * dt;
    if (std::floor(s.phase / (2 * kPi)) > std::floor(before / (2 * kPi))) {
      out.step_times_s.push_back(s.t_s);
      // The next step varies a little in rhythm and length.
      cadence = plan.cadence_hz * (1.0 + 0.03 * rng->Normal());
      step_length = plan.step_length_m * (1.0 + 0.04 * rng->Normal());
    }
    push();
    walked_s += dt;
  }
  // Standing still at the end.
  s.speed = s.yaw_rate = s.gait = 0.0;
  for (double t = 0; t < plan.stand_s; t += dt) push();
  return out;
}

Eigen::Matrix3d DeviceToEarth(double yaw, double pitch, double roll) {
  // Top of the phone (device +y) along the walking direction when level.
  return (Eigen::AngleAxisd(yaw - kPi / 2, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

struct DeviceModel {
  double offset_db = 0;
  double accel_scale = 1;
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();
};

class SessionSimulator {
 public:
  SessionSimulator(const Scenario& sc, const std::vector<ShadowingField>& shadowing,
                   const std::map<std::string, DeviceModel>& devices)
      : sc_(sc), shadowing_(shadowing), devices_(devices) {}

  // The undisturbed earth field (earth frame, uT).
  Eigen::Vector3d EarthField() const {
    const double dip = DegreesToRadians(sc_.imu.dip_degrees);
    const double dec = DegreesToRadians(sc_.imu.declination_degrees);
    const double h = sc_.imu.earth_field_ut * std::cos(dip);
    return {h * std::sin(dec), h * std::cos(dec), -sc_.imu.earth_field_ut * std::sin(dip)};
  }

  // The magnetic field (earth frame, uT) at (x, y), disturbances included.
  Eigen::Vector3d Field(double x, double y) const {
    Eigen::Vector3d b = EarthField();
    for (const MagneticDisturbance& d : sc_.imu.disturbances) {
      const double r2 = (x - d.x_m) * (x - d.x_m) + (y - d.y_m) * (y - d.y_m);
      const double w = std::exp(-r2 / (2 * d.radius_m * d.radius_m));
      b += w * Eigen::Vector3d(d.east_ut, d.north_ut, d.up_ut);
    }
    return b;
  }

  // One scan delivered at time t; each AP was heard shortly before, where
  // `where(time)` puts the walker then. `last` holds each AP's previous
  // reading for stale repeats.
  WifiScan Scan(double t_s, const std::function<Eigen::Vector2d(double)>& where,
                const DeviceModel& device, std::map<std::size_t, WifiReading>* last,
                Rng* rng) const {
    WifiScan scan;
    scan.t_ns = SecondsToNs(t_s);
    const RadioOptions& r = sc_.radio;
    for (std::size_t i = 0; i < sc_.aps.size(); ++i) {
      const TrueAp& ap = sc_.aps[i];
      auto it = last->find(i);
      if (it != last->end() && rng->Bernoulli(r.stale_probability)) {
        scan.readings.push_back(it->second);  // cached: old value, old time
        continue;
      }
      // The phone heard it shortly before it delivered the scan (ms), there.
      const TimeNs heard_ns =
          SecondsToNs(t_s - rng->Uniform(0.05, 0.6)) / kNsPerMillisecond * kNsPerMillisecond;
      const Eigen::Vector2d at = where(NsToSeconds(heard_ns));
      const double x = at.x(), y = at.y();
      const double rssi = PredictRssiDbm(sc_.building, ap, x, y) + shadowing_[i].At(x, y, rng) +
                          device.offset_db + r.temporal_sigma_db * rng->Normal();
      const double measured = std::round(rssi);
      if (measured < r.sensitivity_dbm || rng->Bernoulli(r.drop_probability)) {
        continue;
      }
      WifiReading reading;
      reading.bssid = ap.bssid;
      reading.ssid = ap.ssid;
      reading.rssi_dbm = std::max(measured, -120.0);
      reading.freq_mhz = ap.freq_mhz;
      reading.last_seen_t_ns = heard_ns;
      (*last)[i] = reading;
      scan.readings.push_back(std::move(reading));
    }
    return scan;
  }

  void Walk(const WalkPlan& plan, Rng* rng, Session* session, SessionTruth* truth) const {
    const WalkResult walk = SimulateWalk(plan, sc_.imu.rate_hz, rng);
    const DeviceModel& device = devices_.at(plan.device_id);
    const ImuOptions& o = sc_.imu;
    const double dt = 1.0 / o.rate_hz;
    const std::size_t n = walk.states.size();
    const double pitch0 = DegreesToRadians(plan.pitch_degrees);
    // Longer steps bounce harder: the walker's bounce follows Weinberg's
    // relation L = k (a_max - a_min)^(1/4) with a k of its own (published
    // values are 0.41-0.5), the range clamped to what phones record
    // (2-12 m/s^2). a_max - a_min is the range of the orientation-free
    // activity |a - g| over a stride (motion/step_length.h) as the step
    // counter measures it, sampled and smoothed, which the waveform below
    // makes smaller than its vertical amplitude: the amplitude is solved for
    // so that the measured activity has that range.
    const double weinberg_k = rng->Uniform(0.42, 0.50);
    const double gait_accel = GaitAmplitudeForActivityRange(
        std::clamp(std::pow(plan.step_length_m / weinberg_k, 4.0), 2.0, 12.0), plan.cadence_hz,
        sc_.imu.rate_hz);

    // Attitude per tick (gait sway on pitch and roll).
    std::vector<Eigen::Matrix3d> attitude(n);
    for (std::size_t k = 0; k < n; ++k) {
      const KinematicState& s = walk.states[k];
      const double pitch = pitch0 + s.gait * DegreesToRadians(2.0) * std::sin(s.phase);
      const double roll = s.gait * DegreesToRadians(3.0) * std::sin(s.phase / 2);
      attitude[k] = DeviceToEarth(s.yaw, pitch, roll);
    }
    const Eigen::Vector3d gyro_bias(o.gyro_bias_sigma_radps * rng->Normal(),
                                    o.gyro_bias_sigma_radps * rng->Normal(),
                                    o.gyro_bias_sigma_radps * rng->Normal());
    double rv_yaw_error = 0.0;  // the phone's fused yaw lags the compass
    const Eigen::Vector3d earth = EarthField();

    if (plan.record_imu) {
      session->imu.reserve(n);
      for (std::size_t k = 0; k < n; ++k) {
        const KinematicState& s = walk.states[k];
        const Eigen::Matrix3d& R = attitude[k];
        // Body rate from the attitude's central difference.
        const Eigen::Matrix3d& Ra = attitude[k == 0 ? 0 : k - 1];
        const Eigen::Matrix3d& Rb = attitude[k + 1 == n ? k : k + 1];
        const double span =
            dt * static_cast<double>((k + 1 == n ? k : k + 1) - (k == 0 ? 0 : k - 1));
        const Eigen::AngleAxisd delta(Ra.transpose() * Rb);
        const Eigen::Vector3d omega = span > 0
                                          ? Eigen::Vector3d(delta.axis() * delta.angle() / span)
                                          : Eigen::Vector3d::Zero();
        // World acceleration: vertical bounce, fore-aft surge, sway,
        // centripetal.
        const Eigen::Vector3d fwd(std::cos(s.yaw), std::sin(s.yaw), 0);
        const Eigen::Vector3d left(-std::sin(s.yaw), std::cos(s.yaw), 0);
        const Eigen::Vector3d gait_a = GaitAcceleration(s.gait * gait_accel, s.gait, s.phase);
        const double a_v = gait_a(0), a_f = gait_a(1);
        const double a_l = gait_a(2) + s.speed * s.yaw_rate;
        const Eigen::Vector3d a_world = a_v * Eigen::Vector3d::UnitZ() + a_f * fwd + a_l * left;
        const Eigen::Vector3d gravity(0, 0, o.gravity_mps2);
        auto noise3 = [&](double sigma) {
          return Eigen::Vector3d(sigma * rng->Normal(), sigma * rng->Normal(),
                                 sigma * rng->Normal());
        };
        ImuSample sample;
        sample.t_ns = SecondsToNs(s.t_s);
        sample.accel_mps2 = Quantize(device.accel_scale * (R.transpose() * (a_world + gravity)) +
                                         device.accel_bias + noise3(o.accel_noise_mps2),
                                     1e-4);
        sample.linear_accel_mps2 =
            Quantize(R.transpose() * a_world + noise3(o.accel_noise_mps2), 1e-4);
        sample.gyro_radps = Quantize(omega + gyro_bias + noise3(o.gyro_noise_radps), 1e-5);
        const Eigen::Vector3d field = Field(s.x, s.y);
        sample.mag_ut = Quantize(R.transpose() * field + noise3(o.mag_noise_ut), 1e-3);
        // Compass error of the disturbed field, low-passed (tau = 3 s).
        const double compass_error =
            NormalizeAngle(std::atan2(field.y(), field.x()) - std::atan2(earth.y(), earth.x()));
        rv_yaw_error += (dt / 3.0) * NormalizeAngle(compass_error - rv_yaw_error);
        // The fused yaw is computed against the disturbed north: it reads
        // the heading as if rotated by -error.
        const Eigen::Quaterniond q(Eigen::AngleAxisd(-rv_yaw_error, Eigen::Vector3d::UnitZ()) *
                                   Eigen::Quaterniond(R));
        Eigen::Vector4d qc(Quantize(q.w(), 1e-6), Quantize(q.x(), 1e-6), Quantize(q.y(), 1e-6),
                           Quantize(q.z(), 1e-6));
        qc.normalize();
        sample.rotation = Eigen::Quaterniond(qc[0], qc[1], qc[2], qc[3]);
        sample.fields = kImuAccel | kImuGyro | kImuMag | kImuLinearAccel | kImuRotation;
        session->imu.push_back(sample);
      }
    }

    // Scans along the walk.
    std::map<std::size_t, WifiReading> last;
    const RadioOptions& r = sc_.radio;
    const double t0 = walk.states.front().t_s, t1 = walk.states.back().t_s;
    for (double t = t0 + rng->Uniform(0.0, r.scan_interval_max_s); t <= t1;
         t += rng->Uniform(r.scan_interval_min_s, r.scan_interval_max_s)) {
      auto state_at = [&](double when) -> const KinematicState& {
        const double i = std::round((when - t0) * o.rate_hz);
        return walk.states[std::min(n - 1, static_cast<std::size_t>(std::max(0.0, i)))];
      };
      const KinematicState& s = state_at(t);
      session->scans.push_back(Scan(
          s.t_s,
          [&](double when) {
            const KinematicState& h = state_at(when);
            return Eigen::Vector2d(h.x, h.y);
          },
          device, &last, rng));
    }
    session->marks = walk.marks;

    for (double t : walk.step_times_s) truth->step_t_ns.push_back(SecondsToNs(t));
    const std::size_t stride = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::round(o.rate_hz / sc_.truth_rate_hz)));
    for (std::size_t k = 0; k < n; k += stride) {
      const KinematicState& s = walk.states[k];
      truth->trajectory.push_back({SecondsToNs(s.t_s), s.x, s.y, s.yaw});
    }
    truth->step_length_m = plan.step_length_m;
  }

  void Survey(const SurveyPlan& plan, Rng* rng, Session* session, SessionTruth* truth) const {
    if (plan.points_xy_m.size() % 2 != 0 || plan.points_xy_m.empty() || plan.scans_per_point < 1) {
      throw std::invalid_argument("survey " + plan.session_id +
                                  ": needs (x, y) points and >= 1 scan each");
    }
    const DeviceModel& device = devices_.at(plan.device_id);
    std::map<std::size_t, WifiReading> last;
    double t = plan.start_time_s;
    for (std::size_t i = 0; i + 1 < plan.points_xy_m.size(); i += 2) {
      const double x = plan.points_xy_m[i], y = plan.points_xy_m[i + 1];
      if (i > 0) {  // walk over from the previous point at 1 m/s
        t += std::hypot(x - plan.points_xy_m[i - 2], y - plan.points_xy_m[i - 1]);
      }
      session->marks.push_back({SecondsToNs(t), x, y});
      truth->trajectory.push_back({SecondsToNs(t), x, y, 0.0});
      for (int k = 0; k < plan.scans_per_point; ++k) {
        t += rng->Uniform(sc_.radio.scan_interval_min_s, sc_.radio.scan_interval_max_s);
        session->scans.push_back(Scan(
            t, [&](double) { return Eigen::Vector2d(x, y); }, device, &last, rng));
        truth->trajectory.push_back({SecondsToNs(t), x, y, 0.0});
      }
      t += 1.0;
    }
  }

 private:
  const Scenario& sc_;
  const std::vector<ShadowingField>& shadowing_;
  const std::map<std::string, DeviceModel>& devices_;
};

}  // namespace

bool RadioOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "RadioOptions: " + what;
    return false;
  };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  auto probability = [](double p) { return p >= 0 && p <= 1; };
  if (!nonneg(shadowing_sigma_db)) return fail("shadowing_sigma_db must be finite and >= 0");
  if (!nonneg(shadowing_correlation_m)) {
    return fail("shadowing_correlation_m must be finite and >= 0 (0: independent)");
  }
  if (!nonneg(temporal_sigma_db)) return fail("temporal_sigma_db must be finite and >= 0");
  if (!std::isfinite(sensitivity_dbm)) return fail("sensitivity_dbm must be finite");
  if (!probability(drop_probability)) return fail("drop_probability must be in [0, 1]");
  if (!probability(stale_probability)) return fail("stale_probability must be in [0, 1]");
  if (!(std::isfinite(scan_interval_min_s) && scan_interval_min_s > 0)) {
    return fail("scan_interval_min_s must be finite and > 0");
  }
  if (!(std::isfinite(scan_interval_max_s) && scan_interval_max_s >= scan_interval_min_s)) {
    return fail("scan_interval_max_s must be finite and >= scan_interval_min_s");
  }
  if (!nonneg(device_offset_sigma_db))
    return fail("device_offset_sigma_db must be finite and >= 0");
  return true;
}

bool ImuOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "ImuOptions: " + what;
    return false;
  };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(rate_hz)) return fail("rate_hz must be finite and > 0");
  if (!nonneg(accel_noise_mps2) || !nonneg(gyro_noise_radps) || !nonneg(gyro_bias_sigma_radps) ||
      !nonneg(mag_noise_ut)) {
    return fail(
        "accel_noise_mps2, gyro_noise_radps, gyro_bias_sigma_radps and mag_noise_ut must be "
        "finite and >= 0");
  }
  if (!positive(earth_field_ut)) return fail("earth_field_ut must be finite and > 0");
  if (!(dip_degrees >= -90 && dip_degrees <= 90)) return fail("dip_degrees must be in [-90, 90]");
  if (!std::isfinite(declination_degrees)) return fail("declination_degrees must be finite");
  if (!positive(gravity_mps2)) return fail("gravity_mps2 must be finite and > 0");
  for (std::size_t i = 0; i < disturbances.size(); ++i) {
    const MagneticDisturbance& d = disturbances[i];
    const std::string name = "disturbances[" + std::to_string(i) + "]";
    if (!positive(d.radius_m)) return fail(name + ".radius_m must be finite and > 0");
    if (!std::isfinite(d.x_m) || !std::isfinite(d.y_m) || !std::isfinite(d.east_ut) ||
        !std::isfinite(d.north_ut) || !std::isfinite(d.up_ut)) {
      return fail(name + ": x_m, y_m, east_ut, north_ut and up_ut must be finite");
    }
  }
  return true;
}

double PredictRssiDbm(const Building& building, const TrueAp& ap, double x_m, double y_m) {
  const double d = std::max(0.5, std::hypot(x_m - ap.x_m, y_m - ap.y_m));
  double rssi = ap.a_dbm - 10.0 * ap.gamma * std::log10(d);
  for (const Wall& w : building.walls) {
    if (SegmentsCross(ap.x_m, ap.y_m, x_m, y_m, w)) rssi -= w.attenuation_db;
  }
  return rssi;
}

Simulation Simulate(const Scenario& scenario, std::uint64_t seed) {
  std::string error;
  if (!scenario.radio.IsValid(&error) || !scenario.imu.IsValid(&error)) {
    throw std::invalid_argument("scenario " + scenario.name + ": " + error);
  }
  if (!(std::isfinite(scenario.truth_rate_hz) && scenario.truth_rate_hz > 0)) {
    throw std::invalid_argument("scenario " + scenario.name + ": truth_rate_hz must be positive");
  }
  const RadioOptions& r = scenario.radio;
  Simulation sim;
  GroundTruth& truth = sim.truth;
  truth.scenario = scenario.name;
  truth.seed = seed;
  truth.building = scenario.building;
  truth.aps = scenario.aps;
  truth.shadowing_sigma_db = r.shadowing_sigma_db;

  // Stream 0: radio fields and devices; stream first_session_stream + i:
  // session i.
  Rng world = Rng::Derive(seed, 0);
  std::vector<ShadowingField> shadowing;
  shadowing.reserve(scenario.aps.size());
  for (std::size_t i = 0; i < scenario.aps.size(); ++i) {
    shadowing.emplace_back(r.shadowing_sigma_db, r.shadowing_correlation_m, &world);
  }
  std::map<std::string, DeviceModel> devices;
  auto add_device = [&](const std::string& id) {
    if (devices.count(id) != 0) return;
    DeviceModel d;
    d.offset_db = r.device_offset_sigma_db * world.Normal();
    d.accel_scale = 1.0 + 0.015 * world.Normal();
    d.accel_bias =
        Eigen::Vector3d(0.03 * world.Normal(), 0.03 * world.Normal(), 0.03 * world.Normal());
    devices[id] = d;
    truth.device_offsets_db[id] = d.offset_db;
  };
  for (const WalkPlan& w : scenario.walks) add_device(w.device_id);
  for (const SurveyPlan& s : scenario.surveys) add_device(s.device_id);

  const SessionSimulator simulator(scenario, shadowing, devices);
  std::uint64_t stream = scenario.first_session_stream;
  auto new_session = [&](const std::string& id, const std::string& device) {
    Session session;
    session.id = id;
    session.device.id = device;
    session.device.model = "simulated phone " + device;
    session.building = scenario.building.name;
    session.floor = scenario.floor;
    session.source =
        "iloc simulate --scenario " + scenario.name + " --seed " + std::to_string(seed);
    return session;
  };
  for (const WalkPlan& plan : scenario.walks) {
    Rng rng = Rng::Derive(seed, stream++);
    Session session = new_session(plan.session_id, plan.device_id);
    SessionTruth st;
    st.session_id = plan.session_id;
    st.walker_id = plan.walker_id;
    simulator.Walk(plan, &rng, &session, &st);
    sim.sessions.push_back(std::move(session));
    truth.sessions.push_back(std::move(st));
  }
  for (const SurveyPlan& plan : scenario.surveys) {
    Rng rng = Rng::Derive(seed, stream++);
    Session session = new_session(plan.session_id, plan.device_id);
    SessionTruth st;
    st.session_id = plan.session_id;
    st.walker_id = "surveyor";
    simulator.Survey(plan, &rng, &session, &st);
    sim.sessions.push_back(std::move(session));
    truth.sessions.push_back(std::move(st));
  }
  return sim;
}

}  // namespace iloc
