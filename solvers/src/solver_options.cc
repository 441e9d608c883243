#include "iloc/solvers/solver_options.h"

#include <ceres/problem.h>

// libgomp's, in the process when CHOLMOD was built with OpenMP (Debian's is).
// Weak: without an OpenMP runtime they are null and nothing is changed.
extern "C" {
int omp_get_max_active_levels(void) __attribute__((weak));
void omp_set_max_active_levels(int) __attribute__((weak));
}

namespace iloc {

SerialOpenMp::SerialOpenMp() {
  if (omp_set_max_active_levels == nullptr || omp_get_max_active_levels == nullptr) return;
  saved_levels_ = omp_get_max_active_levels();
  omp_set_max_active_levels(0);
  active_ = true;
}

SerialOpenMp::~SerialOpenMp() {
  if (active_) omp_set_max_active_levels(saved_levels_);
}

void SolveProblem(const ceres::Solver::Options& options, ceres::Problem* problem,
                  ceres::Solver::Summary* summary) {
  const SerialOpenMp serial;
  ceres::Solve(options, problem, summary);
}

ceres::Solver::Options DefaultSolverOptions() {
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  options.minimizer_progress_to_stdout = false;
  options.logging_type = ceres::SILENT;
  options.max_num_iterations = 100;
  options.num_threads = 1;
  return options;
}

bool CheckSolverOptions(const ceres::Solver::Options& options, std::string* error) {
  const bool sparse = options.linear_solver_type == ceres::SPARSE_NORMAL_CHOLESKY ||
                      options.linear_solver_type == ceres::SPARSE_SCHUR;
  if (sparse && !ceres::IsSparseLinearAlgebraLibraryTypeAvailable(
                    options.sparse_linear_algebra_library_type)) {
    *error =
        std::string("sparse linear algebra library ") +
        ceres::SparseLinearAlgebraLibraryTypeToString(options.sparse_linear_algebra_library_type) +
        " is not available in this Ceres build";
    return false;
  }
  return options.IsValid(error);
}

}  // namespace iloc
