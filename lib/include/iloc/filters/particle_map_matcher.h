#pragma once
/// Map matching by a particle filter: dead-reckoning steps, each particle
/// with its own heading bias, step-length scale and a random walk on the
/// heading, weighed by how far its step ends (and its midpoint) lie from
/// where people walk (a floor plan, core/walkable_grid.h) and, with a map, by
/// how well each WiFi scan fits the map's path-loss prediction at the
/// particle. The output is the weighted mean of the surviving particles'
/// ancestral paths: a smoother (every step's estimate uses the whole walk),
/// not the filter's running mean. One Gaussian (the EKF) cannot follow the
/// several corridors a drifted walk may be in; the particles can.

#include <cstdint>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/landmark_map.h"
#include "iloc/core/time.h"
#include "iloc/core/walkable_grid.h"

namespace iloc {

/// Defaults measured on the 63 ILC traces of site2 (docs/filters.md): a
/// plan likelihood of 0.5 m with the particles jittered by 0.5 m after each
/// resampling (without the jitter a tight likelihood starves them and 3 m
/// did best), and a fast heading random walk (2.9 degrees per step). A
/// tighter step scale (0.05) did better on ILC (one phone model) and worse
/// on the simulated phones: 0.08 stays.
struct ParticleMapMatcherOptions {
  int particles = 2000;
  double start_sigma_m = 0.5;           ///< around the known start
  double heading_bias_sigma_rad = 0.2;  ///< initial spread of the bias (11.5 deg)
  double step_scale = 1.0;              ///< the scale's prior mean (a device's calibration)
  double step_scale_sigma = 0.08;       ///< initial spread of the scale around step_scale
  double heading_walk_rad = 0.05;       ///< per-step random walk of the heading
  double step_noise_fraction = 0.05;    ///< per-step length noise
  double walkable_sigma_m = 0.5;        ///< likelihood exp(-d^2 / 2 sigma^2)
  double resample_jitter_m = 0.5;       ///< position noise added after each resampling
  // WiFi (only with a WifiEvidence): each scan weighs a particle by the
  // readings' fit to the map's path-loss prediction at its position.
  double rssi_sigma_db = 6.0;         ///< per reading, plus the AP's position spread
  double rssi_offset_sigma_db = 6.0;  ///< prior of the per-scan common offset (phone, body)
  double rssi_dof = 4.0;              ///< Student-t degrees of freedom (robust to walls)
  /// Exponent on each scan's likelihood over its number of readings (0 =
  /// off): a scan weighs as one reading, its readings sharing their errors.
  double wifi_weight = 1.0;
  int min_scan_readings = 3;   ///< scans with fewer usable readings are skipped
  int max_scan_readings = 20;  ///< only a scan's strongest readings are weighed
  std::uint64_t seed = 1;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// One dead-reckoning step: when, how long, along which heading (rad, map frame).
struct MatcherStep {
  TimeNs t_ns = 0;
  double length_m = 0;
  double yaw_radians = 0;
};

/// A map landmark as the WiFi likelihood reads it.
struct MatcherAp {
  Eigen::Vector2d xy_m = Eigen::Vector2d::Zero();
  double position_sigma_m = 0;  ///< its position's spread (m), added to the prediction's
  double a_dbm = -40, gamma = 3;
};

/// A map's landmarks as the WiFi likelihood reads them (position spread: the
/// RMS of the covariance's two axes), in map order; `index` gets each id's
/// position among them.
std::vector<MatcherAp> MatcherApsFromMap(const LandmarkMap& map,
                                         std::unordered_map<std::string, std::uint32_t>* index);

/// One scan: readings of landmarks by index into WifiEvidence::aps.
struct MatcherScan {
  TimeNs t_ns = 0;
  std::vector<std::pair<std::uint32_t, double>> readings;  ///< (landmark, RSSI dBm)
};

/// WiFi against a map: the landmarks and the session's scans (time order).
/// A scan is read at the particles' positions after the last step at or
/// before it, only its max_scan_readings strongest readings. The phone's offset, a power common to
/// one scan's readings, is profiled out per particle and scan with a prior of rssi_offset_sigma_db
/// about device_offset_db.
struct WifiEvidence {
  std::vector<MatcherAp> aps;
  std::vector<MatcherScan> scans;
  double device_offset_db = 0;
};

/// A walk as the matcher reads it, from its first mark: the dead-reckoning
/// steps after it and each scan's fresh readings by landmark id. `iloc track
/// --method particle` and the refinement's particle starts read the same
/// (ParticleInputFromSession, solvers/map_builder.h).
struct ParticleInput {
  TimeNs start_t_ns = 0;  ///< the first mark's time
  Eigen::Vector2d start_xy_m = Eigen::Vector2d::Zero();
  std::vector<MatcherStep> steps;
  struct Scan {
    TimeNs t_ns = 0;
    std::vector<std::pair<std::string, double>> readings;  ///< (landmark id, RSSI dBm)
  };
  std::vector<Scan> scans;  ///< time order
};

/// The WiFi evidence of `scans` against `map`: readings of landmarks the map
/// does not hold are left out, and scans left without readings; the phone's
/// offset is the map's for `device` (0 if it has none).
WifiEvidence WifiEvidenceFromMap(const std::vector<ParticleInput::Scan>& scans,
                                 const LandmarkMap& map, const std::string& device);

struct MapMatchedPath {
  std::vector<TimeNs> t_ns;  ///< the start, then each step
  std::vector<Eigen::Vector2d> xy_m;
  double heading_bias_radians = 0;  ///< the weighted mean of the kept particles
  double step_scale = 1;
  std::size_t resamples = 0;
  double final_ess = 0;        ///< effective sample size at the end
  std::size_t scans_used = 0;  ///< scans that weighed the particles
};

/// What weighs the particles; null members are left out, at least one is needed.
struct MatcherEvidence {
  const WalkableGrid* plan = nullptr;  ///< the floor plan (core/walkable_grid.h)
  const WifiEvidence* wifi = nullptr;
};

/// @throws std::invalid_argument for invalid options, no evidence, scans out
/// of time order, a reading of a landmark not in wifi->aps or a non-finite
/// one, or a landmark without a finite position and model.
MapMatchedPath MatchParticles(const std::vector<MatcherStep>& steps, TimeNs start_t_ns,
                              const Eigen::Vector2d& start_xy_m, const MatcherEvidence& evidence,
                              const ParticleMapMatcherOptions& options = {});

/// The floor plan alone.
inline MapMatchedPath MatchToFloorPlan(const std::vector<MatcherStep>& steps, TimeNs start_t_ns,
                                       const Eigen::Vector2d& start_xy_m, const WalkableGrid& grid,
                                       const ParticleMapMatcherOptions& options = {}) {
  return MatchParticles(steps, start_t_ns, start_xy_m, {&grid, nullptr}, options);
}

/// The log-likelihood of one scan at `p` (up to a constant), as the matcher
/// weighs it before wifi_weight: Student-t residuals about the path-loss
/// prediction after the best common offset. 0 for fewer than
/// min_scan_readings readings. Exposed for tests.
double ScanLogLikelihood(const MatcherScan& scan, const WifiEvidence& wifi,
                         const Eigen::Vector2d& p, const ParticleMapMatcherOptions& options);

/// The posterior of a position given a Gaussian prior (*mean, *covariance)
/// and what the particles weigh one pose by: a scan (may be null) against
/// evidence.wifi, weighed as the particles weigh it (its max_scan_readings
/// strongest readings, ScanLogLikelihood times wifi_weight over their
/// number), and evidence.plan (may be null) as exp(-d^2 / (2
/// walkable_sigma_m^2)) with d the distance to the walkable area. Bayes's
/// rule on a grid over the prior's 3.5-sigma square in its principal axes
/// (15 to 41 points an axis: half a sigma apart, or closer, down to 0.5 m,
/// for a wide prior), then the posterior's mean and covariance, less the
/// grid's own bias (the same moments of the prior alone on the same points:
/// evidence that weighs every point alike returns the prior exactly). A
/// posterior within a spacing and a half of that grid is summed again, on a
/// grid over it. The EKF's update where a linearised one fails: the RSSI is
/// strongly non-linear over an uncertain pose or near an AP, and a wall
/// truncates the Gaussian. Returns
/// false, leaving both as they were, when nothing weighs (no scan of at
/// least min_scan_readings readings with wifi_weight > 0, and no plan or
/// one walkable everywhere on the grid), for a prior that is not positive
/// definite, or a posterior that is not finite. @throws
/// std::invalid_argument for a reading of a landmark not in evidence.wifi,
/// a non-finite RSSI, or a landmark read without a finite position, A,
/// gamma > 0 and spread >= 0.
bool PositionPosteriorOnGrid(const MatcherScan* scan, const MatcherEvidence& evidence,
                             const ParticleMapMatcherOptions& options, Eigen::Vector2d* mean,
                             Eigen::Matrix2d* covariance);

}  // namespace iloc
