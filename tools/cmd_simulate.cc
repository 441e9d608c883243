// iloc simulate: writes simulated sessions and their ground truth.

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/session_io.h"
#include "iloc/sim/scenarios.h"

namespace iloc::tools {
namespace {

namespace fs = std::filesystem;

int RunSimulate(const Args& args) {
  const std::string name = args.GetChoice("scenario", ScenarioNames());
  const auto seed =
      static_cast<std::uint64_t>(args.GetInt("seed", 0, std::numeric_limits<long long>::max()));
  VenueOptions venue;
  venue.sessions = static_cast<int>(args.GetInt("sessions", 1, 10000));
  venue.aps = static_cast<int>(args.GetInt("aps", 1, 65535));
  venue.duration_s = args.GetDouble("duration-s", 10, 7200);
  venue.width_m = args.GetDouble("width-m", 10, 1e4);
  venue.height_m = args.GetDouble("height-m", 10, 1e4);
  // A floor smaller than one corridor block (20 m) holds one block its size.
  venue.corridor_spacing_m =
      std::min(venue.corridor_spacing_m, std::min(venue.width_m, venue.height_m));
  venue.imu_rate_hz = args.GetDouble("imu-rate-hz", 1, 1000);
  venue.scan_interval_s = args.GetDouble("scan-interval-s", 0.1, 600);
  venue.moved_aps = static_cast<int>(args.GetInt("moved-aps", 0, 65535));
  venue.move_m = args.GetDouble("move-m", 0, 1e4);
  venue.removed_aps = static_cast<int>(args.GetInt("removed-aps", 0, 65535));
  const bool venue_flags_given =
      args.Has("sessions") || args.Has("aps") || args.Has("duration-s") || args.Has("width-m") ||
      args.Has("height-m") || args.Has("scan-interval-s") || args.Has("moved-aps") ||
      args.Has("removed-aps") || args.Has("move-m");
  if (name != "venue" && venue_flags_given) {
    throw UsageError(
        "--sessions, --aps, --duration-s, --width-m, --height-m, "
        "--scan-interval-s, --moved-aps, --move-m and --removed-aps apply to "
        "--scenario venue only");
  }
  // The whole simulation is held in memory before it is written.
  const double samples = venue.sessions * venue.duration_s * args.GetDouble("imu-rate-hz", 1, 1000);
  if (name == "venue" && samples > 5e7) {
    throw UsageError("--sessions x --duration-s x --imu-rate-hz = " + std::to_string(samples) +
                     " IMU samples; more than 5e7 do not fit in memory (write fewer, longer "
                     "runs in several calls)");
  }
  Scenario scenario = MakeScenario(name, seed, venue);
  if (args.Has("imu-rate-hz")) scenario.imu.rate_hz = venue.imu_rate_hz;

  const std::string out_dir = args.Get("out");
  EnsureDirectory(out_dir);
  const Simulation sim = Simulate(scenario, seed);
  nlohmann::json files = nlohmann::json::array();
  std::size_t imu = 0, scans = 0, readings = 0, marks = 0;
  for (const Session& s : sim.sessions) {
    const std::string path = (fs::path(out_dir) / (s.id + kSessionSuffix)).string();
    WriteSession(path, s);
    files.push_back(path);
    imu += s.imu.size();
    scans += s.scans.size();
    readings += s.NumReadings();
    marks += s.marks.size();
  }
  const std::string truth_path = (fs::path(out_dir) / "truth.json").string();
  WriteGroundTruth(truth_path, sim.truth);
  std::size_t steps = 0;
  for (const SessionTruth& t : sim.truth.sessions) steps += t.step_t_ns.size();

  if (args.Flag("json")) {
    PrintJson({{"scenario", name},
               {"seed", seed},
               {"sessions", sim.sessions.size()},
               {"aps", sim.truth.aps.size()},
               {"imu_samples", imu},
               {"scans", scans},
               {"readings", readings},
               {"marks", marks},
               {"steps", steps},
               {"truth", truth_path},
               {"files", files}});
  } else {
    std::cout << "simulated '" << name << "' (seed " << seed << ") into " << out_dir << ": "
              << sim.sessions.size() << " session(s), " << sim.truth.aps.size() << " APs, " << imu
              << " imu samples, " << scans << " scans, " << readings << " readings, " << marks
              << " marks, " << steps << " true steps; truth in " << truth_path << "\n";
  }
  return 0;
}

}  // namespace

Command MakeSimulateCommand() {
  const VenueOptions v;
  Command c;
  c.name = "simulate";
  c.summary = "write simulated sessions and their ground truth from a seed";
  c.usage =
      "Scenarios (docs/simulator.md): thesis-sim (thesis Fig. 4.13), attic\n"
      "(fingerprint survey, 212 points x 4 scans), corridor (3 walkers on the\n"
      "thesis's L-shaped corridor), venue (a grid of corridors sized by the\n"
      "flags). Writes OUT/<session>.session.jsonl and OUT/truth.json\n"
      "(iloc.truth/1). The same scenario and seed give the same files.";
  c.flags = {
      {"scenario", "NAME", "thesis-sim|attic|corridor|venue", "", true},
      {"seed", "N", "random seed", "1"},
      {"out", "DIR", "output directory (created if missing)", "", true},
      {"imu-rate-hz", "HZ", "IMU sample rate (Hz)", "50"},
      {"sessions", "N", "venue: number of walkers/sessions", std::to_string(v.sessions)},
      {"aps", "N", "venue: number of access points", std::to_string(v.aps)},
      {"duration-s", "S", "venue: length of each session (s, at most 7200)", "180"},
      {"width-m", "M", "venue: floor width (m)", "120"},
      {"height-m", "M", "venue: floor height (m)", "80"},
      {"scan-interval-s", "S", "venue: mean WiFi scan interval (s)", "3"},
      {"moved-aps", "N", "venue: the first N APs moved (a later night of the same seed)", "0"},
      {"move-m", "M", "venue: how far the moved APs moved (m)", "8"},
      {"removed-aps", "N", "venue: the last N APs removed", "0"},
  };
  c.run = RunSimulate;
  return c;
}

}  // namespace iloc::tools
