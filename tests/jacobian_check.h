#pragma once
// The Jacobian check every factor test runs.

#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include <vector>

namespace iloc::testing {

/// Compares a cost function's Jacobians with central numeric differences at
/// `parameters` (the GTSAM EXPECT_CORRECT_FACTOR_JACOBIANS idea).
inline void ExpectJacobiansMatchNumericDiff(const ceres::CostFunction* cost,
                                            const std::vector<const double*>& parameters,
                                            double relative_precision = 1e-7,
                                            double ridders_initial_step = 1e-2) {
  // GradientChecker differentiates by Ridders' method from a first step of
  // ridders_initial_step times each parameter: a factor that is only
  // piecewise smooth (a rasterised field) needs a first step inside one piece.
  ceres::NumericDiffOptions numeric;
  numeric.ridders_relative_initial_step_size = ridders_initial_step;
  const ceres::GradientChecker checker(
      cost, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), numeric);
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(parameters.data(), relative_precision, &results)) << results.error_log;
}

}  // namespace iloc::testing
