// Session format throughput: reading and writing iloc.session/1, and the ILC
// importer on a real trace. Bytes/s are the file's bytes.

#include <benchmark/benchmark.h>

#include <filesystem>
#include <sstream>

#include "iloc/io/atomic_file.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/session_io.h"
#include "iloc/sim/scenarios.h"

#ifdef ILOC_BENCH_SIMDJSON
#include <simdjson.h>
#endif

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

#ifdef ILOC_BENCH_SIMDJSON
// What a simdjson (on-demand, iterate_many) session reader could reach at
// best: every record's fields into the structs, no checks, no messages.
// The bar for replacing the reader: at least 2x BM_ParseSession.
void BM_SimdjsonRecordsNoChecks(benchmark::State& state) {
  const std::string& text = LargeText();
  const simdjson::padded_string padded(text);
  simdjson::ondemand::parser parser;
  std::size_t imu_records = 0;
  for (std::size_t at = text.find("{\"k\":\"imu\""); at != std::string::npos;
       at = text.find("{\"k\":\"imu\"", at + 1)) {
    ++imu_records;
  }
  for (auto _ : state) {
    iloc::Session s;
    s.imu.reserve(imu_records);  // as ParseSession does
    simdjson::ondemand::document_stream docs = parser.iterate_many(padded);
    for (auto doc : docs) {
      simdjson::ondemand::object obj = doc.get_object();
      std::string_view kind;
      iloc::ImuSample imu;
      iloc::WifiScan scan;
      for (auto field : obj) {
        const std::string_view key = field.unescaped_key();
        if (key == "k") {
          kind = field.value().get_string();
        } else if (kind.empty()) {
          break;  // the header (its first key is not "k")
        } else if (key == "t_ns") {
          const std::int64_t t = field.value().get_int64();
          imu.t_ns = scan.t_ns = t;
        } else if (kind == "scan" && key == "readings") {
          for (auto r : field.value().get_array()) {
            iloc::WifiReading w;
            for (auto rf : r.get_object()) {
              const std::string_view rk = rf.unescaped_key();
              if (rk == "bssid") {
                w.bssid = std::string(std::string_view(rf.value().get_string()));
              } else if (rk == "rssi_dbm") {
                w.rssi_dbm = rf.value().get_double();
              } else if (rk == "freq_mhz") {
                w.freq_mhz = static_cast<int>(std::int64_t(rf.value().get_int64()));
              } else if (rk == "last_seen_t_ns") {
                w.last_seen_t_ns = rf.value().get_int64();
              }
            }
            scan.readings.push_back(std::move(w));
          }
        } else if (kind == "imu") {
          double v[4] = {0, 0, 0, 0};
          int n = 0;
          for (auto x : field.value().get_array()) {
            if (n < 4) v[n] = x.get_double();
            ++n;
          }
          if (key == "acc") imu.accel_mps2 = Eigen::Vector3d(v[0], v[1], v[2]);
          if (key == "gyr") imu.gyro_radps = Eigen::Vector3d(v[0], v[1], v[2]);
          if (key == "mag") imu.mag_ut = Eigen::Vector3d(v[0], v[1], v[2]);
        }
      }
      if (kind == "imu") s.imu.push_back(imu);
      if (kind == "scan") s.scans.push_back(std::move(scan));
    }
    benchmark::DoNotOptimize(s.imu.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
}
BENCHMARK(BM_SimdjsonRecordsNoChecks)->Unit(benchmark::kMillisecond);
#endif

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
