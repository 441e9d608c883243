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
/// an arm sees one foot much better than the other, and heel strike and toe
/// off as two peaks. The detector therefore also tracks the cadence from the
/// autocorrelation of the activity (the stride repeats whatever the
/// placement) and, while the walker is rhythmic, counts round(interval /
/// step period) steps for the interval since the last step: 0 merges a
/// double peak, 2 or 3 restore missed steps, evenly spaced. Before the
/// cadence is known a run of steps is held until it is long enough to be
/// walking.
/// Defaults were chosen on ../shared/data/steps (bench/step_counter_tune.cc).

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
  /// tau: no two steps closer than this (s); 0.2 s = 5 steps/s.
  double min_step_interval_s = 0.3;
  /// Time constant of the gravity low-pass (s).
  double gravity_time_constant_s = 1.0;
  /// Time constant of the activity smoothing low-pass (s); 0 = none.
  double smoothing_time_constant_s = 0.045;
  /// Count by the cadence (round(interval / period)) while rhythmic.
  bool use_cadence = true;
  /// Window of the cadence autocorrelation (s).
  double cadence_window_s = 4.0;
  /// Minimum normalised autocorrelation at the stride lag to call the
  /// walker rhythmic.
  double min_periodicity = 0.45;
  /// Until the cadence is found, a walk starts only after this many steps
  /// in a row (each within 2 s of the last); a shorter run is dropped
  /// (picking the phone up is not walking). 1 = count every step.
  int min_steps_to_start = 8;
  /// Keep the last measured step period this long when the rhythm is not
  /// clear in the current window (s).
  double period_hold_s = 0.0;
  /// Activity from the vertical component |(a - g) . g/|g|| instead of the
  /// magnitude |a - g| (insensitive to centripetal acceleration in turns).
  bool vertical_activity = false;
  /// A gap in the samples longer than this resets the detector (s).
  double max_gap_s = 1.0;

  bool IsValid(std::string* error) const;
};

/// Feed samples in time order. A call returns the number of steps it
/// confirms (usually 0 or 1); their times are in `new_steps()`.
class StepDetector {
 public:
  /// @throws std::invalid_argument if the options are not valid.
  explicit StepDetector(const StepDetectorOptions& options = {});

  /// One raw accelerometer sample (m/s^2, with gravity, device frame).
  int AddAccel(TimeNs t_ns, const Eigen::Vector3d& accel_mps2);
  /// One linear-acceleration sample (gravity already removed).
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
  int AddActivity(TimeNs t_ns, double raw_activity, double dt_s);
  void Confirm(TimeNs t_ns);
  void Emit(TimeNs t_ns);
  void UpdateCadence(TimeNs t_ns, double a);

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
  std::deque<double> bins_;
  TimeNs bin_start_ns_ = 0;
  double bin_sum_ = 0;
  int bin_count_ = 0;
  int bins_since_update_ = 0;
  double period_s_ = 0;
  TimeNs period_t_ns_ = 0;  // when period_s_ was last measured
  std::vector<TimeNs> tentative_;  // steps held until walking is clear
  std::vector<TimeNs> new_steps_;
  std::size_t steps_ = 0;
};

/// Runs a detector over accelerometer samples; returns the step times.
std::vector<TimeNs> DetectSteps(const std::vector<TimeNs>& t_ns,
                                const std::vector<Eigen::Vector3d>& accel_mps2,
                                const StepDetectorOptions& options = {});

}  // namespace iloc
