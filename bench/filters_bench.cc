// EKF SLAM throughput with N landmarks in the state: one prediction plus
// one range correction per iteration (SPEC §4: the O(N^2) covariance update
// dominates).

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "iloc/filters/range_slam.h"

namespace {

void BM_EkfSlamUpdate(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  iloc::SlamMap map;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-50, 50);
  for (int i = 0; i < n; ++i) map.landmarks.push_back({std::to_string(i), {u(rng), u(rng)}});
  map.covariance = Eigen::MatrixXd::Identity(2 * n, 2 * n);
  iloc::RangeSlamEkf ekf;
  ekf.LoadMap(map);
  ekf.SetPose({0, 0, 0}, Eigen::Matrix3d::Identity() * 0.01);
  int k = 0;
  for (auto _ : state) {
    ekf.Predict(0.1, 0.001);
    const int id = k++ % n;
    const Eigen::Vector2d d = map.landmarks[id].xy_m - ekf.pose().head<2>();
    ekf.CorrectRange(map.landmarks[id].id, d.norm(), 1.0);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EkfSlamUpdate)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
