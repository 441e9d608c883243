#include "iloc/solvers/solver_options.h"

namespace iloc {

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
