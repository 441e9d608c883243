#pragma once
/// The offline solver (SPEC §5): recorded sessions become RSSI (or range) and
/// odometry factors, solved jointly by Ceres for the AP positions, their
/// path-loss parameters, per-device RSSI offsets, per-session heading bias
/// and step-length scale, and the trajectories (docs/offline-solver.md).
///
/// Use:
///   std::vector<Track> tracks = {TrackFromSession(s1, {}), ...};  // track_builder.h
///   MapBuilderOptions options = BuildMapDefaults();  // iloc build-map's
///   MapBuildResult r = BuildMap(tracks, options);
///   if (r.summary.IsSolutionUsable()) WriteLandmarkMap(path, r.map);
///
/// The problem does not grow with the IMU rate: pose nodes sit at scan (or
/// range) times and at marks, and the dead reckoning between two nodes is one
/// odometry factor.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <ceres/solver.h>

#include "iloc/core/landmark_map.h"
#include "iloc/core/time.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/track.h"

namespace iloc {

/// Which marks become anchors (position priors); the others are kept for
/// scoring.
struct AnchorPolicy {
  enum Kind { kNone, kAll, kFirst, kFirstLast, kEvery } kind = kAll;
  int every = 1;  ///< kEvery: marks 0, K, 2K, ...
  /// Parses "none|all|first|first-last|every:K". @throws std::invalid_argument.
  static AnchorPolicy Parse(const std::string& text);
  /// The text Parse reads back ("every:3").
  std::string ToString() const;
  bool IsAnchor(std::size_t mark_index, std::size_t num_marks) const;
};

/// The suffix of a refinement start kept as it is (MapBuilderOptions::
/// refine_start_from, LandmarkMap::refine_start): "particles+plan+wifi as is".
inline const std::string kStartAsIs = " as is";
/// Whether a start name ends with kStartAsIs (a start kept, not refined).
inline bool IsKeptAsIs(const std::string& name) {
  return name.size() > kStartAsIs.size() &&
         name.compare(name.size() - kStartAsIs.size(), kStartAsIs.size(), kStartAsIs) == 0;
}
/// Whether `name` is a refinement start MapBuilderOptions::refine_start_from
/// may name: empty (the lowest cost of all starts), "particles+plan" or
/// "particles+plan+wifi", the last two optionally followed by kStartAsIs,
/// or LandmarkMap::kRefineDeadReckoningAsIs.
inline bool IsRefineStartName(const std::string& name) {
  for (const char* base : {"particles+plan", "particles+plan+wifi"}) {
    if (name == base || name == base + kStartAsIs) return true;
  }
  return name.empty() || name == LandmarkMap::kRefineDeadReckoningAsIs;
}

struct MapBuilderOptions {
  // --- Measurements ---
  double rssi_sigma_db = 4.0;  ///< within [0.1, 1000] (1000: the WiFi ignored)
  double range_sigma_m = 0.5;
  /// Robust loss on the radio residuals. Cauchy: on ILC it halved the
  /// refined error of Huber's (docs/offline-solver.md); the same on Plaza
  /// and the simulations.
  enum class Loss { kNone, kHuber, kCauchy } loss = Loss::kCauchy;
  /// Robust loss scale, in sigmas of the whitened residual.
  double loss_scale = 2.0;
  // --- Which unknowns ---
  bool per_ap_path_loss = true;  ///< else one (A, gamma) for all APs
  /// Per-AP or shared path loss chosen by the data instead (RSSI, not
  /// fixed_path_loss, not against a held prior map; per_ap_path_loss is then
  /// not used): the held-out readings of choose_heading_drift
  /// (holdout_block_s, holdout_folds), per AP solved first (it sets the
  /// fewest APs aside), then both scored on what it kept; shared only when
  /// per-AP's held-out cost is not lower by more than 2 standard errors of
  /// the paired per-block difference, per-AP when nothing could be scored
  /// (summary.models "path_loss"). 2 x folds solves more, one more when
  /// shared is chosen. Before the offsets' and the drift's choices, which
  /// then use it.
  bool choose_path_loss = false;
  /// Hold the path-loss parameters at initial_path_loss (a known model, as
  /// the EKF assumes one).
  bool fixed_path_loss = false;
  PathLossParams initial_path_loss;    ///< start (and shared) values
  double path_loss_a_sigma_db = 15.0;  ///< prior on A around the initial value
  double gamma_min = 1.5, gamma_max = 6.0;
  /// RSSI offset per device, with a prior around 0 dB (a prior map's value
  /// for devices it knows). With the A priors this fixes their common level.
  bool estimate_device_offsets = true;
  double device_offset_sigma_db = 6.0;
  /// With estimate_device_offsets and two devices or more (RSSI, not
  /// against a held prior map): offsets on or off (held at the prior map's
  /// value, else 0 dB) chosen by the held-out readings of
  /// choose_heading_drift; off unless on's held-out cost is lower by more
  /// than 2 standard errors, on when nothing could be scored
  /// (summary.models "device_offsets", after "path_loss", before
  /// "heading_drift"). One device: not chosen (its offset and the APs'
  /// level are one unknown).
  bool choose_device_offsets = false;
  bool estimate_heading_bias = true;
  double heading_bias_sigma_radians = 11.5 * 3.14159265358979323846 / 180.0;
  /// Heading drift: when > 0, each odometry displacement k turns by the
  /// session's bias plus its own drift d_k, a random walk with this sigma
  /// per square-root metre walked (d_0 = 0). Wheel and gyro headings wander;
  /// one constant bias cannot follow them. 0 = off.
  double heading_drift_sigma_rad_per_sqrt_m = 0.0;
  /// Heading drift chosen by the data instead (summary.models says what and
  /// why; heading_drift_sigma_rad_per_sqrt_m is then not used). First the
  /// solve with drift off, setting aside what does not fit; then, with that
  /// left out, off and on (auto_heading_drift_sigma_rad_per_sqrt_m) are each
  /// solved holdout_folds times with every holdout_folds-th block of
  /// holdout_block_s seconds of each walk's radio readings left out, and
  /// the held-out readings scored by their robust cost at the solution. On
  /// is kept, and solved again with every reading, only when its cost is
  /// lower by more than 2 standard errors of the paired per-block
  /// difference. 2 x folds solves more, and one more when on is chosen.
  bool choose_heading_drift = false;
  double auto_heading_drift_sigma_rad_per_sqrt_m = 1.0 * 3.14159265358979323846 / 180.0;
  double holdout_block_s = 10.0;
  int holdout_folds = 2;
  /// How a refinement against this map weighs its WiFi (the RSSI sigma)
  /// and, with a floor plan, which start it keeps: chosen by held-out marks
  /// (ChooseRefineSettings, solvers/refine.h: two more map solves on halves
  /// of the sessions and a refinement of each session with two marks or
  /// more per candidate) and recorded in the map
  /// (LandmarkMap::refine_rssi_sigma_db, refine_start; summary.models).
  /// RSSI maps only.
  bool choose_refine_rssi_sigma = false;
  /// Landmark re-seeding: after the joint solve, when no map is held, each
  /// AP without a map prior is searched for on a grid over the region its
  /// readings were taken in (its own path loss profiled out; the poses,
  /// devices and calibration held as solved). Where its readings' robust
  /// cost is lower by more than reseed_min_gain somewhere the grid tells
  /// apart from where it is, it is moved there, and the problem is solved
  /// again; that solution is kept only if its joint cost is lower (else the
  /// one before is restored). Up to reseed_rounds times; not in the
  /// held-out-readings solves that choose a model (the fold maps of the
  /// refine settings' choice are; summary aps_reseeded,
  /// reseed_solves). A joint solve from trilaterated starts can converge
  /// with an AP metres from where its readings put it and the walk bent to
  /// fit (thesis-sim seed 4). The rounds stop where no AP moves or the
  /// cost does not fall. -1 (auto, the default): 5 where the two starts run
  /// (multi_start; on the simulated venue and thesis-sim 1-9, 2 and 5 rounds
  /// gave the same maps), else 0: on the ILC floors, whose walks every
  /// waypoint holds, the lower costs it reached did not place held-out walks
  /// better (docs/offline-solver.md).
  int reseed_rounds = -1;
  double reseed_min_gain = 2.0;
  bool estimate_step_scale = true;
  double step_scale_sigma = 0.2;  ///< prior around 1
  /// Estimate it even when it trades exactly with an estimated range scale,
  /// and leave the scales' mean to the priors where, with RSSI, every anchor
  /// is at one place (else held at 1 there: a gauge, as the turn is;
  /// docs/offline-solver.md).
  bool force_step_scale = false;
  /// kRange: estimate one range scale and offset for all readings.
  bool estimate_range_calibration = false;
  double range_scale_sigma = 0.2, range_offset_sigma_m = 2.0;
  // --- Gauge ---
  AnchorPolicy anchors;
  double anchor_sigma_m = 0.5;                ///< marked locations
  double start_sigma_m = 0.05;                ///< known start position
  double start_heading_sigma_radians = 0.01;  ///< known start heading
  /// Position fixes (Track::fixes) get a Cauchy loss at this many sigmas:
  /// a fingerprint fix is either near or far off.
  double fix_loss_scale = 1.0;
  /// A floor plan (ReadIlcFloorPlan): every pose node gets a WalkableFactor
  /// with walkable_sigma_m, pulling it out of shops and back inside the
  /// outline. Not owned; must outlive BuildMap. nullptr: none.
  const WalkableGrid* walkable = nullptr;
  double walkable_sigma_m = 0.5;
  /// With one shared (A, gamma) and a prior map: start from, and hold A's
  /// prior around, the median of the map's pairs (else initial_path_loss).
  bool shared_path_loss_from_prior = true;
  /// Refinement of one session against a held map (PriorMap::hold) with a
  /// floor plan: map matching has many minima (the walk fits another
  /// corridor), so the solve is repeated from these heading biases
  /// (degrees) times these step scales, the walk turned and stretched about
  /// its first anchor, and the lowest cost kept (0 and 1 are the first).
  std::vector<double> refine_start_biases_deg = {-30, -20, -10, 10, 20, 30};
  /// (Only with the heading bias estimated and the map held; the scales only
  /// when the step scale is free.)
  std::vector<double> refine_start_scales = {0.85, 1.0, 1.15};
  /// Instead: the refinement solved from the one global start so named
  /// (Track::Start::how, e.g. "particles+plan") and that solution kept,
  /// whatever its cost against the dead reckoning's (empty: the lowest cost
  /// of all starts). The plan enters the cost only at the nodes, so a path
  /// that cuts through a wall between two nodes costs no more than one that
  /// keeps to the corridors: the cost cannot arbitrate between basins that
  /// the particles, which never cross a wall, can. "particles+plan+wifi"
  /// missing (the walk heard none of the map's APs, no map, or no WiFi
  /// start asked for): the "particles+plan" start, which is that path.
  /// Without that start either (no mark, too few steps, no global start
  /// run), the lowest cost of the other starts, as when empty; when its
  /// solve is not usable, the dead
  /// reckoning's solve (a warning). summary.start_kept_how says which.
  /// A name followed by kStartAsIs (" as is"): that start kept as it is,
  /// without the local solve (the held-out marks may find the particles'
  /// path better than any refinement of it: ChooseRefineSettings).
  std::string refine_start_from;
  /// A refinement with a floor plan (one session, the map held, the
  /// particles' "particles+plan" start made) is checked against the two
  /// estimates of the walk that do not rest on the map's radio model: its
  /// dead reckoning through its anchors (the first mark alone, refine's
  /// default) and the particles over the plan. Not with --hold soft (the
  /// map not held) nor without the particles' start. Not in the held-out
  /// refinements that choose a map's refine settings
  /// (ChooseRefineSettings), which score each candidate as it places marks.
  /// With d the mean distance over the walk's nodes from the kept path to
  /// each, and d0 theirs to each other, a path farther from both than
  /// refine_disagreement_factor x d0 + refine_disagreement_margin_m is not
  /// usable (summary.agreement_m has the three; a warning says why). A
  /// margin of 0 switches the check off. 1.5 and 2 m were chosen on ILC
  /// site2 F3 / F4 (each held-out trace of the five-fold refined with the
  /// plan against its fold's map built without one, so that the lowest cost
  /// of all starts is kept): the most runs flagged with none flagged that
  /// had placed its walk better than its dead reckoning (docs/
  /// offline-solver.md).
  double refine_disagreement_factor = 1.5;
  double refine_disagreement_margin_m = 2.0;
  // --- Landmarks left out ---
  std::size_t min_readings = 5;
  double min_spread_m = 1.0;  ///< smaller principal spread of reading positions
  // --- Solving ---
  /// Coarse-to-fine: first a solve with the path-loss parameters held (and
  /// sigmas times coarse_sigma_factor), then everything. Off by default:
  /// measured no better on the simulated suite and Plaza, and 4x slower at
  /// 0.3M residuals (docs/offline-solver.md).
  bool coarse_to_fine = false;
  double coarse_sigma_factor = 3.0;
  /// Two starts: where no map is held, the problem is solved (and
  /// re-seeded, reseed_rounds) both from the trilaterated start and through
  /// the coarse stage (coarse_to_fine says which comes first), and the
  /// solution with the lower joint cost is kept: the same residuals, so the
  /// costs compare. One start's basin can hold an AP metres from where its
  /// readings put it and the walk bent to fit; the other's often does not
  /// (summary starts_tried, start_kept_how). Not in the held-out solves
  /// that choose a model (they compare models from the same start). Auto:
  /// where a walk is anchored at fewer than two marks, so that nothing but
  /// its readings holds its shape (with two marks or more the marks do, and
  /// on the ILC floors the lower cost the search reached placed held-out
  /// walks worse; docs/offline-solver.md).
  enum class MultiStart { kAuto, kOn, kOff } multi_start = MultiStart::kAuto;
  int max_iterations = 100;
  /// Ceres's function tolerance: the solve stops when an iteration lowers
  /// the cost by less than this fraction of it.
  double function_tolerance = 1e-6;
  int threads = 2;  ///< two cores are what Ceres uses well here (docs/scaling-out.md)
  ceres::LinearSolverType linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
  /// AP marginal covariances (ceres::Covariance); the joint AP covariance
  /// (for the EKF seed) when there are at most max_joint_covariance_aps.
  bool compute_covariance = true;
  /// A step scale, heading bias, device offset or AP path loss this many
  /// prior sigmas from its prior mean does not fit (see set_aside_outliers;
  /// without it the solution is not usable, see warnings).
  double max_prior_sigmas = 4.0;
  /// A median |whitened radio residual| above this does not fit: over all
  /// readings the solution is not usable; over one session's readings (at
  /// least min_session_fit_readings of them) that session is set aside.
  double max_median_residual_sigmas = 2.0;
  std::size_t min_session_fit_readings = 20;
  /// No veto: what does not fit is set aside and the rest solved again,
  /// instead of one session or AP failing the whole build. After each solve:
  /// - a session whose heading bias or step scale lies beyond
  ///   max_prior_sigmas has that prior loosened by loosen_prior_factor (the
  ///   prior, not the session, may be wrong: a phone's compass 50 degrees
  ///   off, a step counter that counts every other step) and is solved again;
  ///   still beyond the loosened prior, or its readings not fitting (above),
  ///   it is set aside, the worst one per round;
  /// - every AP whose path loss lies beyond max_prior_sigmas is set aside;
  /// - a device whose offset does not fit has its sessions set aside when
  ///   other devices remain.
  /// At most max_set_aside_rounds rounds. When setting aside would leave
  /// less than 1 - max_set_aside_fraction of the sessions (or of the APs),
  /// the model, not the inputs, is wrong: the solution is not usable.
  /// MapBuildResult::excluded_sessions / excluded_aps / loosened say what
  /// and why. Off: any of these makes the solution not usable.
  /// A step scale outside [min, max] is not a walk the odometry describes
  /// (a counter that misses or doubles every step is the limit): whatever
  /// its prior, that session does not fit and is set aside.
  double min_plausible_step_scale = 0.5, max_plausible_step_scale = 2.0;
  bool set_aside_outliers = true;
  int max_set_aside_rounds = 6;
  double max_set_aside_fraction = 0.5;
  double loosen_prior_factor = 2.5;
  std::size_t max_joint_covariance_aps = 300;
  /// After the solve, APs whose position sigma (sqrt of the covariance's
  /// trace) exceeds this are left out of the map and listed as dropped:
  /// the data did not place them (needs compute_covariance).
  double max_ap_sigma_m = 10.0;
  /// Called once per solver iteration (progress), may be empty: the map's
  /// solves, and those of the model choices' fold maps (the same thread);
  /// not the held-out refinements, which run on worker threads.
  ceres::IterationCallback* callback = nullptr;
  /// Record each AP's position per iteration (MapBuildResult::convergence;
  /// Ceres then copies the state back every iteration).
  bool record_convergence = true;

  /// False (with *error saying which field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// A map to start from: its APs become priors with their covariance
/// (`hold_map`: held constant instead), path-loss parameters and device
/// offsets are taken from it.
struct PriorMap {
  const LandmarkMap* map = nullptr;
  bool hold = false;
  /// Inflate its covariances by this factor (nightly runs: old maps age).
  double covariance_scale = 1.0;
  /// Its AP priors have a Cauchy loss at this many sigmas: an AP that moved
  /// since is pulled back no more than an outlier.
  double loss_scale = 2.0;
  /// Its APs whose position sigma (sqrt of the covariance's trace) exceeds
  /// this are left out, with their readings: a held AP that is really
  /// unknown would pull the walk anywhere.
  double max_ap_sigma_m = 1e9;
  /// Nightly runs: after the solve, each of its APs is re-estimated from the
  /// new readings alone (the poses held as solved); one whose displacement
  /// is at least release_min_move_m and significant under both covariances
  /// (Mahalanobis^2 >= release_mahalanobis2, 13.8 = 99.9 % for 2 dof) loses
  /// its prior and the problem is solved again: the prior would otherwise
  /// hold a moved AP near where it was (MapBuildResult::released).
  bool release_moved = true;
  double release_min_move_m = 3.0;
  double release_mahalanobis2 = 13.8;
  /// Session refinement: when no reading of the map's landmarks is used and
  /// neither a floor plan nor fingerprint fixes hold the walk, the solution
  /// is not usable (else
  /// only a warning: a nightly run may walk somewhere new).
  bool require_readings = false;

  /// False (with *error naming the field) for invalid settings (the map
  /// itself is checked by its reader).
  bool IsValid(std::string* error) const;
};

/// An AP left out of the map, and why: `reason` for people, `kind` a fixed
/// key to count by (summary.json's aps_left_out): "few_readings",
/// "collinear" (read from too near a line), "not_placed" (its position
/// sigma after the solve too large), "prior_too_uncertain" (a refinement's
/// map position), "path_loss_does_not_fit" (excluded_aps).
struct DroppedLandmark {
  std::string id;
  std::size_t readings = 0;
  std::string reason;
  std::string kind;
};

/// A session left out of the solve because it did not fit
/// (MapBuilderOptions::set_aside_outliers), and why.
struct ExcludedSession {
  std::string id;
  std::string reason;
};

/// A prior loosened because the data contradicted it, with the evidence.
struct LoosenedPrior {
  std::string session;
  std::string what;   ///< "heading_bias" or "step_scale"
  double value = 0;   ///< the estimate that contradicted the prior
  double sigmas = 0;  ///< how far out, in the original prior's sigmas
  double sigma_from = 0, sigma_to = 0;
};

/// A refined trajectory: positions at the nodes, and at full rate (the dead
/// reckoning between nodes bent to meet them).
struct RefinedTrack {
  std::string id;
  std::vector<TimeNs> node_t_ns;
  std::vector<Eigen::Vector2d> node_xy_m;
  std::vector<Eigen::Vector2d> dr_node_xy_m;  ///< the initial guess
  double heading_bias_radians = 0, step_scale = 1;
  /// The heading error its odometry modelled (Track::heading_error_from).
  std::string heading_error_from;
  double heading_error_sigma_rad = 0, heading_error_length_m = 0;
  double heading_sigma_per_step_rad = 0;
  std::vector<std::size_t> anchor_marks;  ///< indices of marks used as anchors
  /// The session's radio readings in the solve and their median |whitened
  /// residual| at the solution (0.67 when they fit; 0 without readings).
  std::size_t radio_readings = 0;
  double median_radio_residual_sigmas = 0;
  /// Position at t (full rate between nodes, held outside; along
  /// kept_path from its first time on when there is one).
  Eigen::Vector2d PositionAt(TimeNs t_ns) const;
  /// Dead reckoning alone at t, started where the solver's initial guess
  /// starts (the first anchor, the known start, or the session's origin):
  /// the baseline the refinement is compared with.
  Eigen::Vector2d DeadReckoningAt(TimeNs t_ns) const;

  // Full-rate dead reckoning (from the track), for PositionAt.
  std::vector<TimeNs> dr_t_ns;
  std::vector<Eigen::Vector2d> dr_path_xy_m;
  /// A start kept as it is (MapBuildSummary::start_kept_unsolved) with a
  /// path of its own (Track::Start::path_t_ns): that path, linear between
  /// its poses and held after the last, as `iloc track` reports it. Empty
  /// otherwise.
  std::vector<TimeNs> kept_path_t_ns;
  std::vector<Eigen::Vector2d> kept_path_xy_m;
};

/// A model chosen by the data (MapBuilderOptions::choose_heading_drift), with
/// the criterion and each candidate's score under it.
struct ModelChoice {
  std::string model;   ///< e.g. "heading_drift"
  std::string chosen;  ///< e.g. "off", "on"
  std::string criterion;
  std::vector<std::pair<std::string, double>> evidence;  ///< candidate -> score
};

struct MapBuildSummary {
  /// The kept start's stages: coarse is empty unless that start ran the
  /// coarse stage (coarse_to_fine, or the coarse start of multi_start kept).
  ceres::Solver::Summary coarse, fine;
  std::size_t sessions = 0, aps = 0, poses = 0, residuals = 0;
  std::size_t rssi_residuals = 0, odometry_residuals = 0, anchor_residuals = 0;
  std::size_t fix_residuals = 0;
  std::size_t map_readings = 0;  ///< radio residuals on a prior map's landmarks
  std::size_t walkable_residuals = 0;
  /// Refinement starts tried (multi-start with a floor plan) and the one kept;
  /// how the kept one began ("dead reckoning", "dead reckoning turned by B
  /// deg, scaled by S", or a Track::Start's `how`). A build's two starts
  /// (MapBuilderOptions::multi_start): "trilaterated" or "coarse-to-fine".
  std::size_t starts_tried = 0, start_kept = 0;
  std::string start_kept_how;
  /// The kept start was kept as it is (a start named "... as is"): no local
  /// solve made the result, so it reports no iterations, and the iteration
  /// cap of the dead reckoning's solve, which it replaced, does not apply.
  bool start_kept_unsolved = false;
  std::size_t readings_dropped = 0;
  /// AP initialisation: multi-start trilateration accepted, or the centroid
  /// of the strongest readings where it was refused (ambiguous, poor fit).
  std::size_t aps_trilaterated = 0, aps_centroid = 0;
  /// Landmark re-seeding (MapBuilderOptions::reseed_rounds): APs moved in
  /// the rounds kept, and the solves it ran (kept or not).
  std::size_t aps_reseeded = 0, reseed_solves = 0;
  /// APs solved for but left out of the map (sigma above max_ap_sigma_m).
  std::size_t aps_unplaced = 0;
  /// False: Ceres stopped at MapBuilderOptions::max_iterations before any
  /// of its convergence tests held, in the solve whose answer is kept (a
  /// warning says so; the solution may still be usable, but a longer solve
  /// reaches a lower cost). True also when no solve made the answer
  /// (start_kept_unsolved).
  bool converged = true;
  /// Solves run: 1 + rounds of setting aside what did not fit.
  std::size_t rounds = 1;
  /// Models chosen by the data, with their evidence.
  std::vector<ModelChoice> models;
  std::string gauge;  ///< how the gauge was fixed
  /// A refinement with a floor plan: the mean distance (m) over the walk's
  /// nodes from the kept path to "dead_reckoning" and to "particles+plan",
  /// and "dead_reckoning_to_particles" between those two
  /// (MapBuilderOptions::refine_disagreement_margin_m). Empty otherwise.
  std::map<std::string, double> agreement_m;
  double initial_cost = 0, final_cost = 0;
  double solve_seconds = 0, covariance_seconds = 0;
  bool covariance_ok = false;
  /// What the map's covariances are: "joint" (marginals and the joint one
  /// in the EKF seed), "marginal" (more APs than max_joint_covariance_aps:
  /// the seed is block-diagonal), "off" (not computed: every cov_m2 is a
  /// 1e4 m^2 placeholder), "failed" (rank deficient).
  std::string covariance = "off";
  std::string message;  ///< why not usable, when not
  /// Estimates far out in their prior's tail (more than
  /// MapBuilderOptions::max_prior_sigmas): a sign that the assumed RSSI
  /// level or the odometry is wrong; any of these makes the solution not
  /// usable (`message` names them). Then notes that leave it usable: a prior
  /// map none of whose landmarks was read, covariances not computed.
  std::vector<std::string> warnings;
  /// What a user should know that leaves the solution as usable: e.g. that
  /// nothing but the priors holds the map's scale (every anchor at one
  /// place, no prior map, RSSI only).
  std::vector<std::string> notes;
  /// Median |whitened radio residual| at the solution (0.67 when it fits).
  double median_radio_residual_sigmas = 0;

  /// Levenberg-Marquardt steps of the solve whose answer is kept (its
  /// coarse and fine stages), as max_iterations counts them: Ceres' own
  /// iteration 0, the start's evaluation, is not one; 0 for a start kept as
  /// it is (start_kept_unsolved).
  std::size_t iterations() const;

  bool IsSolutionUsable() const;
  std::string BriefReport() const;
  std::string FullReport() const;
};

/// Landmark convergence (thesis Fig. 4.15, for the smoother): every solved
/// AP's position at the start and after each iteration of the final stage.
struct ConvergenceTrace {
  std::vector<std::string> ids;                       ///< APs in the problem, in `ap_xy_m` order
  std::vector<double> cost;                           ///< per entry: Ceres cost
  std::vector<std::vector<Eigen::Vector2d>> ap_xy_m;  ///< [entry][ap]
};

/// A map of some of the build's sessions and the sessions it was not built
/// from (held out to score a setting on).
struct FoldMap {
  LandmarkMap map;
  std::vector<std::string> held_out;  ///< session ids, each with two marks or more
};

struct MapBuildResult {
  LandmarkMap map;
  std::vector<RefinedTrack> tracks;
  std::vector<DroppedLandmark> dropped;
  /// Sessions left out: no anchor, no known start and no reading of a
  /// mapped landmark, so nothing places them.
  std::vector<std::string> unplaced_sessions;
  /// Prior-map APs that moved (PriorMap::release_moved): solved without
  /// their prior.
  std::vector<std::string> released;
  /// Set aside because they did not fit (MapBuilderOptions::
  /// set_aside_outliers): sessions and APs, with the reason; the map and
  /// the trajectories are built from the rest.
  std::vector<ExcludedSession> excluded_sessions;
  std::vector<DroppedLandmark> excluded_aps;
  std::vector<LoosenedPrior> loosened;
  MapBuildSummary summary;
  /// Filled when MapBuilderOptions::record_convergence.
  ConvergenceTrace convergence;
  /// The usable fold maps the refine settings were chosen on
  /// (choose_refine_rssi_sigma), for other choices on the same folds
  /// (ChooseSeededEkfWifi, solvers/seeded_ekf_choice.h).
  std::vector<FoldMap> fold_maps;
};

/// The nightly map job's settings, `iloc build-map`'s defaults (its --help
/// shows them): MapBuilderOptions' with the heading drift and, for WiFi
/// sessions, refine's RSSI sigma and start chosen by held-out data
/// (choose_heading_drift, choose_refine_rssi_sigma). A library caller that
/// passes these builds the command's map from the same sessions.
MapBuilderOptions BuildMapDefaults();

/// Builds and solves the joint problem. Landmarks read too few times or from
/// too little spread are left out (result.dropped); sessions and APs that do
/// not fit are set aside (result.excluded_*, MapBuilderOptions::
/// set_aside_outliers). @throws
/// std::invalid_argument for invalid options, no tracks, or a gauge that
/// cannot be fixed (no anchors, no known start and no prior map).
MapBuildResult BuildMap(const std::vector<Track>& tracks, const MapBuilderOptions& options,
                        const PriorMap& prior = {});

}  // namespace iloc
