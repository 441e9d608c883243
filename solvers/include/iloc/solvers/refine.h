#pragma once
/// Refinement: one session smoothed against a held map (what `iloc refine`
/// runs), and the choice, by held-out marks, of how much a map's WiFi is
/// worth to it (docs/offline-solver.md, "How much the WiFi weighs").
///
/// Use (RefineSession reads the session as `iloc refine` does):
///   LandmarkMap map = ReadLandmarkMap("map.json");
///   MapBuildResult r = RefineSession(ReadSession("walk.session.jsonl"), map);
///   if (r.summary.IsSolutionUsable()) { ... r.tracks.front() ... }
///
/// RSSI readings of one walk are not independent: a map AP placed a few
/// metres off, or a wall the path-loss model does not know, biases every
/// reading of that AP along the walk alike. Weighted as independent 4 dB
/// readings, hundreds of them outweigh the dead reckoning and pull the walk
/// (its step scale and heading bias first) to where the map's errors agree.
/// The sigma that predicts marked positions best is a property of the map
/// and the venue, so build-map chooses it (ChooseRefineSettings) on its own
/// sessions, by refining half of them against a map of the other half, and
/// records it in the map (LandmarkMap::refine_rssi_sigma_db).

#include <string>
#include <vector>

#include "iloc/core/landmark_map.h"
#include "iloc/solvers/global_start.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/track_builder.h"

namespace iloc {

/// Refine's solver defaults (RefineOptions::solver): MapBuilderOptions'
/// with the first mark as the only anchor and one shared path-loss pair.
MapBuilderOptions RefineSolverDefaults();

struct RefineOptions {
  /// The solver's settings. Refine's own defaults differ from a map
  /// build's in two: the first mark alone anchors the walk, and one shared
  /// (A, gamma) pair is fitted for the session, started from the map's
  /// medians (measured better than the map's per-AP pairs held: ILC
  /// five-fold, docs/offline-solver.md).
  MapBuilderOptions solver = RefineSolverDefaults();
  /// The map's APs (and the device offsets it knows) held constant; else
  /// priors with their covariance.
  bool hold_map = true;
  /// Map APs whose position sigma exceeds this are not used: a held AP that
  /// is really unknown would pull the walk anywhere.
  double max_ap_sigma_m = 5.0;
  /// With solver.walkable (a floor plan): also solve from the particle map
  /// matcher's paths (AddParticleStarts) and keep the lowest cost. Not
  /// added again when the track already has starts.
  bool global_start = true;
  ParticleStartOptions particles;
  /// Use the map's RSSI sigma (LandmarkMap::refine_rssi_sigma_db, chosen by
  /// held-out marks when the map was built) instead of solver.rssi_sigma_db
  /// when the map has one chosen as this refinement runs (with a floor plan
  /// or without: MapSettingsApply); and the map's start
  /// (LandmarkMap::refine_start, RefineStartFrom) instead of
  /// solver.refine_start_from. Against a map whose settings were chosen with
  /// a plan, without one, both together keep the dead reckoning as it is
  /// (MapSettingsForThePlanOnly).
  bool use_map_rssi_sigma = true;
  bool use_map_start = true;
  /// Likewise the map's heading drift (LandmarkMap::
  /// refine_heading_drift_rad_per_sqrt_m) instead of solver.
  /// heading_drift_sigma_rad_per_sqrt_m.
  bool use_map_heading_drift = true;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Whether the map's recorded refine settings apply to a refinement with
/// these options: they were chosen with a floor plan (refine_start is then
/// recorded) or without, and apply only to refinements alike.
bool MapSettingsApply(const LandmarkMap& map, const RefineOptions& options);
/// Whether the map's settings were chosen with a floor plan, this
/// refinement has none and takes the map's sigma and start
/// (use_map_rssi_sigma, use_map_start: no sigma or start of the caller's
/// own): nothing then measured how its WiFi places a walk without a plan,
/// and RefineStartFrom keeps the dead reckoning as it is. Every ILC floor
/// of site2 (F3, F4, F7, F8: 20 maps built without a plan) chose that where
/// it was measured, and the default sigma (4 dB) placed a held-out F7 walk
/// 14.6 m off where its dead reckoning was 7.8 m (new user, 2026-12-25).
bool MapSettingsForThePlanOnly(const LandmarkMap& map, const RefineOptions& options);
/// The mirror: the map's settings were chosen without a floor plan, this
/// refinement has one and takes the map's sigma and start. Nothing measured
/// how the map's WiFi places a walk over a plan; RefineStartFrom keeps
/// kPlanOnlyFallbackStart, what every map of site2's floors built with a
/// plan chose (20 of 20 fold maps, F3 F4 F7 F8, 2026-12-25); the default
/// sigma (4 dB) from the lowest-cost start had placed held-out F8 walks
/// worse (a new user: 2 of 3 not usable).
/// Both only with the map held (hold_map): a soft map's refinement is
/// solved, at the map's sigma where it applies, else the default.
bool MapSettingsWithoutThePlan(const LandmarkMap& map, const RefineOptions& options);
/// RefineStartFrom's start where MapSettingsWithoutThePlan.
inline const std::string kPlanOnlyFallbackStart = "particles+plan+wifi as is";
/// The RSSI sigma RefineTrack uses with these options against `map` (a
/// map's sigma that came with a start kept as it is only with that start;
/// the largest of RefineWeightOptions::candidates_db, the WiFi ignored, with
/// the dead reckoning kept where MapSettingsForThePlanOnly, and with the
/// particles' path kept where MapSettingsWithoutThePlan).
double RefineRssiSigmaDb(const LandmarkMap& map, const RefineOptions& options);
/// The heading drift (rad per sqrt(m); 0 = off) RefineTrack models with
/// these options against `map`.
double RefineHeadingDrift(const LandmarkMap& map, const RefineOptions& options);
/// The start a refinement keeps ("" = the lowest cost of all starts;
/// MapBuilderOptions::refine_start_from): the map's refine_start where it
/// applies, but a path the map keeps as it is (which reads no sigma) only
/// with the map's sigma: given another (use_map_rssi_sigma off), that start
/// refined (the dead reckoning's: the lowest cost). The dead reckoning kept
/// as it is where MapSettingsForThePlanOnly; kPlanOnlyFallbackStart where
/// MapSettingsWithoutThePlan.
std::string RefineStartFrom(const LandmarkMap& map, const RefineOptions& options);

/// One track smoothed against `map` (BuildMap with the map held and the
/// readings required; the result holds one refined track). With a floor
/// plan and global_start, the particle starts are added first.
/// @throws std::invalid_argument for invalid options, or a map of the
/// other kind.
MapBuildResult RefineTrack(Track track, const LandmarkMap& map, const RefineOptions& options = {});

/// RefineSession's settings, `iloc refine`'s defaults: how the session is
/// read (solvers/track_builder.h), the refinement, and a floor plan.
struct RefineSessionOptions {
  TrackFromSessionOptions track;
  RefineOptions refine;
  /// A floor plan (io/floor_plan.h reads one; not owned): every pose is
  /// kept where people walk, the particles give the global start, and the
  /// walk gets a pose node at least every plan_node_every_s (`iloc refine
  /// --floor-plan-node-s`), so that the plan holds it between scans too.
  const WalkableGrid* floor_plan = nullptr;
  double plan_node_every_s = 1.0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// One session smoothed against `map`, as `iloc refine --input SESSION
/// --map MAP [--floor-plan DIR]` does with its defaults (and the same flags
/// set in `options`): the track read from the session, with a floor plan
/// also the particle matcher's input and the extra pose nodes, then
/// RefineTrack.
/// Use:
///   RefineSessionOptions o;
///   MapBuildResult r = RefineSession(ReadSession(path), ReadLandmarkMap(map), o);
///   if (r.summary.IsSolutionUsable()) { ... r.tracks.front() ... }
/// @throws std::invalid_argument for invalid options, a session without IMU
/// or a map of the other kind.
MapBuildResult RefineSession(const Session& session, const LandmarkMap& map,
                             const RefineSessionOptions& options = {});

struct RefineWeightOptions {
  /// RSSI sigmas tried (dB): the per-reading noise, doubled three times,
  /// and 1000 dB, where the WiFi all but drops out and the refinement is
  /// the dead reckoning through its first mark (the fallback when the map's
  /// WiFi does not help on this venue).
  std::vector<double> candidates_db = {4, 8, 16, 32, 1000};
  /// With a floor plan, each sigma is also tried with the refinement kept
  /// from the particles' path alone, over the plan and over the plan and
  /// the map's WiFi (refine_start "particles+plan", "particles+plan+wifi"),
  /// besides the lowest cost of all starts; and both paths are tried as
  /// they are, not refined ("... as is", with the largest sigma): a
  /// smoother that held-out marks find worse than its start keeps the start.
  bool try_particle_start = true;
  /// With a floor plan, the path kept as it is unless another candidate
  /// beats it by no_harm_z standard errors (no harm): the particles' path
  /// over the plan ("particles+plan") or over the plan and the map's WiFi
  /// ("particles+plan+wifi").
  std::string no_harm_start = "particles+plan+wifi";
  /// No harm: the reference is chosen unless another candidate's held-out
  /// average error is lower by this many standard errors of the paired
  /// per-session differences (then the lowest of those). The reference is
  /// the path kept as it is: with a plan no_harm_start, without one the dead
  /// reckoning through the first mark (LandmarkMap::
  /// kRefineDeadReckoningAsIs); off for the heading drift. 0: the lowest
  /// average. 2, as the plan's rule was and build-map's held-out readings
  /// are; 1 (the one-standard-error rule) was tried and refined ILC F3's
  /// held-out walks worse than their dead reckoning (3.110 m against 3.091).
  double no_harm_z = 2.0;
  /// Heading drifts tried (degrees per square-root metre walked) besides
  /// off, once the sigma and start are chosen, with them: a phone's yaw
  /// drifts (gyro bias, magnetic disturbance) by an amount that depends on
  /// the phone and the building. The particle map matcher's heading walk
  /// (0.05 rad per 0.7 m step) is about 3.4; the grid doubles from 3. Empty:
  /// no drift choice.
  std::vector<double> heading_drift_candidates_deg = {3, 6, 12};
  /// Sessions with at least two marks are split in this many folds (by id,
  /// alternately); each fold is refined against a map of the others.
  int folds = 2;
  /// Fewer sessions with two marks or more than this: no choice is made.
  std::size_t min_sessions = 4;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// What ChooseRefineSettings chose (0 / empty: no choice could be made).
struct RefineChoice {
  double rssi_sigma_db = 0;
  /// With a floor plan: "lowest-cost" or a particle start (IsRefineStartName);
  /// without: LandmarkMap::kRefineDeadReckoningAsIs or empty (the lowest cost).
  std::string start;
  /// The heading drift chosen (rad per sqrt(m); 0 = off; negative: none).
  double heading_drift_rad_per_sqrt_m = -1.0;
};

/// Chooses how a refinement against a map built from `tracks` with `build`
/// (its heading drift as chosen; `set_aside` sessions left out) weighs the
/// map's WiFi and, with build.walkable, which start it keeps: each fold's
/// sessions are refined from their first mark against a map of the other
/// sessions, with every candidate (sigma, and with the plan the start
/// policy; the floor plan and particle starts as `iloc refine --floor-plan`
/// runs), and scored by their mean error at their other marks (a candidate
/// that fails a walk by the walk's dead reckoning: what its user is left
/// with), averaged over the sessions. No harm: the reference (with a plan
/// options.no_harm_start kept as it is; without one the dead reckoning
/// kept as it is, LandmarkMap::kRefineDeadReckoningAsIs) is
/// chosen unless another candidate's average is lower by
/// options.no_harm_z standard errors of the paired differences, then the
/// lowest of those. Then, with
/// the chosen sigma and start, each heading drift candidate is scored on the
/// same fold maps and sessions, and off is kept unless a drift's average is
/// lower by as many standard errors (then the lowest). `choices` gets one
/// ModelChoice per setting ("refine_rssi_sigma_db", "refine_start", and
/// "refine_heading_drift" when there are drift candidates) with the criterion and every
/// candidate's mean error (and the dead reckoning's at the same marks); when no choice could be
/// made, the result is empty and their `chosen` says why. `fold_maps`, when
/// given, gets the usable fold maps and the sessions each held out.
/// @throws std::invalid_argument for invalid options (RefineWeightOptions::IsValid).
RefineChoice ChooseRefineSettings(const std::vector<Track>& tracks, const MapBuilderOptions& build,
                                  const PriorMap& prior, const std::vector<std::string>& set_aside,
                                  const RefineWeightOptions& options,
                                  std::vector<ModelChoice>* choices,
                                  std::vector<FoldMap>* fold_maps = nullptr);

}  // namespace iloc
