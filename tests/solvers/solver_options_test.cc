#include "iloc/solvers/solver_options.h"

#include <gtest/gtest.h>

namespace iloc {
namespace {

TEST(DefaultSolverOptions, SparseCholeskyThroughSuiteSparseIsAvailable) {
  const ceres::Solver::Options options = DefaultSolverOptions();
  EXPECT_EQ(options.linear_solver_type, ceres::SPARSE_NORMAL_CHOLESKY);
  EXPECT_EQ(options.sparse_linear_algebra_library_type, ceres::SUITE_SPARSE);
  EXPECT_FALSE(options.minimizer_progress_to_stdout);
  std::string error;
  EXPECT_TRUE(CheckSolverOptions(options, &error)) << error;
}

TEST(CheckSolverOptions, RejectsInvalidOptionsWithAReason) {
  ceres::Solver::Options options = DefaultSolverOptions();
  options.max_num_iterations = -1;
  std::string error;
  EXPECT_FALSE(CheckSolverOptions(options, &error));
  EXPECT_FALSE(error.empty());
  options = DefaultSolverOptions();
  options.sparse_linear_algebra_library_type = ceres::ACCELERATE_SPARSE;  // not on Linux
  error.clear();
  EXPECT_FALSE(CheckSolverOptions(options, &error));
  EXPECT_NE(error.find("ACCELERATE_SPARSE"), std::string::npos) << error;
}

}  // namespace
}  // namespace iloc
