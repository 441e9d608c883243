// Links iloc::solvers from an install prefix: writes and reads a session,
// checks the solver configuration, and solves a one-factor Ceres problem.

#include <ceres/ceres.h>

#include <cstdio>
#include <iloc/factors/position_prior_factor.h>
#include <iloc/iloc.h>
#include <iloc/solvers/solver_options.h>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  iloc::Session s;
  s.id = "consumer";
  s.marks.push_back({0, 1.0, 2.0});
  const std::string path = std::string(argv[1]) + "/c.session.jsonl";
  iloc::WriteSession(path, s);
  const iloc::Session back = iloc::ReadSession(path);

  ceres::Solver::Options options = iloc::DefaultSolverOptions();
  std::string error;
  if (!iloc::CheckSolverOptions(options, &error)) {
    std::printf("solver options: %s\n", error.c_str());
    return 1;
  }
  double xy[2] = {10.0, -10.0};
  ceres::Problem problem;
  problem.AddResidualBlock(
      iloc::PositionPriorFactor::Create(Eigen::Vector2d(back.marks[0].x_m, back.marks[0].y_m),
                                        Eigen::Matrix2d::Identity()),
      nullptr, xy);
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const bool ok =
      summary.IsSolutionUsable() && std::abs(xy[0] - 1.0) < 1e-6 && std::abs(xy[1] - 2.0) < 1e-6;
  std::printf("iloc %s consumer: %s\n", iloc::Version().c_str(), ok ? "ok" : "FAILED");
  return ok ? 0 : 1;
}
