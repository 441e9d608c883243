#include "iloc/motion/step_detector.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace iloc {
namespace {

constexpr double kBinS = 0.04;    // cadence bins: 25 Hz
constexpr double kUpdateS = 0.5;  // cadence re-estimated about twice a second
// Step periods the cadence tracker considers (s): 1.2-2.9 steps/s.
constexpr double kMinStepPeriodS = 0.35;
constexpr double kMaxStepPeriodS = 0.85;
constexpr double kPauseS = 2.0;        // longer intervals break the rhythm
constexpr double kCombS = 2.0;         // the period comb reaches this lag (s)
constexpr double kPeriodStepS = 0.01;  // step periods tried (s), refined below
constexpr int kMaxLag = static_cast<int>(kCombS / kBinS + 0.5) + 1;  // bins
// The shortest lag the comb and its refinement look at (bins): one below
// the shortest step period. Shorter lags are not kept.
constexpr int kMinLag = static_cast<int>(kMinStepPeriodS / kBinS) - 1;
constexpr int kRecomputeBins = 1500;       // exact lagged sums again every minute
constexpr std::size_t kMaxHeldPeaks = 64;  // peaks held without a rhythm, at most

// Whether the peaks of a run come at regular intervals, as steps do and
// handling the phone does not: the intervals' median absolute deviation is
// under a quarter of their median.
bool RegularRun(const std::vector<TimeNs>& peaks) {
  if (peaks.size() < 3) return false;
  std::vector<double> iv;
  for (std::size_t i = 1; i < peaks.size(); ++i) iv.push_back(NsToSeconds(peaks[i] - peaks[i - 1]));
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double m = median(iv);
  std::vector<double> dev;
  for (double x : iv) dev.push_back(std::abs(x - m));
  return median(dev) < 0.25 * m;
}

}  // namespace

double StepDetector::LowPassGain(double dt, double time_constant, CachedGain* cache) {
  // 1 - exp(-dt / T), the gain of a first-order low-pass; sample intervals
  // repeat, so the last one's gain is kept.
  if (dt != cache->dt) {
    cache->dt = dt;
    cache->gain = 1.0 - std::exp(-dt / time_constant);
  }
  return cache->gain;
}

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
  if (!(run_max_gap_periods >= 1)) return fail("run_max_gap_periods must be >= 1");
  if (!(run_lookback_s >= 0)) return fail("run_lookback_s must be >= 0");
  if (!(walking_activity_ratio >= 0 && walking_activity_ratio < 1)) {
    return fail("walking_activity_ratio must be in [0, 1)");
  }
  return true;
}

StepDetector::StepDetector(const StepDetectorOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) {
    throw std::invalid_argument("StepDetectorOptions: " + error);
  }
  Reset();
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
  bins_.Reset(static_cast<int>(std::lround(options_.cadence_window_s / kBinS)) + 1);
  lag_sums_.assign(kMaxLag + 1, 0.0);
  window_vec_sum_.setZero();
  bins_since_recompute_ = 0;
  bin_sum_.setZero();
  bin_count_ = 0;
  bins_since_update_ = 0;
  period_s_ = 0;
  phase_ = 0;
  have_peak_ = false;
  last_period_s_ = 0;
  walked_since_peak_s_ = 0;
  walked_since_step_s_ = 0;
  rhythm_window_start_ns_ = 0;
  new_steps_.clear();
  activity_level_ = 0;
  walking_level_ = 0;
}

int StepDetector::AddAccel(TimeNs t_ns, const Eigen::Vector3d& accel) {
  const double dt = have_sample_ ? NsToSeconds(t_ns - last_t_ns_) : 0.0;
  if (!have_sample_ || dt > options_.max_gap_s || dt < 0) {
    Reset();
    gravity_ = accel;
    return AddActivity(t_ns, 0.0, 0.0, Eigen::Vector3d::Zero());  // nothing walked across a gap
  } else {
    const double alpha = LowPassGain(dt, options_.gravity_time_constant_s, &gravity_gain_);
    gravity_ += alpha * (accel - gravity_);
  }
  const Eigen::Vector3d linear = accel - gravity_;
  const double activity =
      options_.vertical_activity ? std::abs(linear.dot(gravity_.normalized())) : linear.norm();
  return AddActivity(t_ns, activity, dt, linear);
}

int StepDetector::AddLinearAccel(TimeNs t_ns, const Eigen::Vector3d& linear) {
  double dt = have_sample_ ? NsToSeconds(t_ns - last_t_ns_) : 0.0;
  if (!have_sample_ || dt > options_.max_gap_s || dt < 0) {
    Reset();
    dt = 0.0;  // nothing walked across a gap
  }
  return AddActivity(t_ns, linear.norm(), dt, linear);
}

void StepDetector::PushBin(const Eigen::Vector3d& v) {
  if (lag_sums_.empty()) lag_sums_.assign(kMaxLag + 1, 0.0);
  if (bins_.size == bins_.capacity) PopBin();
  const int n = bins_.size;
  // Axis by axis (the ring keeps each axis contiguous), so the loop over
  // lags, each its own sum, vectorises.
  const double *x = bins_.axis(0), *y = bins_.axis(1), *z = bins_.axis(2);
  const int top = std::min(kMaxLag, n);
  double* sums = lag_sums_.data();
  for (int lag = kMinLag; lag <= top; ++lag) {
    sums[lag] += v.x() * x[n - lag] + v.y() * y[n - lag] + v.z() * z[n - lag];
  }
  lag_sums_[0] += v.squaredNorm();
  window_vec_sum_ += v;
  bins_.PushBack(v);
  if (++bins_since_recompute_ >= kRecomputeBins) {
    // Rounding drifts with every add and subtract: start again exactly.
    bins_since_recompute_ = 0;
    std::fill(lag_sums_.begin(), lag_sums_.end(), 0.0);
    window_vec_sum_.setZero();
    const int m = bins_.size;
    for (int i = 0; i < m; ++i) {
      window_vec_sum_ += bins_[i];
      lag_sums_[0] += bins_[i].squaredNorm();
      for (int lag = kMinLag; lag <= kMaxLag && i + lag < m; ++lag) {
        lag_sums_[lag] += bins_[i].dot(bins_[i + lag]);
      }
    }
  }
}

void StepDetector::PopBin() {
  const Eigen::Vector3d f = bins_[0];
  const int n = bins_.size;
  const double *x = bins_.axis(0), *y = bins_.axis(1), *z = bins_.axis(2);
  const int top = std::min(kMaxLag, n - 1);
  double* sums = lag_sums_.data();
  for (int lag = kMinLag; lag <= top; ++lag) {
    sums[lag] -= f.x() * x[lag] + f.y() * y[lag] + f.z() * z[lag];
  }
  lag_sums_[0] -= f.squaredNorm();
  window_vec_sum_ -= f;
  bins_.PopFront();
}

void StepDetector::UpdateCadence(TimeNs t_ns, const Eigen::Vector3d& a) {
  // Bins on a fixed time grid (bin k covers [start + k dt, start + (k+1) dt)),
  // so the lag-to-seconds conversion is exact at any sample rate.
  const TimeNs bin_ns = SecondsToNs(kBinS);
  if (bin_count_ == 0 && bins_.size == 0) bin_start_ns_ = t_ns;
  while (t_ns >= bin_start_ns_ + bin_ns) {
    // Close the current bin; an empty one (a sampling gap) repeats the last.
    const Eigen::Vector3d value = bin_count_ > 0 ? Eigen::Vector3d(bin_sum_ / bin_count_)
                                                 : (bins_.size == 0 ? a : bins_[bins_.size - 1]);
    PushBin(value);
    bin_sum_.setZero();
    bin_count_ = 0;
    bin_start_ns_ += bin_ns;
    ++bins_since_update_;
  }
  bin_sum_ += a;
  ++bin_count_;
  const std::size_t max_bins =
      static_cast<std::size_t>(std::lround(options_.cadence_window_s / kBinS));
  while (static_cast<std::size_t>(bins_.size) > max_bins) PopBin();
  if (bins_since_update_ < std::lround(kUpdateS / kBinS) ||
      static_cast<std::size_t>(bins_.size) < max_bins) {
    return;
  }
  bins_since_update_ = 0;
  // The cadence comes from the linear acceleration vector, all three axes
  // (x_i . x_j), not its magnitude: a thigh or an arm swings sideways at the
  // stride, which the magnitude folds into a muddle of peaks. The step
  // period P is the one whose multiples P, 2P, 3P... (up to kCombS) the
  // acceleration repeats at best on average: a comb over the
  // autocorrelation. One lag alone is ambiguous: a pocket or an armband
  // repeats at 1.5 steps nearly as well as at a stride, and a symmetric
  // walk as well at one step as at two; the comb's mean over the
  // multiples is high only at the true period (at 1.5 steps its odd
  // multiples fall between steps), and a period of half a step has its
  // odd multiples in anti-phase. The walker is rhythmic when the stride
  // (2P) repeats at min_periodicity or better.
  //
  // The lagged products are kept up to date bin by bin (PushBin, PopBin);
  // here they are centred on the window's mean:
  //   sum_i (x_i - m).(x_{i+l} - m)
  //     = sum_i x_i.x_{i+l} - m.(head_l + tail_l) + (n - l) |m|^2,
  // head_l = x_0 + ... + x_{n-1-l}, tail_l = x_l + ... + x_{n-1}, and
  // normalised (unbiased) by the centred energy.
  const int n = bins_.size;
  const int max_lag = kMaxLag;
  const Eigen::Vector3d mean = window_vec_sum_ / n;
  // Only m . (head + tail) is needed: the prefix sums of m . x_i.
  std::vector<double>& prefix = scratch_prefix_;  // prefix[k] = m . (x_0 + ... + x_{k-1})
  prefix.assign(n + 1, 0.0);
  {
    const double *x = bins_.axis(0), *y = bins_.axis(1), *z = bins_.axis(2);
    for (int i = 0; i < n; ++i) {
      prefix[i + 1] = prefix[i] + mean.x() * x[i] + mean.y() * y[i] + mean.z() * z[i];
    }
  }
  const double mean2 = mean.squaredNorm();
  const double energy = lag_sums_[0] - n * mean2;
  std::vector<double>& r = scratch_r_;
  r.assign(max_lag + 1, 0.0);
  for (int lag = kMinLag; lag <= max_lag && lag < n; ++lag) {
    const double head = prefix[n - lag], tail = prefix[n] - prefix[lag];
    const double centred = lag_sums_[lag] - (head + tail) + (n - lag) * mean2;
    r[lag] = energy > 0 ? centred / energy * n / (n - lag) : 0.0;
  }
  auto at = [&](double lag) {  // linear interpolation between bins
    const int k = static_cast<int>(lag);
    const double f = lag - k;
    return k + 1 <= max_lag ? (1 - f) * r[k] + f * r[k + 1] : r[max_lag];
  };
  // Without a clear rhythm now (a turn, a bump) keep the last period for a
  // while: people keep their cadence through a corner.
  auto lose_rhythm = [&]() {
    if (NsToSeconds(t_ns - period_t_ns_) > options_.period_hold_s) period_s_ = 0;
  };
  double best_period = 0, best_score = -1e300;
  for (double p = kMinStepPeriodS; p <= kMaxStepPeriodS + 1e-9; p += kPeriodStepS) {
    const int multiples = std::max(2, static_cast<int>(kCombS / p));
    const double lag = p * (1.0 / kBinS);
    double even = 0, odd = 0;
    for (int k = 1; k <= multiples; ++k) (k % 2 == 0 ? even : odd) += at(k * lag);
    const int n_even = multiples / 2, n_odd = multiples - n_even;
    const double score = even / n_even + 0.5 * odd / n_odd;
    if (score > best_score) {
      best_score = score;
      best_period = p;
    }
  }
  if (at(2 * best_period / kBinS) < options_.min_periodicity) {
    lose_rhythm();
    return;
  }
  // Sub-bin refinement: the autocorrelation's peak near each multiple k P
  // by a parabola through its three bins, then P by least squares through
  // the origin over the multiples (sum k l_k / sum k^2): the far multiples
  // pin it down best.
  double num = 0, den = 0;
  const int multiples = std::max(2, static_cast<int>(kCombS / best_period));
  for (int k = 1; k <= multiples; ++k) {
    int b = static_cast<int>(std::lround(k * best_period / kBinS));
    if (b < 2 || b + 1 > max_lag) continue;
    if (r[b - 1] > r[b] && r[b - 1] >= r[b + 1])
      --b;
    else if (r[b + 1] > r[b])
      ++b;
    if (b < 2 || b + 1 > max_lag) continue;
    const double d = r[b - 1] - 2 * r[b] + r[b + 1];
    if (!(d < 0) || r[b] < r[b - 1] || r[b] < r[b + 1]) continue;  // not a peak
    const double lag = (b + 0.5 * (r[b - 1] - r[b + 1]) / d) * kBinS;
    num += k * lag;
    den += k * k;
  }
  const double refined = den > 0 ? num / den : best_period;
  if (!(period_s_ > 0)) {
    // The rhythm (re)appears: the walk shows in the whole window.
    rhythm_window_start_ns_ = t_ns - SecondsToNs(options_.cadence_window_s);
  }
  period_t_ns_ = t_ns;
  walking_level_ = activity_level_;
  // (A refinement that moves by a whole bin found another peak: not taken.)
  period_s_ = std::abs(refined - best_period) < kBinS ? refined : best_period;
  last_period_s_ = period_s_;
}

int StepDetector::AddActivity(TimeNs t_ns, double raw, double dt, const Eigen::Vector3d& linear) {
  new_steps_.clear();
  double a = raw;
  if (samples_ > 0 && options_.smoothing_time_constant_s > 0) {
    const double alpha = LowPassGain(dt, options_.smoothing_time_constant_s, &smoothing_gain_);
    a = history_[0] + alpha * (raw - history_[0]);
  }
  for (int i = 3; i > 0; --i) history_[i] = history_[i - 1];
  history_[0] = a;
  ++samples_;
  have_sample_ = true;
  last_t_ns_ = t_ns;
  if (options_.use_cadence) {
    UpdateCadence(t_ns, linear);
  }

  // Running mean over the last psi seconds (this sample included).
  window_.emplace_back(t_ns, a);
  window_sum_ += a;
  const TimeNs window_ns = SecondsToNs(options_.mean_window_s);
  while (window_.front().first < t_ns - window_ns) {
    window_sum_ -= window_.front().second;
    window_.pop_front();
  }
  const double mean = window_sum_ / static_cast<double>(window_.size());
  // Time walked: where the mean activity is a walker's (a fraction of its
  // level over the window that last showed the rhythm), not someone's
  // standing at a waypoint: the cadence counts walked time only.
  // (dt / (T + dt): the first-order low-pass without an exp per sample.)
  activity_level_ +=
      (samples_ > 1 ? dt / (options_.cadence_window_s + dt) : 1.0) * (a - activity_level_);
  if (mean >= options_.walking_activity_ratio * walking_level_) {
    walked_since_peak_s_ += dt;
    walked_since_step_s_ += dt;
  }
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
  // Time since the last confirmed peak, counted or not: the phase below
  // integrates every stretch of time once.
  const double since_peak = have_peak_ ? NsToSeconds(t_ns - last_peak_t_ns_) : 1e300;
  have_peak_ = true;
  last_peak_t_ns_ = t_ns;
  const double walked = walked_since_peak_s_;
  const double walked_since_step = walked_since_step_s_;
  walked_since_peak_s_ = 0;
  // The cadence to count by: the current one, or while the peaks keep
  // following a counted walk closely (no gap above run_max_gap_periods) the
  // last one measured: people keep their cadence through a corner, where
  // the window's rhythm fades.
  double period = period_s_;
  if (!(period > 0) && last_period_s_ > 0 && have_step_ && tentative_.empty() &&
      NsToSeconds(t_ns - last_step_t_ns_) <= options_.run_max_gap_periods * last_period_s_) {
    period = last_period_s_;
  }
  if (period > 0 && have_last && since_peak <= kPauseS) {
    // Rhythmic: the steps are the time walked in step periods, whatever
    // the peaks look like (a double peak, a weak foot). The rounding error
    // is carried to the next peak (error feedback), so that a walk counts
    // round(its length / period) from its first peak to its last.
    bool run = !tentative_.empty();  // counting [from, t_ns], else (from, t_ns]
    bool capped = false;
    TimeNs from = last_step_t_ns_;
    if (run) {
      // Peaks held until now were walking where they keep the cadence: back
      // from now to the first gap above run_max_gap_periods (before it the
      // phone was being handled). They count by the cadence too.
      const double max_gap_s = options_.run_max_gap_periods * period;
      std::size_t first = tentative_.size();
      if (NsToSeconds(t_ns - tentative_.back()) <= max_gap_s) {
        first = tentative_.size() - 1;
        while (first > 0 && NsToSeconds(tentative_[first] - tentative_[first - 1]) <= max_gap_s) {
          --first;
        }
      }
      if (first == 0 && have_step_ &&
          NsToSeconds(tentative_.front() - last_step_t_ns_) <= std::min(max_gap_s, kPauseS)) {
        // They continue a counted walk (its rhythm faded for a while, in a
        // turn): the steps walked since its last one.
        run = false;
        phase_ = walked_since_step / period;
      } else {
        // A new walk, its first peak a step, starting no earlier than
        // run_lookback_s before the cadence window that showed the rhythm
        // (or, when it has not faded since, the current window).
        const TimeNs window_start =
            std::max(rhythm_window_start_ns_, t_ns - SecondsToNs(options_.cadence_window_s));
        const TimeNs earliest = window_start - SecondsToNs(options_.run_lookback_s);
        while (first < tentative_.size() && tentative_[first] < earliest) ++first;
        from = first < tentative_.size() ? tentative_[first] : t_ns;
        phase_ = 1.0 + NsToSeconds(t_ns - from) / period;
      }
      tentative_.clear();
    } else {
      phase_ += walked / period;
      capped = true;
    }
    long n = std::lround(phase_);
    if (n <= 0) return;  // a second peak of the same step
    if (capped && n > 3) {
      // More than 3 steps since the last peak is not a rhythm to trust.
      n = 3;
      phase_ = 0;
    } else {
      phase_ -= static_cast<double>(n);
    }
    // n steps evenly in (from, t_ns], or in [from, t_ns] for a run.
    const double span = static_cast<double>(t_ns - from);
    if (run) {
      for (long k = 0; k + 1 < n; ++k) {
        Emit(from +
             static_cast<TimeNs>(span * static_cast<double>(k) / static_cast<double>(n - 1)));
      }
    } else {
      for (long k = 1; k < n; ++k) {
        Emit(from + static_cast<TimeNs>(span * static_cast<double>(k) / static_cast<double>(n)));
      }
    }
    Emit(t_ns);
    return;
  }
  phase_ = 0;
  if (options_.min_steps_to_start <= 1) {
    Emit(t_ns);
    return;
  }
  if (!options_.use_cadence && have_step_ && tentative_.empty() && interval <= kPauseS) {
    Emit(t_ns);  // without the cadence: every peak of a walk that has started
    return;
  }
  // Not (yet) rhythmic: hold the step until a run of them shows walking; a
  // pause before that drops the run (handling the phone is not walking).
  if (interval > kPauseS) tentative_.clear();
  tentative_.push_back(t_ns);
  if (static_cast<int>(tentative_.size()) >= RunToCountWithoutRhythm() &&
      (!options_.use_cadence || RegularRun(tentative_))) {
    for (TimeNs t : tentative_) Emit(t);
    tentative_.clear();
  } else if (tentative_.size() > kMaxHeldPeaks) {
    tentative_.erase(tentative_.begin());  // a long run without rhythm: the oldest goes
  }
}

void StepDetector::Emit(TimeNs t_ns) {
  last_step_t_ns_ = t_ns;
  walked_since_step_s_ = 0;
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

bool Algorithm1Options::IsValid(std::string* error) const {
  auto fail = [&](const char* what) {
    *error = what;
    return false;
  };
  if (!(activity_threshold_mps2 >= 0)) return fail("activity_threshold_mps2 must be >= 0");
  if (!(mean_window_s > 0)) return fail("mean_window_s must be > 0");
  if (!(min_step_interval_s > 0)) return fail("min_step_interval_s must be > 0");
  if (!(gravity_time_constant_s > 0)) return fail("gravity_time_constant_s must be > 0");
  if (!(smoothing_time_constant_s >= 0)) return fail("smoothing_time_constant_s must be >= 0");
  return true;
}

std::vector<TimeNs> DetectStepsAlgorithm1(const std::vector<TimeNs>& t_ns,
                                          const std::vector<Eigen::Vector3d>& accel,
                                          const Algorithm1Options& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("Algorithm1Options: " + error);
  if (t_ns.size() != accel.size()) {
    throw std::invalid_argument("DetectStepsAlgorithm1: times and samples differ in length");
  }
  std::vector<TimeNs> steps;
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();
  double history[4] = {0, 0, 0, 0};
  std::deque<std::pair<TimeNs, double>> window;
  double window_sum = 0;
  const TimeNs window_ns = SecondsToNs(o.mean_window_s);
  for (std::size_t i = 0; i < t_ns.size(); ++i) {
    const double dt = i > 0 ? NsToSeconds(t_ns[i] - t_ns[i - 1]) : 0.0;
    if (i == 0) {
      gravity = accel[0];
    } else {
      gravity += (1.0 - std::exp(-dt / o.gravity_time_constant_s)) * (accel[i] - gravity);
    }
    const double raw = (accel[i] - gravity).norm();
    const double a =
        i > 0 && o.smoothing_time_constant_s > 0
            ? history[0] + (1.0 - std::exp(-dt / o.smoothing_time_constant_s)) * (raw - history[0])
            : raw;
    for (int k = 3; k > 0; --k) history[k] = history[k - 1];
    history[0] = a;
    window.emplace_back(t_ns[i], a);
    window_sum += a;
    while (window.front().first < t_ns[i] - window_ns) {
      window_sum -= window.front().second;
      window.pop_front();
    }
    if (i < 3) continue;
    const double mean = window_sum / static_cast<double>(window.size());
    if (a > o.activity_threshold_mps2 && a > mean && a > history[1] && a > history[2] &&
        a > history[3] &&
        (steps.empty() || NsToSeconds(t_ns[i] - steps.back()) > o.min_step_interval_s)) {
      steps.push_back(t_ns[i]);
    }
  }
  return steps;
}

}  // namespace iloc
