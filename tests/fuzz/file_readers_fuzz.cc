// Fuzz target of the file readers that take a path (issue 18): an ILC trace,
// a map (map.json), an ILC floor plan's GeoJSON, a radio map, a ground-truth
// file, the Plaza range files, an Oxford step recording (a validation CSV and
// a recording folder) and the public WiFi sets (UJIIndoorLoc, SODIndoorLoc
// with its AP positions, Mannheim with its AP locations, Feng et al.), each
// read from the same bytes. Each must either read them or throw the documented error
// (iloc::ParseError, std::invalid_argument); a crash, a sanitizer report or
// any other exception is a bug. `make fuzz` runs it.

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "iloc/core/errors.h"
#include "iloc/io/floor_plan.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/map_io.h"
#include "iloc/io/oxford_reader.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/io/wifi_datasets.h"

namespace {

namespace fs = std::filesystem;

// A folder of this process's own, made once. It is in memory (/dev/shm)
// where the system has it: on ext4 each input's fifteen truncate-and-write
// cycles put a third of perf's samples in system calls (open 16 %, truncate
// 11 %, write-back 8.5 %) and ran 111 inputs/s, against 428 on tmpfs.
const fs::path& Work() {
  static const fs::path dir = [] {
    std::error_code ec;
    const fs::path base = fs::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0
                              ? fs::path("/dev/shm")
                              : fs::temp_directory_path();
    // libFuzzer ends with _Exit (no atexit), so each run first removes the
    // folders of runs that are gone: a live run holds a lock on its folder's
    // .lock (released by the kernel when it ends, however it ends).
    std::vector<fs::path> stale;
    for (const auto& entry : fs::directory_iterator(base, ec)) {
      if (entry.path().filename().string().rfind("iloc-fuzz-", 0) != 0) continue;
      const int fd = ::open((entry.path() / ".lock").c_str(), O_RDWR | O_CLOEXEC);
      if (fd >= 0 && ::flock(fd, LOCK_EX | LOCK_NB) == 0) stale.push_back(entry.path());
      if (fd >= 0) ::close(fd);
    }
    for (const fs::path& p : stale) fs::remove_all(p, ec);
    fs::path d = base / ("iloc-fuzz-" + std::to_string(getpid()));
    fs::create_directories(d);
    const int lock = ::open((d / ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600);
    if (lock < 0 || ::flock(lock, LOCK_EX) != 0) std::abort();  // kept open while the run lives
    return d;
  }();
  return dir;
}

void Write(const fs::path& p, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

template <typename F>
void Expect(F&& read) {
  try {
    read();
  } catch (const iloc::ParseError&) {
  } catch (const std::invalid_argument&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path trace = Work() / "trace.txt";
  Write(trace, data, size);
  Expect([&] { iloc::ReadIlcTrace(trace.string()); });
  iloc::IlcImportOptions skip;
  skip.skip_malformed = true;
  Expect([&] { iloc::ReadIlcTrace(trace.string(), skip); });
  const fs::path map = Work() / "map.json";
  Write(map, data, size);
  Expect([&] { iloc::ReadLandmarkMap(map.string()); });
  const fs::path plan = Work() / "plan";
  fs::create_directories(plan);
  Write(plan / "geojson_map.json", data, size);
  static const char kInfo[] = "{\"map_info\": {\"width\": 100, \"height\": 60}}";
  Write(plan / "floor_info.json", reinterpret_cast<const std::uint8_t*>(kInfo), sizeof kInfo - 1);
  Expect([&] { iloc::ReadIlcFloorPlan(plan.string()); });
  const fs::path radio = Work() / "radio_map.json";
  Write(radio, data, size);
  Expect([&] { iloc::ReadRadioMapFile(radio.string()); });
  const fs::path truth = Work() / "truth.json";
  Write(truth, data, size);
  Expect([&] { iloc::ReadGroundTruth(truth.string()); });
  // Plaza: PREFIX_DR/_TD/_GT/_TL.txt, each these bytes.
  const fs::path plaza = Work() / "plaza";
  for (const char* suffix : {"_DR.txt", "_TD.txt", "_GT.txt", "_TL.txt"}) {
    Write(plaza.string() + suffix, data, size);
  }
  Expect([&] { iloc::ReadPlaza(plaza.string()); });
  const fs::path oxford = Work() / "oxford.csv";
  Write(oxford, data, size);
  Expect([&] { iloc::ReadOxfordRecording(oxford.string()); });
  const fs::path recording = Work() / "recording";
  fs::create_directories(recording);
  Write(recording / "accelerometer.csv", data, size);
  Write(recording / "stepcounter.csv", data, size);
  Expect([&] { iloc::ReadOxfordRecording(recording.string()); });
  const fs::path csv = Work() / "wifi.csv";
  Write(csv, data, size);
  Expect([&] { iloc::ReadUjiIndoorLoc(csv.string()); });
  Expect([&] { iloc::ReadSodIndoorLoc(csv.string()); });
  Expect([&] { iloc::ReadSodIndoorLoc(csv.string(), csv.string(), "CETC331"); });
  Expect([&] { iloc::ReadMannheim(csv.string()); });
  Expect([&] { iloc::ReadMannheim(csv.string(), csv.string()); });
  const fs::path feng = Work() / "office_feng.csv";
  Write(feng, data, size);
  Expect([&] { iloc::ReadFeng(feng.string()); });
  Expect([&] { iloc::ReadFeng(feng.string(), csv.string()); });
  return 0;
}
