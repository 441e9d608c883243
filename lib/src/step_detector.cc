#include "iloc/motion/step_detector.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace iloc {
namespace {

constexpr double kBinS = 0.04;          // cadence bins: 25 Hz
constexpr double kUpdateS = 0.5;        // cadence re-estimated twice a second
// Step periods the cadence tracker considers (s): 1.2-2.9 steps/s.
constexpr double kMinStepPeriodS = 0.35;
constexpr double kMaxStepPeriodS = 0.85;
constexpr double kPauseS = 2.0;         // longer intervals break the rhythm

// Normalised (unbiased) autocorrelation of x at `lag` bins; `energy` is
// sum x_i^2.
double Autocorrelation(const std::vector<double>& x, double energy, int lag) {
  double num = 0;
  const int n = static_cast<int>(x.size());
  for (int i = 0; i + lag < n; ++i) num += x[i] * x[i + lag];
  return energy > 0 ? num / energy * n / (n - lag) : 0.0;
}

}  // namespace

bool StepDetectorOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* what) {
    *error = what;
    return false;
  };
  if (!(activity_threshold_mps2 >= 0)) return fail("activity_threshold_mps2 must be >= 0");
  if (!(mean_window_s > 0)) return fail("mean_window_s must be > 0");
  if (!(min_step_interval_s >= 0.05)) return fail("min_step_interval_s must be >= 0.05");
  if (!(gravity_time_constant_s > 0)) return fail("gravity_time_constant_s must be > 0");
  if (!(smoothing_time_constant_s >= 0)) {
    return fail("smoothing_time_constant_s must be >= 0");
  }
  if (!(cadence_window_s >= 2 * kMaxStepPeriodS * 2)) {
    return fail("cadence_window_s must be at least 3.4 s");
  }
  if (!(min_periodicity > 0 && min_periodicity < 1)) {
    return fail("min_periodicity must be in (0, 1)");
  }
  if (!(max_gap_s > 0)) return fail("max_gap_s must be > 0");
  return true;
}

StepDetector::StepDetector(const StepDetectorOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) {
    throw std::invalid_argument("StepDetectorOptions: " + error);
  }
}

void StepDetector::Reset() {
  have_sample_ = false;
  std::fill(std::begin(history_), std::end(history_), 0.0);
  samples_ = 0;
  window_.clear();
  window_sum_ = 0;
  have_step_ = false;
  have_candidate_ = false;
  tentative_.clear();
  bins_.clear();
  bin_sum_ = 0;
  bin_count_ = 0;
  bins_since_update_ = 0;
  period_s_ = 0;
}

int StepDetector::AddAccel(TimeNs t_ns, const Eigen::Vector3d& accel) {
  const double dt = have_sample_ ? NsToSeconds(t_ns - last_t_ns_) : 0.0;
  if (!have_sample_ || dt > options_.max_gap_s || dt < 0) {
    Reset();
    gravity_ = accel;
  } else {
    const double alpha = 1.0 - std::exp(-dt / options_.gravity_time_constant_s);
    gravity_ += alpha * (accel - gravity_);
  }
  const Eigen::Vector3d linear = accel - gravity_;
  const double activity = options_.vertical_activity
                              ? std::abs(linear.dot(gravity_.normalized()))
                              : linear.norm();
  return AddActivity(t_ns, activity, dt);
}

int StepDetector::AddLinearAccel(TimeNs t_ns, const Eigen::Vector3d& linear) {
  const double dt = have_sample_ ? NsToSeconds(t_ns - last_t_ns_) : 0.0;
  if (!have_sample_ || dt > options_.max_gap_s || dt < 0) Reset();
  return AddActivity(t_ns, linear.norm(), dt);
}

void StepDetector::UpdateCadence(TimeNs t_ns, double a) {
  // Bins on a fixed time grid (bin k covers [start + k dt, start + (k+1) dt)),
  // so the lag-to-seconds conversion is exact at any sample rate.
  const TimeNs bin_ns = SecondsToNs(kBinS);
  if (bin_count_ == 0 && bins_.empty()) bin_start_ns_ = t_ns;
  while (t_ns >= bin_start_ns_ + bin_ns) {
    // Close the current bin; an empty one (a sampling gap) repeats the last.
    const double value = bin_count_ > 0 ? bin_sum_ / bin_count_ : (bins_.empty() ? a : bins_.back());
    bins_.push_back(value);
    bin_sum_ = 0;
    bin_count_ = 0;
    bin_start_ns_ += bin_ns;
    ++bins_since_update_;
  }
  bin_sum_ += a;
  ++bin_count_;
  const std::size_t max_bins =
      static_cast<std::size_t>(std::lround(options_.cadence_window_s / kBinS));
  while (bins_.size() > max_bins) bins_.pop_front();
  if (bins_since_update_ < std::lround(kUpdateS / kBinS) || bins_.size() < max_bins) {
    return;
  }
  bins_since_update_ = 0;
  std::vector<double> x(bins_.begin(), bins_.end());
  double mean = 0;
  for (double v : x) mean += v / x.size();
  for (double& v : x) v -= mean;
  // The stride (two steps) repeats whatever the placement, a single step
  // only when both feet look alike. Among the local maxima of the
  // autocorrelation over stride lags take the first that comes within 85 %
  // of the best: for a symmetric signal the later maxima (3 or 4 steps)
  // are as high, and the first one is the stride.
  const int lo = static_cast<int>(std::ceil(2 * kMinStepPeriodS / kBinS));
  const int hi = static_cast<int>(std::floor(2 * kMaxStepPeriodS / kBinS));
  std::vector<double> r(hi + 2, 0.0);
  double energy = 0;
  for (double v : x) energy += v * v;
  for (int lag = lo - 1; lag <= hi + 1; ++lag) r[lag] = Autocorrelation(x, energy, lag);
  double top = 0;
  for (int lag = lo; lag <= hi; ++lag) top = std::max(top, r[lag]);
  // Without a clear rhythm now (a turn, a bump) keep the last period for a
  // while: people keep their cadence through a corner.
  auto lose_rhythm = [&]() {
    if (NsToSeconds(t_ns - period_t_ns_) > options_.period_hold_s) period_s_ = 0;
  };
  if (top < options_.min_periodicity) {
    lose_rhythm();
    return;
  }
  int best = -1;
  for (int lag = lo; lag <= hi && best < 0; ++lag) {
    if (r[lag] >= r[lag - 1] && r[lag] >= r[lag + 1] && r[lag] >= 0.85 * top) best = lag;
  }
  if (best < 0) {
    lose_rhythm();
    return;
  }
  period_t_ns_ = t_ns;
  // Sub-bin refinement of the stride lag by a parabola through the peak.
  double stride = best;
  if (best > lo && best < hi) {
    const double d = r[best - 1] - 2 * r[best] + r[best + 1];
    if (d < 0) stride += 0.5 * (r[best - 1] - r[best + 1]) / d;
  }
  period_s_ = 0.5 * stride * kBinS;
}

int StepDetector::AddActivity(TimeNs t_ns, double raw, double dt) {
  new_steps_.clear();
  double a = raw;
  if (samples_ > 0 && options_.smoothing_time_constant_s > 0) {
    const double alpha = 1.0 - std::exp(-dt / options_.smoothing_time_constant_s);
    a = history_[0] + alpha * (raw - history_[0]);
  }
  for (int i = 3; i > 0; --i) history_[i] = history_[i - 1];
  history_[0] = a;
  ++samples_;
  have_sample_ = true;
  last_t_ns_ = t_ns;
  if (options_.use_cadence) UpdateCadence(t_ns, a);

  // Running mean over the last psi seconds (this sample included).
  window_.emplace_back(t_ns, a);
  window_sum_ += a;
  const TimeNs window_ns = SecondsToNs(options_.mean_window_s);
  while (window_.front().first < t_ns - window_ns) {
    window_sum_ -= window_.front().second;
    window_.pop_front();
  }
  const double mean = window_sum_ / static_cast<double>(window_.size());
  if (samples_ < 4) return 0;

  const double tau = options_.min_step_interval_s;
  if (have_candidate_ && NsToSeconds(t_ns - candidate_t_ns_) > tau) {
    have_candidate_ = false;
    Confirm(candidate_t_ns_);
  }
  const bool rising = a > history_[1] && a > history_[2] && a > history_[3];
  if (a > options_.activity_threshold_mps2 && a > mean && rising) {
    const bool after_last = !have_step_ || NsToSeconds(t_ns - last_step_t_ns_) > tau;
    if (have_candidate_ ? a > candidate_activity_ : after_last) {
      candidate_t_ns_ = t_ns;
      candidate_activity_ = a;
      have_candidate_ = true;
    }
  }
  return static_cast<int>(new_steps_.size());
}

void StepDetector::Confirm(TimeNs t_ns) {
  const TimeNs last = !tentative_.empty() ? tentative_.back() : last_step_t_ns_;
  const bool have_last = !tentative_.empty() || have_step_;
  const double interval = have_last ? NsToSeconds(t_ns - last) : 0.0;
  if (period_s_ > 0 && have_last && interval <= kPauseS) {
    // Rhythmic: everything tentative was walking.
    for (TimeNs t : tentative_) Emit(t);
    tentative_.clear();
    const long n = std::lround(interval / period_s_);
    if (n <= 0) return;  // a second peak of the same step
    const long count = std::min<long>(n, 3);
    for (long k = 1; k < count; ++k) {
      Emit(last + static_cast<TimeNs>((t_ns - last) * (static_cast<double>(k) / count)));
    }
    Emit(t_ns);
    return;
  }
  if (options_.min_steps_to_start <= 1) {
    Emit(t_ns);
    return;
  }
  // Not (yet) rhythmic: hold the step until a run of them shows walking; a
  // pause before that drops the run (handling the phone is not walking).
  if (interval > kPauseS) tentative_.clear();
  tentative_.push_back(t_ns);
  if (have_step_ && NsToSeconds(tentative_.front() - last_step_t_ns_) <= kPauseS) {
    // Continuing a walk that was already counted.
    for (TimeNs t : tentative_) Emit(t);
    tentative_.clear();
  } else if (static_cast<int>(tentative_.size()) >= options_.min_steps_to_start) {
    for (TimeNs t : tentative_) Emit(t);
    tentative_.clear();
  }
}

void StepDetector::Emit(TimeNs t_ns) {
  last_step_t_ns_ = t_ns;
  have_step_ = true;
  ++steps_;
  new_steps_.push_back(t_ns);
}

int StepDetector::Flush() {
  new_steps_.clear();
  if (have_candidate_) {
    have_candidate_ = false;
    Confirm(candidate_t_ns_);
  }
  tentative_.clear();  // a run too short to be walking
  return static_cast<int>(new_steps_.size());
}

std::vector<TimeNs> DetectSteps(const std::vector<TimeNs>& t_ns,
                                const std::vector<Eigen::Vector3d>& accel,
                                const StepDetectorOptions& options) {
  if (t_ns.size() != accel.size()) {
    throw std::invalid_argument("DetectSteps: times and samples differ in length");
  }
  StepDetector detector(options);
  std::vector<TimeNs> steps;
  for (std::size_t i = 0; i < t_ns.size(); ++i) {
    if (detector.AddAccel(t_ns[i], accel[i]) > 0) {
      steps.insert(steps.end(), detector.new_steps().begin(), detector.new_steps().end());
    }
  }
  detector.Flush();
  steps.insert(steps.end(), detector.new_steps().begin(), detector.new_steps().end());
  return steps;
}

}  // namespace iloc
