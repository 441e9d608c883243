#pragma once
/// Tracks from recordings: a phone session (PDR, nodes at scans and marks)
/// or the Plaza robot's odometry and ranges (solvers/track.h).
///
/// Use:
///   Track t = TrackFromSession(ReadSession(path), {});

#include <string>

#include "iloc/core/session.h"
#include "iloc/filters/particle_map_matcher.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/motion/pdr.h"
#include "iloc/solvers/track.h"

namespace iloc {

struct TrackFromSessionOptions {
  PdrOptions pdr;  ///< heading source auto-chosen when left at its default
  /// A reading counts once per (BSSID, last-seen), at its last-seen time;
  /// first seen more than this before its scan, it is left out.
  double max_reading_age_s = 5.0;
  /// Reading times closer than this share a pose node (s); each reading
  /// keeps its own place through a lever from the node (dead reckoning).
  double node_merge_s = 1.0;
  /// Also a node every this many seconds of the walk (0: none), so that a
  /// floor plan constrains the path between scans too. These times join the
  /// readings' clusters (node_merge_s): with both at 1 s, a node about every
  /// 2 s between scans.
  double node_every_s = 0.0;
  double min_rssi_dbm = -95.0;
  /// Only the strongest readings of each scan (0 = all): the errors of one
  /// scan's readings are not independent (walls, other floors, the body),
  /// and hundreds of weak ones would outweigh the odometry.
  std::size_t max_readings_per_scan = 20;
  /// Per-step odometry noise added on top of PDR's own (independent steps
  /// understate drift): step length (m) and heading (rad). The heading's
  /// sigma is for a session whose heading error is not measured (below).
  double step_length_sigma_m = 0.1;
  double heading_sigma_radians = 4.6 * 3.14159265358979323846 / 180.0;
  /// The odometry's heading error as the session measures it (its heading
  /// source against its gyroscope: EstimateHeadingError, as the EKF
  /// measures it from the first mark): a Gauss-Markov process in the
  /// distance walked, sigma and
  /// correlation length the session's, correlated across the steps of each
  /// node-to-node displacement (consecutive displacements are independent
  /// factors, so the walk's odometry is the tighter the denser its nodes:
  /// a floor plan's node every second cuts it short), plus
  /// measured_heading_floor_radians per step; sigma at most 90 deg. Not
  /// for a session without a gyroscope (nothing to measure it against) or
  /// too short to measure (heading_error.min_steps):
  /// heading_sigma_radians there. False: heading_sigma_radians for every
  /// session.
  bool measure_heading_error = true;
  HeadingErrorOptions heading_error;
  double measured_heading_floor_radians = 1.0 * 3.14159265358979323846 / 180.0;
  /// Floor on a node-to-node odometry sigma (m), e.g. standing still.
  double min_sigma_m = 0.05;
  /// Also keep the session as the particle matcher reads it
  /// (Track::particle_input, ParticleInputFromSession), with readings at
  /// least particle_min_rssi_dbm strong: what `iloc track --method particle`
  /// reads (its --min-rssi-dbm default). Only a session with marks; it
  /// costs a second PDR run and a copy of the readings, so it is off unless
  /// the particles will run (a floor plan: build-map and refine set it).
  bool keep_particle_input = false;
  double particle_min_rssi_dbm = -80.0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Session -> track: PDR from the session start, placed so that it passes
/// through the first mark (at (0, 0) without marks); nodes at scans with
/// usable readings and at marks. @throws std::invalid_argument if the
/// session has no IMU (PDR is impossible) or the options are invalid.
Track TrackFromSession(const Session& session, const TrackFromSessionOptions& options = {});

/// Session -> the particle matcher's input: `pdr_from_first_mark`'s steps
/// (PDR started at the first mark) and each scan's readings heard at most
/// 1 s before the scan completed and at least min_rssi_dbm strong (weaker and
/// stale ones repeat an old spot; non-finite ones are left out), from the
/// first mark's time on. @throws std::invalid_argument without marks.
ParticleInput ParticleInputFromSession(const Session& session,
                                       const PdrTrajectory& pdr_from_first_mark,
                                       double min_rssi_dbm);

struct TrackFromPlazaOptions {
  double distance_sigma_m = 0.01;  ///< per odometry row
  double distance_sigma_fraction = 0.05;
  double heading_sigma_per_m = 0.01;  ///< rad per m travelled
  double min_sigma_m = 0.02;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// Plaza odometry + ranges -> track (kRange). The start pose is the first GT
/// row when present (else the origin, heading 0).
Track TrackFromPlaza(const PlazaData& data, const std::string& id,
                     const TrackFromPlazaOptions& options = {});

}  // namespace iloc
