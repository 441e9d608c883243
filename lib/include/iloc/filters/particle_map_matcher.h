#pragma once
/// Map matching by a particle filter over a floor plan: dead-reckoning
/// steps, each particle with its own heading bias, step-length scale and a
/// random walk on the heading, weighed by how far its step ends (and its
/// midpoint) lie from where people walk (io/floor_plan.h). The output is
/// the weighted mean of the surviving particles' ancestral paths: a
/// smoother (every step's estimate uses the whole walk), not the filter's
/// running mean. One Gaussian (the EKF) cannot follow the several
/// corridors a drifted walk may be in; the particles can.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/time.h"
#include "iloc/io/floor_plan.h"

namespace iloc {

/// Defaults measured on the 63 ILC traces of site2 (docs/filters.md): a
/// loose plan likelihood (3 m: the walks hug shop fronts, the plan is not
/// exact, and a tight one starves the particles) and a fast heading random
/// walk (2.9 degrees per step) did best on both floors.
struct ParticleMapMatcherOptions {
  int particles = 2000;
  double start_sigma_m = 0.5;            ///< around the known start
  double heading_bias_sigma_rad = 0.2;   ///< initial spread of the bias (11.5 deg)
  double step_scale_sigma = 0.08;        ///< initial spread of the scale around 1
  double heading_walk_rad = 0.05;        ///< per-step random walk of the heading
  double step_noise_fraction = 0.05;     ///< per-step length noise
  double walkable_sigma_m = 3.0;         ///< likelihood exp(-d^2 / 2 sigma^2)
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

struct MapMatchedPath {
  std::vector<TimeNs> t_ns;                ///< the start, then each step
  std::vector<Eigen::Vector2d> xy_m;
  double heading_bias_radians = 0;         ///< the weighted mean of the kept particles
  double step_scale = 1;
  std::size_t resamples = 0;
  double final_ess = 0;                    ///< effective sample size at the end
};

/// @throws std::invalid_argument for invalid options.
MapMatchedPath MatchToFloorPlan(const std::vector<MatcherStep>& steps, TimeNs start_t_ns,
                                const Eigen::Vector2d& start_xy_m, const WalkableGrid& grid,
                                const ParticleMapMatcherOptions& options = {});

}  // namespace iloc
