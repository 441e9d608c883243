#pragma once
/// Priors on parameter blocks (SPEC §5: a previous map as a prior, and keeping
/// the path-loss parameters physical).
///
/// GaussianPriorFactor<N>: an independent Gaussian prior on each coordinate.
///   r_k = (x_k - mean_k) / sigma_k,  k = 0..N-1                [dimensionless]
/// Blocks, in order: x[N] (units of mean and sigma).
///
/// RandomWalkFactor<N>: consecutive values of a quantity that wanders (the
/// heading drift of a walk), each step independent:
///   r_k = (x_j[k] - x_i[k]) / sigma_k,  k = 0..N-1           [dimensionless]
/// Blocks, in order: x_i[N], x_j[N] (units of sigma).
///
/// PathLossPriorFactor: a Gaussian prior on A and a one-sided (continuous,
/// zero inside the bounds) quadratic penalty keeping gamma in
/// [gamma_min, gamma_max] (SPEC §3: gamma is 2-6 indoors).
///   r0 = (A - a_mean_dbm) / a_sigma_db                       [dimensionless]
///   r1 = (gamma - gamma_max) / gamma_sigma   if gamma > gamma_max
///        (gamma - gamma_min) / gamma_sigma   if gamma < gamma_min
///        0                                   otherwise       [dimensionless]
/// Blocks, in order: path_loss[2] = {A (dBm at 1 m), gamma}.
///
/// MeanPriorFactor: a Gaussian prior on the weighted mean of one coordinate
/// over n parameter blocks of one size (a gauge no measurement sees, which
/// each of the blocks can take: the turn of a map anchored at one place,
/// which every session's heading bias can absorb; weighted by the blocks'
/// own prior information, the mean held is where their priors put it):
///   r = (sum_i w_i x_i[index] / sum_i w_i - mean) / sigma     [dimensionless]
/// Blocks, in order: x_1[size] ... x_n[size] (units of mean and sigma).

#include <ceres/autodiff_cost_function.h>
#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "iloc/factors/whitening.h"

namespace iloc {

template <int N>
class GaussianPriorFactor {
 public:
  static_assert(N > 0, "GaussianPriorFactor needs at least one parameter");
  static constexpr int kNumResiduals = N, kSize = N;
  using Vector = Eigen::Matrix<double, N, 1>;

  /// @param mean the prior mean, finite.
  /// @param sigma the per-coordinate standard deviations, finite and > 0.
  /// @throws std::invalid_argument otherwise.
  GaussianPriorFactor(const Vector& mean, const Vector& sigma)
      : mean_(mean), inv_sigma_(internal::InverseSigmas<N>(sigma, "GaussianPriorFactor")) {
    if (!mean.allFinite()) {
      throw std::invalid_argument("GaussianPriorFactor: mean is not finite");
    }
  }

  template <typename T>
  bool operator()(const T* const x, T* residual) const {
    for (int k = 0; k < N; ++k) residual[k] = (x[k] - T(mean_[k])) * T(inv_sigma_[k]);
    return true;
  }

  static ceres::CostFunction* Create(const Vector& mean, const Vector& sigma) {
    return new ceres::AutoDiffCostFunction<GaussianPriorFactor, kNumResiduals, kSize>(
        new GaussianPriorFactor(mean, sigma));
  }

 private:
  Vector mean_, inv_sigma_;
};

template <int N>
class RandomWalkFactor {
 public:
  static_assert(N > 0, "RandomWalkFactor needs at least one parameter");
  static constexpr int kNumResiduals = N, kSize = N;
  using Vector = Eigen::Matrix<double, N, 1>;

  /// @param sigma the per-coordinate standard deviations of one step,
  ///        finite and > 0. @throws std::invalid_argument otherwise.
  explicit RandomWalkFactor(const Vector& sigma)
      : inv_sigma_(internal::InverseSigmas<N>(sigma, "RandomWalkFactor")) {}

  template <typename T>
  bool operator()(const T* const x_i, const T* const x_j, T* residual) const {
    for (int k = 0; k < N; ++k) residual[k] = (x_j[k] - x_i[k]) * T(inv_sigma_[k]);
    return true;
  }

  static ceres::CostFunction* Create(const Vector& sigma) {
    return new ceres::AutoDiffCostFunction<RandomWalkFactor, kNumResiduals, kSize, kSize>(
        new RandomWalkFactor(sigma));
  }

 private:
  Vector inv_sigma_;
};

class PathLossPriorFactor {
 public:
  static constexpr int kNumResiduals = 2, kPathLossSize = 2;

  /// @param a_mean_dbm the prior mean of A (dBm at 1 m).
  /// @param a_sigma_db its standard deviation (dB), > 0.
  /// @param gamma_min, gamma_max the bounds on gamma, gamma_min <= gamma_max.
  /// @param gamma_sigma the penalty's scale outside the bounds, > 0.
  /// @throws std::invalid_argument if an argument is not finite or out of
  ///         range as above.
  PathLossPriorFactor(double a_mean_dbm, double a_sigma_db, double gamma_min = 1.5,
                      double gamma_max = 6.0, double gamma_sigma = 0.1)
      : a_mean_dbm_(a_mean_dbm),
        inv_a_sigma_(1.0 / a_sigma_db),
        gamma_min_(gamma_min),
        gamma_max_(gamma_max),
        inv_gamma_sigma_(1.0 / gamma_sigma) {
    if (!std::isfinite(a_mean_dbm) || !std::isfinite(a_sigma_db) || !(a_sigma_db > 0.0) ||
        !std::isfinite(gamma_sigma) || !(gamma_sigma > 0.0)) {
      throw std::invalid_argument(
          "PathLossPriorFactor: a_mean must be finite and the sigmas finite and > 0");
    }
    if (!std::isfinite(gamma_min) || !std::isfinite(gamma_max) || gamma_min > gamma_max) {
      throw std::invalid_argument(
          "PathLossPriorFactor: the gamma bounds must be finite with gamma_min <= gamma_max");
    }
  }

  template <typename T>
  bool operator()(const T* const path_loss, T* residual) const {
    const T& gamma = path_loss[1];
    residual[0] = (path_loss[0] - T(a_mean_dbm_)) * T(inv_a_sigma_);
    if (gamma > T(gamma_max_)) {
      residual[1] = (gamma - T(gamma_max_)) * T(inv_gamma_sigma_);
    } else if (gamma < T(gamma_min_)) {
      residual[1] = (gamma - T(gamma_min_)) * T(inv_gamma_sigma_);
    } else {
      residual[1] = T(0.0);
    }
    return true;
  }

  static ceres::CostFunction* Create(double a_mean_dbm, double a_sigma_db, double gamma_min = 1.5,
                                     double gamma_max = 6.0, double gamma_sigma = 0.1) {
    return new ceres::AutoDiffCostFunction<PathLossPriorFactor, kNumResiduals, kPathLossSize>(
        new PathLossPriorFactor(a_mean_dbm, a_sigma_db, gamma_min, gamma_max, gamma_sigma));
  }

 private:
  double a_mean_dbm_, inv_a_sigma_, gamma_min_, gamma_max_, inv_gamma_sigma_;
};

class MeanPriorFactor : public ceres::CostFunction {
 public:
  /// @param weights w_i, one per block, each finite and > 0 (n = their
  /// number, >= 1); @param block_size each block's size, >= 1; @param index
  /// the coordinate, in [0, block_size); @param mean finite; @param sigma
  /// finite and > 0. @throws std::invalid_argument otherwise.
  MeanPriorFactor(const std::vector<double>& weights, int block_size, int index, double mean,
                  double sigma)
      : size_(block_size), index_(index), mean_(mean) {
    if (weights.empty() || block_size < 1 || index < 0 || index >= block_size) {
      throw std::invalid_argument(
          "MeanPriorFactor: needs a block or more, and an index within the block size");
    }
    double total = 0;
    for (double w : weights) {
      if (!(w > 0) || !std::isfinite(w)) {
        throw std::invalid_argument("MeanPriorFactor: weights must be finite and > 0");
      }
      total += w;
    }
    if (!std::isfinite(mean)) throw std::invalid_argument("MeanPriorFactor: mean is not finite");
    const double inv_sigma = internal::InverseSigma(sigma, "MeanPriorFactor");
    inv_sigma_ = inv_sigma;
    for (double w : weights) coefficient_.push_back(w / total * inv_sigma);
    set_num_residuals(1);
    mutable_parameter_block_sizes()->assign(weights.size(), size_);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    double r = -mean_ * inv_sigma_;
    for (std::size_t i = 0; i < coefficient_.size(); ++i) {
      r += coefficient_[i] * parameters[i][index_];
    }
    residuals[0] = r;
    if (jacobians != nullptr) {
      for (std::size_t i = 0; i < coefficient_.size(); ++i) {
        if (jacobians[i] == nullptr) continue;
        for (int k = 0; k < size_; ++k) jacobians[i][k] = k == index_ ? coefficient_[i] : 0.0;
      }
    }
    return true;
  }

 private:
  int size_, index_;
  double mean_, inv_sigma_ = 1;
  std::vector<double> coefficient_;  // w_i / sum w / sigma
};

}  // namespace iloc
