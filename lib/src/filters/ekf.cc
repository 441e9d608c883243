#include "iloc/filters/ekf.h"

#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>

namespace iloc {

double EkfCorrect(const Eigen::VectorXd& y, const Eigen::MatrixXd& H, const Eigen::MatrixXd& R,
                  double gate, Eigen::VectorXd* x, Eigen::MatrixXd* P, int consider,
                  Eigen::MatrixXd* hph) {
  if (consider < -1 || consider >= x->size()) {
    throw std::invalid_argument("EkfCorrect: consider index " + std::to_string(consider) +
                                " outside the state (size " + std::to_string(x->size()) + ")");
  }
  const Eigen::MatrixXd PHt = (*P) * H.transpose();
  const Eigen::MatrixXd S = H * PHt + R;
  if (hph != nullptr) *hph = S - R;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
  const double d2 = y.dot(ldlt.solve(y));
  if (gate > 0 && d2 > gate) return d2;
  Eigen::MatrixXd K = ldlt.solve(PHt.transpose()).transpose();
  if (consider >= 0) K.row(consider).setZero();
  *x += K * y;
  // Joseph form expanded: (I - KH) P (I - KH)^T + K R K^T
  //   = P - K (HP) - (HP)^T K^T + K S K^T   (exact for any K),
  // which costs O(N^2 m) instead of the O(N^3) of the products as written.
  // In place, without N x N temporaries (P symmetric: HP = PHt^T).
  P->noalias() -= K * PHt.transpose();
  P->noalias() -= PHt * K.transpose();
  const Eigen::MatrixXd SKt = S * K.transpose();
  P->noalias() += K * SKt;
  // Symmetrise: average the two triangles.
  const Eigen::Index n = P->rows();
  for (Eigen::Index c = 0; c < n; ++c) {
    for (Eigen::Index r = c + 1; r < n; ++r) {
      const double v = 0.5 * ((*P)(r, c) + (*P)(c, r));
      (*P)(r, c) = (*P)(c, r) = v;
    }
  }
  return d2;
}

}  // namespace iloc
