#pragma once
/// Robust nonlinear lateration (SPEC §3): the position minimising
/// sum rho((rssi_i - PL_i(|p - ap_i|)) / sigma) over the heard APs with
/// positions (residual in dB, where the noise is close to Gaussian; rho =
/// Cauchy by default), started from the linear lateration, solved by Ceres.

#include <limits>
#include <memory>
#include <string>

#include "iloc/radio/locators.h"

namespace iloc {

enum class RobustLoss { kNone, kHuber, kCauchy };

struct RobustLaterationOptions {
  int n = 0;         ///< use the n loudest (0 = all heard with positions)
  int linear_n = 4;  ///< APs of the linear starting point
  RobustLoss loss = RobustLoss::kCauchy;
  double loss_scale = 1.0;  ///< in sigmas
  double sigma_db = 4.0;
  /// Cap of the linear starting point's distances (m).
  double max_distance_m = std::numeric_limits<double>::infinity();

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

class RobustLaterationLocator : public Locator {
 public:
  /// @throws std::invalid_argument for invalid options, or path-loss models
  /// that are not one or one per AP.
  RobustLaterationLocator(std::vector<std::optional<Eigen::Vector2d>> ap_xy,
                          std::vector<PathLossParams> params,
                          const RobustLaterationOptions& options);
  LocationEstimate Locate(const std::vector<double>& rssi_dbm) const override;

 private:
  std::vector<std::optional<Eigen::Vector2d>> ap_xy_;
  std::vector<PathLossParams> params_;
  RobustLaterationOptions options_;
  LinearLaterationLocator linear_;
};

}  // namespace iloc
