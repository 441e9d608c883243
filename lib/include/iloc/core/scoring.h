#pragma once
/// Scores of an estimate against truth, as `iloc track` and `iloc build-map`
/// report them: RMSE raw, after a rigid 2-D alignment of the estimate to the
/// truth (the gauge), and after a similarity alignment (a scale too: how
/// much of the error is a scale, which a range scale estimated beside the
/// odometry cannot observe). Landmarks are scored in the frame that aligns
/// the trajectory: one gauge for both.

#include <limits>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace iloc {

/// Paired points: the estimate and the truth at the same times, and
/// (estimate, truth) pairs of landmarks.
struct ScoreInput {
  std::vector<Eigen::Vector2d> est, truth;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> landmarks;
};

struct Scores {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  bool has_trajectory = false;  ///< the trajectory fields are set
  double trajectory_rmse_m = kNone;
  double trajectory_rmse_aligned_m = kNone;
  double trajectory_rmse_similarity_m = kNone;
  double similarity_scale = kNone;  ///< truth / estimate
  double final_error_m = kNone;     ///< at the last pair
  bool has_landmarks = false;       ///< the landmark fields are set
  double landmark_rmse_m = kNone;
  double landmark_rmse_aligned_m = kNone;
  double landmark_rmse_similarity_m = kNone;
  double ap_error_mean_m = kNone;
};

/// @throws std::invalid_argument when est and truth differ in size.
Scores Score(const ScoreInput& input);

}  // namespace iloc
