#include "iloc/filters/ekf.h"

#include <Eigen/Cholesky>

namespace iloc {

double EkfCorrect(const Eigen::VectorXd& y, const Eigen::MatrixXd& H, const Eigen::MatrixXd& R,
                  double gate, Eigen::VectorXd* x, Eigen::MatrixXd* P) {
  const Eigen::MatrixXd PHt = (*P) * H.transpose();
  const Eigen::MatrixXd S = H * PHt + R;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
  const double d2 = y.dot(ldlt.solve(y));
  if (gate > 0 && d2 > gate) return d2;
  const Eigen::MatrixXd K = ldlt.solve(PHt.transpose()).transpose();
  *x += K * y;
  const Eigen::MatrixXd I_KH = Eigen::MatrixXd::Identity(P->rows(), P->cols()) - K * H;
  *P = I_KH * (*P) * I_KH.transpose() + K * R * K.transpose();
  *P = 0.5 * (*P + P->transpose());
  return d2;
}

}  // namespace iloc
