#include "iloc/filters/landmark_init.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace iloc {
namespace {

// Whitened cost sum ((|p - s_i| - r_i) / sigma_i)^2.
double Cost(const std::vector<RangeObservation>& obs, const Eigen::Vector2d& p) {
  double c = 0;
  for (const RangeObservation& o : obs) {
    const double r = ((p - o.from_xy_m).norm() - o.range_m) / o.sigma_m;
    c += r * r;
  }
  return c;
}

// Gauss-Newton from p; returns the converged point and J^T W J.
Eigen::Vector2d GaussNewton(const std::vector<RangeObservation>& obs, Eigen::Vector2d p,
                            int iterations, Eigen::Matrix2d* JtJ) {
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
    Eigen::Vector2d b = Eigen::Vector2d::Zero();
    for (const RangeObservation& o : obs) {
      const Eigen::Vector2d d = p - o.from_xy_m;
      const double n = std::max(d.norm(), 1e-6);
      const Eigen::Vector2d J = d / n / o.sigma_m;
      const double r = (n - o.range_m) / o.sigma_m;
      A += J * J.transpose();
      b += J * r;
    }
    if (std::abs(A.determinant()) < 1e-12) break;
    const Eigen::Vector2d step = A.inverse() * b;
    p -= step;
    *JtJ = A;
    if (step.norm() < 1e-6) break;
  }
  return p;
}

}  // namespace

LandmarkInitResult InitializeLandmark(const std::vector<RangeObservation>& obs,
                                      const LandmarkInitOptions& o) {
  LandmarkInitResult res;
  if (static_cast<int>(obs.size()) < o.min_observations) {
    res.reason = "too few observations";
    return res;
  }
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const RangeObservation& ob : obs) mean += ob.from_xy_m / obs.size();
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  double mean_range = 0;
  for (const RangeObservation& ob : obs) {
    const Eigen::Vector2d d = ob.from_xy_m - mean;
    scatter += d * d.transpose() / obs.size();
    mean_range += ob.range_m / obs.size();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  if (std::sqrt(std::max(0.0, eig.eigenvalues()(0))) < o.min_spread_m) {
    res.reason = "positions too close to a line";
    return res;
  }
  struct Minimum {
    Eigen::Vector2d p;
    double cost;
    Eigen::Matrix2d JtJ;
  };
  std::vector<Minimum> minima;
  for (int s = 0; s <= o.starts; ++s) {
    Eigen::Vector2d start = mean;
    if (s > 0) {
      const double a = 2 * 3.14159265358979323846 * (s - 1) / o.starts;
      start += std::max(mean_range, 1.0) * Eigen::Vector2d(std::cos(a), std::sin(a));
    }
    Eigen::Matrix2d JtJ = Eigen::Matrix2d::Identity();
    const Eigen::Vector2d p = GaussNewton(obs, start, o.iterations, &JtJ);
    if (!p.allFinite()) continue;
    minima.push_back({p, Cost(obs, p), JtJ});
  }
  if (minima.empty()) {
    res.reason = "Gauss-Newton diverged from every start";
    return res;
  }
  std::sort(minima.begin(), minima.end(), [](const Minimum& a, const Minimum& b) { return a.cost < b.cost; });
  const Minimum& best = minima.front();
  res.xy_m = best.p;
  res.rms_sigma = std::sqrt(best.cost / obs.size());
  if (res.rms_sigma > o.max_rms_sigma) {
    res.reason = "residual too large";
    return res;
  }
  for (std::size_t i = 1; i < minima.size(); ++i) {
    if ((minima[i].p - best.p).norm() > o.distinct_m &&
        minima[i].cost < o.ambiguity_ratio * std::max(best.cost, 1.0 * obs.size() * 0.25)) {
      res.reason = "ambiguous: another minimum fits almost as well (mirror)";
      return res;
    }
  }
  if (std::abs(best.JtJ.determinant()) < 1e-12) {
    res.reason = "degenerate geometry";
    return res;
  }
  res.covariance_m2 = best.JtJ.inverse();
  res.ok = true;
  return res;
}

}  // namespace iloc
