#include "iloc/filters/particle_map_matcher.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "random.h"

namespace iloc {

bool ParticleMapMatcherOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* what) {
    if (error != nullptr) *error = what;
    return false;
  };
  if (particles < 10 || particles > 1000000) return fail("particles must be in [10, 1e6]");
  for (double v : {start_sigma_m, heading_bias_sigma_rad, step_scale_sigma, heading_walk_rad,
                   step_noise_fraction}) {
    if (!(v >= 0) || !std::isfinite(v)) return fail("the sigmas must be finite and >= 0");
  }
  if (!(walkable_sigma_m > 0) || !std::isfinite(walkable_sigma_m)) {
    return fail("walkable_sigma_m must be > 0");
  }
  return true;
}

MapMatchedPath MatchToFloorPlan(const std::vector<MatcherStep>& steps, TimeNs start_t_ns,
                                const Eigen::Vector2d& start_xy_m, const WalkableGrid& grid,
                                const ParticleMapMatcherOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("ParticleMapMatcher: " + error);
  const std::size_t n = static_cast<std::size_t>(o.particles);
  const std::size_t m = steps.size();
  internal::Rng rng(o.seed);
  struct Particle {
    Eigen::Vector2d p;
    double bias, scale, walk;
  };
  std::vector<Particle> cur(n), next(n);
  std::vector<double> w(n, 1.0 / static_cast<double>(n));
  // History for the ancestral paths: position after each step, and parent.
  std::vector<Eigen::Vector2d> pos((m + 1) * n);
  std::vector<std::uint32_t> parent(m * n);
  for (std::size_t i = 0; i < n; ++i) {
    cur[i] = {start_xy_m + o.start_sigma_m * Eigen::Vector2d(rng.Normal(), rng.Normal()),
              o.heading_bias_sigma_rad * rng.Normal(), 1.0 + o.step_scale_sigma * rng.Normal(),
              0.0};
    pos[i] = cur[i].p;
  }
  const double inv2s2 = 1.0 / (2.0 * o.walkable_sigma_m * o.walkable_sigma_m);
  MapMatchedPath out;
  std::vector<std::uint32_t> index(n);
  for (std::size_t k = 0; k < m; ++k) {
    const MatcherStep& st = steps[k];
    double total = 0;
    for (std::size_t i = 0; i < n; ++i) {
      Particle& q = cur[i];
      q.walk += o.heading_walk_rad * rng.Normal();
      const double yaw = st.yaw_radians + q.bias + q.walk;
      const double len = std::max(0.0, q.scale * st.length_m * (1.0 + o.step_noise_fraction * rng.Normal()));
      const Eigen::Vector2d from = q.p;
      q.p += len * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
      const double d = std::max(grid.DistanceAt(q.p), grid.DistanceAt(0.5 * (from + q.p)));
      w[i] *= std::exp(-d * d * inv2s2);
      total += w[i];
    }
    if (!(total > 0)) {
      // Every particle left the plan at once: keep them, reset the weights.
      std::fill(w.begin(), w.end(), 1.0 / static_cast<double>(n));
    } else {
      for (double& v : w) v /= total;
    }
    double sum2 = 0;
    for (double v : w) sum2 += v * v;
    const double ess = 1.0 / sum2;
    for (std::size_t i = 0; i < n; ++i) index[i] = static_cast<std::uint32_t>(i);
    if (ess < 0.5 * static_cast<double>(n)) {
      // Systematic resampling.
      const double u0 = rng.Uniform() / static_cast<double>(n);
      double c = w[0];
      std::size_t j = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const double u = u0 + static_cast<double>(i) / static_cast<double>(n);
        while (u > c && j + 1 < n) c += w[++j];
        index[i] = static_cast<std::uint32_t>(j);
        next[i] = cur[j];
      }
      cur.swap(next);
      std::fill(w.begin(), w.end(), 1.0 / static_cast<double>(n));
      ++out.resamples;
    }
    for (std::size_t i = 0; i < n; ++i) {
      parent[k * n + i] = index[i];
      pos[(k + 1) * n + i] = cur[i].p;
    }
    if (k + 1 == m) out.final_ess = ess;
  }
  // The weighted mean of the final particles' ancestral paths.
  out.t_ns.push_back(start_t_ns);
  for (const MatcherStep& st : steps) out.t_ns.push_back(st.t_ns);
  out.xy_m.assign(m + 1, Eigen::Vector2d::Zero());
  std::vector<std::uint32_t> line(n);
  for (std::size_t i = 0; i < n; ++i) line[i] = static_cast<std::uint32_t>(i);
  for (std::size_t k = m + 1; k-- > 0;) {
    for (std::size_t i = 0; i < n; ++i) out.xy_m[k] += w[i] * pos[k * n + line[i]];
    if (k > 0) {
      for (std::size_t i = 0; i < n; ++i) line[i] = parent[(k - 1) * n + line[i]];
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    out.heading_bias_radians += w[i] * cur[i].bias;
    out.step_scale += w[i] * (cur[i].scale - 1.0);
  }
  return out;
}

}  // namespace iloc
