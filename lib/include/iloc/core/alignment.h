#pragma once
/// Rigid 2-D alignment (rotation + translation, least squares; Kabsch /
/// Umeyama without scale), for scoring estimates up to the gauge.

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

/// The rigid transform T minimising sum |T(src_i) - dst_i|^2 (a proper
/// rotation: no reflection). Fewer than two points: identity + centroid shift.
inline Rigid2d AlignRigid2d(const std::vector<Eigen::Vector2d>& src,
                            const std::vector<Eigen::Vector2d>& dst) {
  Rigid2d T;
  const std::size_t n = std::min(src.size(), dst.size());
  if (n == 0) return T;
  Eigen::Vector2d ms = Eigen::Vector2d::Zero(), md = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    ms += src[i] / n;
    md += dst[i] / n;
  }
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (std::size_t i = 0; i < n; ++i) C += (dst[i] - md) * (src[i] - ms).transpose();
  if (n >= 2) {
    const Eigen::JacobiSVD<Eigen::Matrix2d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix2d S = Eigen::Matrix2d::Identity();
    if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(1, 1) = -1;
    T.R = svd.matrixU() * S * svd.matrixV().transpose();
  }
  T.t = md - T.R * ms;
  return T;
}

}  // namespace iloc
