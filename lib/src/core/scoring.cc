#include "iloc/core/scoring.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "iloc/core/alignment.h"

namespace iloc {
namespace {

template <typename Transform>
double Rms(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b,
           const Transform& T) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (T.Apply(a[i]) - b[i]).squaredNorm();
  return a.empty() ? std::nan("") : std::sqrt(s / a.size());
}

}  // namespace

Scores Score(const ScoreInput& in) {
  if (in.est.size() != in.truth.size()) {
    throw std::invalid_argument("Score: " + std::to_string(in.est.size()) + " estimates but " +
                                std::to_string(in.truth.size()) + " true points");
  }
  Scores out;
  const Rigid2d identity;
  const Rigid2d T = AlignRigid2d(in.est, in.truth);
  const Similarity2d S = AlignSimilarity2d(in.est, in.truth);
  if (!in.est.empty()) {
    out.has_trajectory = true;
    out.trajectory_rmse_m = Rms(in.est, in.truth, identity);
    out.trajectory_rmse_aligned_m = Rms(in.est, in.truth, T);
    out.trajectory_rmse_similarity_m = Rms(in.est, in.truth, S);
    out.similarity_scale = S.s;
    out.final_error_m = (in.est.back() - in.truth.back()).norm();
  }
  if (!in.landmarks.empty()) {
    std::vector<Eigen::Vector2d> e, t;
    double sum = 0;
    for (const auto& [a, b] : in.landmarks) {
      e.push_back(a);
      t.push_back(b);
      sum += (a - b).norm();
    }
    out.has_landmarks = true;
    out.landmark_rmse_m = Rms(e, t, identity);
    out.landmark_rmse_aligned_m = Rms(e, t, T);
    out.landmark_rmse_similarity_m = Rms(e, t, S);
    out.ap_error_mean_m = sum / in.landmarks.size();
  }
  return out;
}

}  // namespace iloc
