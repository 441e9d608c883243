#pragma once
/// EKF building blocks (SPEC §4): a numerically safe correction (Joseph
/// form, symmetrised) and innovation gating.

#include <Eigen/Core>

namespace iloc {

/// Corrects (x, P) with innovation y = z - h(x), Jacobian H and noise R:
/// K = P H^T S^-1, x += K y, P = (I - K H) P (I - K H)^T + K R K^T, then
/// symmetrised. Returns the squared Mahalanobis distance y^T S^-1 y.
/// If `gate` > 0 and that distance exceeds it, nothing changes (an outlier)
/// and the distance is returned.
double EkfCorrect(const Eigen::VectorXd& y, const Eigen::MatrixXd& H, const Eigen::MatrixXd& R,
                  double gate, Eigen::VectorXd* x, Eigen::MatrixXd* P);

}  // namespace iloc
