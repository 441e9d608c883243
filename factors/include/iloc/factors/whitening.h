#pragma once
/// The whitening shared by the 2-D Gaussian factors (PositionPriorFactor,
/// PdrOdometryFactor, InterpolatedPositionFactor, ...).
///
///   r = L^T e                                                [dimensionless]
///
/// where e is a 2-D error (m, map frame) and L L^T = information =
/// covariance^-1 (m^-2), so that |r|^2 = e^T covariance^-1 e is the squared
/// Mahalanobis distance.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>  // inverse()
#include <cmath>
#include <stdexcept>
#include <string>

namespace iloc {

namespace internal {

/// 1 / sigma. @throws std::invalid_argument (naming `who`) unless sigma is
/// finite and > 0: a zero sigma would make an infinite residual, a negative
/// one would flip its sign silently.
inline double InverseSigma(double sigma, const char* who) {
  if (!std::isfinite(sigma) || !(sigma > 0.0)) {
    throw std::invalid_argument(std::string(who) + ": sigma must be finite and > 0");
  }
  return 1.0 / sigma;
}

/// 1 / sigma per coordinate. @throws std::invalid_argument (naming `who`)
/// unless every sigma is finite and > 0.
template <int N>
Eigen::Matrix<double, N, 1> InverseSigmas(const Eigen::Matrix<double, N, 1>& sigma,
                                          const char* who) {
  Eigen::Matrix<double, N, 1> inv;
  for (int k = 0; k < N; ++k) {
    if (!std::isfinite(sigma[k]) || !(sigma[k] > 0.0)) {
      throw std::invalid_argument(std::string(who) + ": every sigma must be finite and > 0");
    }
    inv[k] = 1.0 / sigma[k];
  }
  return inv;
}

/// `value`, or std::invalid_argument (naming `who` and `what`) if it is not finite.
inline double Finite(double value, const char* who, const char* what) {
  if (!std::isfinite(value)) {
    throw std::invalid_argument(std::string(who) + ": " + what + " is not finite");
  }
  return value;
}

}  // namespace internal

/// L^T (upper triangular), with L L^T = covariance_m2^-1.
/// @param covariance_m2 a 2x2 covariance (m^2), symmetric positive definite.
/// @param who the factor's name, for the exception's message.
/// @throws std::invalid_argument if the covariance is not SPD.
inline Eigen::Matrix2d SqrtInformationT(const Eigen::Matrix2d& covariance_m2, const char* who) {
  const Eigen::LLT<Eigen::Matrix2d> llt(covariance_m2.inverse());
  if (!covariance_m2.allFinite() || llt.info() != Eigen::Success ||
      covariance_m2.determinant() <= 0.0) {
    throw std::invalid_argument(std::string(who) +
                                ": covariance is not symmetric positive definite");
  }
  return llt.matrixL().transpose();
}

/// residual = sqrt_information_t * (ex, ey), for doubles and Ceres Jets.
template <typename T>
void WhitenXy(const Eigen::Matrix2d& sqrt_information_t, const T& ex, const T& ey, T* residual) {
  residual[0] = T(sqrt_information_t(0, 0)) * ex + T(sqrt_information_t(0, 1)) * ey;
  residual[1] = T(sqrt_information_t(1, 0)) * ex + T(sqrt_information_t(1, 1)) * ey;
}

}  // namespace iloc
