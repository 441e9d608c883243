// Throughput of the motion filters in samples per second (one core).

#include <benchmark/benchmark.h>

#include "iloc/motion/orientation.h"
#include "iloc/motion/step_detector.h"
#include "iloc/sim/scenarios.h"

namespace {

const std::vector<iloc::ImuSample>& Imu() {
  static const std::vector<iloc::ImuSample> imu = [] {
    iloc::VenueOptions v;
    v.sessions = 1;
    v.duration_s = 600;
    return iloc::Simulate(iloc::MakeScenario("venue", 3, v), 3).sessions[0].imu;
  }();
  return imu;
}

void BM_StepDetector(benchmark::State& state) {
  const auto& imu = Imu();
  std::size_t steps = 0;
  for (auto _ : state) {
    iloc::StepDetector d;
    for (const auto& s : imu) steps += d.AddAccel(s.t_ns, s.accel_mps2);
    benchmark::DoNotOptimize(steps);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * imu.size()));
}
BENCHMARK(BM_StepDetector)->Unit(benchmark::kMillisecond);

void BM_OrientationEkf(benchmark::State& state) {
  const auto& imu = Imu();
  const iloc::MagneticReference ref = iloc::EstimateMagneticReference(imu);
  for (auto _ : state) {
    iloc::OrientationEkf ekf({}, ref);
    for (const auto& s : imu) ekf.Update(s);
    benchmark::DoNotOptimize(ekf.attitude());
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * imu.size()));
}
BENCHMARK(BM_OrientationEkf)->Unit(benchmark::kMillisecond);

void BM_AccelMagBaseline(benchmark::State& state) {
  const auto& imu = Imu();
  iloc::HeadingOptions o;
  o.source = iloc::HeadingSource::kAccelMag;
  for (auto _ : state) benchmark::DoNotOptimize(iloc::ComputeWalkingYaw(imu, o));
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * imu.size()));
}
BENCHMARK(BM_AccelMagBaseline)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
