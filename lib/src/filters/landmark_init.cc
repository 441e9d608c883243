#include "iloc/filters/landmark_init.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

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

// Spread test of both initialisers: sqrt of the smaller eigenvalue
// of the positions' scatter, and their centroid.
template <typename Obs>
double SmallerSpread(const std::vector<Obs>& obs, Eigen::Vector2d* mean) {
  *mean = Eigen::Vector2d::Zero();
  for (const Obs& ob : obs) *mean += ob.from_xy_m / static_cast<double>(obs.size());
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (const Obs& ob : obs) {
    const Eigen::Vector2d d = ob.from_xy_m - *mean;
    scatter += d * d.transpose() / static_cast<double>(obs.size());
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  return std::sqrt(std::max(0.0, eig.eigenvalues()(0)));
}

constexpr double kPi = 3.14159265358979323846;

// RSSI model pieces: h = A - 10 gamma log10(max(d, kMinD)).
constexpr double kMinD = 0.5;

struct RssiProblem {
  const std::vector<RssiObservation>& obs;
  double gamma, a0, sa;

  double Cost(const Eigen::Vector3d& q) const {
    double c = (q(2) - a0) * (q(2) - a0) / (sa * sa);
    for (const RssiObservation& o : obs) {
      const double d = std::max((q.head<2>() - o.from_xy_m).norm(), kMinD);
      const double r = (o.rssi_dbm - (q(2) - 10.0 * gamma * std::log10(d))) / o.sigma_db;
      c += r * r;
    }
    return c;
  }
  // J^T W J (and J^T W e in *b) at q, the prior on A included.
  Eigen::Matrix3d Normal(const Eigen::Vector3d& q, Eigen::Vector3d* b) const {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    b->setZero();
    A(2, 2) = 1.0 / (sa * sa);
    (*b)(2) = (q(2) - a0) / (sa * sa);
    for (const RssiObservation& o : obs) {
      const Eigen::Vector2d delta = q.head<2>() - o.from_xy_m;
      const double n = delta.norm();
      const double d = std::max(n, kMinD);
      // residual e = (h - rssi) / sigma; de/dm = -10 gamma / (ln10 d^2) delta.
      Eigen::Vector3d J;
      J.head<2>() = n > kMinD ? Eigen::Vector2d(-10.0 * gamma / (std::log(10.0) * d * d) * delta)
                              : Eigen::Vector2d::Zero();
      J(2) = 1.0;
      J /= o.sigma_db;
      const double e = ((q(2) - 10.0 * gamma * std::log10(d)) - o.rssi_dbm) / o.sigma_db;
      A += J * J.transpose();
      *b += J * e;
    }
    return A;
  }
  // The cost at p with A at its best, in one pass: with u_i = rssi_i +
  // 10 gamma log10 d_i - a0 and weights w_i (the prior's u = 0, weight
  // 1 / sa^2), the cost is sum w u^2 - (sum w u)^2 / sum w (about a0, so
  // that the difference keeps its digits).
  double ProfiledCost(const Eigen::Vector2d& p) const {
    double sw = 1.0 / (sa * sa), swu = 0, swu2 = 0;
    for (const RssiObservation& o : obs) {
      const double w = 1.0 / (o.sigma_db * o.sigma_db);
      const double d2 = std::max((p - o.from_xy_m).squaredNorm(), kMinD * kMinD);
      const double u = o.rssi_dbm + 5.0 * gamma * std::log10(d2) - a0;
      sw += w;
      swu += w * u;
      swu2 += w * u * u;
    }
    return std::max(0.0, swu2 - swu * swu / sw);
  }
  // The share of the position's likelihood over [lo, hi] that lies within
  // `radius` of `center`: inside, a fine grid (41 points an axis over the
  // disk's square); outside, a coarse one over the box (41 points an axis),
  // each point weighed by its cell's area. The disk is at least 1.5 coarse
  // cells wide, so that a coarse point next to a tight minimum, which
  // stands for a cell mostly outside it, is not counted against it.
  double ShareNear(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                   const Eigen::Vector2d& center, double radius) const {
    constexpr int kPoints = 41;
    const Eigen::Vector2d coarse = (hi - lo) / (kPoints - 1);
    const double r = std::max(radius, 1.5 * coarse.maxCoeff());
    const double fine = 2.0 * r / (kPoints - 1);
    std::vector<std::pair<double, double>> near, far;  // cost, cell area
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < kPoints; ++i) {
      for (int j = 0; j < kPoints; ++j) {
        const Eigen::Vector2d p = center + Eigen::Vector2d(-r + i * fine, -r + j * fine);
        if ((p - center).norm() > r) continue;
        near.push_back({ProfiledCost(p), fine * fine});
        best = std::min(best, near.back().first);
      }
    }
    for (int i = 0; i < kPoints; ++i) {
      for (int j = 0; j < kPoints; ++j) {
        const Eigen::Vector2d q = lo + Eigen::Vector2d(i * coarse.x(), j * coarse.y());
        if ((q - center).norm() <= r) continue;
        far.push_back({ProfiledCost(q), coarse.x() * coarse.y()});
        best = std::min(best, far.back().first);
      }
    }
    auto mass = [&](const std::vector<std::pair<double, double>>& points) {
      double m = 0;
      for (const auto& [c, area] : points) m += area * std::exp(-0.5 * (c - best));
      return m;
    };
    const double in = mass(near), out = mass(far);
    return in + out > 0 ? in / (in + out) : 0.0;
  }
  // Gauss-Newton with step halving; returns the point, *info = J^T W J there.
  Eigen::Vector3d Solve(Eigen::Vector3d q, int iterations, Eigen::Matrix3d* info) const {
    double cost = Cost(q);
    Eigen::Vector3d b;
    for (int it = 0; it < iterations; ++it) {
      const Eigen::Matrix3d A = Normal(q, &b);
      if (std::abs(A.determinant()) < 1e-18) break;
      Eigen::Vector3d step = A.inverse() * b;
      // A step that raises the cost is halved (the log makes full steps overshoot near the AP).
      double next = Cost(q - step);
      for (int h = 0; h < 8 && !(next <= cost); ++h) {
        step *= 0.5;
        next = Cost(q - step);
      }
      if (!(next <= cost)) break;
      q -= step;
      const double gain = cost - next;
      cost = next;
      if (step.head<2>().norm() < 1e-4 && gain < 1e-9) break;
    }
    *info = Normal(q, &b);
    return q;
  }
};

}  // namespace

bool LandmarkInitOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "LandmarkInitOptions: " + what;
    return false;
  };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (min_observations < 1) return fail("min_observations must be at least 1");
  if (starts < 1) return fail("starts must be at least 1");
  if (iterations < 1) return fail("iterations must be at least 1");
  if (!nonneg(min_spread_m)) return fail("min_spread_m must be finite and >= 0");
  if (!(std::isfinite(max_rms_sigma) && max_rms_sigma > 0)) {
    return fail("max_rms_sigma must be finite and > 0");
  }
  if (!nonneg(ambiguity_ratio)) return fail("ambiguity_ratio must be finite and >= 0");
  if (!nonneg(distinct_m)) return fail("distinct_m must be finite and >= 0");
  if (!nonneg(ambiguity_chi2)) return fail("ambiguity_chi2 must be finite and >= 0");
  if (!(min_likelihood_share >= 0 && min_likelihood_share <= 1)) {
    return fail("min_likelihood_share must be within [0, 1]");
  }
  if (!(max_sigma_m > 0)) return fail("max_sigma_m must be > 0 (infinity: no limit)");
  if (!(max_sigma_fraction > 0)) {
    return fail("max_sigma_fraction must be > 0 (infinity: no limit)");
  }
  return true;
}

RssiInitResult InitializeLandmarkRssi(const std::vector<RssiObservation>& obs, double gamma,
                                      double a_prior_dbm, double a_prior_sigma_db,
                                      const LandmarkInitOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  if (!(gamma > 0) || !std::isfinite(gamma) || !(a_prior_sigma_db > 0) ||
      !std::isfinite(a_prior_sigma_db) || !std::isfinite(a_prior_dbm)) {
    throw std::invalid_argument("InitializeLandmarkRssi: gamma and the prior sigma must be > 0");
  }
  for (const RssiObservation& ob : obs) {
    if (!(ob.sigma_db > 0) || !std::isfinite(ob.rssi_dbm) || !ob.from_xy_m.allFinite()) {
      throw std::invalid_argument(
          "InitializeLandmarkRssi: a reading with sigma <= 0 or not finite");
    }
  }
  RssiInitResult res;
  if (obs.size() < 3 || static_cast<int>(obs.size()) < o.min_observations) {
    res.reason = "too few observations";
    return res;
  }
  Eigen::Vector2d mean;
  if (SmallerSpread(obs, &mean) < o.min_spread_m) {
    res.reason = "positions too close to a line";
    return res;
  }
  const RssiProblem problem{obs, gamma, a_prior_dbm, a_prior_sigma_db};
  // Starts: the centroid and the strongest reading's spot, each with a ring
  // at the distance the prior power gives for the mean / strongest RSSI.
  const RssiObservation* strongest = &obs.front();
  double mean_rssi = 0;
  for (const RssiObservation& ob : obs) {
    if (ob.rssi_dbm > strongest->rssi_dbm) strongest = &ob;
    mean_rssi += ob.rssi_dbm / static_cast<double>(obs.size());
  }
  auto range_for = [&](double rssi) {
    return std::clamp(std::pow(10.0, (a_prior_dbm - rssi) / (10.0 * gamma)), 1.0, 50.0);
  };
  struct Minimum {
    Eigen::Vector3d q;
    double cost;
    Eigen::Matrix3d info;
  };
  std::vector<Minimum> minima;
  auto from = [&](const Eigen::Vector2d& centre, double radius) {
    for (int s = 0; s <= o.starts; ++s) {
      Eigen::Vector2d p = centre;
      if (s > 0) {
        const double a = 2 * kPi * (s - 1) / o.starts;
        p += radius * Eigen::Vector2d(std::cos(a), std::sin(a));
      }
      // The power that fits best from there (closed form, no prior).
      double a_fit = 0;
      for (const RssiObservation& ob : obs) {
        a_fit +=
            (ob.rssi_dbm + 10.0 * gamma * std::log10(std::max((p - ob.from_xy_m).norm(), kMinD))) /
            static_cast<double>(obs.size());
      }
      Eigen::Matrix3d info = Eigen::Matrix3d::Identity();
      const Eigen::Vector3d q =
          problem.Solve(Eigen::Vector3d(p.x(), p.y(), a_fit), o.iterations, &info);
      if (q.allFinite()) minima.push_back({q, problem.Cost(q), info});
    }
  };
  from(mean, range_for(mean_rssi));
  from(strongest->from_xy_m, range_for(strongest->rssi_dbm));
  if (minima.empty()) {
    res.reason = "Gauss-Newton diverged from every start";
    return res;
  }
  std::sort(minima.begin(), minima.end(),
            [](const Minimum& a, const Minimum& b) { return a.cost < b.cost; });
  const Minimum& best = minima.front();
  res.xy_m = best.q.head<2>();
  res.a_dbm = best.q(2);
  res.rms_sigma = std::sqrt(best.cost / static_cast<double>(obs.size()));
  if (res.rms_sigma > o.max_rms_sigma) {
    res.reason = "residual too large";
    return res;
  }
  // With the power free the cost scales with the readings, so a ratio test
  // would call two clearly different fits ambiguous: compare the cost
  // difference, in units of the best fit's reduced chi-square, instead.
  const double unit = std::max(1.0, best.cost / static_cast<double>(obs.size()));
  for (std::size_t i = 1; i < minima.size(); ++i) {
    if ((minima[i].q.head<2>() - best.q.head<2>()).norm() > o.distinct_m &&
        (minima[i].cost - best.cost) / unit < o.ambiguity_chi2) {
      res.reason = "ambiguous: another minimum fits almost as well (mirror)";
      return res;
    }
  }
  if (std::abs(best.info.determinant()) < 1e-18) {
    res.reason = "degenerate geometry";
    return res;
  }
  res.covariance = best.info.inverse();
  if (!res.covariance.allFinite() || res.covariance(0, 0) <= 0 || res.covariance(1, 1) <= 0) {
    res.reason = "degenerate geometry";
    return res;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> pos(res.covariance.topLeftCorner<2, 2>());
  const double sigma = std::sqrt(std::max(0.0, pos.eigenvalues()(1)));
  if (sigma > o.max_sigma_m) {
    res.reason = "position too uncertain";
    return res;
  }
  double nearest = std::numeric_limits<double>::infinity();
  for (const RssiObservation& ob : obs)
    nearest = std::min(nearest, (ob.from_xy_m - res.xy_m).norm());
  if (sigma > o.max_sigma_fraction * std::max(1.0, nearest)) {
    res.reason = "position too uncertain for its distance";
    return res;
  }
  if (o.min_likelihood_share > 0) {
    const RssiObservation* weakest = &obs.front();
    Eigen::Vector2d lo = obs.front().from_xy_m, hi = lo;
    for (const RssiObservation& ob : obs) {
      if (ob.rssi_dbm < weakest->rssi_dbm) weakest = &ob;
      lo = lo.cwiseMin(ob.from_xy_m);
      hi = hi.cwiseMax(ob.from_xy_m);
    }
    const double reach = range_for(weakest->rssi_dbm);
    lo = lo.cwiseMin(res.xy_m) - Eigen::Vector2d::Constant(reach);
    hi = hi.cwiseMax(res.xy_m) + Eigen::Vector2d::Constant(reach);
    if (problem.ShareNear(lo, hi, res.xy_m, 3.0 * sigma) < o.min_likelihood_share) {
      res.reason = "ambiguous: most of its readings' likelihood is away from the fit";
      return res;
    }
  }
  res.ok = true;
  return res;
}

LandmarkInitResult InitializeLandmark(const std::vector<RangeObservation>& obs,
                                      const LandmarkInitOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  LandmarkInitResult res;
  if (static_cast<int>(obs.size()) < o.min_observations) {
    res.reason = "too few observations";
    return res;
  }
  Eigen::Vector2d mean;
  if (SmallerSpread(obs, &mean) < o.min_spread_m) {
    res.reason = "positions too close to a line";
    return res;
  }
  double mean_range = 0;
  for (const RangeObservation& ob : obs) mean_range += ob.range_m / obs.size();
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
  std::sort(minima.begin(), minima.end(),
            [](const Minimum& a, const Minimum& b) { return a.cost < b.cost; });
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
