// EKF SLAM throughput with N landmarks in the state: one prediction plus
// one range correction per iteration (SPEC §4: the O(N^2) covariance update
// dominates).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "iloc/filters/particle_map_matcher.h"
#include "iloc/filters/range_slam.h"

namespace {

// n landmarks uniform over [-half, half]^2 m, each with A = -40 dBm (4 dB^2)
// and `variance` m^2 on each axis.
iloc::SlamMap PoweredMap(int n, double half, double variance) {
  iloc::SlamMap map;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-half, half);
  for (int i = 0; i < n; ++i) {
    iloc::MapLandmark l{std::to_string(i), {u(rng), u(rng)}};
    l.a_dbm = -40;
    l.a_variance_db2 = 4;
    map.landmarks.push_back(l);
  }
  map.covariance = Eigen::MatrixXd::Identity(2 * n, 2 * n) * variance;
  return map;
}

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
  const iloc::SlamMap map = PoweredMap(n, 50, 1.0);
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

// The same with the sessions' heading model (issue 19): a PDR step along an
// absolute heading whose error is a Gauss-Markov process, the heading's bias
// in the state, and the step scale.
void BM_EkfSlamRssiUpdateWithHeadingBias(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const iloc::SlamMap map = PoweredMap(n, 50, 1.0);
  iloc::RangeSlamOptions o;
  o.estimate_landmark_power = true;
  o.estimate_rssi_offset = true;
  o.estimate_odometry_scale = true;
  o.heading_error_sigma_rad = 0.1;
  o.heading_bias_sigma_rad = 0.2;
  iloc::RangeSlamEkf ekf(o);
  ekf.LoadMap(map);
  ekf.SetPose({0, 0, 0}, Eigen::Matrix3d::Identity() * 0.01);
  int k = 0;
  for (auto _ : state) {
    ekf.PredictStep(0.7, 0.001 * k);
    const int id = k++ % n;
    const double d = (map.landmarks[id].xy_m - ekf.pose().head<2>()).norm();
    ekf.CorrectRssi(map.landmarks[id].id, -40 - 30 * std::log10(std::max(d, 0.5)), 5.0, -40, 3.0);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EkfSlamRssiUpdateWithHeadingBias)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);

// One step and one scan of 20 readings against a map of N landmarks (the
// seeded EKF's case), taken in reading by reading (state.range(1) = 0) or
// at once by the grid (1): items are scans.
void BM_SeededScan(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const bool grid = state.range(1) == 1;
  const iloc::SlamMap map = PoweredMap(n, 30, 0.5);
  iloc::RangeSlamOptions o;
  o.estimate_landmark_power = true;
  iloc::RangeSlamEkf ekf(o);
  ekf.LoadMap(map);
  ekf.SetPose({0, 0, 0}, Eigen::Matrix3d::Identity() * 4.0);
  const int per_scan = std::min(n, 20);
  int k = 0;
  for (auto _ : state) {
    ekf.PredictTurnThenMove(0.7, 0.001);
    const Eigen::Vector2d p = ekf.pose().head<2>();
    iloc::WifiEvidence wifi;
    iloc::MatcherScan scan;
    for (int r = 0; r < per_scan; ++r) {
      const iloc::MapLandmark& l = map.landmarks[(k + r) % n];
      const double rssi = -40 - 30 * std::log10(std::max((l.xy_m - p).norm(), 1.0));
      if (grid) {
        Eigen::Vector2d xy;
        Eigen::Matrix2d cov;
        ekf.Landmark(l.id, &xy, &cov);
        scan.readings.push_back({static_cast<std::uint32_t>(wifi.aps.size()), rssi});
        wifi.aps.push_back({xy, std::sqrt(0.5 * cov.trace()), -40, 3.0});
      } else {
        ekf.CorrectRssi(l.id, rssi, 5.0 * std::sqrt(per_scan), -40, 3.0);
      }
    }
    if (grid) {
      Eigen::Vector2d mean = p;
      Eigen::Matrix2d cov = ekf.pose_covariance().topLeftCorner<2, 2>();
      if (iloc::PositionPosteriorOnGrid(&scan, {nullptr, &wifi}, {}, &mean, &cov)) {
        ekf.SetPositionMarginal(mean, cov);
      }
    }
    k += per_scan;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SeededScan)
    ->ArgsProduct({{10, 100, 1000}, {0, 1}})
    ->ArgNames({"landmarks", "grid"})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
