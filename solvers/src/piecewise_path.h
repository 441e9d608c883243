#pragma once
// A piecewise-linear path sampled at increasing times.

#include <algorithm>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/time.h"

namespace iloc::internal {

/// Index j with t[j-1] <= at < t[j] and the weight of t[j] (at inside the
/// range); j = 0 or t.size() outside it.
inline std::size_t Bracket(const std::vector<TimeNs>& t, TimeNs at, double* w) {
  const std::size_t j = std::upper_bound(t.begin(), t.end(), at) - t.begin();
  *w = 0;
  if (j > 0 && j < t.size()) {
    *w = static_cast<double>(at - t[j - 1]) / static_cast<double>(t[j] - t[j - 1]);
  }
  return j;
}

/// Position on the path at `at` (held outside).
inline Eigen::Vector2d PathAt(const std::vector<TimeNs>& t, const std::vector<Eigen::Vector2d>& xy,
                              TimeNs at) {
  if (t.empty()) return Eigen::Vector2d::Zero();
  double w;
  const std::size_t j = Bracket(t, at, &w);
  if (j == 0) return xy.front();
  if (j >= t.size()) return xy.back();
  return xy[j - 1] + w * (xy[j] - xy[j - 1]);
}

}  // namespace iloc::internal
