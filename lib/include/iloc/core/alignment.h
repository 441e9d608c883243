#pragma once
/// Rigid 2-D alignment (rotation + translation, least squares; Kabsch /
/// Umeyama without scale), for scoring estimates up to the gauge; and the
/// similarity alignment (with a scale, Umeyama), which tells how much of an
/// error is a scale the data cannot observe (Plaza: an odometry scale trades
/// exactly with an estimated range scale).

#include <algorithm>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>

namespace iloc {

struct Rigid2d {
  Eigen::Matrix2d R = Eigen::Matrix2d::Identity();
  Eigen::Vector2d t = Eigen::Vector2d::Zero();
  Eigen::Vector2d Apply(const Eigen::Vector2d& p) const { return R * p + t; }
};

/// s R p + t.
struct Similarity2d {
  double s = 1;
  Eigen::Matrix2d R = Eigen::Matrix2d::Identity();
  Eigen::Vector2d t = Eigen::Vector2d::Zero();
  Eigen::Vector2d Apply(const Eigen::Vector2d& p) const { return s * (R * p) + t; }
};

namespace internal {
// Centroids and the cross-covariance sum (dst - md)(src - ms)^T; the
// rotation of its SVD (proper: no reflection) and the diagonal sign.
struct Procrustes2d {
  Eigen::Vector2d ms = Eigen::Vector2d::Zero(), md = Eigen::Vector2d::Zero();
  Eigen::Matrix2d R = Eigen::Matrix2d::Identity();
  double trace_ds = 0;  ///< trace(D S): the aligned cross term
  double var_src = 0;   ///< sum |src_i - ms|^2
  std::size_t n = 0;
};
inline Procrustes2d SolveProcrustes2d(const std::vector<Eigen::Vector2d>& src,
                                      const std::vector<Eigen::Vector2d>& dst) {
  Procrustes2d p;
  p.n = std::min(src.size(), dst.size());
  if (p.n == 0) return p;
  for (std::size_t i = 0; i < p.n; ++i) {
    p.ms += src[i] / p.n;
    p.md += dst[i] / p.n;
  }
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (std::size_t i = 0; i < p.n; ++i) {
    C += (dst[i] - p.md) * (src[i] - p.ms).transpose();
    p.var_src += (src[i] - p.ms).squaredNorm();
  }
  if (p.n >= 2) {
    const Eigen::JacobiSVD<Eigen::Matrix2d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix2d S = Eigen::Matrix2d::Identity();
    if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(1, 1) = -1;
    p.R = svd.matrixU() * S * svd.matrixV().transpose();
    p.trace_ds = svd.singularValues()(0) + S(1, 1) * svd.singularValues()(1);
  }
  return p;
}
}  // namespace internal

/// The rigid transform T minimising sum |T(src_i) - dst_i|^2 (a proper
/// rotation: no reflection). Fewer than two points: identity + centroid shift.
inline Rigid2d AlignRigid2d(const std::vector<Eigen::Vector2d>& src,
                            const std::vector<Eigen::Vector2d>& dst) {
  const internal::Procrustes2d p = internal::SolveProcrustes2d(src, dst);
  Rigid2d T;
  T.R = p.R;
  T.t = p.md - T.R * p.ms;
  return T;
}

/// The similarity minimising sum |T(src_i) - dst_i|^2 (Umeyama 1991: the
/// rigid rotation, s = trace(D S) / sum |src_i - ms|^2). Fewer than two
/// distinct points: scale 1, the centroid shift.
inline Similarity2d AlignSimilarity2d(const std::vector<Eigen::Vector2d>& src,
                                      const std::vector<Eigen::Vector2d>& dst) {
  const internal::Procrustes2d p = internal::SolveProcrustes2d(src, dst);
  Similarity2d T;
  T.R = p.R;
  if (p.n >= 2 && p.var_src > 0) T.s = p.trace_ds / p.var_src;
  T.t = p.md - T.s * (T.R * p.ms);
  return T;
}

}  // namespace iloc
