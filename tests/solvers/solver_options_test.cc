#include "iloc/solvers/solver_options.h"

#include <thread>

#include <ceres/ceres.h>
#include <gtest/gtest.h>

// libgomp's, present when this process has CHOLMOD's OpenMP runtime.
extern "C" int omp_get_max_active_levels(void) __attribute__((weak));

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

TEST(SerialOpenMp, KeepsItsThreadsParallelRegionsToOneThreadAndRestores) {
  if (omp_get_max_active_levels == nullptr) {
    GTEST_SKIP() << "no OpenMP runtime in this process (a CHOLMOD built without OpenMP)";
  }
  const int before = omp_get_max_active_levels();
  ASSERT_GT(before, 0);
  {
    const SerialOpenMp outer;
    EXPECT_EQ(omp_get_max_active_levels(), 0);
    {
      const SerialOpenMp nested;
      EXPECT_EQ(omp_get_max_active_levels(), 0);
    }
    EXPECT_EQ(omp_get_max_active_levels(), 0) << "the nested scope's end restored it too early";
    // Another thread (a second solve) has its own setting, and its scope
    // does not change this thread's.
    int other_before = -1, other_inside = -1;
    std::thread other([&other_before, &other_inside] {
      other_before = omp_get_max_active_levels();  // not this thread's 0
      const SerialOpenMp inner;
      other_inside = omp_get_max_active_levels();
    });
    other.join();
    EXPECT_EQ(other_before, before) << "an OpenMP runtime that keeps the setting for the process";
    EXPECT_EQ(other_inside, 0);
    EXPECT_EQ(omp_get_max_active_levels(), 0);
  }
  EXPECT_EQ(omp_get_max_active_levels(), before);
}

struct Offset {
  template <typename T>
  bool operator()(const T* x, T* r) const {
    r[0] = x[0] - T(3.0);
    return true;
  }
};

TEST(SolveProblem, SolvesAndRestoresOpenMp) {
  double x = 0.0;
  ceres::Problem problem;
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Offset, 1, 1>(new Offset), nullptr, &x);
  ceres::Solver::Summary summary;
  const int before = omp_get_max_active_levels != nullptr ? omp_get_max_active_levels() : 0;
  SolveProblem(DefaultSolverOptions(), &problem, &summary);
  EXPECT_TRUE(summary.IsSolutionUsable()) << summary.message;
  EXPECT_NEAR(x, 3.0, 1e-6);
  if (omp_get_max_active_levels != nullptr) {
    EXPECT_EQ(omp_get_max_active_levels(), before);
  }
}

}  // namespace
}  // namespace iloc
