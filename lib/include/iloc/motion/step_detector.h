#pragma once
/// Streaming step detector (SPEC §2, thesis §2.2.4 Algorithm 1).
///
/// Activity is the magnitude of the linear acceleration, all three axes, so
/// it does not depend on how the phone is held: |a_raw - g_est|, where g_est
/// is a low-passed accelerometer (gravity is estimated, never assumed to be
/// 9.81: ILC's phone reads about 9.44), or |linear acceleration| when the
/// phone records it; then smoothed by a first-order low-pass.
///
/// Candidates are Algorithm 1's: a sample t with
///   a(t) > epsilon                      (activity threshold)
///   a(t) > mu(t)                        (mean activity over the last psi s)
///   a(t) > a(t-1), a(t-2), a(t-3)       (rising)
///   t - t_last_step > tau               (refractory time, >= 0.2 s: 5 steps/s)
/// A higher candidate within tau replaces the pending one, so a step is
/// placed at its peak; it is confirmed once tau passes without a higher one.
///
/// What real phones add (docs/motion.md): a phone in a pocket, a bag or on
/// an arm sees one foot much better than the other, heel strike and toe
/// off as two peaks, the thigh's swing, and handling before and after a
/// walk. So the peaks only say *that* the walker is stepping; the count
/// comes from the cadence. The step period P is tracked from the
/// autocorrelation of the linear acceleration vector over the last
/// cadence_window_s (a comb over its multiples P, 2P, ...: the stride
/// repeats whatever the placement); while the walker is rhythmic, each
/// confirmed peak adds the time walked since the previous one, in periods,
/// and the whole steps of that sum are counted, its remainder carried (so
/// a double peak or a missed weak foot neither adds nor loses a step).
/// Before the rhythm shows, peaks are held; when it appears they count by
/// the cadence from where they start keeping it (no gap above
/// run_max_gap_periods, no earlier than run_lookback_s before the window
/// that showed it); a run that never shows a rhythm counts only when it is
/// long (2 min_steps_to_start peaks) and regular. Handling the phone is
/// neither.
/// Defaults: bench/step_counter_cv (leave-one-user-out and
/// leave-one-placement-out over ../shared/data/steps) and ILC PDR (docs/motion.md).

#include <deque>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/time.h"

namespace iloc {

struct StepDetectorOptions {
  /// epsilon: minimum smoothed activity for a step (m/s^2).
  double activity_threshold_mps2 = 1.0;
  /// psi: window of the running mean activity (s).
  double mean_window_s = 1.0;
  /// tau: no two peaks closer than this (s); 0.2 s = 5 steps/s (>= 0.05).
  double min_step_interval_s = 0.3;
  /// Time constant of the gravity low-pass (s).
  double gravity_time_constant_s = 1.0;
  /// Time constant of the activity smoothing low-pass (s); 0 = none.
  double smoothing_time_constant_s = 0.045;
  /// Count by the cadence (the time walked in step periods) while rhythmic;
  /// false: every peak is a step (Algorithm 1 with a held start).
  bool use_cadence = true;
  /// Window of the cadence autocorrelation (s).
  double cadence_window_s = 4.0;
  /// Minimum normalised autocorrelation at the stride lag to call the
  /// walker rhythmic.
  double min_periodicity = 0.45;
  /// Until the cadence is found, a walk starts only after this many steps
  /// in a row (each within 2 s of the last; with the cadence on, twice as
  /// many and at regular intervals); a shorter run is dropped (picking the
  /// phone up is not walking). 1 = count every step.
  int min_steps_to_start = 8;
  /// Keep the last measured step period this long when the rhythm is not
  /// clear in the current window (s).
  double period_hold_s = 0.0;
  /// Activity from the vertical component |(a - g) . g/|g|| instead of the
  /// magnitude |a - g| (insensitive to centripetal acceleration in turns).
  bool vertical_activity = false;
  /// When the rhythm appears, the peaks held until then count as walking
  /// back to the first gap longer than this many step periods...
  double run_max_gap_periods = 4.0;
  /// ... but not before this long ahead of the cadence window that showed
  /// the rhythm (s).
  double run_lookback_s = 2.0;
  /// While rhythmic the steps are the time walked in step periods; time
  /// counts as walked where the mean activity (over psi) is at least this
  /// fraction of the walk's own (its mean over the cadence window that last
  /// showed the rhythm): a pause at a waypoint is not walked.
  double walking_activity_ratio = 0.5;
  /// A gap in the samples longer than this resets the detector (s).
  double max_gap_s = 1.0;

  bool IsValid(std::string* error) const;
};

/// Feed samples in time order. A call returns the number of steps it
/// confirms (usually 0 or 1; a held run counted at once gives more); their
/// times are in `new_steps()`. steps() is the total since construction
/// (Reset() and gaps over max_gap_s restart the detection, not the total).
class StepDetector {
 public:
  /// @throws std::invalid_argument if the options are not valid.
  explicit StepDetector(const StepDetectorOptions& options = {});

  /// One raw accelerometer sample (m/s^2, with gravity, device frame).
  int AddAccel(TimeNs t_ns, const Eigen::Vector3d& accel_mps2);
  /// One linear-acceleration sample (gravity already removed; the activity
  /// is its magnitude, vertical_activity does not apply).
  int AddLinearAccel(TimeNs t_ns, const Eigen::Vector3d& linear_mps2);
  /// At the end of a recording: confirms a pending candidate.
  int Flush();

  /// The steps confirmed by the last call, in time order.
  const std::vector<TimeNs>& new_steps() const { return new_steps_; }
  /// The smoothed activity of the last sample (m/s^2).
  double activity() const { return history_[0]; }
  /// The current step period from the cadence tracker (s); 0 = not rhythmic.
  double step_period_s() const { return period_s_; }
  std::size_t steps() const { return steps_; }
  void Reset();

 private:
  int AddActivity(TimeNs t_ns, double raw_activity, double dt_s, const Eigen::Vector3d& linear);
  void Confirm(TimeNs t_ns);
  void Emit(TimeNs t_ns);
  void UpdateCadence(TimeNs t_ns, const Eigen::Vector3d& a);
  void PushBin(const Eigen::Vector3d& v);
  struct CachedGain {
    double dt = -1, gain = 0;
  };
  static double LowPassGain(double dt, double time_constant, CachedGain* cache);
  void PopBin();
  // Peaks in a run without rhythm before it counts: a walk this long fills
  // the cadence window, so it would show its rhythm.
  int RunToCountWithoutRhythm() const {
    return options_.use_cadence ? 2 * options_.min_steps_to_start : options_.min_steps_to_start;
  }

  StepDetectorOptions options_;
  bool have_sample_ = false;
  TimeNs last_t_ns_ = 0;
  Eigen::Vector3d gravity_ = Eigen::Vector3d::Zero();
  double history_[4] = {0, 0, 0, 0};  // smoothed a(t), a(t-1), a(t-2), a(t-3)
  std::size_t samples_ = 0;
  std::deque<std::pair<TimeNs, double>> window_;
  double window_sum_ = 0;
  bool have_step_ = false;
  TimeNs last_step_t_ns_ = 0;
  bool have_candidate_ = false;
  TimeNs candidate_t_ns_ = 0;
  double candidate_activity_ = 0;
  // Cadence: activity averaged into fixed bins.
  // The cadence bins, oldest first, in a ring stored twice over so that the
  // window is always contiguous, one array per axis (axis(k)[i]).
  struct BinRing {
    std::vector<double> buf[3];  // 2 * capacity each
    int capacity = 0, head = 0, size = 0;
    void Reset(int cap) {
      capacity = cap;
      for (auto& b : buf) b.assign(2 * static_cast<std::size_t>(cap), 0.0);
      head = size = 0;
    }
    const double* axis(int k) const { return buf[k].data() + head; }
    Eigen::Vector3d operator[](int i) const {
      return {buf[0][head + i], buf[1][head + i], buf[2][head + i]};
    }
    void PushBack(const Eigen::Vector3d& v) {  // size < capacity
      const int slot = (head + size) % capacity;
      for (int k = 0; k < 3; ++k) buf[k][slot] = buf[k][slot + capacity] = v[k];
      ++size;
    }
    void PopFront() {
      head = (head + 1) % capacity;
      --size;
    }
  };
  BinRing bins_;
  std::vector<double> lag_sums_;  // sum_i bins_[i] . bins_[i + lag], lag 0..kMaxLag
  Eigen::Vector3d window_vec_sum_ = Eigen::Vector3d::Zero();  // sum of bins_
  int bins_since_recompute_ = 0;
  CachedGain gravity_gain_, smoothing_gain_;
  std::vector<double> scratch_prefix_, scratch_r_;  // UpdateCadence's, kept to save allocations
  TimeNs bin_start_ns_ = 0;
  Eigen::Vector3d bin_sum_ = Eigen::Vector3d::Zero();
  int bin_count_ = 0;
  int bins_since_update_ = 0;
  double period_s_ = 0;
  TimeNs period_t_ns_ = 0;  // when period_s_ was last measured
  double phase_ = 0;        // steps elapsed minus steps counted, in periods
  bool have_peak_ = false;
  TimeNs last_peak_t_ns_ = 0;          // the last confirmed peak, counted or not
  TimeNs rhythm_window_start_ns_ = 0;  // the window in which the rhythm last appeared
  double last_period_s_ = 0;           // the last step period measured (s)
  double walked_since_peak_s_ = 0;     // time walked since the last peak (s)
  double walked_since_step_s_ = 0;     // ... and since the last counted step (s)
  double activity_level_ = 0;          // activity low-passed over the cadence window
  double walking_level_ = 0;           // activity_level_ when the rhythm last showed
  std::vector<TimeNs> tentative_;      // steps held until walking is clear
  std::vector<TimeNs> new_steps_;
  std::size_t steps_ = 0;
};

/// The thesis's Algorithm 1 exactly as SPEC §2 writes it, kept as the
/// baseline the detector is measured against (bench/step_counter_cv): a
/// step at the first sample t with a(t) > epsilon, a(t) > the mean over the
/// last psi s, a(t) > a(t-1), a(t-2), a(t-3), and more than tau since the
/// last step; a = |a_raw - g_est| (g_est low-passed), optionally smoothed.
struct Algorithm1Options {
  double activity_threshold_mps2 = 1.0;    ///< epsilon (m/s^2)
  double mean_window_s = 1.0;              ///< psi (s)
  double min_step_interval_s = 0.3;        ///< tau (s)
  double gravity_time_constant_s = 1.0;    ///< gravity low-pass (s)
  double smoothing_time_constant_s = 0.0;  ///< activity low-pass (s); 0 = none

  bool IsValid(std::string* error) const;
};

/// Algorithm 1 over accelerometer samples (m/s^2, with gravity); returns
/// the step times. @throws std::invalid_argument on invalid options or
/// sizes that differ.
std::vector<TimeNs> DetectStepsAlgorithm1(const std::vector<TimeNs>& t_ns,
                                          const std::vector<Eigen::Vector3d>& accel_mps2,
                                          const Algorithm1Options& options = {});

/// Runs a detector over accelerometer samples; returns the step times.
std::vector<TimeNs> DetectSteps(const std::vector<TimeNs>& t_ns,
                                const std::vector<Eigen::Vector3d>& accel_mps2,
                                const StepDetectorOptions& options = {});

}  // namespace iloc
