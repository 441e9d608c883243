#pragma once
/// Step length models (SPEC §2).
///
/// - kConstant: L = `constant_m` for every step (thesis: 0.8 m mean, 0.1 m
///   spread; make it per walker).
/// - kWeinberg: L = k (a_max - a_min)^(1/4) (Weinberg 2002), with a_max,
///   a_min the extremes of the vertical acceleration over the step; here of
///   the orientation-free activity |a - g|. k is per walker.
/// Either is multiplied by `scale` (a per-session factor the offline solver
/// estimates; 1 by default).

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace iloc {

enum class StepLengthModel { kConstant, kWeinberg };

/// Defaults (docs/motion.md): Weinberg with k = 0.45, inside the published
/// range (0.41-0.5), measured better on the ILC traces than any constant;
/// the constant model's default is the thesis's 0.8 m.
struct StepLengthOptions {
  StepLengthModel model = StepLengthModel::kWeinberg;
  double constant_m = 0.8;
  double weinberg_k = 0.45;
  double scale = 1.0;
  double min_m = 0.2, max_m = 1.5;  ///< physiological clamp

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

inline bool StepLengthOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "StepLengthOptions: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(constant_m)) return fail("constant_m must be finite and > 0");
  if (!positive(weinberg_k)) return fail("weinberg_k must be finite and > 0");
  if (!positive(scale)) return fail("scale must be finite and > 0");
  if (!positive(min_m)) return fail("min_m must be finite and > 0");
  if (!(std::isfinite(max_m) && max_m >= min_m)) return fail("max_m must be finite and >= min_m");
  return true;
}

/// The length of one step given the activity extremes over it (m/s^2).
/// @throws std::invalid_argument for invalid options.
inline double StepLength(const StepLengthOptions& o, double activity_max_mps2,
                         double activity_min_mps2) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  double length = o.constant_m;
  if (o.model == StepLengthModel::kWeinberg) {
    const double range = std::max(0.0, activity_max_mps2 - activity_min_mps2);
    length = o.weinberg_k * std::pow(range, 0.25);
  }
  length *= o.scale;
  return std::min(o.max_m, std::max(o.min_m, length));
}

inline StepLengthModel ParseStepLengthModel(const std::string& name) {
  if (name == "constant") return StepLengthModel::kConstant;
  if (name == "weinberg") return StepLengthModel::kWeinberg;
  throw std::invalid_argument("unknown step length model '" + name + "' (constant, weinberg)");
}

}  // namespace iloc
