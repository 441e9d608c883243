#pragma once
/// A map of landmarks (WiFi APs by BSSID, or range beacons by id): what the
/// offline solver writes, the multi-user EKF starts from, and the radio
/// locators query. Stored as `iloc.map/1` (docs/map-format.md).

#include <limits>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/path_loss_params.h"

namespace iloc {

/// What a map's landmarks are measured by.
enum class MeasurementKind {
  kRssi,   ///< WiFi RSSI in dBm through the path-loss model
  kRange,  ///< ranges in metres (radio beacons)
};

/// One landmark: position (map frame, m), its marginal covariance,
/// path-loss parameters (RSSI maps), and where it was seen.
struct MapAp {
  std::string id;
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance_m2 = Eigen::Matrix2d::Identity();
  PathLossParams path_loss;
  /// Standard deviation of path_loss.a_dbm (dB) when estimated (the EKF
  /// with per-landmark power); NaN when not known.
  double a_sigma_db = std::numeric_limits<double>::quiet_NaN();
  std::size_t readings = 0;
  std::vector<std::string> sessions;
};

struct LandmarkMap {
  std::string frame;
  /// The floor its sessions were recorded on (Session::floor) when they all
  /// name the same one; empty: none named, or several. refine and track
  /// warn of a session recorded on another.
  std::string floor;
  /// The building they were recorded in (Session::building), the same way.
  std::string building;
  MeasurementKind kind = MeasurementKind::kRssi;
  std::vector<MapAp> aps;
  /// Device id -> RSSI offset (dB) relative to the map's reference device.
  std::map<std::string, double> device_offsets_db;
  /// Range calibration (kRange): measured = scale * distance + offset.
  double range_scale = 1.0, range_offset_m = 0.0;
  /// kRssi: the RSSI sigma (dB) a refinement against this map uses, chosen
  /// by held-out marks when it was built (0: none recorded; refine then uses
  /// its own). One walk's readings of an AP share the map's error, so they
  /// weigh less than independent readings would.
  double refine_rssi_sigma_db = 0.0;
  /// kRssi, with a floor plan: which start a refinement with the plan keeps,
  /// chosen by held-out marks with the sigma: "lowest-cost" (of all starts),
  /// "particles+plan" or "particles+plan+wifi" (the particle map matcher's
  /// path, refined locally), either followed by " as is" (kept, not refined).
  /// Without a plan: kRefineDeadReckoningAsIs when the held-out marks did
  /// not find the map's WiFi better than the dead reckoning, else empty.
  /// Empty: none recorded (or, without a plan, the lowest cost).
  std::string refine_start;
  /// The refine_start that keeps the dead reckoning through the first mark
  /// as it is (no local solve; chosen without a floor plan).
  static constexpr const char* kRefineDeadReckoningAsIs = "dead-reckoning as is";
  /// Whether the refine settings were chosen with a floor plan (then
  /// refine_start names the plan's start policy).
  bool RefineChosenWithPlan() const {
    return !refine_start.empty() && refine_start != kRefineDeadReckoningAsIs;
  }
  /// kRssi: how the map-seeded EKF's grid update (multi-user-ekf --map)
  /// weighs this map's WiFi, chosen by held-out marks when it was built: a
  /// scan's RSSI sigma (dB, at most 30), or 0: the map's WiFi not used (the
  /// dead reckoning, with the floor plan when there is one; landmarks the
  /// filter places itself are still used). Negative: none recorded.
  /// ekf_grid_with_plan: chosen tracking with the build's floor plan, so it
  /// applies to tracking with a plan (and otherwise to tracking without).
  double ekf_grid_rssi_sigma_db = -1.0;
  bool ekf_grid_with_plan = false;
  /// kRssi: the heading drift (a random walk of the heading, rad per
  /// square-root metre walked; 0 = off) a refinement against this map
  /// models, chosen by held-out marks with the sigma and start. Negative:
  /// none recorded (refine then uses its own). The JSON keeps it in degrees
  /// (refine_heading_drift_deg_per_sqrt_m).
  double refine_heading_drift_rad_per_sqrt_m = -1.0;
  /// Joint covariance of all landmark coordinates (x1, y1, x2, ...) in `aps`
  /// order; empty when not computed (then the marginals stand alone).
  Eigen::MatrixXd joint_covariance_m2;

  /// The landmark with this id, or nullptr.
  const MapAp* Find(const std::string& id) const {
    for (const MapAp& ap : aps) {
      if (ap.id == id) return &ap;
    }
    return nullptr;
  }
};

}  // namespace iloc
