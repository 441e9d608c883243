#include "scoring.h"

namespace iloc::tools {

void AddScores(const ScoreInput& input, nlohmann::json* out) {
  const Scores s = Score(input);
  if (s.has_trajectory) {
    (*out)["trajectory_rmse_m"] = s.trajectory_rmse_m;
    (*out)["trajectory_rmse_aligned_m"] = s.trajectory_rmse_aligned_m;
    (*out)["trajectory_rmse_similarity_m"] = s.trajectory_rmse_similarity_m;
    (*out)["similarity_scale"] = s.similarity_scale;
    (*out)["final_error_m"] = s.final_error_m;
  }
  if (s.has_landmarks) {
    (*out)["landmark_rmse_m"] = s.landmark_rmse_m;
    (*out)["landmark_rmse_aligned_m"] = s.landmark_rmse_aligned_m;
    (*out)["landmark_rmse_similarity_m"] = s.landmark_rmse_similarity_m;
    (*out)["ap_error_mean_m"] = s.ap_error_mean_m;
  }
}

}  // namespace iloc::tools
