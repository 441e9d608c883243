// iloc simulate: writes simulated sessions and their ground truth.

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "option_flags.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/session_io.h"
#include "iloc/sim/scenarios.h"

namespace iloc::tools {
namespace {

namespace fs = std::filesystem;

// The venue's flags, bound to VenueOptions (its defaults and bounds);
// --imu-rate-hz applies to every scenario.
OptionFlags<VenueOptions> VenueFlags() {
  using O = VenueOptions;
  OptionFlags<O> f;
  f.Integer<int>(
      "sessions", "N", "venue: number of walkers/sessions", "sessions",
      [](O& o) -> int& { return o.sessions; }, 1, 10000);
  f.Integer<int>(
      "aps", "N", "venue: number of access points", "aps", [](O& o) -> int& { return o.aps; }, 1,
      65535);
  f.Number("duration-s", "S", "venue: length of each session (s, at most 7200)", "duration_s",
           [](O& o) -> double& { return o.duration_s; });
  f.Number("width-m", "M", "venue: floor width (m)", "width_m",
           [](O& o) -> double& { return o.width_m; });
  f.Number("height-m", "M", "venue: floor height (m)", "height_m",
           [](O& o) -> double& { return o.height_m; });
  f.Number("scan-interval-s", "S", "venue: mean WiFi scan interval (s)", "scan_interval_s",
           [](O& o) -> double& { return o.scan_interval_s; });
  f.Integer<int>(
      "moved-aps", "N", "venue: the first N APs moved (a later night of the same seed)",
      "moved_aps", [](O& o) -> int& { return o.moved_aps; }, 0, 65535);
  f.Number("move-m", "M", "venue: how far the moved APs moved (m)", "move_m",
           [](O& o) -> double& { return o.move_m; });
  f.Integer<int>(
      "removed-aps", "N", "venue: the last N APs removed", "removed_aps",
      [](O& o) -> int& { return o.removed_aps; }, 0, 65535);
  f.Integer<int>(
      "added-aps", "N", "venue: N new APs (BSSIDs after the last index) at places of their own",
      "added_aps", [](O& o) -> int& { return o.added_aps; }, 0, 65535);
  f.Integer<int>(
      "night", "N",
      "venue: night N of the same seed: its own walkers, routes and noise over the same "
      "building, APs and shadowing (the same phones with as many APs) (0: the seed's own)",
      "night", [](O& o) -> int& { return o.night; }, 0, 1000);
  return f;
}

OptionFlags<VenueOptions> ImuRateFlags() {
  OptionFlags<VenueOptions> f;
  f.Number("imu-rate-hz", "HZ", "IMU sample rate (Hz)", "imu_rate_hz",
           [](VenueOptions& o) -> double& { return o.imu_rate_hz; });
  return f;
}

int RunSimulate(const Args& args) {
  const std::string name = args.GetChoice("scenario", ScenarioNames());
  const auto seed =
      static_cast<std::uint64_t>(args.GetInt("seed", 0, std::numeric_limits<long long>::max()));
  if (name != "venue" && VenueFlags().AnyGiven(args)) {
    throw UsageError(
        "--sessions, --aps, --duration-s, --width-m, --height-m, "
        "--scan-interval-s, --moved-aps, --move-m, --removed-aps, --added-aps and --night "
        "apply to --scenario venue only");
  }
  VenueOptions venue;
  ImuRateFlags().Apply(args, &venue);
  VenueFlags().Apply(args, &venue, [](VenueOptions* v) {
    // A floor smaller than one corridor block (20 m) holds one block its size.
    v->corridor_spacing_m = std::min(v->corridor_spacing_m, std::min(v->width_m, v->height_m));
  });
  // The whole simulation is held in memory before it is written.
  const double samples = venue.sessions * venue.duration_s * venue.imu_rate_hz;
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
  };
  const VenueOptions defaults;
  for (FlagSpec& f : ImuRateFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : VenueFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  c.run = RunSimulate;
  return c;
}

}  // namespace iloc::tools
