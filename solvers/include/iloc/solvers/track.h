#pragma once
/// A track: one session as the offline solver reads it (pose nodes with
/// their dead reckoning and odometry covariances, readings, marks, fixes).
/// solvers/track_builder.h makes tracks from sessions and from the Plaza
/// data; solvers/map_builder.h solves them.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/landmark_map.h"
#include "iloc/core/time.h"
#include "iloc/filters/particle_map_matcher.h"

namespace iloc {

/// One reading of landmark `landmark` from pose node `node`.
struct TrackReading {
  int node = 0;
  std::string landmark;  ///< BSSID or beacon id
  double value = 0;      ///< dBm (kRssi) or m (kRange)
  /// Where it was heard relative to the node, by the dead reckoning (m).
  Eigen::Vector2d lever_m = Eigen::Vector2d::Zero();
};

/// A marked location (anchor candidate) at pose node `node`.
struct TrackMark {
  int node = 0;
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
};

/// A position fix at pose node `node` (e.g. fingerprint KNN on a radio map):
/// a robust position prior.
struct TrackFix {
  int node = 0;
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  double sigma_m = 4.0;
};

/// One session prepared for the offline problem.
struct Track {
  std::string id;
  std::string device;  ///< RSSI offsets are estimated per device
  MeasurementKind kind = MeasurementKind::kRssi;
  std::vector<TimeNs> node_t_ns;         ///< increasing
  std::vector<Eigen::Vector2d> dr_xy_m;  ///< dead reckoning at the nodes
  /// Odometry node k -> k+1 (size nodes - 1): its covariance (m^2).
  std::vector<Eigen::Matrix2d> delta_covariance_m2;
  /// The heading error the odometry covariance models
  /// (TrackFromSessionOptions::measure_heading_error): "measured" (sigma,
  /// correlation length; 0 otherwise), "not measured" (asked, but no
  /// gyroscope or too few steps) or "off"; empty for Plaza. And the
  /// independent per-step heading sigma it used besides (the measured
  /// floor, else heading_sigma_radians).
  std::string heading_error_from;
  double heading_error_sigma_rad = 0, heading_error_length_m = 0;
  double heading_sigma_per_step_rad = 0;
  std::vector<TrackReading> readings;
  std::vector<TrackMark> marks;
  std::vector<TrackFix> fixes;
  /// A known start position (Plaza: the first GT row), used as the gauge
  /// when there are no anchors.
  std::optional<Eigen::Vector2d> known_start_xy_m;
  /// The dead reckoning starts with a known heading (Plaza: the first GT
  /// row): the heading bias is then held by start_heading_sigma_radians.
  bool known_start_heading = false;
  /// The dead reckoning at full rate (steps or odometry rows), for refined
  /// trajectories between nodes.
  std::vector<TimeNs> dr_t_ns;
  std::vector<Eigen::Vector2d> dr_path_xy_m;
  /// Starts from a global search (AddParticleStarts, solvers/global_start.h):
  /// refinement against a held map with a floor plan also solves from each
  /// and keeps the lowest cost.
  struct Start {
    std::string how;                         ///< e.g. "particles+plan"
    std::vector<Eigen::Vector2d> node_xy_m;  ///< one per node
    double heading_bias_radians = 0, step_scale = 1;
    /// Its own full-rate path where it has one (the particles' poses, from
    /// the first mark): a start kept as it is (MapBuilderOptions::
    /// refine_start_from "... as is") is reported along it, not along the
    /// dead reckoning bent through its nodes. Empty: none.
    std::vector<TimeNs> path_t_ns;
    std::vector<Eigen::Vector2d> path_xy_m;
  };
  std::vector<Start> starts;
  /// The session as the particle matcher reads it (TrackFromSessionOptions::
  /// keep_particle_input): the particle starts then follow the same steps
  /// and scans as `iloc track --method particle`; without it, the full-rate
  /// dead reckoning and the readings grouped by node.
  std::optional<ParticleInput> particle_input;

  std::size_t num_nodes() const { return node_t_ns.size(); }
};

}  // namespace iloc
