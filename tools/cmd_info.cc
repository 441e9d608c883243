// iloc info: a summary of session files.

#include <cstdio>
#include <iostream>
#include <set>

#include "commands.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {
namespace {

int RunInfo(const Args& args) {
  const std::string reads_ilc = "iloc import --format ilc";
  const std::vector<std::string> files = CollectSessionFiles(args.GetAll("input"), reads_ilc);
  nlohmann::json rows = nlohmann::json::array();
  std::set<std::string> all_bssids;
  std::size_t imu = 0, scans = 0, readings = 0, marks = 0;
  double seconds = 0;
  const bool json = args.Flag("json");
  if (!json) {
    std::printf("%-28s %-14s %-6s %8s %8s %7s %6s %9s %5s %6s\n", "session", "device", "floor",
                "dur_s", "imu", "imu_hz", "scans", "readings", "aps", "marks");
  }
  for (const std::string& file : files) {
    const Session s = ReadSessionFile(file, reads_ilc);
    std::set<std::string> bssids;
    for (const WifiScan& scan : s.scans) {
      for (const WifiReading& r : scan.readings) bssids.insert(r.bssid);
    }
    all_bssids.insert(bssids.begin(), bssids.end());
    const double dur = NsToSeconds(s.EndTime() - s.StartTime());
    // From the median interval: a gap or a clock jump does not hide it.
    const double imu_hz = ImuRateHz(s);
    imu += s.imu.size();
    scans += s.scans.size();
    readings += s.NumReadings();
    marks += s.marks.size();
    seconds += dur;
    rows.push_back({{"file", file},
                    {"id", s.id},
                    {"device", s.device.id},
                    {"floor", s.floor},
                    {"duration_s", dur},
                    {"imu_samples", s.imu.size()},
                    {"imu_rate_hz", imu_hz},
                    {"scans", s.scans.size()},
                    {"readings", s.NumReadings()},
                    {"aps", bssids.size()},
                    {"marks", s.marks.size()}});
    if (!json) {
      std::printf("%-28.28s %-14.14s %-6.6s %8.1f %8zu %7.1f %6zu %9zu %5zu %6zu\n", s.id.c_str(),
                  s.device.id.c_str(), s.floor.c_str(), dur, s.imu.size(), imu_hz, s.scans.size(),
                  s.NumReadings(), bssids.size(), s.marks.size());
    }
  }
  if (json) {
    PrintJson({{"sessions", files.size()},
               {"duration_s", seconds},
               {"imu_samples", imu},
               {"scans", scans},
               {"readings", readings},
               {"aps", all_bssids.size()},
               {"marks", marks},
               {"per_session", rows}});
  } else {
    std::printf(
        "%zu session(s), %.1f s, %zu imu samples, %zu scans, %zu "
        "readings of %zu distinct APs, %zu marks\n",
        files.size(), seconds, imu, scans, readings, all_bssids.size(), marks);
  }
  return 0;
}

}  // namespace

Command MakeInfoCommand() {
  Command c;
  c.name = "info";
  c.summary = "summarise session files (durations, rates, scans, APs, marks)";
  c.usage = "Reads and validates each session file and prints one row each.";
  c.flags = {{"input", "PATH", "session file(s) or directories", "", true, true}};
  c.run = RunInfo;
  return c;
}

}  // namespace iloc::tools
