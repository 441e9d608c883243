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
