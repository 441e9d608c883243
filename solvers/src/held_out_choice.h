#pragma once
// The rules the held-out choices share (refine's settings, the seeded EKF's
// WiFi weight): per session, each candidate's mean mark error; the lowest
// average, the paired z of one candidate's excess error over another's, and
// the no-harm rule built on them.

#include <cmath>
#include <cstddef>
#include <vector>

namespace iloc::solvers_internal {

/// The lowest average (a tie: the first, the simpler).
inline std::size_t Lowest(const std::vector<double>& average) {
  std::size_t best = 0;
  for (std::size_t c = 0; c < average.size(); ++c) {
    if (average[c] < average[best]) best = c;
  }
  return best;
}

/// The paired z of candidate c's excess error over candidate b's: errs[s]
/// holds session s's error per candidate, average their means over the
/// sessions. 0 without a spread (or fewer than two sessions).
inline double PairedZ(const std::vector<std::vector<double>>& errs,
                      const std::vector<double>& average, std::size_t c, std::size_t b) {
  const double ns = static_cast<double>(errs.size());
  if (errs.size() < 2) return 0.0;
  const double mean = average[c] - average[b];
  double var = 0;
  for (const auto& e : errs) var += (e[c] - e[b] - mean) * (e[c] - e[b] - mean);
  const double se = std::sqrt(var / (ns - 1) / ns);
  return se > 0 ? mean / se : 0.0;
}

/// No harm: `reference` is chosen unless another candidate's average is
/// lower by `min_z` standard errors of the paired per-session differences
/// (PairedZ of the reference over it), then the lowest of those. Without a
/// reference (reference >= average.size()) or with fewer than two sessions:
/// the lowest average. Only the first average.size() candidates are
/// considered (errs' rows may hold more columns).
inline std::size_t ChooseNoHarm(const std::vector<std::vector<double>>& errs,
                                const std::vector<double>& average, std::size_t reference,
                                double min_z) {
  if (reference >= average.size() || errs.size() < 2) return Lowest(average);
  std::size_t chosen = reference;
  for (std::size_t c = 0; c < average.size(); ++c) {
    if (c != reference && PairedZ(errs, average, reference, c) >= min_z &&
        average[c] < average[chosen]) {
      chosen = c;
    }
  }
  return chosen;
}

}  // namespace iloc::solvers_internal
