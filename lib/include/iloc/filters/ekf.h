#pragma once
/// EKF building blocks (SPEC §4): a numerically safe correction (Joseph
/// form, symmetrised) and innovation gating.

#include <Eigen/Core>

namespace iloc {

/// Corrects (x, P) with innovation y = z - h(x), Jacobian H and noise R:
/// K = P H^T S^-1, x += K y, P = (I - K H) P (I - K H)^T + K R K^T, then
/// symmetrised. Returns the squared Mahalanobis distance y^T S^-1 y.
/// If `gate` > 0 and that distance exceeds it, nothing changes (an outlier)
/// and the distance is returned. A `consider` index in [0, x.size()) is a
/// consider parameter (the Schmidt-Kalman filter): its row of K is zeroed,
/// so the correction never moves it or its variance, while its uncertainty
/// still widens the others' through their covariance (Joseph's form holds
/// for any gain); -1: none. @throws std::invalid_argument for an index
/// outside [-1, x.size()). `hph` (may be null) gets H P H^T (before the
/// correction; its (0, 0) for a scalar measurement, the NIS's).
double EkfCorrect(const Eigen::VectorXd& y, const Eigen::MatrixXd& H, const Eigen::MatrixXd& R,
                  double gate, Eigen::VectorXd* x, Eigen::MatrixXd* P, int consider = -1,
                  Eigen::MatrixXd* hph = nullptr);

}  // namespace iloc
