#pragma once
/// Pedestrian dead reckoning (SPEC §2): steps x step length along the
/// walking heading, with a covariance that grows with every step.
///
/// Step k (at t_k) moves the walker by L_k along the heading of the step's
/// interval. `StepTiming::kPreviousStep` is the thesis's rule (the bearing
/// delayed by one step: the heading at t_{k-1}); `kMeanOverStep` uses the
/// circular mean of the heading over [t_{k-1}, t_k], the direction actually
/// walked during the step. The first step of a walk uses the heading at its
/// own time.
///
/// Uncertainty: each step adds J diag(sigma_L^2, sigma_theta^2) J^T with
/// J = d(displacement)/d(L, theta) = [[cos, -L sin], [sin, L cos]]; steps are
/// treated as independent, which understates a heading bias (the offline
/// solver estimates one per session).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/session.h"
#include "iloc/motion/orientation.h"
#include "iloc/motion/step_detector.h"
#include "iloc/motion/step_length.h"

namespace iloc {

enum class StepTiming { kPreviousStep, kMeanOverStep };

struct PdrOptions {
  StepDetectorOptions steps;
  HeadingOptions heading;
  StepLengthOptions step_length;
  StepTiming timing = StepTiming::kMeanOverStep;
  double step_length_sigma_m = 0.1;     ///< thesis: 0.8 +- 0.1 m
  double heading_sigma_radians = 0.05;  ///< per step

  /// False (with *error naming the field) for invalid settings, including
  /// those of the step detector and the orientation EKF.
  bool IsValid(std::string* error) const;
};

struct PdrStep {
  TimeNs t_ns = 0;
  double x_m = 0, y_m = 0;  ///< position after the step (map frame)
  double yaw_radians = 0;   ///< heading used for the step
  double length_m = 0;
  Eigen::Matrix2d covariance_m2 = Eigen::Matrix2d::Zero();
};

/// A PDR trajectory: the start pose and one entry per step.
struct PdrTrajectory {
  TimeNs start_t_ns = 0;
  double start_x_m = 0, start_y_m = 0;
  std::vector<PdrStep> steps;

  /// Position at time t: piecewise linear between steps, held before the
  /// first and after the last.
  Eigen::Vector2d PositionAt(TimeNs t_ns) const;
};

/// Runs PDR over a session's IMU from (x0, y0) at t0 (steps before t0 are
/// not used). @throws std::invalid_argument if the session has no
/// accelerometer samples or the heading source has no data (e.g. no
/// rotation vector recorded).
PdrTrajectory RunPdr(const Session& session, const PdrOptions& options, TimeNs t0_ns, double x0_m,
                     double y0_m);

/// How far a PDR's measured heading strays, measured without ground truth:
/// the heading source (a rotation vector or a compass fusion, absolute but
/// turned by magnetic disturbances) against the gyroscope's rate about the
/// vertical (the low-passed accelerometer's up), integrated (locally exact,
/// drifting slowly), both averaged over each step's
/// interval. Their difference, with its slow part (the gyro's drift and
/// start) taken out by a line fitted over +-detrend_window_s, is the
/// source's error as it varies, as a Gauss-Markov process (the model of
/// RangeSlamOptions::heading_error_sigma_rad): `length_m` the correlation
/// length (m walked) whose detrended residual is expected to cross 1/e in
/// its autocorrelation where this residual does, and `sigma_rad` the
/// residual's RMS over the share of a unit process's variance the
/// detrending leaves at that length (at most a doubling of the RMS). The
/// detrending takes part of a slow error with the drift: read off the
/// residual alone, on venue-like steps, sigma came out 5-18 % and the length
/// 4-36 % short at 3-8 m. The expectations are computed through the
/// detrending's own operator, on at most 64 rows spread over the walk; an
/// autocorrelation that never falls below 1/e within the lags scanned gives
/// the length they reach.
/// Not valid (nothing measured) without a gyroscope or with fewer than
/// min_steps steps; steps with a non-finite yaw or length are skipped. The
/// source's yaw must be the step's mean (StepTiming::kMeanOverStep, the
/// default), as the gyro's is. A gap in the IMU over 1 s loses the turn
/// made in it: the difference then steps, and the sigma comes out larger.
struct HeadingErrorOptions {
  double detrend_window_s = 30.0;
  std::size_t min_steps = 30;
  /// length_m is clamped to these (within [0.1, 1000] m).
  double min_length_m = 1.0, max_length_m = 50.0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};
struct HeadingErrorEstimate {
  bool valid = false;
  double sigma_rad = 0;
  double length_m = 0;
  std::size_t steps = 0;  ///< the steps it was measured on
};
/// @throws std::invalid_argument for invalid options.
HeadingErrorEstimate EstimateHeadingError(const std::vector<ImuSample>& imu,
                                          const PdrTrajectory& pdr,
                                          const HeadingErrorOptions& options = {});

/// Displacement error between consecutive marks (ILC's segment metric):
/// |(pdr(t_{i+1}) - pdr(t_i)) - (mark_{i+1} - mark_i)| for each pair.
std::vector<double> SegmentErrors(const PdrTrajectory& pdr,
                                  const std::vector<MarkedLocation>& marks);

}  // namespace iloc
