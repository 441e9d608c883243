#pragma once
/// Least-squares path-loss fit with Ceres (SPEC §3): residual in dB, robust
/// (Huber) loss, one global model or one per AP.

#include <string>

#include "iloc/radio/path_loss_fit.h"

namespace iloc {

struct LsFitOptions {
  bool per_ap = false;
  double huber_db = 3.0;           ///< Huber loss scale (dB); 0 = plain least squares
  double min_samples_per_ap = 10;  ///< fewer: the AP keeps the global model
  /// Soft prior keeping gamma physical (1.5-6): a quadratic penalty outside.
  double gamma_min = 1.5, gamma_max = 6.0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// @throws std::invalid_argument with no samples or invalid options.
PathLossFit FitPathLossLeastSquares(const std::vector<RangeSample>& samples, std::size_t num_aps,
                                    const LsFitOptions& options = {});

}  // namespace iloc
