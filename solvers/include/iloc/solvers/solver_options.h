#pragma once
/// Shared Ceres settings of iloc's solvers (SPEC §5, STYLE §3.4).

#include <string>

#include <ceres/solver.h>

namespace iloc {

/// Ceres options every iloc solver starts from: Levenberg-Marquardt with
/// sparse normal Cholesky through SuiteSparse (CHOLMOD), no progress on
/// stdout (a library never prints), one thread per core is left to callers.
ceres::Solver::Options DefaultSolverOptions();

/// Whether this Ceres build can run `options` (linear solver and sparse
/// library present). On false, `*error` says what is missing.
bool CheckSolverOptions(const ceres::Solver::Options& options, std::string* error);

}  // namespace iloc
