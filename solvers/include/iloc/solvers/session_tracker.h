#pragma once
/// Causal tracking of recorded sessions, as `iloc track --format session`
/// runs it: each session starts at its first mark; pedestrian dead reckoning
/// predicts, and fresh WiFi readings correct an EKF with the APs as
/// landmarks (single-user, or multi-user: each session continues from the
/// map the previous one left), or particles match the walk to a floor plan
/// and/or a map's WiFi (docs/filters.md).
///
///   SessionTracker tracker(options, &map, &walkable);   // both may be null
///   for (const Session& s : sessions) {
///     const SessionTrack t = tracker.Track(s);
///     t.PositionAt(time, nullptr);
///   }
///   LandmarkMap made = tracker.MadeMap();               // the filters' map

#include <cstddef>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/ground_truth.h"
#include "iloc/core/landmark_map.h"
#include "iloc/core/path_loss_params.h"
#include "iloc/core/scoring.h"
#include "iloc/core/session.h"
#include "iloc/core/time.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/filters/particle_map_matcher.h"
#include "iloc/filters/range_slam.h"
#include "iloc/solvers/track_builder.h"

namespace iloc {

enum class TrackMethod { kDeadReckoning, kEkfSlam, kMultiUserEkf, kParticle };
/// "dr", "ekf-slam", "multi-user-ekf", "particle".
const char* ToString(TrackMethod method);

/// An estimate the tracker puts in the filter's state, or not; kAuto
/// decides by the rule the option names.
enum class StateSwitch { kAuto, kOn, kOff };

/// How the EKF takes in a scan's readings of a loaded map's landmarks: one
/// linearised correction per reading, or one update of the position by the
/// scan's likelihood on a grid (PositionPosteriorOnGrid, RangeSlamEkf::
/// SetPositionMarginal); kAuto: the grid for multi-user-ekf against a map
/// (`--map`), the readings otherwise.
enum class ScanUpdate { kAuto, kReadings, kGrid };

/// How a reading corrects the filter: in dB (the path loss of the distance)
/// or as a range (RSSI -> metres through the path-loss model, the thesis's).
enum class RssiMeasurement { kRssi, kRange };

struct SessionTrackerOptions {
  TrackMethod method = TrackMethod::kEkfSlam;
  /// The EKF. Sessions' noisy RSSI ranges wait for more and wider-spread
  /// readings before a landmark is placed than Plaza's radio ranges, and a
  /// step-length scale is in the state (Weinberg's k is not the walker's).
  RangeSlamOptions filter = SessionFilterDefaults();
  RssiMeasurement measurement = RssiMeasurement::kRssi;
  /// The path loss of APs the map does not carry (all of them without one).
  PathLossParams path_loss{-40.0, 3.0};
  double rssi_sigma_db = 5.0;  ///< RSSI noise about the model (the EKF)
  /// The EKF: the readings of one scan that correct landmarks in the state
  /// weigh together as this many readings: with n of them, each one's
  /// variance is multiplied by n / scan_weight (when n > scan_weight); a
  /// reading buffered to place a new landmark keeps its own. They share
  /// errors (the phone's orientation, the walker's body, walls near the
  /// walker), so 30 readings of one scan are not 30 independent ones; the
  /// particles weigh a scan as one reading too. 0: every reading alone.
  /// 1 was chosen on ILC site2/F3 (the map-seeded EKF 4.83 -> 3.44 m);
  /// simulator seeds 1-3 prefer 0 a little (docs/filters.md).
  double scan_weight = 1.0;
  /// kGrid (and kAuto: multi-user-ekf with a map): a scan's readings of the
  /// map's landmarks (the tracker's map, not the one an earlier session
  /// left; the strongest `particles.max_scan_readings`, scans of at least
  /// `particles.min_scan_readings`) update the position at once by their
  /// likelihood as the particles weigh it (`particles`' rssi_sigma_db,
  /// rssi_offset_sigma_db, rssi_dof, wifi_weight: not rssi_sigma_db
  /// above), and the rest of the state through its correlation with the
  /// position. The map's landmarks are then held as loaded (read with their
  /// spread; not refined, gated or checked). Readings of the landmarks the
  /// filter places are corrected one by one as with kReadings, in this
  /// session and the next ones. The RSSI form of multi-user-ekf with a map
  /// only (kGrid is refused for ekf-slam and, by SessionTracker, without a
  /// map); no session offset in the state (rssi_offset). Chosen on ILC
  /// site2/F3 (docs/filters.md).
  ScanUpdate scan_update = ScanUpdate::kAuto;
  /// Weaker readings are not used (the particles' input reads the same).
  double min_rssi_dbm = TrackFromSessionOptions{}.particle_min_rssi_dbm;
  /// New landmarks start only from readings this strong (short, sharp ranges).
  double init_min_rssi_dbm = -78.0;
  /// With a floor plan: how far outside the walkable area a pose may be
  /// (the particles' likelihood).
  double walkable_sigma_m = 0.5;
  /// With a floor plan, the EKF: the sigma of its correction towards the
  /// walkable area after each step (linearised; with the grid, the plan's
  /// weight exp(-d^2 / 2 sigma^2) on the grid, as the particles weigh a
  /// pose). Made once per step, so it is counted step after step as if
  /// independent: wider than the particles' sigma. 5 was chosen on ILC
  /// site2/F3 among 0.5-5 (F4 would choose 2), and again with the grid
  /// among 0.5, 2, 5 and 10 (docs/filters.md).
  double ekf_walkable_sigma_m = 5.0;
  /// The EKF and the dead reckoning's covariance: the measured heading's
  /// error as a Gauss-Markov process (RangeSlamOptions::
  /// heading_error_sigma_rad, _length_m) whose sigma and length each
  /// session measures (EstimateHeadingError: its heading source against its
  /// gyroscope), replacing `filter`'s; and the first heading's variance at
  /// least that sigma squared. Not for a gyroscope heading (it has no
  /// absolute error to measure) or a session it cannot measure: `filter`'s
  /// then. False: `filter`'s always.
  bool measure_heading_error = true;
  HeadingErrorOptions heading_error;
  /// Each landmark's RSSI at 1 m in the state; auto: in the RSSI form.
  StateSwitch landmark_power = StateSwitch::kAuto;
  /// The device's RSSI offset in the state; auto: with the landmark power,
  /// unless the map already knows this device's offset (build-map
  /// estimated it: the phone is read through it) or the grid takes the
  /// scans in (it profiles each scan's offset; on is refused there).
  StateSwitch rssi_offset = StateSwitch::kAuto;
  /// A scale on the odometry distances in the state (on: estimated). auto:
  /// estimated where something measures it (multi-user with a map's
  /// landmarks, or the landmarks' RSSI at 1 m not in the state); else a
  /// consider parameter (RangeSlamOptions::odometry_scale_consider: its
  /// uncertainty carried, never corrected), also for dead reckoning. There
  /// the filter places every landmark itself (multi-user: earlier walks
  /// did; ekf-slam takes only a map's path loss) and estimates each one's
  /// power: a walk k times longer fits every reading as well with each
  /// power shifted by 10 gamma log10 k, so the scale is a gauge nothing
  /// sees, and the filter had moved it by what its priors and early
  /// landmarks favoured (docs/filters.md). A floor plan is not counted.
  StateSwitch odometry_scale = StateSwitch::kAuto;
  /// The considered scale's sigma (it replaces filter.odometry_scale_sigma
  /// there): the spread of Weinberg's k between walkers (published
  /// 0.41-0.5: 5.7 % of its middle for a uniform spread), what the walk's
  /// length may be off by when nothing measures it. At 0.15 the pose's
  /// covariance was so wide that the filter's own landmarks pulled it
  /// further (shape 0.727 against 0.441 m on thesis-sim seeds 11-49 odd;
  /// docs/filters.md); at 0.057 venue seed 9's dead reckoning has a mean
  /// NEES of 3.91 (3.46 with the heading bias in the state; 1.82 at 0.15).
  double odometry_scale_consider_sigma = 0.057;
  /// The measured heading's constant bias (filter.heading_bias_sigma_rad >
  /// 0; on: estimated in the state, off: nowhere). auto: estimated where a
  /// map's landmarks measure it (multi-user with a map); else held: not in
  /// the filter's state, the walk's turn about its first mark the measured
  /// heading's, and its sigma added to each reported pose covariance as
  /// that turn's (HeldTurnSigma), as is the map it leaves (the landmarks it
  /// placed turn with it, jointly). Landmarks the filter placed itself fit
  /// a walk turned about its first mark as well, turned with it: the turn
  /// is a gauge nothing sees, as build-map holds it at one anchored place.
  /// In the state, estimated or only carried (a consider parameter), its
  /// uncertainty let the filter's own early landmarks pull the poses
  /// (docs/filters.md). Multi-user without a map: an earlier walk's
  /// landmarks measure a later walk's turn against that walk's frame;
  /// estimated there it was worse (venue seeds, docs/filters.md), so it is
  /// held too. A floor plan is not counted, as for the scale (not
  /// measured: the chosen-on runs have none).
  StateSwitch heading_bias = StateSwitch::kAuto;
  /// kParticle. Its walkable_sigma_m is walkable_sigma_m above.
  ParticleMapMatcherOptions particles;

  /// The filter for the sessions of `device` against `map` (may be null):
  /// `filter` with the switches decided. Its estimate_landmark_power,
  /// estimate_rssi_offset, estimate_odometry_scale and
  /// odometry_scale_consider are the switches' (landmark_power,
  /// rssi_offset, odometry_scale), whatever `filter` holds; its
  /// heading_bias_sigma_rad is 0 unless heading_bias has the bias estimated.
  RangeSlamOptions FilterFor(const LandmarkMap* map, const std::string& device) const;
  /// The sigma (rad) of the turn about the first mark that the reported
  /// covariances carry for a held heading bias (heading_bias); 0 where the
  /// bias is estimated or off, and for the particles (their own heading
  /// model).
  double HeldTurnSigma(const LandmarkMap* map) const;

  /// Whether the EKF takes scans in by the grid (scan_update, the RSSI
  /// form) when it tracks against a map (`with_map`) or not.
  bool UsesGrid(bool with_map) const;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;

  /// RangeSlamOptions{} with the sessions' landmark initialisation (6
  /// readings spread over 2 m, a position sigma under 0.3 of the distance
  /// to the nearest reading) and the odometry scale in the state.
  static RangeSlamOptions SessionFilterDefaults();
};

/// One tracked session: the pose after every step (the particles: their
/// path's points), from the first mark on.
struct SessionTrack {
  std::string session_id;
  TrackMethod method = TrackMethod::kEkfSlam;
  TimeNs start_t_ns = 0;  ///< the first mark
  Eigen::Vector2d start_xy_m = Eigen::Vector2d::Zero();
  std::vector<TimeNs> t_ns;
  std::vector<Eigen::Vector2d> xy_m;
  /// The filter's position covariance at each pose (m^2); none for the
  /// particles, which are not one Gaussian.
  std::vector<Eigen::Matrix2d> covariance;
  bool has_covariance = false;
  Eigen::Matrix2d final_covariance = Eigen::Matrix2d::Identity();

  /// For the particles, the counts and estimates of the filter below are
  /// its start's (no EKF runs): readings_used 0, odometry_scale 1, ...
  std::size_t steps = 0;  ///< PDR steps
  std::size_t readings_used = 0, readings_gated = 0, landmarks_initialised = 0;
  /// The EKF's normalised innovation squared over the readings it corrected
  /// with one by one (RangeSlamEkf::nis_sum / nis_readings), each reading at
  /// its own sigma (rssi_sigma_db, not the scan weight's down-weighting):
  /// the mean is about 1 for a filter whose covariance and noise fit its
  /// innovations; NaN with no such reading (dead reckoning, the grid update
  /// alone, the particles).
  double nis_mean = std::numeric_limits<double>::quiet_NaN();
  std::size_t nis_readings = 0;
  /// Readings of loaded landmarks (the map's, the last session's) that
  /// waited: too uncertain for their distance (loaded_max_sigma_fraction).
  std::size_t readings_deferred = 0;
  /// Landmarks this session placed (landmarks_initialised counts those in
  /// the state at the end, a loaded map's included), those the innovation
  /// check took out (RangeSlamOptions::landmark_check_window), and the APs
  /// it stopped using after too many resets.
  std::size_t landmarks_placed = 0, landmarks_reset = 0, landmarks_dropped = 0;
  double odometry_scale = 1.0, rssi_offset_db = 0.0;
  /// The heading error model the EKF used (RangeSlamOptions::
  /// heading_error_sigma_rad, _length_m; sigma 0: the random walk alone),
  /// and where it came from: "measured" (measure_heading_error), "not
  /// measured" (asked, but no gyroscope, or too few steps: the options'),
  /// "given" (the options' sigma) or "off" (sigma 0 by the options).
  double heading_error_sigma_rad = 0.0, heading_error_length_m = 0.0;
  std::string heading_error_from = "off";
  /// The EKF took the map's readings in by the grid (ScanUpdate), not one
  /// by one.
  bool scan_update_grid = false;
  std::size_t walkable_corrections = 0, particle_resamples = 0, particle_scans_used = 0;
  double seconds = 0;  ///< the filter's wall time
  /// The filter's landmarks at the end (id -> position).
  std::map<std::string, Eigen::Vector2d> landmarks;

  /// The position at time t: linear between the poses around it (the walker
  /// is between two steps' ends; refine scores its path the same way), the
  /// first mark before the first step, the last pose after the last. *cov
  /// (may be null) gets the next pose's covariance (identity without).
  Eigen::Vector2d PositionAt(TimeNs t, Eigen::Matrix2d* cov) const;
};

/// The distance from the track to every mark after the first (the filter
/// used only the first).
std::vector<double> MarkErrorsM(const SessionTrack& track, const Session& session);

/// The track against the simulator's truth: the trajectory from the first
/// mark on and the APs the filter placed (ScoreInput), and the filter's
/// consistency over the same poses.
struct SessionTrackTruthScore {
  ScoreInput input;
  std::size_t poses = 0;
  double nees_mean = 0;          ///< 2 for a consistent filter (covariance only)
  double inside_2sigma_pct = 0;  ///< 86.5 % expected (covariance only)
  std::vector<double> landmark_errors_m;
};
SessionTrackTruthScore ScoreAgainstTruth(const SessionTrack& track, const SessionTruth& truth,
                                         const std::vector<TrueAp>& aps);

class SessionTracker {
 public:
  /// `map` and `walkable` may be null; both must outlive the tracker.
  /// @throws std::invalid_argument for invalid options, or kParticle with
  /// neither a floor plan nor a map.
  SessionTracker(SessionTrackerOptions options, const LandmarkMap* map,
                 const WalkableGrid* walkable);

  /// Tracks one session from its first mark.
  /// @throws std::invalid_argument for a session without marks, or a map
  /// whose landmarks lack what the filter needs (RangeSlamEkf::LoadMap).
  SessionTrack Track(const Session& session);

  /// Whether the filters made a map (EKF SLAM, or a map loaded).
  bool has_map() const { return has_slam_map_; }
  /// The landmarks the last filter left (multi-user: every session's;
  /// empty while has_map() is false), with
  /// the path loss the filter read them by and the devices' offsets (the
  /// loaded map's, then the ones estimated). With a loaded map, also its
  /// frame, its refine settings and its landmarks' readings and sessions
  /// (what built them; the filter's own readings are not counted).
  LandmarkMap MadeMap() const;

 private:
  SessionTrackerOptions options_;
  const LandmarkMap* model_;
  const WalkableGrid* walkable_;
  SlamMap slam_map_;
  bool has_slam_map_ = false;
  std::map<std::string, double> estimated_offsets_;  // device -> the filter's offset
  // Landmark id -> the sessions whose readings placed or corrected it (the
  // made map's; for ekf-slam, the last session's alone).
  std::map<std::string, std::vector<std::string>> landmark_sessions_;
};

}  // namespace iloc
