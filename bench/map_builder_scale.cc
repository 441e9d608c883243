// Scale of the offline solver: the `venue` scenario sized to a target number
// of RSSI residuals, solved by BuildMap; prints one JSON line with the
// residuals, the solve time, the iterations and the process's peak memory.
// Run one size per process (peak memory is per process):
//   map_builder_scale --sessions 20 --duration-s 1800 --aps 200 [--linear-solver NAME]
// bench/map_scale.sh runs the 0.1M / 0.3M / 1M sizes.

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "iloc/sim/scenarios.h"
#include "iloc/sim/simulator.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/track_builder.h"

namespace {

double PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // Linux: kilobytes
}

ceres::LinearSolverType ParseSolver(const std::string& s) {
  if (s == "sparse_normal_cholesky") return ceres::SPARSE_NORMAL_CHOLESKY;
  if (s == "sparse_schur") return ceres::SPARSE_SCHUR;
  if (s == "iterative_schur") return ceres::ITERATIVE_SCHUR;
  if (s == "cgnr") return ceres::CGNR;
  std::fprintf(stderr, "unknown --linear-solver %s\n", s.c_str());
  std::exit(1);
}

}  // namespace

int main(int argc, char** argv) {
  iloc::VenueOptions v;
  v.imu_rate_hz = 25;
  v.scan_interval_s = 2;
  std::string solver = "sparse_normal_cholesky";
  int threads = 2;
  bool covariance = false;
  bool coarse = false;
  bool ceres_report = false;   // Ceres's FullReport of the fine solve, on stderr
  bool iteration_log = false;  // each iteration of the fine solve, on stderr
  double function_tolerance = 1e-6;
  std::string dump_aps;  // FILE: "id x y A gamma" of every AP solved
  std::string loss = "cauchy";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], val = argv[i + 1];
    if (k == "--sessions")
      v.sessions = std::atoi(val.c_str());
    else if (k == "--duration-s")
      v.duration_s = std::atof(val.c_str());
    else if (k == "--aps")
      v.aps = std::atoi(val.c_str());
    else if (k == "--width-m")
      v.width_m = std::atof(val.c_str());
    else if (k == "--height-m")
      v.height_m = std::atof(val.c_str());
    else if (k == "--scan-interval-s")
      v.scan_interval_s = std::atof(val.c_str());
    else if (k == "--linear-solver")
      solver = val;
    else if (k == "--threads")
      threads = std::atoi(val.c_str());
    else if (k == "--covariance")
      covariance = val == "on";
    else if (k == "--coarse-to-fine")
      coarse = val == "on";
    else if (k == "--ceres-report")
      ceres_report = val == "on";
    else if (k == "--iteration-log")
      iteration_log = val == "on";
    else if (k == "--function-tolerance")
      function_tolerance = std::atof(val.c_str());
    else if (k == "--dump-aps")
      dump_aps = val;
    else if (k == "--loss")
      loss = val;
    else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      return 1;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  const iloc::Simulation sim = iloc::Simulate(iloc::MakeScenario("venue", 7, v), 7);
  std::vector<iloc::Track> tracks;
  // Every reading kept (no strongest-N cap), so the sizes are the residual
  // counts asked for.
  iloc::TrackFromSessionOptions to;
  to.max_readings_per_scan = 0;
  to.keep_particle_input = false;  // no floor plan: no particle starts
  for (const iloc::Session& s : sim.sessions) tracks.push_back(iloc::TrackFromSession(s, to));
  const double prep_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  iloc::MapBuilderOptions o;
  o.linear_solver = ParseSolver(solver);
  o.threads = threads;
  o.compute_covariance = covariance;
  o.coarse_to_fine = coarse;
  o.function_tolerance = function_tolerance;
  o.loss = loss == "none"    ? iloc::MapBuilderOptions::Loss::kNone
           : loss == "huber" ? iloc::MapBuilderOptions::Loss::kHuber
                             : iloc::MapBuilderOptions::Loss::kCauchy;
  o.anchors = iloc::AnchorPolicy::Parse("every:4");
  const auto t1 = std::chrono::steady_clock::now();
  const iloc::MapBuildResult r = iloc::BuildMap(tracks, o);
  // The whole BuildMap (initialisation, assembly, Ceres, the report), not
  // only Ceres's own time (solve_seconds).
  const double build_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  if (ceres_report) std::fprintf(stderr, "%s\n", r.summary.fine.FullReport().c_str());
  if (iteration_log) {
    for (const ceres::IterationSummary& it : r.summary.fine.iterations) {
      std::fprintf(
          stderr,
          "%3d cost %.6e change %.3e step %s radius %.2e rho %.3f lin_s %.3f total_s %.3f\n",
          it.iteration, it.cost, it.cost_change, it.step_is_successful ? "ok" : "no",
          it.trust_region_radius, it.relative_decrease, it.step_solver_time_in_seconds,
          it.cumulative_time_in_seconds);
    }
  }
  if (!dump_aps.empty()) {
    FILE* f = std::fopen(dump_aps.c_str(), "w");
    if (f == nullptr) {
      std::fprintf(stderr, "--dump-aps %s: cannot write\n", dump_aps.c_str());
      return 1;
    }
    for (const iloc::MapAp& ap : r.map.aps) {
      std::fprintf(f, "%s %.9f %.9f %.6f %.6f\n", ap.id.c_str(), ap.xy_m.x(), ap.xy_m.y(),
                   ap.path_loss.a_dbm, ap.path_loss.gamma);
    }
    std::fclose(f);
  }
  double ap_err = 0;
  int n = 0;
  for (const iloc::TrueAp& ap : sim.truth.aps) {
    if (const iloc::MapAp* m = r.map.Find(ap.bssid)) {
      ap_err += (m->xy_m - Eigen::Vector2d(ap.x_m, ap.y_m)).norm();
      ++n;
    }
  }
  std::printf(
      "{\"sessions\": %d, \"aps\": %zu, \"poses\": %zu, \"rssi_residuals\": %zu, "
      "\"residuals\": %zu, \"linear_solver\": \"%s\", \"threads\": %d, \"iterations\": %zu, "
      "\"coarse_iterations\": %zu, "
      "\"solve_seconds\": %.3f, \"build_seconds\": %.3f, \"covariance_seconds\": %.3f, "
      "\"prepare_seconds\": %.3f, "
      "\"peak_rss_mb\": %.1f, \"ap_error_mean_m\": %.3f, \"initial_cost\": %.1f, "
      "\"final_cost\": %.1f, \"usable\": %s}\n",
      v.sessions, r.summary.aps, r.summary.poses, r.summary.rssi_residuals, r.summary.residuals,
      solver.c_str(), threads,
      r.summary.coarse.iterations.size() + r.summary.fine.iterations.size(),
      r.summary.coarse.iterations.size(), r.summary.solve_seconds, build_s,
      r.summary.covariance_seconds, prep_s, PeakRssMb(), n ? ap_err / n : -1.0,
      r.summary.initial_cost, r.summary.final_cost,
      r.summary.IsSolutionUsable() ? "true" : "false");
  return r.summary.IsSolutionUsable() ? 0 : 2;
}
