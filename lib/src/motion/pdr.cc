#include "iloc/motion/pdr.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "iloc/core/angles.h"

namespace iloc {
namespace {

// Index of the first sample at or after t.
std::size_t IndexAt(const std::vector<ImuSample>& imu, TimeNs t) {
  return static_cast<std::size_t>(
      std::lower_bound(imu.begin(), imu.end(), t,
                       [](const ImuSample& s, TimeNs v) { return s.t_ns < v; }) -
      imu.begin());
}

// Circular mean of the valid yaws in [begin, end]; NaN if none.
double MeanYaw(const std::vector<double>& yaw, std::size_t begin, std::size_t end) {
  double c = 0, s = 0;
  for (std::size_t i = begin; i <= end && i < yaw.size(); ++i) {
    if (std::isnan(yaw[i])) continue;
    c += std::cos(yaw[i]);
    s += std::sin(yaw[i]);
  }
  return c == 0 && s == 0 ? std::nan("") : std::atan2(s, c);
}

// The rotation about the vertical integrated from the gyroscope, per sample
// (radians, from 0 at the first sample with both; NaN before): the rate
// projected on the up direction the low-passed accelerometer gives (time
// constant 1 s), so that a gyro bias tilting an integrated attitude does not
// leak into the yaw when the walker turns. A gap over 1 s is not integrated.
std::vector<double> GyroVerticalYaw(const std::vector<ImuSample>& imu) {
  std::vector<double> yaw(imu.size(), std::nan(""));
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  bool have_up = false, started = false;
  double psi = 0;
  TimeNs last_up = 0, last_gyro = 0;
  for (std::size_t i = 0; i < imu.size(); ++i) {
    const ImuSample& s = imu[i];
    if (s.Has(kImuAccel) && s.accel_mps2.allFinite()) {
      const double dt = have_up ? NsToSeconds(s.t_ns - last_up) : 0.0;
      const double w = have_up && dt >= 0 && dt < 1.0 ? 1.0 - std::exp(-dt / 1.0) : 1.0;
      up += w * (s.accel_mps2 - up);
      have_up = true;
      last_up = s.t_ns;
    }
    if (s.Has(kImuGyro) && s.gyro_radps.allFinite() && have_up && up.norm() > 1e-6) {
      if (started) {
        const double dt = NsToSeconds(s.t_ns - last_gyro);
        if (dt > 0 && dt < 1.0) psi += s.gyro_radps.dot(up.normalized()) * dt;
      }
      started = true;
      last_gyro = s.t_ns;
    }
    if (started) yaw[i] = psi;
  }
  return yaw;
}

// The detrending EstimateHeadingError applies (a line fitted over a window
// of the steps, read at each step) as a linear operator, row by row: row i
// holds the window [lo, hi) and the line's coefficients there, so that the
// residual at i is d_i - sum_k h_ik d_k with h_ik = 1 / n + (t_i - mt) (t_k
// - mt) / (n var_t).
struct DetrendRow {
  std::size_t lo = 0, hi = 0;
  double t = 0, mt = 0, var_t = 0;
  double Coefficient(double t_k) const {
    const double n = static_cast<double>(hi - lo);
    return 1.0 / n + (var_t > 1e-9 ? (t - mt) * (t_k - mt) / (n * var_t) : 0.0);
  }
};

// K v for the unit exponential kernel K_jk = exp(-|s_j - s_k| / length) at
// increasing positions s, given decay[j] = exp(-(s_j - s_{j-1}) / length):
// O(n) by the kernel's recursions forward and back (each pass sums one side,
// the diagonal counted once).
std::vector<double> KernelTimes(const std::vector<double>& decay, const std::vector<double>& v) {
  const std::size_t n = v.size();
  std::vector<double> forward(n), out(n);
  double f = 0;
  for (std::size_t j = 0; j < n; ++j) forward[j] = f = v[j] + (j > 0 ? decay[j] * f : 0.0);
  double b = 0;
  for (std::size_t j = n; j-- > 0;) {
    b = v[j] + (j + 1 < n ? decay[j + 1] * b : 0.0);
    out[j] = forward[j] + b - v[j];
  }
  return out;
}

// Where an autocorrelation, given lag by lag from lag 1, first falls below
// 1/e, interpolated between the lags around it (lag 0 is 1); `censored`
// when it never does.
double OneOverECrossing(const std::vector<double>& rho, bool* censored) {
  const double target = std::exp(-1.0);
  double prev = 1.0;
  for (std::size_t l = 0; l < rho.size(); ++l) {
    if (rho[l] < target) {
      *censored = false;
      return static_cast<double>(l) + (prev - target) / (prev - rho[l]);
    }
    prev = rho[l];
  }
  *censored = true;
  return static_cast<double>(rho.size());
}

// What the detrended residual of a unit Gauss-Markov error of correlation
// `length` (m walked) is expected to show at the steps (positions s, times
// t, the detrending `rows`): its variance and its autocorrelation at lags 1
// to max_lag, averaged over at most kRows rows spread over the walk (each
// exact: a_i^T K a_j with a_i = e_i - h_i).
struct ExpectedResidual {
  double variance = 0;
  std::vector<double> rho;
};
ExpectedResidual ExpectResidual(const std::vector<double>& s, const std::vector<double>& t,
                                const std::vector<DetrendRow>& rows, std::size_t max_lag,
                                double length) {
  constexpr std::size_t kRows = 64;
  const std::size_t n = s.size();
  const std::size_t every = (n + kRows - 1) / kRows;
  std::vector<double> cov(max_lag + 1, 0.0), count(max_lag + 1, 0.0), a(n, 0.0), decay(n, 0.0),
      p0(n + 1, 0.0), p1(n + 1, 0.0);
  for (std::size_t j = 1; j < n; ++j) decay[j] = std::exp(-(s[j] - s[j - 1]) / length);
  for (std::size_t i = 0; i < n; i += every) {
    const DetrendRow& r = rows[i];
    std::fill(a.begin(), a.end(), 0.0);
    for (std::size_t k = r.lo; k < r.hi; ++k) a[k] = -r.Coefficient(t[k]);
    a[i] += 1.0;
    const std::vector<double> ka = KernelTimes(decay, a);
    // Prefix sums of ka and t ka: each row's line over its window in O(1).
    p0[0] = p1[0] = 0;
    for (std::size_t k = 0; k < n; ++k) {
      p0[k + 1] = p0[k] + ka[k];
      p1[k + 1] = p1[k] + t[k] * ka[k];
    }
    for (std::size_t lag = 0; lag <= max_lag && i + lag < n; ++lag) {
      const DetrendRow& q = rows[i + lag];
      const double m = static_cast<double>(q.hi - q.lo);
      const double sum = p0[q.hi] - p0[q.lo], tsum = p1[q.hi] - p1[q.lo];
      const double line =
          sum / m + (q.var_t > 1e-9 ? (q.t - q.mt) * (tsum - q.mt * sum) / (m * q.var_t) : 0.0);
      cov[lag] += ka[i + lag] - line;
      count[lag] += 1;
    }
  }
  ExpectedResidual e;
  e.variance = cov[0] / count[0];
  for (std::size_t lag = 1; lag <= max_lag; ++lag) {
    e.rho.push_back(count[lag] > 0 && e.variance > 0 ? cov[lag] / count[lag] / e.variance : 0.0);
  }
  return e;
}

}  // namespace

Eigen::Vector2d PdrTrajectory::PositionAt(TimeNs t) const {
  if (steps.empty() || t <= start_t_ns) return {start_x_m, start_y_m};
  auto it = std::lower_bound(steps.begin(), steps.end(), t,
                             [](const PdrStep& s, TimeNs v) { return s.t_ns < v; });
  if (it == steps.end()) return {steps.back().x_m, steps.back().y_m};
  const double bx = it->x_m, by = it->y_m;
  const TimeNs tb = it->t_ns;
  double ax = start_x_m, ay = start_y_m;
  TimeNs ta = start_t_ns;
  if (it != steps.begin()) {
    ax = (it - 1)->x_m;
    ay = (it - 1)->y_m;
    ta = (it - 1)->t_ns;
  }
  if (tb <= ta) return {bx, by};
  const double w = static_cast<double>(t - ta) / static_cast<double>(tb - ta);
  return {ax + w * (bx - ax), ay + w * (by - ay)};
}

bool PdrOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "PdrOptions: " + what;
    return false;
  };
  std::string inner;
  if (!steps.IsValid(&inner)) return fail("steps: " + inner);
  if (!heading.IsValid(&inner)) return fail("heading: " + inner);
  if (!step_length.IsValid(&inner)) return fail("step_length: " + inner);
  if (!(step_length_sigma_m >= 0) || !std::isfinite(step_length_sigma_m)) {
    return fail("step_length_sigma_m: must be finite and >= 0");
  }
  if (!(heading_sigma_radians >= 0) || !std::isfinite(heading_sigma_radians)) {
    return fail("heading_sigma_radians: must be finite and >= 0");
  }
  return true;
}

PdrTrajectory RunPdr(const Session& session, const PdrOptions& options, TimeNs t0, double x0,
                     double y0) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const std::vector<ImuSample>& imu = session.imu;
  const std::vector<double> yaw = ComputeWalkingYaw(imu, options.heading);
  if (std::all_of(yaw.begin(), yaw.end(), [](double v) { return std::isnan(v); })) {
    throw std::invalid_argument("session '" + session.id + "': no " +
                                HeadingSourceName(options.heading.source) +
                                " heading (the sensors it needs are not recorded)");
  }
  // Steps and the activity at every sample (for Weinberg).
  StepDetector detector(options.steps);
  std::vector<double> activity(imu.size(), 0.0);
  std::vector<TimeNs> step_times;
  bool any_accel = false;
  for (std::size_t i = 0; i < imu.size(); ++i) {
    if (!imu[i].Has(kImuAccel)) continue;
    any_accel = true;
    if (detector.AddAccel(imu[i].t_ns, imu[i].accel_mps2) > 0) {
      step_times.insert(step_times.end(), detector.new_steps().begin(), detector.new_steps().end());
    }
    activity[i] = detector.activity();
  }
  if (!any_accel) {
    throw std::invalid_argument("session '" + session.id + "': no accelerometer samples");
  }
  detector.Flush();
  step_times.insert(step_times.end(), detector.new_steps().begin(), detector.new_steps().end());

  PdrTrajectory out;
  out.start_t_ns = t0;
  out.start_x_m = x0;
  out.start_y_m = y0;
  double x = x0, y = y0;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  TimeNs prev_t = t0;
  double last_yaw = std::nan("");
  bool first = true;
  for (TimeNs t : step_times) {
    if (t < t0) continue;
    const std::size_t k = std::min(IndexAt(imu, t), imu.size() - 1);
    const std::size_t k_prev = std::min(IndexAt(imu, prev_t), k);
    double heading;
    if (first || options.timing == StepTiming::kPreviousStep) {
      heading = yaw[first ? k : k_prev];
      if (std::isnan(heading)) heading = MeanYaw(yaw, k_prev, k);
    } else {
      heading = MeanYaw(yaw, k_prev, k);
    }
    if (std::isnan(heading)) heading = last_yaw;
    if (std::isnan(heading)) {  // no heading yet: the step cannot be placed
      prev_t = t;
      continue;
    }
    double a_max = 0, a_min = 1e9;
    for (std::size_t i = k_prev; i <= k; ++i) {
      a_max = std::max(a_max, activity[i]);
      a_min = std::min(a_min, activity[i]);
    }
    const double length = StepLength(options.step_length, a_max, std::min(a_min, a_max));
    const double c = std::cos(heading), s = std::sin(heading);
    x += length * c;
    y += length * s;
    Eigen::Matrix2d J;
    J << c, -length * s, s, length * c;
    const Eigen::Vector2d var(options.step_length_sigma_m * options.step_length_sigma_m,
                              options.heading_sigma_radians * options.heading_sigma_radians);
    cov += J * var.asDiagonal() * J.transpose();
    out.steps.push_back({t, x, y, heading, length, cov});
    last_yaw = heading;
    prev_t = t;
    first = false;
  }
  return out;
}

bool HeadingErrorOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "HeadingErrorOptions: " + what;
    return false;
  };
  if (!(detrend_window_s > 0) || !std::isfinite(detrend_window_s)) {
    return fail("detrend_window_s: must be finite and > 0");
  }
  if (min_steps < 3) return fail("min_steps: must be at least 3");
  if (!(min_length_m >= 0.1) || !(max_length_m >= min_length_m) || !(max_length_m <= 1000)) {
    return fail("min_length_m, max_length_m: must be within [0.1, 1000] m with min <= max");
  }
  return true;
}

HeadingErrorEstimate EstimateHeadingError(const std::vector<ImuSample>& imu,
                                          const PdrTrajectory& pdr,
                                          const HeadingErrorOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  HeadingErrorEstimate out;
  const bool gyro_recorded =
      std::any_of(imu.begin(), imu.end(), [](const ImuSample& s) { return s.Has(kImuGyro); });
  if (pdr.steps.size() < options.min_steps || !gyro_recorded) return out;
  const std::vector<double> gyro = GyroVerticalYaw(imu);
  // The difference at each step, unwrapped, and the distance walked.
  std::vector<double> diff, t_s, walked;  // walked: m, to each step
  double walked_m = 0;
  TimeNs prev_t = pdr.start_t_ns;
  for (const PdrStep& step : pdr.steps) {
    const std::size_t k = std::min(IndexAt(imu, step.t_ns), imu.size() - 1);
    const std::size_t k_prev = std::min(IndexAt(imu, prev_t), k);
    prev_t = step.t_ns;
    const double g = MeanYaw(gyro, k_prev, k);
    if (std::isnan(g) || !std::isfinite(step.yaw_radians) || !std::isfinite(step.length_m)) {
      continue;
    }
    double d = NormalizeAngle(step.yaw_radians - g);
    if (!diff.empty()) d = diff.back() + NormalizeAngle(d - diff.back());
    diff.push_back(d);
    t_s.push_back(NsToSeconds(step.t_ns - pdr.start_t_ns));
    walked_m += step.length_m;
    walked.push_back(walked_m);
  }
  const std::size_t n = diff.size();
  if (n < options.min_steps) return out;
  // Its slow part (the gyro's start and its drift, about linear): a line
  // fitted over +-detrend_window_s around each step, read at the step; a
  // running median would lag a drift near the ends.
  std::vector<double> residual(n);
  std::vector<DetrendRow> rows(n);
  std::size_t lo = 0, hi = 0;
  double s0 = 0, st = 0, stt = 0, sd = 0, std_ = 0;  // sums over [lo, hi)
  for (std::size_t i = 0; i < n; ++i) {
    while (hi < n && t_s[hi] <= t_s[i] + options.detrend_window_s) {
      s0 += 1, st += t_s[hi], stt += t_s[hi] * t_s[hi], sd += diff[hi], std_ += t_s[hi] * diff[hi];
      ++hi;
    }
    while (t_s[lo] < t_s[i] - options.detrend_window_s) {
      s0 -= 1, st -= t_s[lo], stt -= t_s[lo] * t_s[lo], sd -= diff[lo], std_ -= t_s[lo] * diff[lo];
      ++lo;
    }
    // The line through the window's means, read at t_i.
    const double mt = st / s0, md = sd / s0;
    const double var_t = stt / s0 - mt * mt, cov = std_ / s0 - mt * md;
    const double slope = var_t > 1e-9 ? cov / var_t : 0.0;
    residual[i] = diff[i] - (md + slope * (t_s[i] - mt));
    rows[i] = {lo, hi, t_s[i], mt, var_t};
  }
  double ss = 0;
  for (double r : residual) ss += r * r;
  const double var = ss / n;
  // The residual's autocorrelation, lag by lag, until it falls below 1/e
  // (no further than the clamp reaches).
  const double step_m = walked_m / n;
  std::size_t max_lag = 1;
  while (max_lag + 1 < n / 2 && (max_lag + 1) * step_m <= options.max_length_m) ++max_lag;
  std::vector<double> rho;
  for (std::size_t lag = 1; lag <= max_lag && var > 0; ++lag) {
    double c = 0;
    for (std::size_t i = 0; i + lag < n; ++i) c += residual[i] * residual[i + lag];
    rho.push_back(c / ((n - lag) * var));
    if (rho.back() < std::exp(-1.0)) break;
  }
  bool censored = true;
  const double crossing = OneOverECrossing(rho, &censored);
  // The detrending takes part of the error with the drift: the slower the
  // error, the more (about a tenth of the sigma and a fifth of the length
  // at 5 m with the 30 s default). The length is the one whose detrended
  // residual is expected to cross 1/e where this one does (the crossing
  // grows with it: bisection on its log), and sigma^2 the variance over what
  // the detrending leaves of a unit one at that length, at most a doubling
  // of the sigma. Read as it is where the detrending cannot be undone: no
  // error at all (the shortest length), never below 1/e within the lags
  // scanned (the length they reach), or more correlated than any process up
  // to max_length_m leaves after the detrending (a short walk, whose windows
  // span most of it: what is left is the gyro's, not the source's).
  double length = var > 0 ? (censored ? static_cast<double>(max_lag) : crossing) * step_m
                          : options.min_length_m;
  bool through = false;
  if (!censored && var > 0 && walked_m > 0) {
    // The lags that can tell the crossing is beyond this one's.
    const std::size_t lags = std::min(max_lag, static_cast<std::size_t>(std::floor(crossing)) + 2);
    auto beyond = [&](double l) {  // expected to cross later than this residual does
      bool c = true;
      const double at = OneOverECrossing(ExpectResidual(walked, t_s, rows, lags, l).rho, &c);
      return c || at > crossing;
    };
    if (beyond(options.max_length_m)) {
      double lo_l = std::log(0.01), hi_l = std::log(options.max_length_m);
      for (int it = 0; it < 24; ++it) {  // log(length) to 1e-6
        const double mid = 0.5 * (lo_l + hi_l);
        (beyond(std::exp(mid)) ? hi_l : lo_l) = mid;
      }
      length = std::exp(0.5 * (lo_l + hi_l));
      through = true;
    }
  }
  length = std::clamp(length, options.min_length_m, options.max_length_m);
  const double kept = through ? ExpectResidual(walked, t_s, rows, 0, length).variance : 1.0;
  out.valid = true;
  out.steps = n;
  out.sigma_rad = std::sqrt(var / std::clamp(kept, 0.25, 1.0));
  out.length_m = length;
  return out;
}

std::vector<double> SegmentErrors(const PdrTrajectory& pdr,
                                  const std::vector<MarkedLocation>& marks) {
  std::vector<double> errors;
  for (std::size_t i = 0; i + 1 < marks.size(); ++i) {
    const Eigen::Vector2d d_pdr = pdr.PositionAt(marks[i + 1].t_ns) - pdr.PositionAt(marks[i].t_ns);
    const Eigen::Vector2d d_true(marks[i + 1].x_m - marks[i].x_m, marks[i + 1].y_m - marks[i].y_m);
    errors.push_back((d_pdr - d_true).norm());
  }
  return errors;
}

}  // namespace iloc
