#pragma once
// The library's scores against truth (iloc/core/scoring.h) as the JSON keys
// that `iloc track` and `iloc build-map` print.

#include <nlohmann/json.hpp>

#include "iloc/core/scoring.h"

namespace iloc::tools {

/// Adds "trajectory_rmse_m", "trajectory_rmse_aligned_m",
/// "trajectory_rmse_similarity_m", "similarity_scale", "final_error_m" and,
/// with landmarks, "landmark_rmse_m", "landmark_rmse_aligned_m",
/// "landmark_rmse_similarity_m", "ap_error_mean_m" (Score's fields).
void AddScores(const ScoreInput& input, nlohmann::json* out);

}  // namespace iloc::tools
