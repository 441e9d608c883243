#pragma once
/// What changed between two maps of the same site (nightly runs, issue 7):
/// APs new, gone, and moved. Moved = the displacement is significant under
/// both maps' covariances (Mahalanobis, chi-square 2 dof) and at least
/// `min_move_m`: an AP re-estimated within its uncertainty, or by a few
/// centimetres, has not moved. AddChangeEvidence then says per changed AP
/// what tonight's build saw of it (issue 20: an operator judges a change by
/// it): its readings, and how far tonight's refined walks went near it.

#include <map>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/landmark_map.h"
#include "iloc/solvers/map_builder.h"

namespace iloc {

struct MapChangeOptions {
  double min_move_m = 3.0;
  /// Squared Mahalanobis distance of the displacement under the sum of the
  /// two covariances; 13.8 = 99.9 % for 2 dof.
  double min_mahalanobis2 = 13.8;
  /// Evidence (AddChangeEvidence): tonight's refined walks count as "near"
  /// an AP within this distance of it (m). 10 m: well inside the range a
  /// phone hears an AP in a mall, so a walk that near and no reading is a
  /// sign the AP is gone.
  double near_radius_m = 10.0;
  /// Verdicts (AddChangeEvidence). A gone AP is confirmed when tonight had
  /// no reading of it over at least this many metres walked within
  /// near_radius_m of its previous position (10 m: a walk through the disc,
  /// not past its rim).
  double gone_walked_near_m = 10.0;
  /// A moved AP is confirmed when tonight's readings of it alone place it at
  /// tonight's position rather than at the previous one (and, with the
  /// previous night's readings, PreviousNight, those alone place it at the
  /// previous position rather than tonight's, by the same test): its readings in
  /// blocks of confirm_block_s seconds of each walk, each block's squared
  /// residual (A profiled, tonight's gamma) at the previous position minus
  /// at tonight's, at least confirm_min_blocks blocks, and Wilcoxon's
  /// signed-rank z of the differences at least confirm_z (blocks, not
  /// readings: the readings of one stretch of walk share their errors;
  /// ranks: the blocks near the AP gain far more than the rest). z 3 needs
  /// 12 blocks or more, 2 minutes of walking that hear it.
  double confirm_block_s = 10.0;
  int confirm_min_blocks = 3;
  double confirm_z = 3.0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// What the previous night's build left beside its map.json (its output
/// folder): every BSSID it heard in its raw scans, with how often
/// (summary.json's `heard`), its refined walks (trajectories/) and its
/// readings (readings.csv). An AP in tonight's map and not in the previous
/// one is new only if the previous night did not hear it where it walked
/// (without this every AP a sparse night left out and a denser one placed
/// was "added"); a move is confirmed only if the previous night's readings
/// alone place the AP where the previous map has it.
struct PreviousNight {
  bool present = false;                      ///< summary.json with `heard`, and trajectories/
  std::string missing;                       ///< when not present: what was missing, in words
  std::map<std::string, std::size_t> heard;  ///< BSSID -> raw readings
  std::vector<std::vector<Eigen::Vector2d>> walks;  ///< refined, one per session
  /// Its readings of each mapped AP (readings.csv) where its refined walks
  /// put them, the device's offset taken off (value less the difference of
  /// readings.csv's `predicted` and the map's law at `distance_m`), and each
  /// AP's gamma. Empty without readings.csv.
  struct Reading {
    std::string session;
    double t_s = 0;
    Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
    double value = 0;
  };
  std::map<std::string, std::vector<Reading>> readings;
  std::map<std::string, double> gamma;
  double range_scale = 1.0, range_offset_m = 0.0;  ///< its map's (beacon maps)
  /// When its readings.csv was missing or could not be read: why (no move
  /// can then be confirmed; the rest stands).
  std::string readings_note;
};

/// The previous night beside `map_path` (a link resolved; DIR/map.json ->
/// DIR/summary.json,
/// DIR/trajectories/*.csv and, when there, DIR/readings.csv), whose map is
/// `previous_map` (its path loss, kind and range calibration). Only the
/// readings of `readings_of` are kept (the moved APs: readings.csv has every
/// reading of the night). Not present (with `missing` saying why) when
/// summary.json, its `heard` or trajectories/ is missing.
/// @throws ParseError naming the file and line for one that cannot be read.
PreviousNight ReadPreviousNight(const std::string& map_path, const LandmarkMap& previous_map,
                                const std::set<std::string>& readings_of = {});

/// What tonight's build saw of one changed AP.
struct ChangeEvidence {
  /// All of tonight's readings of its BSSID in the input (every session,
  /// also those the solve set aside or left out).
  std::size_t readings_heard = 0;
  /// Those in tonight's solve: tonight's map's MapAp::readings, 0 when the
  /// AP is not in tonight's map.
  std::size_t readings_used = 0;
  /// Metres of tonight's refined walks within near_radius_m of its
  /// position: the previous one for removed and moved APs, tonight's for
  /// added ones.
  double walked_near_m = 0;
  /// Moved APs: the same near tonight's position.
  double walked_near_to_m = 0;
  /// Added APs, from the previous night (PreviousNight): its raw readings of
  /// the BSSID and the metres it walked within near_radius_m of tonight's
  /// position.
  std::size_t readings_previous = 0;
  double walked_near_previous_m = 0;
  /// Moved APs with the previous night's readings: the same test as
  /// test_* on them, for the previous position over tonight's.
  bool previous_tested = false;
  std::size_t previous_test_blocks = 0;
  double previous_test_gain_db2 = 0, previous_test_z = 0;
  /// "confirmed" or "unconfirmed" (added APs: only with a PreviousNight),
  /// and why in words.
  std::string verdict, reason;
  /// Moved APs, the readings-alone test: blocks, the mean per-block gain in
  /// squared residual (dB^2) of tonight's position over the previous one,
  /// and the signed-rank z of the gains (0 when not computed).
  std::size_t test_blocks = 0;
  double test_gain_db2 = 0, test_z = 0;
};

/// An AP in one map only, with tonight's evidence.
struct ChangedMapAp : MapAp {
  ChangeEvidence evidence;
};

struct MovedAp {
  std::string id;
  Eigen::Vector2d from_m = Eigen::Vector2d::Zero(), to_m = Eigen::Vector2d::Zero();
  /// The previous map's and tonight's position covariances (m^2).
  Eigen::Matrix2d from_cov_m2 = Eigen::Matrix2d::Zero(), to_cov_m2 = Eigen::Matrix2d::Zero();
  double distance_m = 0, mahalanobis2 = 0;
  ChangeEvidence evidence;  ///< moved only (kept APs have none)
};

struct MapChanges {
  std::vector<ChangedMapAp> added;    ///< in the new map only
  std::vector<ChangedMapAp> removed;  ///< in the previous map only
  std::vector<MovedAp> moved;
  /// In both and not moved: displacement and its Mahalanobis distance, for
  /// the record (sorted by id).
  std::vector<MovedAp> kept;
  /// AddChangeEvidence filled the evidence of added, removed and moved
  /// (WriteMapChanges writes it only then).
  bool has_evidence = false;
  /// ... with a PreviousNight present: the added APs have verdicts too.
  bool previous_night = false;
};

/// @throws std::invalid_argument for invalid options.
MapChanges CompareMaps(const LandmarkMap& previous, const LandmarkMap& current,
                       const MapChangeOptions& options = {});

/// Fills the evidence of every added, removed and moved AP from tonight's
/// build: `tonight` the tracks given to BuildMap (the readings heard),
/// `refined` its refined walks (MapBuildResult::tracks, the sessions it
/// placed) and `current` tonight's map (the readings used); and the verdict
/// of each removed and moved AP (MapChangeOptions: gone_walked_near_m, the
/// readings-alone test).
/// `heard`, when given, counts each BSSID's readings in tonight's raw scans
/// (the tracks keep only the strongest readings of a scan: an AP heard in
/// every scan can be cut from them). @throws std::invalid_argument for
/// invalid options.
/// `previous` is the previous night: with it (present), each added AP is
/// confirmed only when that night walked at least gone_walked_near_m within
/// near_radius_m of tonight's position and did not hear it at all; a moved
/// AP needs the previous night's readings of it (readings.csv) to be
/// confirmed at all: tonight's alone cannot tell a move from a previous
/// estimate that was off.
void AddChangeEvidence(const std::vector<Track>& tonight, const std::vector<RefinedTrack>& refined,
                       const LandmarkMap& current, const MapChangeOptions& options,
                       MapChanges* changes,
                       const std::map<std::string, std::size_t>* heard = nullptr,
                       const PreviousNight* previous = nullptr);

/// How many of `aps` (ChangedMapAp or MovedAp) have the verdict "confirmed".
template <typename Change>
std::size_t CountConfirmed(const std::vector<Change>& aps) {
  std::size_t n = 0;
  for (const Change& a : aps) n += a.evidence.verdict == "confirmed";
  return n;
}

/// The length (m) of the polyline `path` within `radius_m` of `centre`
/// (each segment clipped to the disc).
double LengthWithin(const std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& centre,
                    double radius_m);

/// `iloc.changes/1` (docs/map-format.md), written atomically.
/// @throws std::invalid_argument for invalid options.
void WriteMapChanges(const std::string& path, const MapChanges& changes,
                     const std::string& previous_path, const MapChangeOptions& options);

}  // namespace iloc
