#pragma once
// Evaluates a cost function with all its Jacobians, for the factor tests that
// look at the Jacobians themselves (exact values, finiteness at edge points).

#include <ceres/cost_function.h>

#include <cmath>
#include <vector>

namespace iloc::testing {

struct CostEvaluation {
  bool ok = false;
  std::vector<double> residuals;
  /// jacobians[k] is block k's num_residuals x block_size Jacobian, row-major.
  std::vector<std::vector<double>> jacobians;

  double J(int block, int row, int col) const {
    const int cols = static_cast<int>(jacobians[block].size() / residuals.size());
    return jacobians[block][row * cols + col];
  }
  bool AllFinite() const {
    for (double r : residuals)
      if (!std::isfinite(r)) return false;
    for (const auto& jac : jacobians)
      for (double j : jac)
        if (!std::isfinite(j)) return false;
    return true;
  }
};

inline CostEvaluation EvaluateCost(const ceres::CostFunction& cost,
                                   const std::vector<const double*>& parameters) {
  CostEvaluation e;
  const std::vector<int32_t>& sizes = cost.parameter_block_sizes();
  e.residuals.assign(cost.num_residuals(), 0.0);
  e.jacobians.reserve(sizes.size());
  std::vector<double*> jacobian_ptrs;
  for (int32_t size : sizes) {
    e.jacobians.emplace_back(static_cast<size_t>(cost.num_residuals() * size), 0.0);
    jacobian_ptrs.push_back(e.jacobians.back().data());
  }
  e.ok = parameters.size() == sizes.size() &&
         cost.Evaluate(parameters.data(), e.residuals.data(), jacobian_ptrs.data());
  return e;
}

}  // namespace iloc::testing
