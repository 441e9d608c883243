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

/// While one of these lives, the OpenMP parallel regions that its thread
/// starts run on one thread (max-active-levels 0; the value before is
/// restored at its end). libgomp keeps the setting per thread (GCC 11 and
/// later; Debian 12 has GCC 12's), so other threads are not touched; with
/// an older libgomp the setting is the process's and two solves in
/// parallel could restore it under each other. Without an OpenMP runtime in the process it does
/// nothing. Why: Debian's CHOLMOD (SuiteSparse 5.12) zeroes each supernode in
/// a parallel loop of a fixed 4 threads; on 2 cores that made Ceres's
/// factorisation 2.3x slower (bench/map_scale.sh, docs/offline-solver.md).
class SerialOpenMp {
 public:
  SerialOpenMp();
  ~SerialOpenMp();
  SerialOpenMp(const SerialOpenMp&) = delete;
  SerialOpenMp& operator=(const SerialOpenMp&) = delete;

 private:
  bool active_ = false;
  int saved_levels_ = 0;
};

/// ceres::Solve in a SerialOpenMp scope (Ceres factorises in the calling thread).
void SolveProblem(const ceres::Solver::Options& options, ceres::Problem* problem,
                  ceres::Solver::Summary* summary);

}  // namespace iloc
