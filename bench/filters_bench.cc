// EKF SLAM throughput with N landmarks in the state: one prediction plus
// one range correction per iteration (SPEC §4: the O(N^2) covariance update
// dominates).

#include <benchmark/benchmark.h>

#include <algorithm>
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

// The sessions' default: RSSI corrections with each landmark's power in the
// state ([x, y, A] per landmark) and the device offset.
void BM_EkfSlamRssiUpdateWithLandmarkPower(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  iloc::SlamMap map;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-50, 50);
  for (int i = 0; i < n; ++i) {
    iloc::MapLandmark l{std::to_string(i), {u(rng), u(rng)}};
    l.a_dbm = -40;
    l.a_variance_db2 = 4;
    map.landmarks.push_back(l);
  }
  map.covariance = Eigen::MatrixXd::Identity(2 * n, 2 * n);
  iloc::RangeSlamOptions o;
  o.estimate_landmark_power = true;
  o.estimate_rssi_offset = true;
  iloc::RangeSlamEkf ekf(o);
  ekf.LoadMap(map);
  ekf.SetPose({0, 0, 0}, Eigen::Matrix3d::Identity() * 0.01);
  int k = 0;
  for (auto _ : state) {
    ekf.PredictTurnThenMove(0.7, 0.001);
    const int id = k++ % n;
    const double d = (map.landmarks[id].xy_m - ekf.pose().head<2>()).norm();
    ekf.CorrectRssi(map.landmarks[id].id, -40 - 30 * std::log10(std::max(d, 0.5)), 5.0, -40, 3.0);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EkfSlamRssiUpdateWithLandmarkPower)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
