#pragma once
/// How much the map-seeded EKF weighs the map's WiFi, measured when the map
/// is built (LandmarkMap::ekf_grid_rssi_sigma_db).
///
/// The grid update (session_tracker.h, ScanUpdate::kGrid) weighs each scan by
/// the particles' likelihood, with a per-reading sigma. How far a scan can be
/// trusted is a property of the map and the venue: on ILC site2/F4 (five-fold,
/// with the floor plan) 6 dB pulled walks off by their map's errors (4.70 m,
/// dead reckoning 4.47 m) where 24 dB gave 3.87 m, while on F3 the sigma
/// barely mattered (2.60-2.65 m). So build-map measures it on its own
/// sessions, on the fold maps it chose refine's settings on: each fold's
/// held-out sessions tracked from their first mark against the map of the
/// other sessions (multi-user-ekf --map, one session per tracker, with the
/// build's floor plan when it has one), with every candidate, scored by
/// their mean error at their other marks and averaged over the sessions.
///
///   ModelChoice choice;
///   const double sigma = ChooseSeededEkfWifi(sessions, result.fold_maps,
///                                            tracker_options, plan, {}, &choice);
///
/// What it measures differs from what `iloc track` runs in two ways: the fold
/// maps carry each AP's marginal covariance only (ekf_seed.json also the
/// joint one, which the grid update does not read: it holds the map's
/// landmarks and reads their spread), and each held-out session is tracked
/// alone (a track run given several sessions carries the landmarks the
/// filter placed from one to the next).

#include <map>
#include <string>
#include <vector>

#include "iloc/core/session.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/session_tracker.h"

namespace iloc {

struct SeededEkfWifiOptions {
  /// The grid's per-reading RSSI sigma (dB), within [0.1, 30]: the
  /// particles' 6, doubled twice; and "off" (the map's WiFi not used: the
  /// dead reckoning, with the plan when there is one, and the filter's own
  /// landmarks of APs the map lacks, as without a map), which a map whose
  /// WiFi misleads its held-out walks chooses.
  std::vector<double> rssi_sigma_db = {6.0, 12.0, 24.0};
  bool try_off = true;
  /// No harm: with try_off and no_harm_z > 0, off is chosen unless a
  /// sigma's average is lower by this many standard errors of the paired
  /// per-session differences (then the lowest of those); 0: the lowest
  /// average (a tie: the smaller sigma, off last). 0 by default: 2, as
  /// refine's choice uses (RefineWeightOptions::no_harm_z), was measured on
  /// the ILC five-fold (docs/filters.md) and kept the map-seeded EKF no
  /// worse than dead reckoning on F8 (4.277 -> 4.218 m) but cost it its gains
  /// on F3 (3.012 -> 3.091) and F7 (4.575 -> 4.895), and with the plan on F8
  /// (3.744 -> 3.904).
  double no_harm_z = 0.0;
  /// Fewer scored sessions: no choice (a note in the model's `chosen`).
  std::size_t min_sessions = 4;
  int threads = 1;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Chooses the seeded EKF's grid sigma on `folds` (MapBuildResult::
/// fold_maps) with the held-out `sessions` (by id; those missing or with
/// fewer than two marks are skipped), tracked with `base` (its method set to
/// multi-user-ekf, its grid sigma and WiFi weight the candidate's) and
/// `plan` (may be null). The lowest average of the sessions' mean mark errors
/// is chosen (a tie: the smaller sigma, "off" last); with options.no_harm_z
/// > 0, "off" unless a sigma's average is lower by that many standard errors
/// of the paired differences, then the lowest of those. A session a candidate
/// cannot track is scored there by its dead reckoning. Returns the sigma
/// (0: off), or -1 when no choice could be made; `choice` (model
/// "ekf_grid_rssi_sigma_db") gets the criterion, every candidate's average
/// and the dead reckoning's, and why when none was made.
/// @throws std::invalid_argument for invalid options.
double ChooseSeededEkfWifi(const std::map<std::string, Session>& sessions,
                           const std::vector<FoldMap>& folds, const SessionTrackerOptions& base,
                           const WalkableGrid* plan, const SeededEkfWifiOptions& options,
                           ModelChoice* choice);

}  // namespace iloc
