// Session format throughput: reading and writing iloc.session/1, and the ILC
// importer on a real trace. Bytes/s are the file's bytes.

#include <benchmark/benchmark.h>

#include <filesystem>
#include <sstream>

#include "iloc/io/atomic_file.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/session_io.h"
#include "iloc/sim/scenarios.h"

namespace {

// One long simulated walk: 30 min at 50 Hz (90k IMU records) with scans.
const iloc::Session& LargeSession() {
  static const iloc::Session session = [] {
    iloc::VenueOptions v;
    v.sessions = 1;
    v.aps = 60;
    v.duration_s = 1800;
    v.width_m = 200;
    v.height_m = 120;
    return iloc::Simulate(iloc::MakeScenario("venue", 1, v), 1).sessions[0];
  }();
  return session;
}

const std::string& LargeText() {
  static const std::string text = [] {
    std::ostringstream out;
    iloc::WriteSession(out, LargeSession());
    return out.str();
  }();
  return text;
}

void BM_ParseSession(benchmark::State& state) {
  const std::string& text = LargeText();
  for (auto _ : state) {
    iloc::Session s = iloc::ParseSession(text, "bench");
    benchmark::DoNotOptimize(s.imu.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
  state.counters["file_MB"] = static_cast<double>(text.size()) / 1e6;
  state.counters["records"] = static_cast<double>(
      LargeSession().imu.size() + LargeSession().scans.size() + LargeSession().marks.size());
}
BENCHMARK(BM_ParseSession)->Unit(benchmark::kMillisecond);

void BM_ReadSessionFromDisk(benchmark::State& state) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "iloc_bench.session.jsonl").string();
  iloc::WriteSession(path, LargeSession());
  const auto bytes = std::filesystem::file_size(path);
  for (auto _ : state) {
    iloc::Session s = iloc::ReadSession(path);
    benchmark::DoNotOptimize(s.imu.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes));
  std::filesystem::remove(path);
}
BENCHMARK(BM_ReadSessionFromDisk)->Unit(benchmark::kMillisecond);

void BM_WriteSession(benchmark::State& state) {
  const iloc::Session& s = LargeSession();
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::ostringstream out;
    iloc::WriteSession(out, s);
    bytes = out.str().size();
    benchmark::DoNotOptimize(bytes);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_WriteSession)->Unit(benchmark::kMillisecond);

void BM_ImportIlcTrace(benchmark::State& state) {
  const std::string trace = std::string(ILOC_SHARED_DATA_DIR) +
                            "/ilc/site2/F3/path_data_files/5dd38fff44333f00067aa387.txt";
  if (!std::filesystem::exists(trace)) {
    state.SkipWithError("../shared/data/ilc is missing");
    return;
  }
  const auto bytes = std::filesystem::file_size(trace);
  for (auto _ : state) {
    iloc::Session s = iloc::ReadIlcTrace(trace);
    benchmark::DoNotOptimize(s.imu.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_ImportIlcTrace)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
