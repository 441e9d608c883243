#include "scoring.h"

#include <cmath>

#include "iloc/core/alignment.h"

namespace iloc::tools {
namespace {

template <typename Transform>
double Rms(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b,
           const Transform& T) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (T.Apply(a[i]) - b[i]).squaredNorm();
  return a.empty() ? std::nan("") : std::sqrt(s / a.size());
}

}  // namespace

void AddScores(const Scores& sc, nlohmann::json* out) {
  const Rigid2d identity;
  const Rigid2d T = AlignRigid2d(sc.est, sc.truth);
  const Similarity2d S = AlignSimilarity2d(sc.est, sc.truth);
  if (!sc.est.empty()) {
    (*out)["trajectory_rmse_m"] = Rms(sc.est, sc.truth, identity);
    (*out)["trajectory_rmse_aligned_m"] = Rms(sc.est, sc.truth, T);
    (*out)["trajectory_rmse_similarity_m"] = Rms(sc.est, sc.truth, S);
    (*out)["similarity_scale"] = S.s;
    (*out)["final_error_m"] = (sc.est.back() - sc.truth.back()).norm();
  }
  if (!sc.landmarks.empty()) {
    std::vector<Eigen::Vector2d> e, t;
    double sum = 0;
    for (const auto& [a, b] : sc.landmarks) {
      e.push_back(a);
      t.push_back(b);
      sum += (a - b).norm();
    }
    (*out)["landmark_rmse_m"] = Rms(e, t, identity);
    (*out)["landmark_rmse_aligned_m"] = Rms(e, t, T);
    (*out)["landmark_rmse_similarity_m"] = Rms(e, t, S);
    (*out)["ap_error_mean_m"] = sum / sc.landmarks.size();
  }
}

}  // namespace iloc::tools
