#pragma once
// Scores against truth shared by `iloc track` and `iloc build-map`: RMSE raw
// and after a rigid 2-D alignment of the estimate to the truth.

#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace iloc::tools {

struct Scores {
  std::vector<Eigen::Vector2d> est, truth;                             // paired trajectory points
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> landmarks;  // est, truth
};

/// Adds "trajectory_rmse_m", "trajectory_rmse_aligned_m", "final_error_m"
/// and, with landmarks, "landmark_rmse_m", "landmark_rmse_aligned_m" (in the
/// frame that aligns the trajectory: one gauge for both), "ap_error_mean_m".
/// Also after a similarity alignment of the trajectory (a scale too):
/// "trajectory_rmse_similarity_m", "similarity_scale" (truth / estimate) and
/// "landmark_rmse_similarity_m": how much of the error is a scale, which a
/// range scale estimated beside the odometry cannot observe.
void AddScores(const Scores& scores, nlohmann::json* out);

}  // namespace iloc::tools
