// The iloc command as a user runs it: exit codes, outputs, messages.

#include <sys/stat.h>
#include <sys/file.h>
#include <sys/sysmacros.h>
#include <fcntl.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <random>
#include <regex>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <limits>
#include <string>
#include <vector>
#include <nlohmann/json.hpp>

#include "iloc/io/floor_plan.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/map_io.h"
#include "iloc/io/session_io.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/io/csv.h"
#include "iloc/solvers/refine.h"
#include "iloc/solvers/session_tracker.h"
#include "iloc/solvers/track_builder.h"
#include "test_util.h"

namespace iloc {
namespace {

struct Result {
  int code;
  std::string out;
  std::string err;
};

Result Iloc(const std::string& args, const testing::TempDir& dir) {
  const std::string err_file = dir.File("stderr.txt");
  int code = 0;
  const std::string out =
      testing::Run(std::string(ILOC_BINARY) + " " + args + " 2>" + err_file, &code);
  return {code, out, testing::ReadText(err_file)};
}

// Writes session file `walk` (a bundled corridor walk, whose header names
// floor F1) to `out` as recorded on `floor`; false if its header names none.
// An ILC floor plan folder DIR/name whose one walkable polygon covers the
// bundled corridor's walks (x -70..20 m, y -10..40 m), its feature naming
// `floor` (none when empty). Returns the folder.
std::string WriteCorridorPlan(const testing::TempDir& dir, const std::string& name,
                              const std::string& floor) {
  std::filesystem::create_directories(dir.File(name));
  testing::WriteText(dir.File(name + "/geojson_map.json"),
                     "{\"type\":\"FeatureCollection\",\"features\":[{\"type\":\"Feature\","
                     "\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[-70,-10],[20,-10],"
                     "[20,40],[-70,40],[-70,-10]]]},\"properties\":{" +
                         (floor.empty() ? "" : "\"floor\":\"" + floor + "\"") + "}}]}");
  testing::WriteText(dir.File(name + "/floor_info.json"),
                     "{\"map_info\": {\"width\": 90, \"height\": 50}}");
  return dir.File(name);
}

bool WriteWalkOnFloor(const std::string& walk, const std::string& floor, const std::string& out) {
  std::string text = testing::ReadText(walk);
  const std::string f1 = "\"floor\":\"F1\"";
  const std::size_t at = text.find(f1);
  if (at == std::string::npos) return false;
  text.replace(at, f1.size(), "\"floor\":\"" + floor + "\"");
  testing::WriteText(out, text);
  return true;
}

TEST(Cli, HelpListsCommandsAndUnknownCommandFails) {
  testing::TempDir dir("help");
  Result r = Iloc("help", dir);
  EXPECT_EQ(r.code, 0);
  for (const char* c : {"import", "validate", "simulate", "info"}) {
    EXPECT_NE(r.out.find(c), std::string::npos) << c;
  }
  r = Iloc("simulate --help", dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--scenario NAME"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("[default: 50]"), std::string::npos) << r.out;
  r = Iloc("frobnicate", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("unknown command 'frobnicate'"), std::string::npos);
  EXPECT_EQ(Iloc("", dir).code, 1);
}

TEST(Cli, BadFlagsExitOneWithAReason) {
  testing::TempDir dir("flags");
  Result r = Iloc("import --format ilc --out x --bogus 1", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("unknown flag --bogus"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(see iloc import --help)"), std::string::npos) << r.err;  // nothing near
  // A session given to track without --format (plaza, a file prefix): said.
  r = Iloc("track --method dr --input " + dir.File("walk.session.jsonl"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("walk.session.jsonl: a session file: --format session reads it"),
            std::string::npos)
      << r.err;
  // A misspelt or cut flag: the nearest named, in a file of options too.
  for (const auto& [typed, meant] : std::vector<std::pair<std::string, std::string>>{
           {"--ancors first", "(did you mean --anchors? see iloc build-map --help)"},
           {"--rssi-sigma 8", "(did you mean --rssi-sigma-db? "},
           {"--floorplan x", "(did you mean --floor-plan? "}}) {
    r = Iloc("build-map --input x --out y " + typed, dir);
    EXPECT_EQ(r.code, 1) << typed;
    EXPECT_NE(r.err.find(meant), std::string::npos) << r.err;
  }
  r = Iloc("import --format csv --input a --out b", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--format: 'csv' is not one of ilc"), std::string::npos) << r.err;
  r = Iloc("simulate --scenario corridor --out " + dir.File("o") + " --seed -3", dir);
  EXPECT_EQ(r.code, 1);
  // A venue floor smaller than a corridor block (but within the flags'
  // bounds) is one block its size, not an error.
  r = Iloc(
      "simulate --scenario venue --width-m 15 --height-m 12 --sessions 1 --aps 4 "
      "--duration-s 30 --quiet --out " +
          dir.File("small"),
      dir);
  EXPECT_EQ(r.code, 0) << r.err;
  r = Iloc("simulate --scenario corridor --aps 5 --out " + dir.File("o"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--scenario venue only"), std::string::npos) << r.err;
  // The bounds are VenueOptions', named by the flag.
  r = Iloc("simulate --scenario venue --width-m 5 --out " + dir.File("o"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--width-m 5: width_m must be within [10, 1e4]"), std::string::npos)
      << r.err;
  r = Iloc("simulate --scenario thesis-sim --imu-rate-hz 5000 --out " + dir.File("o"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--imu-rate-hz 5000: imu_rate_hz"), std::string::npos) << r.err;
  r = Iloc("validate", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("missing required flag --input"), std::string::npos) << r.err;
  // An RSSI sigma beyond what a map may record for refine (1000 dB: the
  // WiFi ignored) is refused by name, and no folder is made.
  const std::string corridor = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  r = Iloc("build-map --input " + corridor + " --out " + dir.File("wide") + " --rssi-sigma-db 5000",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--rssi-sigma-db 5000: rssi_sigma_db must be within [0.1, 1000] dB"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("wide")));
}

TEST(Cli, SimulateThenValidateThenInfo) {
  testing::TempDir dir("sim");
  const std::string out = dir.File("corridor");
  Result r = Iloc("simulate --scenario corridor --seed 3 --out " + out + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sessions"], 3);
  EXPECT_EQ(j["aps"], 12);
  EXPECT_EQ(j["marks"], 69);
  EXPECT_TRUE(std::filesystem::exists(out + "/truth.json"));

  r = Iloc("validate --input " + out, dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("corridor-walker-2.session.jsonl: ok"), std::string::npos);

  r = Iloc("info --input " + out + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["sessions"], 3);
  EXPECT_EQ(info["aps"], 12);
  EXPECT_EQ(info["marks"], 69);

  // A corrupted file: validate exits 1 naming file and line, never crashes.
  const std::string file = out + "/corridor-walker-1.session.jsonl";
  std::string text = testing::ReadText(file);
  const std::size_t third_line = text.find('\n', text.find('\n') + 1) + 1;
  text.insert(third_line, "{\"k\":\"imu\",\"t_ns\":\"later\"}\n");
  testing::WriteText(file, text);
  r = Iloc("validate --input " + file, dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(file + ":3: field 't_ns'"), std::string::npos) << r.err;
}

// A session that passes every format rule but whose clock jumps ten days
// halfway (issue 18): validate and import say so (exit 0), and info's IMU
// rate is not 0 Hz. The untouched session gets no warning.
TEST(Cli, ValidateWarnsOfATimeJumpAndInfoKeepsTheImuRate) {
  testing::TempDir dir("jump");
  const std::string src =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  Result r = Iloc("validate --input " + src + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out)["files"][0]["warnings"].empty());
  // Every record after the middle line ten days later (the order is kept).
  std::istringstream in(testing::ReadText(src));
  std::string line, text;
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (i > lines.size() / 2 && lines[i].find("\"t_ns\":") != std::string::npos) {
      nlohmann::json j = nlohmann::json::parse(lines[i]);
      j["t_ns"] = j["t_ns"].get<std::int64_t>() + 864000LL * 1000000000LL;
      lines[i] = j.dump();
    }
    text += lines[i] + "\n";
  }
  const std::string file = dir.File("jump.session.jsonl");
  testing::WriteText(file, text);
  r = Iloc("validate --input " + file + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json w = nlohmann::json::parse(r.out)["files"][0]["warnings"];
  ASSERT_EQ(w.size(), 2u) << w;
  EXPECT_NE(w[0].get<std::string>().find("imu: a gap of 864000.0 s"), std::string::npos) << w;
  EXPECT_NE(w[1].get<std::string>().find("scans: a gap of"), std::string::npos) << w;
  EXPECT_NE(r.err.find(file + ": warning: imu: a gap"), std::string::npos) << r.err;
  r = Iloc("info --input " + file + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const double hz = nlohmann::json::parse(r.out)["per_session"][0]["imu_rate_hz"].get<double>();
  EXPECT_NEAR(hz, 25.0, 0.5);  // the corridor's IMU rate; 0.0035 Hz over the span
  // Every command that reads it says so too (build-map did not).
  r = Iloc("build-map --input " + file + " --out " + dir.File("m") + " --quiet", dir);
  EXPECT_NE(r.err.find("iloc: warning: " + file + ": imu: a gap of 864000.0 s"), std::string::npos)
      << r.err;
}

// One home for the defaults (issue 17): track with every flag left out is
// the library's SessionTracker with SessionTrackerOptions{}; a flag that
// does not apply to the run is said, not silently taken.
TEST(Cli, TrackWithItsDefaultsIsTheLibrarysSessionTracker) {
  testing::TempDir dir("track_defaults");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // Multi-user EKF with no flag (and with only the landmarks' sigma bound
  // lifted, so the corridor's landmarks are placed and every other default
  // acts): SessionTrackerOptions{} over the three walkers in the order the
  // folder is read.
  auto compare = [&](const std::string& extra, const SessionTrackerOptions& o,
                     std::vector<SessionTrack>* lib) {
    Result r =
        Iloc("track --method multi-user-ekf --format session --input " + data + " --out " +
                 dir.File("t.csv") + " --save-map " + dir.File("m.json") + " --quiet" + extra,
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const CsvTable cli = ReadCsvTable(dir.File("t.csv"));
    SessionTracker tracker(o, nullptr, nullptr);
    for (const char* w : {"1", "2", "3"}) {
      lib->push_back(tracker.Track(
          ReadSession(data + "/corridor-walker-" + std::string(w) + ".session.jsonl")));
    }
    ASSERT_GT(cli.rows.size(), 100u);
    std::size_t row = 0;
    double gap = 0;
    for (const SessionTrack& t : *lib) {
      for (std::size_t k = 0; k < t.t_ns.size(); ++k, ++row) {
        ASSERT_LT(row, cli.rows.size());
        EXPECT_EQ(cli.rows[row][0], t.session_id);
        gap = std::max(gap, std::abs(cli.Number(row, cli.Column("x_m")) - t.xy_m[k].x()));
        gap = std::max(gap, std::abs(cli.Number(row, cli.Column("y_m")) - t.xy_m[k].y()));
        gap = std::max(gap, std::abs(cli.Number(row, cli.Column("sigma_x_m")) -
                                     std::sqrt(t.covariance[k](0, 0))));
        gap = std::max(gap, std::abs(cli.Number(row, cli.Column("sigma_y_m")) -
                                     std::sqrt(t.covariance[k](1, 1))));
      }
    }
    EXPECT_EQ(row, cli.rows.size());
    EXPECT_LE(gap, 0.0005 + 1e-9);  // the CSV's rounding
    const LandmarkMap saved = ReadLandmarkMap(dir.File("m.json"));
    const LandmarkMap made = tracker.MadeMap();
    ASSERT_EQ(saved.aps.size(), made.aps.size());
    for (const MapAp& ap : made.aps) {
      const MapAp* s = saved.Find(ap.id);
      ASSERT_NE(s, nullptr) << ap.id;
      EXPECT_LT((s->xy_m - ap.xy_m).norm(), 1e-6) << ap.id;
      EXPECT_NEAR(s->path_loss.a_dbm, ap.path_loss.a_dbm, 1e-6) << ap.id;
    }
    EXPECT_EQ(saved.device_offsets_db.size(), made.device_offsets_db.size());
  };
  SessionTrackerOptions o;
  o.method = TrackMethod::kMultiUserEkf;
  std::vector<SessionTrack> lib, placing;
  compare("", o, &lib);
  // Both placement bounds lifted, so that the corridor's walks place
  // landmarks (they pass their APs along one line: a mirror on either side).
  o.filter.init.max_sigma_fraction = std::numeric_limits<double>::infinity();
  o.filter.init.min_likelihood_share = 0;
  compare(" --init-max-sigma-fraction none --init-min-likelihood-share 0", o, &placing);
  std::size_t placed = 0;
  for (const SessionTrack& t : placing) placed += t.landmarks_placed;
  EXPECT_GT(placed, 0u);
  Result r;
  // Flags that do not apply to the run are said: the plan's sigma without a
  // plan, the power's prior without it.
  for (const std::string& extra :
       {std::string(" --method ekf-slam --walkable-sigma-m 2"),
        std::string(" --method ekf-slam --ekf-walkable-sigma-m 2"),
        std::string(" --method dr --scan-weight 3"),
        std::string(" --method dr --landmark-check-window 5"),
        std::string(" --method ekf-slam --landmark-power off --landmark-power-sigma-db 3"),
        // The dead reckoning reads no WiFi and no map; the particles have
        // none of the EKF's settings.
        std::string(" --method dr --rssi-sigma-db 3"),
        std::string(" --method dr --min-rssi-dbm -80"), std::string(" --method dr --gate 4"),
        std::string(" --method dr --map " + dir.File("m.json")),
        std::string(" --method ekf-slam --scan-update grid"),
        std::string(" --method particle --map " + dir.File("m.json") + " --gate 4"),
        std::string(" --method particle --map " + dir.File("m.json") +
                    " --odometry-scale-sigma 0.1")}) {
    r = Iloc("track --format session --input " + data + "/corridor-walker-1.session.jsonl" + extra,
             dir);
    EXPECT_EQ(r.code, 0) << extra << r.err;
    const std::string flag = extra.substr(extra.rfind("--"), extra.rfind(' ') - extra.rfind("--"));
    EXPECT_NE(r.err.find(flag + " does not apply here"), std::string::npos) << extra << r.err;
  }
  // Where a flag does not apply, its value is still checked: a typo is a
  // typo (exit 1, the flag named), not a warning; so is asking for what the
  // run contradicts (a device offset on ranges).
  for (const std::string& extra :
       {std::string(" --method ekf-slam --loaded-max-sigma-fraction abc"),
        std::string(" --method ekf-slam --measurement range --rssi-offset on"),
        std::string(" --method dr --rssi-sigma-db -3"), std::string(" --method dr --gate x"),
        std::string(" --method particle --map " + dir.File("m.json") +
                    " --ekf-heading-bias-sigma-deg -1"),
        std::string(" --method ekf-slam --particles 0")}) {
    r = Iloc("track --format session --input " + data + "/corridor-walker-1.session.jsonl" + extra,
             dir);
    EXPECT_EQ(r.code, 1) << extra << r.err;
    const std::string flag = extra.substr(extra.rfind("--"), extra.rfind(' ') - extra.rfind("--"));
    EXPECT_NE(r.err.find(flag), std::string::npos) << extra << r.err;
    EXPECT_EQ(r.err.find("does not apply"), std::string::npos) << extra << r.err;
  }
  // A bound without an upper end names none (an "inf" typed would be refused).
  r = Iloc("track --format session --input " + data +
               "/corridor-walker-1.session.jsonl --method multi-user-ekf "
               "--loaded-max-sigma-fraction 0.005",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("must be at least 0.01"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("inf"), std::string::npos) << r.err;
  // And flags that act are taken, without a word: the dead reckoning's noise
  // widens its covariance; the particles read the readings with a map.
  const std::string walk1 = data + "/corridor-walker-1.session.jsonl";
  const std::string truth = " --truth " + data + "/truth.json";
  r = Iloc("track --method dr --format session --input " + walk1 + truth + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json one = nlohmann::json::parse(r.out);
  const double dr_sigma = one["final_sigma_x_m"].get<double>();
  // One session: its fields at the top level and the same per_session as
  // with many.
  ASSERT_EQ(one["per_session"].size(), 1u) << one;
  EXPECT_EQ(one["per_session"][0]["final_sigma_x_m"], one["final_sigma_x_m"]);
  EXPECT_EQ(one["sessions"], 1);
  EXPECT_EQ(one["session"], "corridor-walker-1") << one;
  r = Iloc("track --method dr --format session --input " + walk1 + truth +
               " --json --heading-sigma-per-m 0.1 --odometry-scale-sigma 0.3",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("does not apply"), std::string::npos) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["final_sigma_x_m"].get<double>(), dr_sigma + 0.1);
  r = Iloc("track --method particle --format session --input " + walk1 + " --map " +
               dir.File("m.json") + " --json --min-rssi-dbm -70 --rssi-sigma-db 9",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("does not apply"), std::string::npos) << r.err;
  // Out of its range, a flag is refused by name.
  r = Iloc(
      "track --method ekf-slam --format session --input " + data + " --odometry-scale-sigma 1e200",
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--odometry-scale-sigma 1e200: filter.odometry_scale_sigma must be within"),
            std::string::npos)
      << r.err;
  // So the comparison can fail: other settings move the path.
  o.scan_weight = 0;
  SessionTracker other(o, nullptr, nullptr);
  const SessionTrack moved = other.Track(ReadSession(data + "/corridor-walker-1.session.jsonl"));
  EXPECT_GT((moved.xy_m.back() - placing[0].xy_m.back()).norm(), 0.001);
  EXPECT_GT((placing[0].xy_m.back() - lib[0].xy_m.back()).norm(), 0.001);
}

// One home for the defaults (issue 17): build-map with every flag left out
// builds the map a library caller gets from TrackFromSession and BuildMap
// with default options (the command's model choices, which the library
// leaves to its caller, off). The help shows those defaults. Before, the
// command's heading sigma (4.6 deg) and heading-bias prior (11.5 deg) were
// not the library's (0.08 rad, 0.2 rad), nor its threads (2 against 1).
TEST(Cli, BuildMapWithItsDefaultsIsTheLibrarysBuildMap) {
  testing::TempDir dir("defaults");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // No flag: the command's defaults are BuildMapDefaults() (the heading
  // drift chosen by held-out readings on this data).
  Result r = Iloc("build-map --input " + data + " --out " + dir.File("m") + " --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const LandmarkMap cli = ReadLandmarkMap(dir.File("m/map.json"));
  std::vector<Track> tracks;
  for (const char* w : {"1", "2", "3"}) {
    tracks.push_back(TrackFromSession(
        ReadSession(data + "/corridor-walker-" + std::string(w) + ".session.jsonl")));
  }
  const MapBuildResult lib = BuildMap(tracks, BuildMapDefaults());
  ASSERT_FALSE(lib.summary.models.empty());  // the drift's choice ran
  // ... in solves of its own, which the summary counts beside the map's.
  const nlohmann::json summary =
      nlohmann::json::parse(testing::ReadText(dir.File("m/summary.json")));
  EXPECT_GE(summary["solves"].get<int>(), 5) << summary["solves"];  // 2 x 2 folds, the map
  EXPECT_GT(summary["iterations_all_solves"].get<int>(), summary["iterations"].get<int>());
  // So the comparison can fail: the model the choice refused builds
  // another map. (Since the odometry carries each session's measured
  // heading error the choice is off here, z 1.2, was on at z 3.9: the
  // struct's plain defaults, which do not choose, build this map too.)
  MapBuilderOptions drifting;
  drifting.heading_drift_sigma_rad_per_sqrt_m =
      BuildMapDefaults().auto_heading_drift_sigma_rad_per_sqrt_m;
  ASSERT_EQ(summary["models"][0]["model"], "heading_drift");
  ASSERT_EQ(summary["models"][0]["chosen"], "off");
  const MapBuildResult plain = BuildMap(tracks, drifting);
  double moved = 0;
  for (const MapAp& ap : plain.map.aps) {
    if (const MapAp* c = cli.Find(ap.id)) moved = std::max(moved, (c->xy_m - ap.xy_m).norm());
  }
  EXPECT_GT(moved, 1e-3);
  ASSERT_TRUE(lib.summary.IsSolutionUsable()) << lib.summary.message;
  ASSERT_EQ(cli.aps.size(), lib.map.aps.size());
  for (const MapAp& ap : lib.map.aps) {
    const MapAp* c = cli.Find(ap.id);
    ASSERT_NE(c, nullptr) << ap.id;
    EXPECT_LT((c->xy_m - ap.xy_m).norm(), 1e-6) << ap.id;
    EXPECT_NEAR(c->path_loss.a_dbm, ap.path_loss.a_dbm, 1e-6) << ap.id;
  }
  // The help's defaults are the structs'.
  r = Iloc("build-map --help", dir);
  ASSERT_EQ(r.code, 0);
  const std::string help = r.out + r.err;
  for (const char* shown :
       {"--threads N", "--heading-sigma-deg DEG", "--heading-bias-sigma-deg DEG"}) {
    EXPECT_NE(help.find(shown), std::string::npos) << shown;
  }
  auto default_of = [&](const std::string& flag) {
    const std::size_t at = help.find("\n  --" + flag + " ");  // its own line
    if (at == std::string::npos) return std::string();
    const std::size_t d = help.find("[default: ", at);
    const std::size_t e = help.find(']', d);
    return d == std::string::npos ? std::string() : help.substr(d + 10, e - d - 10);
  };
  EXPECT_EQ(default_of("threads"), std::to_string(MapBuilderOptions{}.threads));
  EXPECT_EQ(default_of("heading-sigma-deg"), "4.6");
  EXPECT_NEAR(TrackFromSessionOptions{}.heading_sigma_radians * 180 / 3.14159265358979323846, 4.6,
              1e-12);
  EXPECT_NEAR(MapBuilderOptions{}.heading_bias_sigma_radians * 180 / 3.14159265358979323846,
              std::stod(default_of("heading-bias-sigma-deg")), 1e-9);
  EXPECT_EQ(default_of("heading-drift"), "auto");
  EXPECT_EQ(default_of("refine-weight"), "auto");
  // refine's defaults are RefineSolverDefaults()'s, shown by its --help.
  r = Iloc("refine --help", dir);
  ASSERT_EQ(r.code, 0);
  const std::string refine_help = r.out + r.err;
  auto refine_default = [&](const std::string& flag) {
    const std::size_t at = refine_help.find("\n  --" + flag + " ");
    const std::size_t d = refine_help.find("[default: ", at);
    return at == std::string::npos || d == std::string::npos
               ? std::string()
               : refine_help.substr(d + 10, refine_help.find(']', d) - d - 10);
  };
  EXPECT_EQ(refine_default("anchors"), RefineSolverDefaults().anchors.ToString());
  EXPECT_EQ(refine_default("anchors"), "first");
  EXPECT_EQ(refine_default("path-loss"), "shared");
  EXPECT_EQ(refine_default("heading-drift"), "off");
  // A flag's bounds are the struct's IsValid, reported naming the flag.
  r = Iloc("build-map --input " + data + " --out " + dir.File("bad") + " --rssi-sigma-db 0", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--rssi-sigma-db 0: rssi_sigma_db must be within [0.1, 1000] dB"),
            std::string::npos)
      << r.err;
  r = Iloc("build-map --input " + data + " --out " + dir.File("bad") + " --gamma 9", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--gamma 9: initial_path_loss.gamma (9) must be within"), std::string::npos)
      << r.err;
  // Values that would overflow a time in nanoseconds, or no exponent.
  for (const auto& [flag, message] : std::vector<std::pair<std::string, std::string>>{
           {"--node-merge-s 1e10", "--node-merge-s 1e10: node_merge_s must be in [0, 3600] s"},
           {"--max-reading-age-s 1e12",
            "--max-reading-age-s 1e12: max_reading_age_s must be in [0, 86400] s"},
           {"--path-loss fixed --gamma 0", "--gamma 0: initial_path_loss.gamma must be > 0"}}) {
    r = Iloc("build-map --input " + data + " --out " + dir.File("bad") + " " + flag, dir);
    EXPECT_EQ(r.code, 1) << flag;
    EXPECT_NE(r.err.find(message), std::string::npos) << flag << ": " << r.err;
  }
  r = Iloc("refine --input " + data + "/corridor-walker-1.session.jsonl --map " +
               dir.File("m/map.json") + " --out " + dir.File("r.csv") +
               " --heading-bias off --heading-drift-deg 2",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--heading-drift-deg 2: heading_drift_sigma_rad_per_sqrt_m needs"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("bad")));
}

// --options FILE (#17): a build's summary.json records the flags it was
// given, the other flags' defaults and the version, and reruns it.
TEST(Cli, ABuildsSummaryRerunsItThroughOptions) {
  testing::TempDir dir("options");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = Iloc("build-map --input " + data + " --heading-drift off --refine-weight off " +
                      "--rssi-sigma-db 5 --out " + dir.File("a") + " --quiet",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json a = nlohmann::json::parse(testing::ReadText(dir.File("a/summary.json")));
  ASSERT_TRUE(a.contains("options")) << a.dump();
  const nlohmann::json& given = a["options"];
  EXPECT_EQ(given["input"], nlohmann::json::array({data}));
  EXPECT_EQ(given["rssi-sigma-db"], "5");
  EXPECT_EQ(given["quiet"], true);
  EXPECT_FALSE(given.contains("threads"));  // not given: among the defaults
  EXPECT_EQ(a["option_defaults"]["threads"], std::to_string(MapBuilderOptions{}.threads));
  EXPECT_FALSE(a["option_defaults"].contains("rssi-sigma-db"));
  EXPECT_FALSE(a["version"].get<std::string>().empty());
  // The rerun from the summary alone, into another folder (the command
  // line wins over the file): the same map, byte for byte.
  r = Iloc("build-map --options " + dir.File("a/summary.json") + " --out " + dir.File("b"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("a/map.json")), testing::ReadText(dir.File("b/map.json")));
  const nlohmann::json b = nlohmann::json::parse(testing::ReadText(dir.File("b/summary.json")));
  EXPECT_EQ(b["options"]["out"], dir.File("b"));
  EXPECT_EQ(b["options"]["rssi-sigma-db"], "5");
  // A different value from the file changes the build: it is read.
  {
    std::ofstream f(dir.File("sigma.json"));
    f << "{\"input\": [\"" << data << "\"], \"heading-drift\": \"off\", "
      << "\"refine-weight\": \"off\", \"rssi-sigma-db\": 12.5, \"quiet\": true}";
  }
  r = Iloc("build-map --options " + dir.File("sigma.json") + " --out " + dir.File("c"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json c = nlohmann::json::parse(testing::ReadText(dir.File("c/summary.json")));
  EXPECT_EQ(c["options"]["rssi-sigma-db"], "12.5");  // as written, not 12.5000000000000000
  EXPECT_NE(testing::ReadText(dir.File("a/map.json")), testing::ReadText(dir.File("c/map.json")));
  // A relative input in the file that is not there from here: the error
  // says the path came from the file and where relative paths are read.
  {
    std::ofstream f(dir.File("rel.json"));
    f << "{\"input\": [\"no-such-folder/walks\"], \"heading-drift\": \"off\", \"quiet\": "
         "true}";
  }
  r = Iloc("build-map --options " + dir.File("rel.json") + " --out " + dir.File("d"), dir);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("no-such-folder/walks"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--input came from --options " + dir.File("rel.json") +
                       "; a relative path there is read from the current folder"),
            std::string::npos)
      << r.err;
  // An error the file's flags did not cause says nothing of the file
  // (--heading-drift-deg is not --heading-drift, and "off" is no path).
  r = Iloc("build-map --options " + dir.File("rel.json") + " --input " + data +
               " --heading-drift-deg -1 --out " + dir.File("e"),
           dir);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("--heading-drift-deg"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("came from --options"), std::string::npos) << r.err;
}

TEST(Cli, AnOptionsFileThatDoesNotFitIsRefusedNamingTheFileAndTheFlag) {
  testing::TempDir dir("options-bad");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir.File(name)) << text;
    return dir.File(name);
  };
  const std::string out = " --out " + dir.File("o") + " --scenario attic";
  struct Case {
    std::string text, message;
  };
  for (const Case& c : std::vector<Case>{
           {"{\"sead\": 3}", "unknown flag \"sead\" for 'iloc simulate' (did you mean --seed?"},
           {"{\"seed\": [1, 2]}", "\"seed\" takes one value, not a list"},
           {"{\"seed\": {\"a\": 1}}", "\"seed\" takes a string or a number"},
           {"{\"quiet\": \"yes\"}", "\"quiet\" is a flag without a value: true or false"},
           {"[1, 2]", "expected an object of flags"},
           {"{\"seed\": ", "not JSON"},
           {"{\"options\": {\"options\": \"x\"}}",
            "unknown flag \"options\" for 'iloc simulate' (see iloc simulate --help)"},
       }) {
    const std::string file = write("bad.json", c.text);
    const Result r = Iloc("simulate --options " + file + out, dir);
    EXPECT_EQ(r.code, 1) << c.text;
    EXPECT_NE(r.err.find("--options " + file), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.text << ": " << r.err;
  }
  // A value the command line overrides is checked too.
  Result r =
      Iloc("simulate --options " + write("over.json", "{\"seed\": {\"a\": 1}}") + " --seed 3" + out,
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("\"seed\" takes a string or a number"), std::string::npos) << r.err;
  // An object with "options" but no "version" is not a summary: its
  // "options" is a flag the command does not have.
  r = Iloc("simulate --options " + write("mixed.json", "{\"options\": {\"seed\": 1}}") + out, dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("unknown flag \"options\""), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("o")));
  r = Iloc("simulate --options " + dir.File("none.json") + out, dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("cannot be read"), std::string::npos) << r.err;
  // A good file: its values are used, the command line's win.
  const std::string file = write("good.json", "{\"seed\": 11, \"quiet\": true}");
  ASSERT_EQ(
      Iloc("simulate --options " + file + " --scenario attic --out " + dir.File("a"), dir).code, 0);
  ASSERT_EQ(Iloc("simulate --scenario attic --seed 11 --quiet --out " + dir.File("b"), dir).code,
            0);
  ASSERT_EQ(
      Iloc("simulate --options " + file + " --seed 12 --scenario attic --out " + dir.File("c"), dir)
          .code,
      0);
  const std::string a = testing::ReadText(dir.File("a/attic-survey.session.jsonl"));
  EXPECT_EQ(a, testing::ReadText(dir.File("b/attic-survey.session.jsonl")));
  EXPECT_NE(a, testing::ReadText(dir.File("c/attic-survey.session.jsonl")));
}

TEST(Cli, SimulateIsDeterministic) {
  testing::TempDir dir("det");
  ASSERT_EQ(
      Iloc("simulate --scenario attic --seed 11 --out " + dir.File("a") + " --quiet", dir).code, 0);
  ASSERT_EQ(
      Iloc("simulate --scenario attic --seed 11 --out " + dir.File("b") + " --quiet", dir).code, 0);
  EXPECT_EQ(testing::ReadText(dir.File("a/attic-survey.session.jsonl")),
            testing::ReadText(dir.File("b/attic-survey.session.jsonl")));
  EXPECT_EQ(testing::ReadText(dir.File("a/truth.json")),
            testing::ReadText(dir.File("b/truth.json")));
}

const char* kTrace =
    "#\tstartTime:1574142011992\n"
    "#\tSiteID:site\tSiteName:Mall\tFloorId:x\tFloorName:F4\n"
    "1574142012005\tTYPE_WAYPOINT\t1.5\t2.5\n"
    "1574142012137\tTYPE_ACCELEROMETER\t0.1\t1.3\t8.3\t2\n"
    "1574142012157\tTYPE_ACCELEROMETER\t0.1\t1.3\t8.3\t2\n"
    "1574142014177\tTYPE_WIFI\tA\t04:40:a9:a1:89:00\t-49\t5300\t1574142013701\n"
    "1574142014177\tTYPE_WIFI\tB\t04:40:a9:a1:89:01\t-60\t5300\t1574142013701\n"
    "1574142015000\tTYPE_MYSTERY\t1\n";

// What a new user met (F8, session 15): validate and info point an ILC
// trace to what reads it, validate refuses one id twice as build-map does,
// and an output folder that is a file says so.
TEST(Cli, ValidateSaysWhatReadsAnIlcTraceAndRefusesOneIdTwice) {
  testing::TempDir dir("validate_ilc");
  std::filesystem::create_directories(dir.File("in"));
  std::filesystem::create_directories(dir.File("twice"));
  testing::WriteText(dir.File("in/t1.txt"), kTrace);
  for (const char* command : {"validate", "info"}) {
    Result r = Iloc(std::string(command) + " --input " + dir.File("in"), dir);
    EXPECT_EQ(r.code, 1) << command;
    EXPECT_NE(r.err.find("ILC path file(s): iloc import --format ilc reads those"),
              std::string::npos)
        << command << ": " << r.err;
    r = Iloc(std::string(command) + " --input " + dir.File("in/t1.txt"), dir);
    EXPECT_EQ(r.code, 1) << command;
    EXPECT_NE(r.err.find(dir.File("in/t1.txt") + ":1:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("(an ILC path file: iloc import --format ilc reads it)"),
              std::string::npos)
        << command << ": " << r.err;
  }
  // build-map, which has --format, names its own flag.
  Result r = Iloc("build-map --input " + dir.File("in/t1.txt") + " --out " + dir.File("m"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("(an ILC path file: --format ilc reads it)"), std::string::npos) << r.err;
  // track too, now that it has --format ilc (it pointed to iloc import).
  r = Iloc("track --method dr --format session --input " + dir.File("in/t1.txt"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("(an ILC path file: --format ilc reads it)"), std::string::npos) << r.err;
  // One session id in two files.
  const std::string walk =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  testing::WriteText(dir.File("twice/a.session.jsonl"), testing::ReadText(walk));
  testing::WriteText(dir.File("twice/b.session.jsonl"), testing::ReadText(walk));
  r = Iloc("validate --input " + dir.File("twice"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("session id 'corridor-walker-1' is also"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(dir.File("twice/a.session.jsonl")), std::string::npos) << r.err;
  EXPECT_EQ(Iloc("validate --input " + walk, dir).code, 0);
  // One ILC trace copied under another name: another id (the file name),
  // one recording; refused by build-map and validate alike.
  std::filesystem::create_directories(dir.File("copies"));
  // (kTrace: the same small trace under two names; a session copied with
  // another id for build-map, which reads kTrace's too few sensors.)
  testing::WriteText(dir.File("copies/a.txt"), kTrace);
  testing::WriteText(dir.File("copies/b.txt"), kTrace);
  std::filesystem::create_directories(dir.File("renamed"));
  testing::WriteText(dir.File("renamed/a.session.jsonl"), testing::ReadText(walk));
  testing::WriteText(
      dir.File("renamed/b.session.jsonl"),
      std::regex_replace(testing::ReadText(walk), std::regex("\"id\":\"corridor-walker-1\""),
                         "\"id\":\"copy\""));
  r = Iloc("build-map --input " + dir.File("renamed") + " --out " + dir.File("cm"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("sessions 'corridor-walker-1' and 'copy' ("), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(") are one recording"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("cm")));
  ASSERT_EQ(Iloc("import --format ilc --input " + dir.File("copies") + " --out " +
                     dir.File("copies_s") + " --quiet",
                 dir)
                .code,
            0);
  r = Iloc("validate --input " + dir.File("copies_s"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("the same recording as"), std::string::npos) << r.err;
  // --map naming the build's folder.
  r = Iloc("refine --input " + walk + " --map " + dir.File("twice") + " --out " + dir.File("r.csv"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("a folder; its map is " + dir.File("twice") + "/map.json"),
            std::string::npos)
      << r.err;
  // A --map that does not exist is said before the input is read (here an
  // input that does not exist either: the map's error comes first).
  r = Iloc("refine --input " + dir.File("no_walk.jsonl") + " --map " + dir.File("no_map.json") +
               " --out " + dir.File("r.csv"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--map " + dir.File("no_map.json") + ": no such file"), std::string::npos)
      << r.err;
  // --out naming a file.
  testing::WriteText(dir.File("file"), "x");
  r = Iloc("build-map --input " + walk + " --out " + dir.File("file"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("cannot create the output directory: a file of that name exists"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("file")), "x");
}

// Progress a nightly job's log can keep (#20): with stderr not a terminal
// (auto = log) whole lines with the elapsed time, one per stage's start and
// end; --progress tty rewrites one line; off and --quiet print none.
TEST(Cli, ProgressIsWholeLinesInALogAndOneLineOnATerminal) {
  testing::TempDir dir("progress");
  const std::string in = dir.File("corridor");
  ASSERT_EQ(Iloc("simulate --scenario corridor --seed 3 --out " + in, dir).code, 0);
  Result r = Iloc("build-map --input " + in + " --out " + dir.File("m") + " --covariance off", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::regex line(R"(iloc build-map: [0-9]+\.[0-9] s: ([^\n]*)\n)");
  std::vector<std::string> stages;
  for (std::sregex_iterator it(r.err.begin(), r.err.end(), line), end; it != end; ++it) {
    stages.push_back((*it)[1]);
  }
  ASSERT_GE(stages.size(), 5u) << r.err;
  EXPECT_EQ(stages[0].rfind("reading 1 ", 0), 0u) << stages[0];
  EXPECT_EQ(stages[1], "reading: 3 done in " + stages[1].substr(19)) << stages[1];
  EXPECT_EQ(stages[2].rfind("solve 1: iteration 0, cost ", 0), 0u) << stages[2];
  EXPECT_NE(std::find_if(stages.begin(), stages.end(),
                         [](const std::string& s) { return s.rfind("solve: ", 0) == 0; }),
            stages.end())
      << r.err;
  EXPECT_EQ(stages.back(), "writing " + dir.File("m")) << r.err;
  EXPECT_EQ(r.err.find('\r'), std::string::npos);
  // With a line every 0 s, every solver iteration is a line.
  r = Iloc("build-map --input " + in + " --out " + dir.File("m") +
               " --covariance off "
               "--progress log --progress-every-s 0 --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  std::size_t iteration_lines = 0;
  for (std::size_t at = 0; (at = r.err.find(": iteration ", at)) != std::string::npos; ++at) {
    ++iteration_lines;
  }
  EXPECT_GE(iteration_lines, j["iterations"].get<std::size_t>()) << r.err;
  r = Iloc("build-map --input " + in + " --out " + dir.File("m") +
               " --covariance off "
               "--progress tty",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("\r\033[Ksolve 1: iteration 0"), std::string::npos) << r.err;
  // The last line shown ("writing DIR") is cleared before the JSON; the
  // build's warnings (covariances off) follow it as whole lines.
  const std::size_t cleared = r.err.rfind('\r');
  ASSERT_NE(cleared, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("iloc build-map: "), r.err.find("iloc build-map: ", cleared)) << r.err;
  EXPECT_EQ(r.err.substr(cleared, 4), "\r\033[K") << r.err;
  std::istringstream after(r.err.substr(cleared + 4));
  std::size_t warned = 0;
  for (std::string line; std::getline(after, line);) {
    EXPECT_EQ(line.rfind("iloc build-map: warning: ", 0), 0u) << line;
    ++warned;
  }
  EXPECT_GE(warned, 1u) << r.err;
  // --quiet with a mode named (a plan's jobs): the progress lines, no warnings.
  r = Iloc("build-map --input " + in + " --out " + dir.File("m") +
               " --covariance off --quiet "
               "--progress log",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("iloc build-map: "), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  // A command without progress takes the flags without a word, and checks them.
  r = Iloc("validate --input " + in + " --progress log", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("does not apply"), std::string::npos) << r.err;
  EXPECT_EQ(Iloc("validate --input " + in + " --progress-every-s -1", dir).code, 1);
  for (const char* quiet : {"--progress off", "--quiet"}) {
    r = Iloc("pdr --format session --input " + in + " --out " + dir.File("p.csv") + " " + quiet,
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err, "") << quiet;
  }
  r = Iloc("pdr --format session --input " + in + " --out " + dir.File("p.csv"), dir);
  EXPECT_NE(r.err.find("iloc pdr: "), std::string::npos) << r.err;
  r = Iloc("pdr --format session --input " + in + " --out " + dir.File("p.csv") +
               " --progress sometimes",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--progress: 'sometimes' is not one of"), std::string::npos) << r.err;
}

// Labels a locator cannot trust (#18): a training file whose BUILDINGID is
// its row number. locate sets them aside, says so on stderr and in its JSON,
// scores no building hit, and places every test point by position alone.
TEST(Cli, LocateSetsAsideBuildingLabelsThatAreRowNumbers) {
  testing::TempDir dir("labels");
  const std::string header = "WAP001,WAP002,WAP003,LONGITUDE,LATITUDE,FLOOR,BUILDINGID,SPACEID\n";
  std::string train = header, test = header;
  for (int i = 0; i < 12; ++i) {
    const double x = 3.0 * i;
    char row[160];
    std::snprintf(row, sizeof(row), "%d,%d,%d,%.1f,0,0,%d,1\n", -40 - 3 * i, -76 + 3 * i,
                  -60 - (i % 3), x, i);
    train += row;
    if (i % 4 == 1) {
      std::snprintf(row, sizeof(row), "%d,%d,%d,%.1f,0,0,0,1\n", -41 - 3 * i, -75 + 3 * i,
                    -60 - (i % 3), x + 0.5);
      test += row;
    }
  }
  testing::WriteText(dir.File("train.csv"), train);
  testing::WriteText(dir.File("test.csv"), test);
  auto locate = [&](const std::string& extra) {
    return Iloc("locate --format uji --train " + dir.File("train.csv") + " --test " +
                    dir.File("test.csv") + " --method wknn --k 3 --json" + extra,
                dir);
  };
  Result r = locate("");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("iloc locate: warning: 12 distinct building labels for 12 reference "
                       "positions in"),
            std::string::npos)
      << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["labels"]["buildings"], "set aside");
  EXPECT_EQ(j["labels"]["floors"], "trusted");
  ASSERT_EQ(j["warnings"].size(), 1u);
  EXPECT_FALSE(j.contains("building_hit"));
  EXPECT_EQ(j["n"], 3);
  // Every test point placed by its neighbours (the accuracy gain is
  // measured on UJIIndoorLoc: RadioRealData.UjiWithRowNumberedBuildings...).
  EXPECT_LT(j["mean_m"].get<double>(), 2.0) << r.out;
  EXPECT_EQ(locate(" --quiet").err, "");
}

TEST(Cli, ImportIlcWritesSessionsAndSummary) {
  testing::TempDir dir("import");
  std::filesystem::create_directories(dir.path() / "in");
  testing::WriteText(dir.File("in/t1.txt"), kTrace);
  testing::WriteText(dir.File("in/t2.txt"), kTrace);
  Result r = Iloc(
      "import --format ilc --input " + dir.File("in") + " --out " + dir.File("out") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sessions"], 2);
  EXPECT_EQ(j["scans"], 2);
  EXPECT_EQ(j["readings"], 4);
  EXPECT_EQ(j["marks"], 2);
  EXPECT_EQ(j["imu_samples"], 4);
  EXPECT_EQ(j["skipped_by_type"]["TYPE_MYSTERY"], 2);
  EXPECT_EQ(Iloc("validate --input " + dir.File("out/t1.session.jsonl"), dir).code, 0);
  // These traces have no endTime line (the recorder writes it last): said
  // as possibly cut short, by import and by every command reading them.
  EXPECT_EQ(j["unended_files"].size(), 2u);
  EXPECT_NE(r.err.find("t1.txt: no endTime header line (the recorder writes it last); the trace "
                       "may be cut short"),
            std::string::npos)
      << r.err;
  const Result tracked =
      Iloc("track --method dr --format ilc --input " + dir.File("in/t1.txt") + " --json", dir);
  EXPECT_NE(tracked.err.find("t1.txt: no endTime header line"), std::string::npos) << tracked.err;
  std::filesystem::create_directories(dir.path() / "whole");
  testing::WriteText(dir.File("whole/t3.txt"), std::string(kTrace) + "#\tendTime:1574142016000\n");
  r = Iloc(
      "import --format ilc --input " + dir.File("whole") + " --out " + dir.File("out3") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out)["unended_files"].empty());
  EXPECT_EQ(r.err.find("endTime"), std::string::npos) << r.err;

  // A malformed line: exit 1, file and line named, nothing written for it.
  testing::WriteText(dir.File("bad.txt"),
                     std::string(kTrace) + "1574142016000\tTYPE_WAYPOINT\t1.5\n");
  r = Iloc("import --format ilc --input " + dir.File("bad.txt") + " --out " + dir.File("out2"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(dir.File("bad.txt") + ":9: TYPE_WAYPOINT"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("out2/bad.session.jsonl")));
  // ... unless asked to skip it.
  r = Iloc("import --format ilc --skip-malformed --quiet --input " + dir.File("bad.txt") +
               " --out " + dir.File("out2"),
           dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir.File("out2/bad.session.jsonl")));

  r = Iloc("import --format ilc --input " + dir.File("nope") + " --out " + dir.File("o3"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no such file"), std::string::npos) << r.err;

  // All or nothing: a good trace and a bad one write nothing, not even the
  // folder; with --skip-malformed an empty trace still fails the lot.
  r = Iloc("import --format ilc --input " + dir.File("in/t1.txt") + " " + dir.File("bad.txt") +
               " --out " + dir.File("o4"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("bad.txt:9"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("o4")));
  testing::WriteText(dir.File("empty.txt"), "");
  r = Iloc("import --format ilc --skip-malformed --quiet --input " + dir.File("bad.txt") + " " +
               dir.File("empty.txt") + " --out " + dir.File("o5"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("empty.txt"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("o5/bad.session.jsonl")));
  // Two traces with one id would overwrite each other: refused, nothing written.
  std::filesystem::create_directories(dir.path() / "again");
  testing::WriteText(dir.File("again/t1.txt"), kTrace);
  r = Iloc("import --format ilc --input " + dir.File("in/t1.txt") + " " + dir.File("again/t1.txt") +
               " --out " + dir.File("o6"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("session id 't1'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("o6")));
  // An existing folder keeps what it had.
  r = Iloc("import --format ilc --input " + dir.File("in/t2.txt") + " " + dir.File("bad.txt") +
               " --out " + dir.File("out"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(std::filesystem::exists(dir.File("out/t1.session.jsonl")));
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

// import says, on stderr and in its JSON, that a trace jumps ten days (a
// valid trace that looks wrong), and still writes it.
TEST(Cli, ImportWarnsOfATimeJump) {
  testing::TempDir dir("import_jump");
  testing::WriteText(
      dir.File("jump.txt"),
      std::string(kTrace) +
          "1575006014177\tTYPE_WIFI\tA\t04:40:a9:a1:89:00\t-50\t5300\t1575006013701\n");
  const Result r = Iloc(
      "import --format ilc --input " + dir.File("jump.txt") + " --out " + dir.File("o") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json w = nlohmann::json::parse(r.out)["warnings"];
  // The gap, and (the trace has no endTime line) that it may be cut short.
  ASSERT_EQ(w.size(), 2u) << r.out;
  EXPECT_NE(w[0].get<std::string>().find("scans: a gap of 864000.0 s"), std::string::npos) << w;
  EXPECT_NE(w[1].get<std::string>().find("no endTime header line"), std::string::npos) << w;
  EXPECT_NE(r.err.find("warning: " + dir.File("jump.txt") + ": scans: a gap"), std::string::npos)
      << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir.File("o/jump.session.jsonl")));
}

// A *.txt in an ILC folder that is not a trace (empty, notes): skipped and
// said, on stderr and in the JSON (it had been skipped in silence).
TEST(Cli, TextFilesThatAreNotTracesAreSaidToBeSkipped) {
  testing::TempDir dir("junk_txt");
  std::filesystem::create_directories(dir.path() / "in");
  testing::WriteText(dir.File("in/t1.txt"), kTrace);
  testing::WriteText(dir.File("in/empty.txt"), "");
  testing::WriteText(dir.File("in/notes.txt"), "walked by Ann, phone in hand\n");
  testing::WriteText(dir.File("in/plan.png"), "not text");
  Result r = Iloc(
      "import --format ilc --input " + dir.File("in") + " --out " + dir.File("o") + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sessions"], 1);
  ASSERT_EQ(j["skipped_inputs"].size(), 1u) << r.out;
  EXPECT_EQ(j["skipped_inputs"][0]["count"], 2);  // the two .txt, not the .png
  EXPECT_TRUE(j["skipped_inputs"][0]["reads_them"].is_null());
  EXPECT_NE(r.err.find("2 *.txt file(s) that are not ILC path files"), std::string::npos) << r.err;
  EXPECT_NE(j["warnings"].dump().find("not ILC path files"), std::string::npos) << j["warnings"];
}

// A folder holding both formats: each command reads its own, and says on
// stderr and in its JSON how many of the other it skipped; folders linked
// in are followed.
TEST(Cli, AFolderOfBothFormatsSaysWhatItSkippedAndLinkedFoldersAreRead) {
  testing::TempDir dir("both_formats");
  namespace fs = std::filesystem;
  fs::create_directories(dir.path() / "in");
  testing::WriteText(dir.File("in/t1.txt"), kTrace);
  testing::WriteText(dir.File("in/t2.txt"), kTrace);
  Result r = Iloc("import --format ilc --input " + dir.File("in/t1.txt") + " --out " +
                      dir.File("mixed") + " --quiet",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  fs::copy_file(dir.File("in/t2.txt"), dir.File("mixed/t2.txt"));
  r = Iloc("validate --input " + dir.File("mixed") + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["files"].size(), 1u);
  ASSERT_EQ(j["skipped_inputs"].size(), 1u) << r.out;
  EXPECT_EQ(j["skipped_inputs"][0]["count"], 1);
  EXPECT_EQ(j["skipped_inputs"][0]["files"][0], dir.File("mixed/t2.txt"));
  // validate has no --format: it names the command that reads them.
  EXPECT_NE(r.err.find("1 ILC path file(s) skipped (iloc import --format ilc reads those)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(j["skipped_inputs"][0]["reads_them"], "iloc import --format ilc");
  r = Iloc(
      "import --format ilc --input " + dir.File("mixed") + " --out " + dir.File("o2") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sessions"], 1);
  ASSERT_EQ(j["skipped_inputs"].size(), 1u) << r.out;
  EXPECT_EQ(j["skipped_inputs"][0]["files"][0], dir.File("mixed/t1.session.jsonl"));
  EXPECT_NE(r.err.find("1 session file(s)"), std::string::npos) << r.err;
  // One format alone: nothing skipped, nothing said.
  r = Iloc("validate --input " + dir.File("o2") + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out).contains("skipped_inputs")) << r.out;
  EXPECT_EQ(r.err.find("skipped"), std::string::npos) << r.err;
  // A folder that links to another input folder: its sessions are read once.
  fs::create_directories(dir.path() / "also");
  fs::create_directory_symlink(dir.path() / "o2", dir.path() / "also/o2");
  r = Iloc("validate --input " + dir.File("o2") + " " + dir.File("also") + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["files"].size(), 1u) << r.out;
  // A folder that holds only a link to the traces' folder.
  fs::create_directories(dir.path() / "floor");
  fs::create_directory_symlink(dir.path() / "in", dir.path() / "floor/traces");
  r = Iloc(
      "import --format ilc --input " + dir.File("floor") + " --out " + dir.File("o3") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["sessions"], 2);
  // Traces where sessions were asked for: the error says what is there.
  r = Iloc("validate --input " + dir.File("in"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("2 ILC path file(s): iloc import --format ilc reads those"),
            std::string::npos)
      << r.err;
}

// data/README.md says how the sample was made; that must stay true.
TEST(Cli, BundledSampleIsRemadeBitForBitByTheSimulator) {
  testing::TempDir dir("data");
  int code = 0;
  testing::Run("sh " + std::string(ILOC_TEST_DATA_DIR) + "/make_data.sh " + ILOC_BINARY + " " +
                   dir.File("remade"),
               &code);
  ASSERT_EQ(code, 0);
  std::size_t compared = 0;
  for (const char* sub : {"corridor", "attic"}) {
    for (const auto& e :
         std::filesystem::directory_iterator(std::string(ILOC_TEST_DATA_DIR) + "/" + sub)) {
      const std::string remade =
          dir.File(std::string("remade/") + sub + "/" + e.path().filename().string());
      EXPECT_EQ(testing::ReadText(e.path().string()), testing::ReadText(remade))
          << e.path() << " differs: regenerate data/ with data/make_data.sh";
      ++compared;
    }
  }
  EXPECT_EQ(compared, 6u);
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

TEST(Cli, StepsOnSimulatedSessionsWithTruth) {
  testing::TempDir dir("steps");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = Iloc(
      "steps --format session --input " + data + " --truth " + data + "/truth.json --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["recordings"], 3);
  EXPECT_GT(j["steps"].get<int>(), 500);
  EXPECT_LT(j["worst_error_pct"].get<double>(), 1.5);  // measured 1.06 % (2 of 189 steps)
  double worst = 0;
  for (const auto& row : j["per_recording"]) {
    ASSERT_TRUE(row.contains("truth_steps"));
    const double steps = row["steps"].get<double>(), truth = row["truth_steps"].get<double>();
    EXPECT_NEAR(row["error_pct"].get<double>(), 100.0 * std::abs(steps - truth) / truth, 1e-9);
    worst = std::max(worst, row["error_pct"].get<double>());
  }
  EXPECT_DOUBLE_EQ(j["worst_error_pct"].get<double>(), worst);
}

TEST(Cli, StepsOnTheOxfordValidationWalk) {
  const std::string shared = testing::SharedData("steps/oxford/validation");
  if (shared.empty()) GTEST_SKIP() << "../shared/data/steps/oxford is missing";
  testing::TempDir dir("oxford");
  Result r =
      Iloc("steps --format oxford --input " + shared + "/user2_hand_1506421987098.csv --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["truth_steps"], 340);
  const double steps = j["steps"].get<double>();
  EXPECT_NEAR(j["error_pct"].get<double>(), 100.0 * std::abs(steps - 340) / 340, 1e-9);
  EXPECT_LT(j["error_pct"].get<double>(), 1.2);  // measured 0.59 % (342 of 340)
}

TEST(Cli, PdrScoresSegmentsAndWritesTrajectories) {
  testing::TempDir dir("pdr");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = Iloc("pdr --format session --input " + data + " --heading two-stage-ekf --truth " +
                      data + "/truth.json --per-trace --json --out " + dir.File("pdr.json"),
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["traces"], 3);
  EXPECT_EQ(j["segments"], 66);                              // 22 per walker
  EXPECT_LT(j["segment_error_mean_m"].get<double>(), 1.8);   // measured 1.51 m
  EXPECT_LT(j["heading_rms_deg_mean"].get<double>(), 12.0);  // measured 10.9 deg
  ASSERT_EQ(j["per_trace"].size(), 3u);
  const nlohmann::json out = nlohmann::json::parse(testing::ReadText(dir.File("pdr.json")));
  EXPECT_EQ(out["format"], "iloc.pdr/1");
  ASSERT_EQ(out["trajectories"].size(), 3u);
  EXPECT_GT(out["trajectories"][0]["steps"].size(), 100u);
  // A heading source the recording lacks is a clear error, exit 1.
  r = Iloc(
      "pdr --format session --input " + std::string(ILOC_TEST_DATA_DIR) + "/attic --heading gyro",
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("attic-survey"), std::string::npos) << r.err;
  r = Iloc("pdr --format session --input " + data + " --heading compass", dir);
  EXPECT_EQ(r.code, 1);
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

TEST(Cli, TrackSessionsMultiUserContinuesTheMap) {
  testing::TempDir dir("track");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // The corridor's landmarks are placed only without the default bound on
  // their sigma against their distance.
  const std::string placing = " --init-max-sigma-fraction 1e9";
  Result r = Iloc("track --method multi-user-ekf --format session --input " + data + " --truth " +
                      data + "/truth.json --save-map " + dir.File("map.json") + " --json" + placing,
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["sessions"], 3);
  const auto& rows = j["per_session"];
  // Each walker starts from the map the previous one left: never fewer
  // landmarks than before.
  EXPECT_GT(rows[0]["landmarks_initialised"].get<int>(), 0);
  EXPECT_GE(rows[1]["landmarks_initialised"], rows[0]["landmarks_initialised"]);
  EXPECT_GE(rows[2]["landmarks_initialised"], rows[1]["landmarks_initialised"]);
  for (const char* key :
       {"trajectory_rmse_m", "trajectory_rmse_aligned_m", "landmark_rmse_m",
        "landmark_rmse_aligned_m", "final_error_m", "mark_error_mean_m", "nees_mean", "seconds"}) {
    EXPECT_TRUE(rows[2].contains(key)) << key;
  }
  EXPECT_EQ(rows[2]["mark_errors_m"].size(), 22u);
  // Over all sessions: every mark after each first weighs alike, and the
  // sessions' means are averaged alike.
  double sum = 0, means = 0;
  std::size_t marks = 0;
  for (const auto& row : rows) {
    for (const auto& e : row["mark_errors_m"]) sum += e.get<double>();
    marks += row["mark_errors_m"].size();
    means += row["mark_error_mean_m"].get<double>();
  }
  EXPECT_EQ(j["marks_scored"].get<std::size_t>(), marks);
  EXPECT_NEAR(j["mark_error_mean_m"].get<double>(), sum / marks, 1e-12);
  EXPECT_EQ(j["sessions_scored"], 3);
  EXPECT_NEAR(j["session_mark_error_mean_m"].get<double>(), means / 3, 1e-12);
  // The saved map starts a later run.
  r = Iloc("track --method multi-user-ekf --format session --input " + data +
               "/corridor-walker-1.session.jsonl --map " + dir.File("map.json") + " --json" +
               placing,
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_GE(nlohmann::json::parse(r.out)["landmarks_initialised"].get<int>(),
            rows[2]["landmarks_initialised"].get<int>());
  // Plaza needs --map for multi-user.
  r = Iloc("track --method multi-user-ekf --format plaza --input nowhere", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("needs --map"), std::string::npos) << r.err;
}

// Issue #5's must-show on the bundled corridor (thesis Figs. 4.16-4.18):
// dead reckoning, EKF SLAM and multi-user EKF SLAM over the three walkers,
// scored at the marks the filters do not use. Since issue 19 the defaults
// place none of the corridor's landmarks (their sigma is large against
// their distance: the walkers pass them along one line, and most of their
// likelihood is in the mirror), so the filters are dead reckoning there, no
// worse. With both bounds lifted, each reading weighed alone and the
// thesis's heading model (a random walk of the increments), the filters
// place the landmarks the defaults refuse; on the sample the simulator
// makes since 33ce668 (its PDR no longer 12 % short: 3.46 / 3.61 / 3.32 m
// per walker) that does harm: EKF SLAM 6.52 / 3.45 / 3.13 m, multi-user
// 6.52 / 7.95 / 6.67 (walker 1 ruined by a landmark the bounds refuse), so
// the thesis's ordering is not reproduced there (docs/filters.md). What
// holds: the defaults do no harm, multi-user is single-user for the first
// walker, and placing the refused landmarks is worse than the defaults.
TEST(Cli, TrackCorridorFiltersDoNoHarmWhereTheThesisPlacedLandmarks) {
  testing::TempDir dir("corridor");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  auto per_walker = [&](const std::string& method, const std::string& extra) {
    Result r = Iloc("track --method " + method + " --format session --input " + data + " --truth " +
                        data + "/truth.json --json" + extra,
                    dir);
    EXPECT_EQ(r.code, 0) << r.err;
    std::vector<double> e;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    for (const auto& row : j["per_session"]) {
      e.push_back(row["mark_error_mean_m"].get<double>());
    }
    EXPECT_EQ(e.size(), 3u);
    e.resize(3);
    return e;
  };
  const std::string placing =
      " --init-max-sigma-fraction 1e9 --init-min-likelihood-share 0 --scan-weight 0 "
      "--heading-error off --ekf-heading-bias-sigma-deg 0";
  const std::vector<double> dr = per_walker("dr", ""), ekf = per_walker("ekf-slam", placing),
                            mu = per_walker("multi-user-ekf", placing);
  auto mean = [](const std::vector<double>& v) { return (v[0] + v[1] + v[2]) / 3; };
  // With the defaults: no harm.
  const std::vector<double> ekf_defaults = per_walker("ekf-slam", "");
  EXPECT_LE(mean(ekf_defaults), mean(dr) + 1e-9);
  EXPECT_LE(mean(per_walker("multi-user-ekf", "")), mean(dr) + 1e-9);
  // Walker 1 has no map before it: multi-user is single-user there.
  EXPECT_NEAR(mu[0], ekf[0], 1e-9);
  // The landmarks the bounds refuse do harm here.
  EXPECT_GT(mean(ekf), mean(ekf_defaults)) << "ekf " << mean(ekf) << " dr " << mean(dr);
}

// build-map over the corridor's walkers 1 and 2, every mark anchored, into dir/m.
Result BuildCorridorMapOfWalkers12(const std::string& data, const testing::TempDir& dir) {
  return Iloc("build-map --input " + data + "/corridor-walker-1.session.jsonl " + data +
                  "/corridor-walker-2.session.jsonl --anchors all --out " + dir.File("m") +
                  " --quiet --json",
              dir);
}

// Corridor walker 3 tracked by the multi-user EKF against dir/m (the map of
// walkers 1-2), a scan's readings of the map's landmarks one by one.
nlohmann::json TrackCorridorWalker3ByReadings(const std::string& data, const testing::TempDir& dir,
                                              const std::string& extra) {
  Result t = Iloc("track --method multi-user-ekf --format session --input " + data +
                      "/corridor-walker-3.session.jsonl --truth " + data + "/truth.json --map " +
                      dir.File("m/ekf_seed.json") + " --json --scan-update readings" + extra,
                  dir);
  EXPECT_EQ(t.code, 0) << t.err;
  return t.code == 0 ? nlohmann::json::parse(t.out) : nlohmann::json::object();
}

// A map from build-map knows the offsets of the phones it saw: those are
// read through them; a phone it does not know gets the offset state.
TEST(Cli, TrackSeededByBuildMapEstimatesOnlyUnknownPhoneOffsets) {
  testing::TempDir dir("seeded");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = BuildCorridorMapOfWalkers12(data, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto offset = [&](const std::string& walker, const std::string& extra) {
    Result t = Iloc("track --method multi-user-ekf --format session --input " + data +
                        "/corridor-walker-" + walker + ".session.jsonl --map " +
                        dir.File("m/ekf_seed.json") + " --json" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out)["rssi_offset_db"].get<double>() : -999.0;
  };
  const std::string readings = " --scan-update readings";
  EXPECT_EQ(offset("2", readings), 0.0);  // phone b: in the map
  EXPECT_NE(offset("3", readings), 0.0);  // phone c: not in the map
  EXPECT_NE(offset("2", readings + " --rssi-offset on"), 0.0);
  EXPECT_EQ(offset("3", readings + " --rssi-offset off"), 0.0);
  // The grid (the default against a map) profiles each scan's offset: none
  // in the state, and --rssi-offset does not apply.
  EXPECT_EQ(offset("3", ""), 0.0);
  Result t = Iloc("track --method multi-user-ekf --format session --input " + data +
                      "/corridor-walker-3.session.jsonl --map " + dir.File("m/ekf_seed.json") +
                      " --json --rssi-offset on",
                  dir);
  EXPECT_NE(t.err.find("--rssi-offset does not apply here"), std::string::npos) << t.err;
}

// Against a map the EKF takes each scan in by its likelihood on a grid (the
// default): corridor walker 3 against a map of walkers 1-2 ends nearer its
// marks than with one linearised correction per reading, and its covariance
// holds its errors (NEES, 2 for a consistent filter, not far above), with
// the random walk heading the grid was chosen with. (With the measured
// heading error, the default since, both are consistent here and the
// readings nearer: the next test; ILC site2/F4 still prefers the grid,
// docs/filters.md.)
TEST(Cli, TrackAgainstAMapByTheGridIsNearerAndConsistent) {
  testing::TempDir dir("grid");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = BuildCorridorMapOfWalkers12(data, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto track = [&](const std::string& extra) {
    Result t = Iloc("track --method multi-user-ekf --format session --input " + data +
                        "/corridor-walker-3.session.jsonl --truth " + data + "/truth.json --map " +
                        dir.File("m/ekf_seed.json") +
                        " --json --heading-error off --ekf-heading-bias-sigma-deg 0" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out) : nlohmann::json::object();
  };
  const nlohmann::json grid = track("");
  const nlohmann::json readings = track(" --scan-update readings");
  ASSERT_TRUE(grid.contains("nees_mean") && readings.contains("nees_mean"));
  EXPECT_EQ(grid["mark_errors_m"], track(" --scan-update grid")["mark_errors_m"]);  // the default
  EXPECT_LT(grid["mark_error_mean_m"].get<double>(), readings["mark_error_mean_m"].get<double>());
  EXPECT_LT(grid["nees_mean"].get<double>(), 3.0);
  EXPECT_GT(readings["nees_mean"].get<double>(), 3.0);
  EXPECT_GT(grid["readings_used"].get<int>(), 50);
  EXPECT_EQ(grid["scan_update"], "grid");
  EXPECT_EQ(readings["scan_update"], "readings");
  // The map's landmarks are held as loaded (the readings' update moves them).
  // The seed with a frame and refine settings of its own (the corridor's
  // build records none), so that their passing through is seen.
  LandmarkMap seed = ReadLandmarkMap(dir.File("m/ekf_seed.json"));
  seed.frame = "corridor-building";
  seed.refine_rssi_sigma_db = 7.0;
  seed.refine_heading_drift_rad_per_sqrt_m = 0.01;
  // Measured with a plan: this run without one keeps the default sigma.
  seed.ekf_grid_rssi_sigma_db = 12.0;
  seed.ekf_grid_with_plan = true;
  WriteLandmarkMap(dir.File("seed.json"), seed);
  auto saved = [&](const std::string& extra) {
    Result t = Iloc("track --method multi-user-ekf --format session --input " + data +
                        "/corridor-walker-3.session.jsonl --map " + dir.File("seed.json") +
                        " --save-map " + dir.File("s.json") + " --json" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return ReadLandmarkMap(dir.File("s.json"));
  };
  auto moved_m = [&](const LandmarkMap& m) {
    double most = 0;
    for (const MapAp& ap : seed.aps) {
      const MapAp* now = m.Find(ap.id);
      EXPECT_NE(now, nullptr) << ap.id;
      if (now != nullptr) most = std::max(most, (now->xy_m - ap.xy_m).norm());
    }
    return most;
  };
  const LandmarkMap held = saved("");
  EXPECT_LT(moved_m(held), 1e-6);
  // What the map knew comes with it: its frame, refine settings, readings.
  EXPECT_EQ(held.frame, "corridor-building");
  EXPECT_EQ(held.refine_rssi_sigma_db, 7.0);
  EXPECT_NEAR(held.refine_heading_drift_rad_per_sqrt_m, 0.01, 1e-9);
  EXPECT_EQ(held.ekf_grid_rssi_sigma_db, 12.0);
  EXPECT_TRUE(held.ekf_grid_with_plan);
  for (const MapAp& ap : seed.aps) {
    const MapAp* now = held.Find(ap.id);
    ASSERT_NE(now, nullptr);
    ASSERT_GT(ap.readings, 0u) << ap.id;
    EXPECT_EQ(now->readings, ap.readings) << ap.id;
    EXPECT_EQ(now->sessions, ap.sessions) << ap.id;
  }
  EXPECT_GT(moved_m(saved(" --scan-update readings")), 0.05);
  // The particles have no offset state: the flag does not apply there.
  Result t = Iloc("track --method particle --format session --input " + data +
                      "/corridor-walker-3.session.jsonl --map " + dir.File("m/map.json") +
                      " --json --rssi-offset on",
                  dir);
  EXPECT_EQ(t.code, 0) << t.err;
  EXPECT_NE(t.err.find("--rssi-offset does not apply here"), std::string::npos) << t.err;
}

// Each session measures its heading source's error against its gyroscope
// (a Gauss-Markov process in the filter) and the covariance carries a
// constant heading bias (held: the turn about the first mark): on venue
// seed 9 (a seed nothing was chosen on) the dead reckoning's covariance
// then all but holds its errors (mean NEES 3.91, 2 for a consistent
// filter), where the increments' random walk alone does not (12.4); the
// path itself is the same. Corridor walker 3 against a map of
// walkers 1-2: the readings' update, overconfident with the random walk
// (the test above), is less so with it.
// --ekf-heading-bias: auto holds the bias without a map (the turn in the
// covariance only), on estimates it and moves the path, off leaves the
// turn out of the covariance too; anything else is refused.
TEST(Cli, TrackHoldsOrEstimatesTheHeadingBiasAsAsked) {
  testing::TempDir dir("heading-bias");
  const std::string walker =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  auto track = [&](const std::string& extra) {
    Result t = Iloc("track --method ekf-slam --format session --input " + walker + " --truth " +
                        std::string(ILOC_TEST_DATA_DIR) +
                        "/corridor/truth.json --json --init-max-sigma-fraction none" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out)["per_session"][0] : nlohmann::json();
  };
  const nlohmann::json held = track(""), on = track(" --ekf-heading-bias on"),
                       off = track(" --ekf-heading-bias off");
  ASSERT_FALSE(held.is_null());
  ASSERT_FALSE(on.is_null());
  ASSERT_FALSE(off.is_null());
  ASSERT_GT(held["readings_used"].get<int>(), 10);
  EXPECT_NE(held["mark_errors_m"], on["mark_errors_m"]);
  // Off starts from the former 13 deg heading instead of the held turn.
  EXPECT_NE(held["final_sigma_x_m"], off["final_sigma_x_m"]);
  Result r = Iloc("track --method ekf-slam --format session --input " + walker +
                      " --ekf-heading-bias sometimes",
                  dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--ekf-heading-bias: 'sometimes' is not one of"), std::string::npos)
      << r.err;
}

TEST(Cli, TrackMeasuresTheHeadingsErrorAndItsCovarianceHoldsTheErrors) {
  testing::TempDir dir("heading-error");
  Result r = Iloc("simulate --scenario venue --seed 9 --quiet --out " + dir.File("v"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto dr = [&](const std::string& extra) {
    Result t = Iloc("track --method dr --format session --input " + dir.File("v") + " --truth " +
                        dir.File("v/truth.json") + " --json" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out) : nlohmann::json::object();
  };
  auto mean_nees = [](const nlohmann::json& j) {
    double sum = 0;
    for (const auto& row : j["per_session"]) sum += row["nees_mean"].get<double>();
    return sum / j["per_session"].size();
  };
  const nlohmann::json measured = dr(""),
                       walk = dr(" --heading-error off --ekf-heading-bias-sigma-deg 0");
  ASSERT_EQ(measured["per_session"].size(), 6u);
  ASSERT_EQ(walk["per_session"].size(), 6u);
  // Mean NEES 3.07 measured, 12.4 with the random walk. Since the
  // odometry scale is carried at 5.7 % (the walkers' k spread) rather than
  // 15 % the dead reckoning's covariance is narrower, and venue seed 9's
  // walkers are not all within it (1.82 at 15 %). Since the heading bias is
  // held out of the state (session 31) its random walk decays with the
  // heading's error: 3.46 while it was the bias's, 3.91 before the error
  // was read through its detrending (session 32).
  EXPECT_LE(mean_nees(measured), 3.3);
  EXPECT_GT(mean_nees(walk), 3 * mean_nees(measured));
  for (std::size_t i = 0; i < 6; ++i) {
    const auto& m = measured["per_session"][i];
    EXPECT_EQ(m["heading_error_from"], "measured");
    EXPECT_GT(m["heading_error_sigma_deg"].get<double>(), 3.0);  // the disturbed compass
    EXPECT_EQ(walk["per_session"][i]["heading_error_from"], "off");
    // No process modelled: no sigma or length given (0 would read as a
    // perfect heading).
    EXPECT_FALSE(walk["per_session"][i].contains("heading_error_sigma_deg"));
    EXPECT_FALSE(walk["per_session"][i].contains("heading_error_length_m"));
    const auto a = m["mark_errors_m"].get<std::vector<double>>();
    const auto b = walk["per_session"][i]["mark_errors_m"].get<std::vector<double>>();
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(a[k], b[k], 1e-9);
  }
  const nlohmann::json fixed = dr(" --heading-error 12");
  EXPECT_EQ(fixed["per_session"][0]["heading_error_from"], "given");
  EXPECT_NEAR(fixed["per_session"][0]["heading_error_sigma_deg"].get<double>(), 12.0, 1e-9);
  r = Iloc(
      "track --method dr --format session --input " + dir.File("v") + " --heading-error sometimes",
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--heading-error"), std::string::npos) << r.err;
  // A length only goes with a given sigma, also when measured is the default.
  for (const char* with : {"", " --heading-error off", " --heading-error measured"}) {
    r = Iloc("track --method dr --format session --input " + dir.File("v") + with +
                 " --heading-error-length-m 7",
             dir);
    EXPECT_EQ(r.code, 1) << with;
    EXPECT_NE(r.err.find("--heading-error-length-m applies only with --heading-error DEG"),
              std::string::npos)
        << r.err;
  }
  EXPECT_NEAR(dr(" --heading-error 12 --heading-error-length-m 7")["per_session"][0]
                                                                  ["heading_error_length_m"]
                                                                      .get<double>(),
              7.0, 1e-12);
  // A session without a gyroscope says it was not measured.
  {
    std::ifstream in(dir.File("v/venue-1.session.jsonl"));
    std::ofstream out(dir.File("nogyro.session.jsonl"));
    std::string line;
    while (std::getline(in, line)) {
      nlohmann::json j = nlohmann::json::parse(line);
      if (j.value("k", "") == "imu") j.erase("gyr");
      out << j.dump() << "\n";
    }
  }
  r = Iloc(
      "track --method dr --format session --input " + dir.File("nogyro.session.jsonl") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["heading_error_from"], "not measured");
  r = Iloc("track --method dr --format session --input " + dir.File("v") +
               " --ekf-heading-bias-sigma-deg 1e200",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("filter.heading_bias_sigma_rad must be within"), std::string::npos) << r.err;

  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  r = BuildCorridorMapOfWalkers12(data, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto readings = [&](const std::string& extra) {
    return TrackCorridorWalker3ByReadings(data, dir, extra);
  };
  // On the sample the simulator makes since 33ce668 the readings' update
  // is overconfident either way (mean NEES 6.5 measured, 8.6 with the
  // random walk; 2.7 and 10.6 on the sample before): the measured error
  // makes it the less so.
  EXPECT_LT(
      readings("")["nees_mean"].get<double>(),
      readings(" --heading-error off --ekf-heading-bias-sigma-deg 0")["nees_mean"].get<double>());
}

// Multi-user EKF: a landmark one walk placed metres off corrects a later
// walker only where it is known well enough for its distance (the test a
// new landmark passes). Venue seed 26 (with the heading's error read
// through its detrending, session 32): without the test the multi-user
// walks are 4.61 m from their marks, with it 4.09, single-user 4.11. The
// seed moves with the filter: 26 showed it first (5.44 against 4.07), then
// 33 (7.20 against 7.00 in session 31, all three 7.24 now). The map's own landmarks
// (build-map's) are not tested: seeded, the readings' update is the same
// with the test and without.
// Venue seed 42 (the simulator of 33ce668; seed 26's walker 2 had shown it
// before, an AP placed 30 m off): walker 4's EKF places an AP 8.4 m from
// where it is, from readings whose likelihood is hardly lower elsewhere,
// and ends 2.23 m from its marks against its dead reckoning's 2.06 (3.14
// while the heading bias was estimated without a map: held, the walk's
// turn no longer follows the wrong landmark). With the likelihood-share
// test it places none and is its dead reckoning.
TEST(Cli, TheSessionEkfPlacesNoLandmarkItsReadingsCannotLocate) {
  testing::TempDir dir("likelihood-share");
  Result r = Iloc("simulate --scenario venue --seed 42 --quiet --out " + dir.File("v"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto walker4 = [&](const std::string& method, const std::string& extra) {
    Result t = Iloc("track --method " + method + " --format session --input " +
                        dir.File("v/venue-4.session.jsonl") + " --truth " +
                        dir.File("v/truth.json") + " --json" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out)["per_session"][0] : nlohmann::json();
  };
  const nlohmann::json dr = walker4("dr", ""), ekf = walker4("ekf-slam", ""),
                       before = walker4("ekf-slam", " --init-min-likelihood-share 0");
  ASSERT_FALSE(ekf.is_null());
  ASSERT_FALSE(before.is_null());
  EXPECT_EQ(ekf["landmarks_placed"], 0);
  EXPECT_LE(ekf["mark_error_mean_m"].get<double>(), dr["mark_error_mean_m"].get<double>() + 1e-9);
  EXPECT_EQ(before["landmarks_placed"], 1);
  EXPECT_GT(before["landmark_error_mean_m"].get<double>(), 5.0);
  EXPECT_GT(before["mark_error_mean_m"].get<double>(),
            1.05 * dr["mark_error_mean_m"].get<double>());
  r = Iloc("track --method ekf-slam --format session --input " + dir.File("v") +
               " --init-min-likelihood-share 2",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("filter.init.min_likelihood_share must be within [0, 1]"), std::string::npos)
      << r.err;
}

TEST(Cli, MultiUserReadsAnEarlierWalksLandmarkOnlyWhereItIsKnownForItsDistance) {
  testing::TempDir dir("loaded-sigma");
  Result r = Iloc("simulate --scenario venue --seed 26 --quiet --out " + dir.File("v"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  // The landmarks the test below is about are ones the likelihood-share
  // test refuses (most of their likelihood is elsewhere): without that
  // test here.
  auto track = [&](const std::string& method, const std::string& extra) {
    Result t = Iloc("track --method " + method + " --format session --input " + dir.File("v") +
                        " --truth " + dir.File("v/truth.json") +
                        " --json --init-min-likelihood-share 0" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out) : nlohmann::json::object();
  };
  auto errors = [](const nlohmann::json& j) {
    std::vector<std::vector<double>> e;
    for (const auto& row : j["per_session"]) e.push_back(row["mark_errors_m"]);
    return e;
  };
  auto mean = [](const nlohmann::json& j) {
    double sum = 0;
    for (const auto& row : j["per_session"]) sum += row["mark_error_mean_m"].get<double>();
    return sum / j["per_session"].size();
  };
  const nlohmann::json single = track("ekf-slam", ""), multi = track("multi-user-ekf", ""),
                       untested = track("multi-user-ekf", " --loaded-max-sigma-fraction none");
  ASSERT_EQ(multi["per_session"].size(), 6u);
  ASSERT_EQ(untested["per_session"].size(), 6u);
  EXPECT_LE(mean(multi), 1.01 * mean(single));
  EXPECT_GT(mean(untested), 1.02 * mean(single));
  std::size_t deferred = 0;
  for (const auto& row : multi["per_session"])
    deferred += row["readings_deferred"].get<std::size_t>();
  EXPECT_GT(deferred, 0u);
  for (const auto& row : untested["per_session"]) EXPECT_EQ(row["readings_deferred"], 0);
  for (const auto& row : single["per_session"]) EXPECT_EQ(row["readings_deferred"], 0);
  r = Iloc("track --method multi-user-ekf --format session --input " + dir.File("v") +
               " --loaded-max-sigma-fraction 0",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("filter.loaded_max_sigma_fraction must be at least 0.01"), std::string::npos)
      << r.err;
  // It is init's bound unless given: lifting that one lifts both (the
  // thesis figures' settings).
  const nlohmann::json lifted = track("multi-user-ekf", " --init-max-sigma-fraction none"),
                       lifted_both = track(
                           "multi-user-ekf",
                           " --init-max-sigma-fraction none --loaded-max-sigma-fraction none");
  EXPECT_EQ(errors(lifted), errors(lifted_both));
  EXPECT_EQ(errors(track("multi-user-ekf", " --loaded-max-sigma-fraction 0.3")), errors(multi));
  // Only where it applies: the multi-user EKF with each landmark's power.
  for (const char* elsewhere :
       {"--method ekf-slam", "--method multi-user-ekf --landmark-power off"}) {
    r = Iloc(std::string("track ") + elsewhere + " --format session --input " + dir.File("v") +
                 " --loaded-max-sigma-fraction 0.5",
             dir);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("--loaded-max-sigma-fraction does not apply here"), std::string::npos)
        << elsewhere << ": " << r.err;
  }
  for (const auto& row : track("multi-user-ekf", " --landmark-power off")["per_session"]) {
    EXPECT_EQ(row["readings_deferred"], 0);
  }

  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  r = BuildCorridorMapOfWalkers12(data, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json with = TrackCorridorWalker3ByReadings(data, dir, ""),
                       without = TrackCorridorWalker3ByReadings(
                           data, dir, " --loaded-max-sigma-fraction none");
  EXPECT_EQ(with["readings_deferred"], 0);
  EXPECT_EQ(with["mark_errors_m"], without["mark_errors_m"]);
  // The single-user filter reads a map's model, not its landmarks, and says so.
  r = Iloc("track --method ekf-slam --format session --input " + data +
               "/corridor-walker-3.session.jsonl --map " + dir.File("m/ekf_seed.json"),
           dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("--method ekf-slam takes --map's path loss and phone offsets, not its "
                       "landmarks"),
            std::string::npos)
      << r.err;
}

// Particles weighed by the WiFi against a build-map map (no floor plan):
// corridor walker 3 against a map of walkers 1-2 ends nearer its marks than
// its dead reckoning.
TEST(Cli, TrackParticlesAgainstAMapBeatDeadReckoning) {
  testing::TempDir dir("particle_wifi");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = BuildCorridorMapOfWalkers12(data, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto track = [&](const std::string& method, const std::string& extra) {
    Result t = Iloc("track --method " + method + " --format session --input " + data +
                        "/corridor-walker-3.session.jsonl --json" + extra,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out) : nlohmann::json::object();
  };
  const nlohmann::json dr = track("dr", "");
  const nlohmann::json pf = track("particle", " --map " + dir.File("m/map.json"));
  ASSERT_TRUE(pf.contains("mark_error_mean_m"));
  EXPECT_GT(pf["particle_scans_used"].get<int>(), 10);
  EXPECT_LT(pf["mark_error_mean_m"].get<double>(), 0.8 * dr["mark_error_mean_m"].get<double>())
      << pf["mark_error_mean_m"] << " vs dead reckoning " << dr["mark_error_mean_m"];
  // The step scale's prior is a flag; out of range is refused by name.
  const nlohmann::json tight =
      track("particle", " --map " + dir.File("m/map.json") + " --step-scale-sigma 0.01");
  EXPECT_NE(tight["mark_error_mean_m"].get<double>(), pf["mark_error_mean_m"].get<double>());
  r = Iloc("track --method particle --format session --input " + data +
               "/corridor-walker-3.session.jsonl --map " + dir.File("m/map.json") +
               " --step-scale-sigma 2",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--step-scale-sigma"), std::string::npos) << r.err;
  // With the WiFi weighed out the particles have nothing to go on but the steps.
  const nlohmann::json blind =
      track("particle", " --map " + dir.File("m/map.json") + " --wifi-weight 0");
  EXPECT_EQ(blind["particle_scans_used"].get<int>(), 0);
  EXPECT_GT(blind["mark_error_mean_m"].get<double>(), pf["mark_error_mean_m"].get<double>());
}

// --out: the tracked poses, one row per step, for every session in order,
// written only when every session was tracked.
TEST(Cli, TrackOutWritesEveryStepOfEverySessionOrNothing) {
  testing::TempDir dir("track_out");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = BuildCorridorMapOfWalkers12(data, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = Iloc("track --method particle --format session --input " + data +
               "/corridor-walker-3.session.jsonl --map " + dir.File("m/map.json") + " --out " +
               dir.File("pf.csv"),
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream csv(testing::ReadText(dir.File("pf.csv")));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "session,t_s,x_m,y_m,sigma_x_m,sigma_y_m");
  int rows = 0;
  double last_t = -1;
  while (std::getline(csv, line)) {
    ++rows;
    EXPECT_EQ(line.rfind("corridor-walker-3,", 0), 0u) << line;
    EXPECT_EQ(line.substr(line.size() - 2), ",,") << line;  // particles: no sigma
    const double t = std::stod(line.substr(line.find(',') + 1));
    EXPECT_GT(t, last_t) << line;
    last_t = t;
  }
  EXPECT_EQ(rows, nlohmann::json::parse(r.out)["steps"].get<int>());
  // Two sessions through the EKF: both, in order, each row with its sigma.
  r = Iloc("track --method ekf-slam --format session --input " + data +
               "/corridor-walker-2.session.jsonl " + data +
               "/corridor-walker-3.session.jsonl --out " + dir.File("ekf.csv") + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  std::istringstream ekf(testing::ReadText(dir.File("ekf.csv")));
  std::getline(ekf, line);
  std::vector<std::string> order;
  std::map<std::string, int> per_session;
  while (std::getline(ekf, line)) {
    char id[64];
    double t, x, y, sx, sy;
    ASSERT_EQ(std::sscanf(line.c_str(), "%63[^,],%lf,%lf,%lf,%lf,%lf", id, &t, &x, &y, &sx, &sy), 6)
        << line;
    EXPECT_GT(sx, 0.0) << line;
    EXPECT_GT(sy, 0.0) << line;
    if (order.empty() || order.back() != id) order.push_back(id);
    ++per_session[id];
  }
  EXPECT_EQ(order, (std::vector<std::string>{"corridor-walker-2", "corridor-walker-3"}));
  for (const nlohmann::json& s : j["per_session"]) {
    EXPECT_EQ(per_session[s["session"].get<std::string>()], s["steps"].get<int>()) << s["session"];
  }
  // A run that fails on its second session leaves no file behind.
  testing::WriteText(dir.File("bad.session.jsonl"), "{\"format\":\"iloc.session/1\"}\nnot json\n");
  r = Iloc("track --method dr --format session --input " + data +
               "/corridor-walker-3.session.jsonl " + dir.File("bad.session.jsonl") + " --out " +
               dir.File("failed.csv"),
           dir);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("failed.csv")));
  r = Iloc("track --method dr --format plaza --input nowhere --out " + dir.File("p.csv"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
}

// A mark is scored at the position at its time: between the two steps
// around it (as refine scores its path), not at the next step's end.
TEST(Cli, TrackScoresEachMarkBetweenTheStepsAroundIt) {
  const std::string session =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  testing::TempDir dir("track_marks");
  const Result r = Iloc("track --method dr --format session --input " + session + " --out " +
                            dir.File("dr.csv") + " --json",
                        dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  std::vector<std::pair<double, Eigen::Vector2d>> poses;
  std::istringstream csv(testing::ReadText(dir.File("dr.csv")));
  std::string line;
  std::getline(csv, line);
  while (std::getline(csv, line)) {
    char id[64];
    double t, x, y, sx, sy;
    ASSERT_EQ(std::sscanf(line.c_str(), "%63[^,],%lf,%lf,%lf,%lf,%lf", id, &t, &x, &y, &sx, &sy),
              6);
    poses.push_back({t, {x, y}});
  }
  const Session s = ReadSession(session);
  ASSERT_GT(s.marks.size(), 3u);
  const std::vector<double> errors = j["mark_errors_m"].get<std::vector<double>>();
  ASSERT_EQ(errors.size(), s.marks.size() - 1);
  std::size_t between = 0;  // marks away from any step's time
  for (std::size_t i = 1; i < s.marks.size(); ++i) {
    const double t = NsToSeconds(s.marks[i].t_ns);
    const auto next = std::lower_bound(poses.begin(), poses.end(), t,
                                       [](const auto& p, double v) { return p.first < v; });
    if (next == poses.begin() || next == poses.end()) continue;  // not between two steps
    const auto& a = *std::prev(next);
    const double f = (t - a.first) / (next->first - a.first);
    const Eigen::Vector2d at = a.second + f * (next->second - a.second);
    const Eigen::Vector2d mark(s.marks[i].x_m, s.marks[i].y_m);
    EXPECT_NEAR(errors[i - 1], (at - mark).norm(), 0.01) << "mark " << i;
    between += (next->second - at).norm() > 0.05;
  }
  EXPECT_GT(between, 5u);  // so the next step's end would score otherwise
}

// The refined trajectory's CSV (t_s,x_m,y_m,...) as (time, position).
std::vector<std::pair<double, Eigen::Vector2d>> ReadTrajectoryCsv(const std::string& path) {
  std::istringstream csv(testing::ReadText(path));
  std::string line;
  std::getline(csv, line);  // the header
  std::vector<std::pair<double, Eigen::Vector2d>> rows;
  while (std::getline(csv, line)) {
    double t, x, y;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &t, &x, &y) == 3) rows.push_back({t, {x, y}});
  }
  return rows;
}

// The largest distance between the command's refined walk and the library's.
double LargestGap(const std::vector<std::pair<double, Eigen::Vector2d>>& cli,
                  const MapBuildResult& lib) {
  double gap = 0;
  for (const auto& [t, xy] : cli) {
    gap = std::max(
        gap,
        (lib.tracks.front().PositionAt(static_cast<TimeNs>(std::llround(t * 1e9))) - xy).norm());
  }
  return gap;
}

// --multi-start and --reseed-rounds: auto runs both starts where a walk has
// one anchor (re-seeded), not where every mark holds it; a bad count is a
// usage error naming the flag; refine, which holds the map, says they do not
// apply.
TEST(Cli, TheMultiStartRunsWhereAWalkHasOneAnchor) {
  testing::TempDir dir("multi_start");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-";
  const std::string in = "build-map --input " + data + "1.session.jsonl " + data +
                         "2.session.jsonl --quiet --json --out ";
  auto build = [&](const std::string& out, const std::string& extra) {
    Result r = Iloc(in + dir.File(out) + extra, dir);
    EXPECT_EQ(r.code, 0) << r.err;
    return r.code == 0 ? nlohmann::json::parse(r.out) : nlohmann::json::object();
  };
  const nlohmann::json first = build("first", " --anchors first");
  EXPECT_EQ(first["starts_tried"], 2);
  EXPECT_TRUE(first["start_kept_how"] == "trilaterated" ||
              first["start_kept_how"] == "coarse-to-fine")
      << first["start_kept_how"];
  EXPECT_EQ(first["option_defaults"]["multi-start"], "auto");
  EXPECT_EQ(first["option_defaults"]["reseed-rounds"], "auto");
  const nlohmann::json off = build("off", " --anchors first --multi-start off --reseed-rounds 0");
  EXPECT_EQ(off["starts_tried"], 0);
  EXPECT_EQ(off["reseed_solves"], 0);
  EXPECT_LE(first["final_cost"].get<double>(), off["final_cost"].get<double>() * (1 + 1e-6));
  const nlohmann::json all = build("all", " --anchors all");
  EXPECT_EQ(all["starts_tried"], 0);
  EXPECT_EQ(all["reseed_solves"], 0);
  for (const char* v : {"-3", "x", "101"}) {
    Result bad = Iloc(in + dir.File("bad") + " --reseed-rounds " + v, dir);
    EXPECT_NE(bad.code, 0) << v;
    EXPECT_NE(bad.err.find("--reseed-rounds: '" + std::string(v) +
                           "' is not auto or an integer in [0, 100]"),
              std::string::npos)
        << bad.err;
  }
  const nlohmann::json given = build("given", " --anchors first --reseed-rounds auto");
  EXPECT_EQ(given["final_cost"], first["final_cost"]);
  Result r = Iloc("refine --input " + data + "3.session.jsonl --map " + dir.File("all/map.json") +
                      " --out " + dir.File("r.csv") + " --quiet --multi-start on",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  bool said = false;
  for (const auto& w : j["warnings"]) {
    said =
        said || w.get<std::string>().find("--multi-start does not apply here") != std::string::npos;
  }
  EXPECT_TRUE(said) << j["warnings"];
}

// RefineSession (#17): a C++ caller gets what `iloc refine` gives, with the
// command's defaults as the struct's.
TEST(Cli, RefineSessionIsWhatIlocRefineDoesWithItsDefaults) {
  testing::TempDir dir("refine_session");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-";
  Result r = Iloc("build-map --input " + data + "1.session.jsonl " + data +
                      "2.session.jsonl --out " + dir.File("m") + " --quiet",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string session = data + "3.session.jsonl";
  r = Iloc("refine --input " + session + " --map " + dir.File("m/map.json") + " --out " +
               dir.File("r.csv") + " --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  {
    // Each mark after the first (the anchor) scored, as track reports them:
    // the walk's 23 marks give 22, whose mean is the reported one.
    const nlohmann::json j = nlohmann::json::parse(r.out);
    const nlohmann::json& row = j["per_session"][0];
    ASSERT_EQ(row["mark_errors_m"].size(), 22u) << row;
    ASSERT_EQ(row["dr_mark_errors_m"].size(), 22u);
    EXPECT_EQ(j["marks_scored"], 22);
    double sum = 0, dr_sum = 0;
    for (std::size_t k = 0; k < 22; ++k) {
      sum += row["mark_errors_m"][k].get<double>();
      dr_sum += row["dr_mark_errors_m"][k].get<double>();
    }
    EXPECT_NEAR(sum / 22, row["mark_error_mean_m"].get<double>(), 1e-9);
    EXPECT_NEAR(dr_sum / 22, row["dr_mark_error_mean_m"].get<double>(), 1e-9);
  }
  const auto cli = ReadTrajectoryCsv(dir.File("r.csv"));
  ASSERT_GT(cli.size(), 100u);
  const LandmarkMap map = ReadLandmarkMap(dir.File("m/map.json"));
  const MapBuildResult lib = RefineSession(ReadSession(session), map);
  ASSERT_TRUE(lib.summary.IsSolutionUsable()) << lib.summary.message;
  ASSERT_EQ(lib.tracks.size(), 1u);
  // The CSV's 1 ms times and 1 mm positions are the only difference.
  EXPECT_LT(LargestGap(cli, lib), 5e-3);
  // So the comparison can fail: a refinement with another setting is not it.
  RefineSessionOptions other;
  other.refine.solver.rssi_sigma_db = 1.0;
  other.refine.use_map_rssi_sigma = false;
  EXPECT_GT(LargestGap(cli, RefineSession(ReadSession(session), map, other)), 0.01);
  RefineSessionOptions bad;
  bad.track.node_merge_s = -1;
  EXPECT_THROW(RefineSession(ReadSession(session), map, bad), std::invalid_argument);
}

// The map of three ILC site2 F3 traces built with the floor plan into
// DIR/m (the floor-plan refine tests' map); `extra` flags are added.
Result BuildF3ThreeTraceMap(const std::string& floor, const testing::TempDir& dir,
                            const std::string& extra) {
  const std::string p = floor + "/path_data_files/";
  return Iloc("build-map --format ilc --input " + p + "5dd38ffd27889b0006b76aca.txt " + p +
                  "5dd38fff44333f00067aa387.txt " + p + "5dd3901227889b0006b76ad4.txt --out " +
                  dir.File("m") + " --floor-plan " + floor + " --quiet" + extra,
              dir);
}

// A map whose refine settings were chosen without a floor plan, refined
// with one: nothing measured its WiFi over a plan, so the walk is the
// particles' path over the plan and the map's WiFi as it is (what every
// map built with a plan chose on site2), said in the JSON's notes, not a
// solve at the default sigma with a warning; --rssi-sigma-db still solves.
TEST(Cli, AMapChosenWithoutAPlanRefinedWithOneKeepsTheParticles) {
  const std::string floor = testing::SharedData("ilc/site2/F3");
  if (floor.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("without_plan");
  std::vector<std::string> traces;
  for (const auto& e : std::filesystem::directory_iterator(floor + "/path_data_files")) {
    traces.push_back(e.path().string());
  }
  std::sort(traces.begin(), traces.end());
  ASSERT_GE(traces.size(), 9u);
  std::string in;  // eight: enough held-out walks for the refine settings' choice
  for (std::size_t i = 0; i < 8; ++i) in += " " + traces[i];
  Result r =
      Iloc("build-map --format ilc --input" + in + " --out " + dir.File("m") + " --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const LandmarkMap map = ReadLandmarkMap(dir.File("m/map.json"));
  ASSERT_GT(map.refine_rssi_sigma_db, 0);
  ASSERT_FALSE(map.RefineChosenWithPlan());
  {
    // The build says where its held-out walks found its WiFi of no use.
    const nlohmann::json summary =
        nlohmann::json::parse(testing::ReadText(dir.File("m/summary.json")));
    const bool said = summary["warnings"].dump().find(
                          "its WiFi placed the marks no better "
                          "than") != std::string::npos;
    EXPECT_EQ(said, map.refine_start == LandmarkMap::kRefineDeadReckoningAsIs ||
                        map.ekf_grid_rssi_sigma_db == 0)
        << summary["warnings"] << " refine_start " << map.refine_start << ", ekf grid "
        << map.ekf_grid_rssi_sigma_db;
    // These eight walks (measured 2026-12-25): refine keeps the dead
    // reckoning, the seeded EKF reads the map's WiFi.
    if (map.refine_start == LandmarkMap::kRefineDeadReckoningAsIs &&
        map.ekf_grid_rssi_sigma_db > 0) {
      EXPECT_NE(summary["warnings"].dump().find(
                    "placed the marks no better than their dead reckoning: refine keeps it "
                    "(refine_start 'dead-reckoning as is'); the APs are mapped, but this map's "
                    "radio model does not locate new walks here (with --floor-plan, refine and "
                    "the particles use the plan)"),
                std::string::npos)
          << summary["warnings"];
    }
  }
  auto refine = [&](const std::string& extra) {
    return Iloc("refine --format ilc --input " + traces[8] + " --map " + dir.File("m/map.json") +
                    " --floor-plan " + floor + " --out " + dir.File("r.csv") + " --json" + extra,
                dir);
  };
  r = refine("");
  ASSERT_TRUE(r.code == 0 || r.code == 2) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["keep_start"], "particles+plan+wifi as is");
  EXPECT_NE(j["keep_start_from"].get<std::string>().find("chosen without a floor plan"),
            std::string::npos)
      << j["keep_start_from"];
  EXPECT_TRUE(j["start_kept_how"] == "particles+plan+wifi as is" ||
              j["start_kept_how"] == "particles+plan as is")
      << j["start_kept_how"];
  ASSERT_TRUE(j.contains("notes")) << j;
  EXPECT_NE(j["notes"].dump().find("the particles' path over the plan"), std::string::npos)
      << j["notes"];
  EXPECT_NE(r.err.find("iloc refine: note: the map's refine settings were chosen for "
                       "refinements without a floor plan"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(j["warnings"].dump().find("uses the default"), std::string::npos) << j["warnings"];
  r = refine(" --quiet --rssi-sigma-db 8");
  ASSERT_TRUE(r.code == 0 || r.code == 2) << r.err;
  const nlohmann::json own = nlohmann::json::parse(r.out);
  EXPECT_EQ(own["keep_start"], "lowest-cost");
  EXPECT_EQ(own["rssi_sigma_db"], 8.0);
  EXPECT_FALSE(own["start_kept_unsolved"].get<bool>());
  // --hold soft searches no start: the JSON says so, and a warning that the
  // plan's starts apply with --hold fixed only.
  r = refine(" --quiet --hold soft");
  ASSERT_TRUE(r.code == 0 || r.code == 2) << r.err;
  const nlohmann::json soft = nlohmann::json::parse(r.out);
  EXPECT_EQ(soft["keep_start_from"], "--hold soft");
  EXPECT_EQ(soft["starts_tried"], 0);
  EXPECT_EQ(soft["rssi_sigma_db"], 4.0);  // refine's default: the WiFi read, not ignored
  EXPECT_NE(soft["warnings"].dump().find("apply with --hold fixed only"), std::string::npos)
      << soft["warnings"];
}

// A refinement with a plan that the map's radio model pulls far from both
// estimates of the walk that do not rest on it (its dead reckoning and the
// particles over the plan) is not usable (issue 15, "an honest usable").
// Here the map's APs are moved 30 m west: the walk refined against them
// lands metres from both.
TEST(Cli, RefineFarFromItsDeadReckoningAndTheParticlesIsNotUsable) {
  const std::string floor = testing::SharedData("ilc/site2/F3");
  if (floor.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("disagree");
  const std::string p = floor + "/path_data_files/";
  Result r = BuildF3ThreeTraceMap(floor, dir, "");
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json map = nlohmann::json::parse(testing::ReadText(dir.File("m/map.json")));
  for (nlohmann::json& l : map["landmarks"]) l["x_m"] = l["x_m"].get<double>() - 30.0;
  testing::WriteText(dir.File("moved.json"), map.dump());
  auto refine = [&](const std::string& extra) {
    return Iloc("refine --format ilc --input " + p + "5dd38fff44333f00067aa387.txt --map " +
                    dir.File("moved.json") + " --floor-plan " + floor + " --out " +
                    dir.File("r.csv") + " --json --quiet" + extra,
                dir);
  };
  // Off: usable, and the three distances reported.
  r = refine(" --disagreement-margin-m 0");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json off = nlohmann::json::parse(r.out);
  ASSERT_TRUE(off.contains("agreement_m")) << off;
  const double to_dr = off["agreement_m"]["dead_reckoning"].get<double>();
  const double to_particles = off["agreement_m"]["particles+plan"].get<double>();
  const double between = off["agreement_m"]["dead_reckoning_to_particles"].get<double>();
  // Pulled by the moved APs: metres from both, and placed worse than its
  // dead reckoning.
  const double beyond = std::min(to_dr, to_particles) - 1.5 * between;
  ASSERT_GT(beyond, 0.4) << off["agreement_m"];
  EXPECT_GT(off["mark_error_mean_m"].get<double>(), off["dr_mark_error_mean_m"].get<double>());
  // A margin just under how far it is: not usable, nothing written, the
  // reason said; just over: usable.
  std::filesystem::remove(dir.File("r.csv"));
  r = refine(" --disagreement-margin-m " + std::to_string(beyond - 0.2));
  EXPECT_EQ(r.code, 2) << r.err;
  const nlohmann::json on = nlohmann::json::parse(r.out);
  EXPECT_FALSE(on["usable"].get<bool>());
  EXPECT_NE(on["message"].get<std::string>().find("far from both estimates of the walk"),
            std::string::npos)
      << on["message"];
  EXPECT_FALSE(std::filesystem::exists(dir.File("r.csv")));
  r = refine(" --disagreement-margin-m " + std::to_string(beyond + 0.2));
  EXPECT_EQ(r.code, 0) << r.err;
  // Without the plan there is no particle path to check against.
  r = Iloc("refine --format ilc --input " + p + "5dd38fff44333f00067aa387.txt --map " +
               dir.File("moved.json") + " --out " + dir.File("r2.csv") + " --json --quiet",
           dir);
  ASSERT_TRUE(r.code == 0 || r.code == 2) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out).contains("agreement_m"));
}

// A refined session whose readings do not fall with distance (every RSSI
// -60 dBm): refine's one shared path-loss pair leaves gamma's bounds, and
// the message says so once, as the pair's, not as each AP's.
TEST(Cli, RefineNamesTheSharedPathLossPairThatDoesNotFit) {
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  testing::TempDir dir("shared_pair");
  Result r = Iloc("build-map --input " + data + "/corridor-walker-1.session.jsonl " + data +
                      "/corridor-walker-2.session.jsonl --out " + dir.File("m") + " --quiet",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string walk = testing::ReadText(data + "/corridor-walker-3.session.jsonl");
  std::string flat;
  std::size_t from = 0, at;
  while ((at = walk.find("\"rssi_dbm\":", from)) != std::string::npos) {
    const std::size_t value = at + 11, end = walk.find_first_of(",}", value);
    flat += walk.substr(from, value - from) + "-60";
    from = end;
  }
  flat += walk.substr(from);
  ASSERT_NE(flat, walk);
  testing::WriteText(dir.File("flat.session.jsonl"), flat);
  r = Iloc("refine --input " + dir.File("flat.session.jsonl") + " --map " + dir.File("m/map.json") +
               " --out " + dir.File("f.csv") + " --json",
           dir);
  EXPECT_EQ(r.code, 2) << r.err;
  const std::string message = nlohmann::json::parse(r.out)["message"].get<std::string>();
  EXPECT_NE(message.find("the shared path-loss pair's gamma"), std::string::npos) << message;
  EXPECT_NE(message.find("1 check(s)"), std::string::npos) << message;
  EXPECT_EQ(message.find("AP(s) with gamma"), std::string::npos) << message;
  EXPECT_NE(r.err.find("solution not usable, nothing written"), std::string::npos) << r.err;
}

// A floor plan (ILC site2 F3): build-map and refine keep the poses where
// people walk, and refine tries several starts (map matching has minima).
TEST(Cli, RefineWithAFloorPlanKeepsTheWalkInTheCorridors) {
  const std::string floor = testing::SharedData("ilc/site2/F3");
  if (floor.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("floor_plan");
  const std::string p = floor + "/path_data_files/";
  Result r = BuildF3ThreeTraceMap(floor, dir, " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json built = nlohmann::json::parse(r.out);
  EXPECT_GT(built["walkable_residuals"].get<int>(), 0);
  // One count of the map's APs (issue 18): the summary's, map.json's and
  // the report's agree; the solve's holds those the data did not place too.
  const std::size_t in_map =
      nlohmann::json::parse(testing::ReadText(dir.File("m/map.json")))["landmarks"].size();
  EXPECT_EQ(built["aps"].get<std::size_t>(), in_map);
  EXPECT_GT(built["aps_unplaced"].get<std::size_t>(), 0u);  // so the counts differ here
  EXPECT_EQ(built["aps_solved"].get<std::size_t>(),
            in_map + built["aps_unplaced"].get<std::size_t>());
  EXPECT_NE(testing::ReadText(dir.File("m/report.html"))
                .find("<th>landmarks</th><td>" + std::to_string(in_map) + " WiFi APs</td>"),
            std::string::npos);
  // The fourth trace refined against the map with the plan (extra flags).
  auto refine = [&](const std::string& csv, const std::string& extra) {
    return Iloc("refine --format ilc --input " + p + "5dd398d327889b0006b76b87.txt --map " +
                    dir.File("m/map.json") + " --floor-plan " + floor + " --out " + dir.File(csv) +
                    " --json" + extra,
                dir);
  };
  r = refine("r.csv", "");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  {
    // The library's RefineSession with the plan gives the same walk.
    RefineSessionOptions o;
    const WalkableGrid plan(ReadIlcFloorPlan(floor), 0.25);
    o.floor_plan = &plan;
    const MapBuildResult lib = RefineSession(ReadIlcTrace(p + "5dd398d327889b0006b76b87.txt"),
                                             ReadLandmarkMap(dir.File("m/map.json")), o);
    ASSERT_TRUE(lib.summary.IsSolutionUsable()) << lib.summary.message;
    EXPECT_LT(LargestGap(ReadTrajectoryCsv(dir.File("r.csv")), lib), 5e-3);
  }
  // 7 heading biases x 3 step scales, and the particles' path over the
  // plan; none over the plan with the map's WiFi: read as `iloc track
  // --method particle` reads it (fresh readings of -80 dBm or more), this
  // walk hears none of the map's APs.
  EXPECT_EQ(j["starts_tried"], 22);
  EXPECT_TRUE(j.contains("start_kept_how"));
  {
    // A start kept as it is by the map's choice says that no solve ran
    // (three walks choose none: the choice written into a copy of the map).
    EXPECT_EQ(j.value("notes", nlohmann::json::array()).dump().find("no local solve ran"),
              std::string::npos);
    nlohmann::json chose = nlohmann::json::parse(testing::ReadText(dir.File("m/map.json")));
    chose["refine_start"] = "particles+plan as is";
    chose["refine_rssi_sigma_db"] = 8;
    testing::WriteText(dir.File("chose.json"), chose.dump());
    for (const std::string keep : {"", " --keep-start map", " --keep-start lowest-cost"}) {
      const Result k =
          Iloc("refine --format ilc --input " + p + "5dd398d327889b0006b76b87.txt --map " +
                   dir.File("chose.json") + " --floor-plan " + floor + " --out " +
                   dir.File("k.csv") + " --json --quiet" + keep,
               dir);
      ASSERT_EQ(k.code, 0) << keep << k.err;
      const nlohmann::json jk = nlohmann::json::parse(k.out);
      const bool said = jk.value("notes", nlohmann::json::array())
                            .dump()
                            .find(
                                "kept as it is, as the map's held-out walks chose (map.json "
                                "refine_start): no local solve ran") != std::string::npos;
      EXPECT_EQ(said, keep != " --keep-start lowest-cost")
          << keep << jk.value("notes", nlohmann::json::array());
      if (said) EXPECT_EQ(jk["start_kept_how"], "particles+plan as is");
    }
  }
  // This walk hears none of the map's APs (among its 20 strongest per
  // scan): the plan refines it, and the summary says the map did not.
  EXPECT_EQ(j["map_readings"], 0);
  EXPECT_NE(j["warnings"].dump().find("not tied to the map"), std::string::npos) << j["warnings"];
  EXPECT_GT(j["walkable_residuals"].get<int>(), 0);
  // The refined walk is nearer the corridors than its dead reckoning.
  const WalkableGrid grid(ReadIlcFloorPlan(floor), 0.25);
  std::istringstream csv(testing::ReadText(dir.File("r.csv")));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "t_s,x_m,y_m,dr_x_m,dr_y_m");
  double refined = 0, dead = 0;
  std::size_t n = 0;
  while (std::getline(csv, line)) {
    double t, x, y, dx, dy;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf", &t, &x, &y, &dx, &dy), 5) << line;
    refined += grid.DistanceAt({x, y});
    dead += grid.DistanceAt({dx, dy});
    ++n;
  }
  ASSERT_GT(n, 50u);
  EXPECT_LT(refined, 0.5 * dead) << "mean distance from walkable: refined " << refined / n
                                 << " m, dead reckoning " << dead / n << " m";
  // Three traces are too few to choose the start by held-out marks: the
  // lowest cost of all starts, by default; the particles' path alone when
  // asked, which is then what is kept.
  EXPECT_EQ(j["keep_start"], "lowest-cost");
  EXPECT_EQ(j["keep_start_from"], "default");
  r = refine("r2.csv", " --quiet --keep-start particles+plan");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json k = nlohmann::json::parse(r.out);
  EXPECT_EQ(k["keep_start"], "particles+plan");
  EXPECT_EQ(k["keep_start_from"], "--keep-start");
  EXPECT_EQ(k["starts_tried"], 2);
  EXPECT_EQ(k["start_kept_how"], "particles+plan");
  // The particles over the plan and the map's WiFi, by name too; this walk
  // hears none of the three traces' APs the map kept, so (as documented)
  // that start is the plan's alone, and the JSON says no reading was used.
  r = refine("r4.csv", " --quiet --keep-start particles+plan+wifi");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json w = nlohmann::json::parse(r.out);
  EXPECT_EQ(w["keep_start"], "particles+plan+wifi");
  EXPECT_EQ(w["map_readings"], 0);
  EXPECT_EQ(w["start_kept_how"], "particles+plan") << w.dump();
  EXPECT_NE(w["warnings"].dump().find("no reading of the map's landmarks was used"),
            std::string::npos);
  // The same walk said to be of another floor: this floor's plan would fit
  // it into corridors it never walked, refused (exit 1, no CSV); without the
  // plan, none of its readings of the map's APs used, it is not usable
  // either (exit 2, no CSV).
  std::string text = testing::ReadText(p + "5dd398d327889b0006b76b87.txt");
  const std::size_t at = text.find("FloorName:F3");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 12, "FloorName:F7");
  testing::WriteText(dir.File("elsewhere.txt"), text);
  r = Iloc("refine --format ilc --input " + dir.File("elsewhere.txt") + " --map " +
               dir.File("m/map.json") + " --floor-plan " + floor + " --out " +
               dir.File("elsewhere.csv") + " --json",
           dir);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("session 'elsewhere' was recorded on floor 'F7', the floor plan " + floor +
                       " is of floor 'F3': a plan of another floor?"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("elsewhere.csv")));
  r = Iloc("refine --format ilc --input " + dir.File("elsewhere.txt") + " --map " +
               dir.File("m/map.json") + " --out " + dir.File("elsewhere.csv") + " --json",
           dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("the map on floor 'F3': a map of another floor? None of its readings of "
                       "the map's landmarks could be used"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("elsewhere.csv")));
  r = Iloc("refine --format ilc --input " + p + "5dd398d327889b0006b76b87.txt --map " +
               dir.File("m/map.json") + " --out " + dir.File("r3.csv") +
               " --keep-start particles+plan",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--keep-start"), std::string::npos) << r.err;
  // Particles over the plan, from the trace's first waypoint (track reads
  // sessions: the trace imported first).
  ASSERT_EQ(Iloc("import --format ilc --input " + p + "5dd398d327889b0006b76b87.txt --out " +
                     dir.File("s") + " --quiet",
                 dir)
                .code,
            0);
  r = Iloc("track --method particle --format session --input " + dir.File("s") + " --floor-plan " +
               floor + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json pj = nlohmann::json::parse(r.out);
  EXPECT_EQ(pj["mark_errors_m"].size(), 14u);  // 15 waypoints, the first is the start
  EXPECT_GT(pj["particle_resamples"].get<int>(), 0);
  EXPECT_FALSE(pj.contains("nees_mean"));  // particles have no filter covariance
  r = Iloc("track --method particle --format session --input " + dir.File("s"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("needs --floor-plan"), std::string::npos) << r.err;
  // Plaza has no floor plan: refused before any input is read.
  r = Iloc(
      "build-map --format plaza --input nowhere --out " + dir.File("p") + " --floor-plan " + floor,
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--floor-plan needs sessions"), std::string::npos) << r.err;
  // A bad plan is named, before the inputs are read.
  r = Iloc("refine --format ilc --input nowhere --map nowhere --out " + dir.File("x.csv") +
               " --floor-plan " + dir.File("no_plan"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("floor_info.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no_plan: no such folder"), std::string::npos) << r.err;
  // One of the plan's files given for its folder: said so.
  testing::WriteText(dir.File("geojson_map.json"), "{}");
  r = Iloc("refine --format ilc --input nowhere --map nowhere --out " + dir.File("x.csv") +
               " --floor-plan " + dir.File("geojson_map.json"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("a file; expected the floor's folder"), std::string::npos) << r.err;
}

TEST(Cli, PlanGivesEachFloorItsFloorPlan) {
  const std::string site = testing::SharedData("ilc/site2");
  if (site.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("plan_plans");
  Result r = Iloc("plan --format ilc --input " + site + "/F3/path_data_files " + site +
                      "/F4/path_data_files --out-root " + dir.File("maps") + " --floor-plans " +
                      site + " --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["count"], 2);
  for (const auto& job : j["jobs"]) {
    const std::vector<std::string> argv = job["argv"].get<std::vector<std::string>>();
    const auto it = std::find(argv.begin(), argv.end(), "--floor-plan");
    ASSERT_NE(it, argv.end());
    EXPECT_EQ(std::filesystem::path(*(it + 1)).filename().string(),
              job["floor"].get<std::string>());
  }
  // No plan for a floor that has none.
  r = Iloc("plan --format ilc --input " + site + "/F3/path_data_files --out-root " +
               dir.File("maps") + " --floor-plans " + dir.File("empty") + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.find("--floor-plan"), std::string::npos);
}

TEST(Cli, TrackPlazaReportsTheScores) {
  const std::string plaza = testing::SharedData("plaza");
  if (plaza.empty()) GTEST_SKIP() << "../shared/data/plaza is missing";
  testing::TempDir dir("plaza");
  Result r = Iloc("track --method ekf-slam --format plaza --input " + plaza +
                      "/Plaza1 --range-calibration --range-sigma-m 2 --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["landmarks_initialised"], 4);
  EXPECT_LT(j["trajectory_rmse_aligned_m"].get<double>(), 0.85);  // measured 0.77
  EXPECT_LT(j["landmark_rmse_aligned_m"].get<double>(), 1.8);     // measured 1.57
  EXPECT_NEAR(j["range_scale"].get<double>(), 1.057, 0.02);
}

// No veto from the command line: a fourth walk whose readings are noise (a
// phone on another floor) is set aside with its reason and the map built
// from the three others; with --set-aside off it fails the build (exit 2).
TEST(Cli, BuildMapSetsAsideAWalkThatDoesNotFit) {
  testing::TempDir dir("set_aside");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  std::filesystem::create_directories(dir.File("in"));
  for (int w = 1; w <= 3; ++w) {
    const std::string name = "corridor-walker-" + std::to_string(w) + ".session.jsonl";
    std::filesystem::copy_file(data + "/" + name, dir.File("in/" + name));
  }
  std::string text = testing::ReadText(data + "/corridor-walker-1.session.jsonl");
  text =
      std::regex_replace(text, std::regex("\"id\":\"corridor-walker-1\""), "\"id\":\"elsewhere\"");
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> u(-95, -30);
  std::string noisy;
  const std::regex rssi("\"rssi_dbm\":-?[0-9]+");
  auto last = text.cbegin();
  for (std::sregex_iterator it(text.begin(), text.end(), rssi), end; it != end; ++it) {
    noisy.append(last, text.cbegin() + it->position());
    noisy += "\"rssi_dbm\":" + std::to_string(u(rng));
    last = text.cbegin() + it->position() + it->length();
  }
  noisy.append(last, text.cend());
  {
    std::ofstream f(dir.File("in/elsewhere.session.jsonl"));
    f << noisy;
  }
  Result r = Iloc(
      "build-map --input " + dir.File("in") + " --out " + dir.File("map") + " --json --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sessions"], 3);
  ASSERT_EQ(j["excluded_sessions"].size(), 1u) << r.out;
  EXPECT_EQ(j["excluded_sessions"][0]["session"], "elsewhere");
  EXPECT_NE(j["excluded_sessions"][0]["reason"].get<std::string>().find("do not fit"),
            std::string::npos);
  EXPECT_GE(j["rounds"].get<int>(), 2);
  EXPECT_TRUE(j["converged"].is_boolean());
  EXPECT_FALSE(std::filesystem::exists(dir.File("map/trajectories/elsewhere.csv")));
  EXPECT_TRUE(std::filesystem::exists(dir.File("map/trajectories/corridor-walker-1.csv")));
  // summary.json says the same.
  const nlohmann::json summary =
      nlohmann::json::parse(testing::ReadText(dir.File("map/summary.json")));
  EXPECT_EQ(summary["excluded_sessions"], j["excluded_sessions"]);
  r = Iloc("build-map --input " + dir.File("in") + " --out " + dir.File("veto") +
               " --json --quiet --set-aside off",
           dir);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.err.find("elsewhere"), std::string::npos) << r.err;
  r = Iloc(
      "build-map --input " + dir.File("in") + " --out " + dir.File("veto") + " --set-aside maybe",
      dir);
  EXPECT_EQ(r.code, 1);
}

// One AP count for one build: every AP the sessions heard is in map.json
// (summary aps, the EKF seed, the report's landmarks) or left out, counted
// by reason in summary.json and the report alike.
TEST(Cli, EveryApHeardIsInTheMapOrLeftOutByReason) {
  testing::TempDir dir("ap_count");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // The corridor's sessions, walker 1 also hearing one AP only at -99 dBm
  // (below the tracks' floor): heard, but with no reading to solve with.
  std::filesystem::create_directories(dir.path() / "in");
  std::set<std::string> heard;
  for (const char* walker : {"1", "2", "3"}) {
    const std::string name = "corridor-walker-" + std::string(walker) + ".session.jsonl";
    std::istringstream in(testing::ReadText(data + "/" + name));
    std::string line, text;
    int added = 0;
    while (std::getline(in, line)) {
      nlohmann::json j = nlohmann::json::parse(line);
      if (j.value("k", "") == "scan") {
        if (walker == std::string("1") && added < 3) {
          j["readings"].push_back({{"bssid", "02:1c:03:00:00:fe"},
                                   {"ssid", "faint"},
                                   {"rssi_dbm", -99},
                                   {"freq_mhz", 2412},
                                   {"last_seen_t_ns", j["t_ns"]}});
          ++added;
        }
        for (const nlohmann::json& r : j["readings"]) heard.insert(r["bssid"].get<std::string>());
      }
      if (j.value("k", "") == "end") j["readings"] = j["readings"].get<int>() + added;
      text += j.dump() + "\n";
    }
    testing::WriteText(dir.File("in/" + name), text);
  }
  const Result r = Iloc("build-map --input " + dir.File("in") + " --out " + dir.File("m") +
                            " --json --quiet --refine-weight off",
                        dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json summary =
      nlohmann::json::parse(testing::ReadText(dir.File("m/summary.json")));
  const nlohmann::json map = nlohmann::json::parse(testing::ReadText(dir.File("m/map.json")));
  const nlohmann::json seed = nlohmann::json::parse(testing::ReadText(dir.File("m/ekf_seed.json")));
  const nlohmann::json& left = summary["aps_left_out"];
  ASSERT_TRUE(left["total"].is_number()) << summary.dump(1);
  EXPECT_GT(left["total"].get<int>(), 0);  // the corridor has one read from a line
  EXPECT_EQ(left["by_reason"]["no_usable_readings"], 1) << left;
  EXPECT_EQ(left["no_usable_readings_ids"], nlohmann::json::array({"02:1c:03:00:00:fe"}));
  EXPECT_EQ(summary["aps"].get<std::size_t>() + left["total"].get<std::size_t>(), heard.size());
  EXPECT_EQ(map["landmarks"].size(), summary["aps"].get<std::size_t>());
  EXPECT_EQ(seed["landmarks"].size(), summary["aps"].get<std::size_t>());
  std::map<std::string, int> counted;
  for (const char* list : {"dropped", "excluded_aps"}) {
    for (const nlohmann::json& d : summary[list]) ++counted[d["kind"].get<std::string>()];
  }
  int sum = 0;
  counted["no_usable_readings"] = 1;
  for (const auto& [kind, n] : left["by_reason"].items()) {
    EXPECT_EQ(counted[kind], n.get<int>()) << kind;
    sum += n.get<int>();
  }
  EXPECT_EQ(sum, left["total"].get<int>());
  const std::string report = testing::ReadText(dir.File("m/report.html"));
  EXPECT_NE(report.find("<th>landmarks</th><td>" + summary["aps"].dump() + " WiFi APs"),
            std::string::npos);
  EXPECT_NE(report.find("<th>landmarks left out</th><td>" + left["total"].dump() + " ("),
            std::string::npos);
}

// The heading drift is chosen per run (auto, the default) and summary.json
// says which, by what criterion and with both scores; off and on force it.
// One session anchored at its first mark only: RSSI cannot fix the map's
// scale, and summary.json, the JSON and the report say so in a note that
// leaves the map usable; a second anchor elsewhere removes it.
TEST(Cli, BuildMapSaysWhenOnlyThePriorsHoldTheScale) {
  testing::TempDir dir("scale_note");
  const std::string walk =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  auto build = [&](const std::string& anchors, const std::string& out) {
    Result r = Iloc("build-map --input " + walk + " --anchors " + anchors + " --out " +
                        dir.File(out) + " --quiet --json",
                    dir);
    EXPECT_EQ(r.code, 0) << r.err;
    return r.code == 0 ? nlohmann::json::parse(r.out) : nlohmann::json::object();
  };
  const nlohmann::json first = build("first", "first");
  ASSERT_TRUE(first.contains("notes")) << first.dump();
  // The scale's note, and the turn's: held at the dead reckoning's.
  ASSERT_EQ(first["notes"].size(), 2u);
  EXPECT_NE(first["notes"][0].get<std::string>().find("turn about its one anchored place"),
            std::string::npos);
  EXPECT_NE(first["notes"][1].get<std::string>().find("scale rests on the priors"),
            std::string::npos);
  EXPECT_TRUE(first["usable"].get<bool>());
  EXPECT_EQ(first["warnings"], nlohmann::json::array());  // always there, empty
  const nlohmann::json summary =
      nlohmann::json::parse(testing::ReadText(dir.File("first/summary.json")));
  EXPECT_EQ(summary["notes"], first["notes"]);
  EXPECT_NE(testing::ReadText(dir.File("first/report.html")).find("scale rests on the priors"),
            std::string::npos);
  EXPECT_FALSE(build("all", "all").contains("notes"));
}

// Thesis-sim seed 4: one walk, anchored at its first mark only. Its dead
// reckoning's heading is within 0.3 degrees of the truth all along; the turn
// about that mark that no reading sees used to be left wherever the solver
// stopped (a heading bias of -2.4 degrees), and the map then placed the other
// marks worse than the dead reckoning (1.22 against 1.01 m). Its scale is
// such a gauge too (RSSI fits a map k times larger with A shifted): left
// free, the solve stretched the walk by 8.5 % (step scale 1.085) and placed
// the marks at 2.41 m against the dead reckoning's 1.06. Held, the heading
// bias is 0 and the step scale 1, and the marks are placed about as the dead
// reckoning places them (1.12 m: the walk's own scale error, which nothing
// here can see, is most of it).
TEST(Cli, AMapAnchoredAtOnePlaceKeepsTheDeadReckoningsTurnAndScale) {
  testing::TempDir dir("held_turn");
  ASSERT_EQ(
      Iloc("simulate --scenario thesis-sim --seed 4 --quiet --out " + dir.File("sim"), dir).code,
      0);
  const Result r =
      Iloc("build-map --input " + dir.File("sim") + " --truth " + dir.File("sim/truth.json") +
               " --anchors first --out " + dir.File("map") + " --quiet --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["per_session"].size(), 1u);
  const nlohmann::json& s = j["per_session"][0];
  EXPECT_NEAR(s["heading_bias_deg"].get<double>(), 0.0, 0.1) << s;
  EXPECT_NEAR(s["step_scale"].get<double>(), 1.0, 1e-3) << s;
  EXPECT_LT(s["mark_error_mean_m"].get<double>(), 1.25 * s["dr_mark_error_mean_m"].get<double>())
      << s;
  ASSERT_TRUE(j.contains("notes")) << j;
  bool scale_note = false;
  for (const auto& n : j["notes"]) {
    scale_note = scale_note || n.get<std::string>().find(
                                   "held at the dead reckoning's (the step "
                                   "scales' mean at 1)") != std::string::npos;
  }
  EXPECT_TRUE(scale_note) << j["notes"];
  // --step-scale on leaves the mean to the priors: the scale moves again.
  const Result on =
      Iloc("build-map --input " + dir.File("sim") + " --anchors first --step-scale on --out " +
               dir.File("map_on") + " --quiet --json",
           dir);
  ASSERT_EQ(on.code, 0) << on.err;
  const nlohmann::json jo = nlohmann::json::parse(on.out);
  EXPECT_GT(std::abs(jo["per_session"][0]["step_scale"].get<double>() - 1.0), 0.02) << jo;
}

TEST(Cli, BuildMapChoosesTheHeadingDriftAndSaysWhy) {
  testing::TempDir dir("drift");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // (--refine-weight off: this test is about the drift's choice alone.)
  Result r = Iloc("build-map --input " + data + " --out " + dir.File("auto") +
                      " --json --quiet --refine-weight off",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["models"].size(), 1u) << r.out;
  const nlohmann::json& m = j["models"][0];
  EXPECT_EQ(m["model"], "heading_drift");
  EXPECT_TRUE(m["chosen"] == "on" || m["chosen"] == "off") << m;
  ASSERT_TRUE(m["evidence"]["off"].is_number()) << m;
  ASSERT_TRUE(m["evidence"]["on"].is_number()) << m;
  // On only by more than two standard errors of the paired difference.
  EXPECT_EQ(m["chosen"], m["evidence"]["z"].get<double>() > 2.0 ? "on" : "off");
  EXPECT_GE(m["evidence"]["blocks"].get<double>(), 2.0);
  // Counts are integers, scores are not.
  EXPECT_TRUE(m["evidence"]["blocks"].is_number_integer()) << m;
  EXPECT_TRUE(m["evidence"]["readings"].is_number_integer()) << m;
  EXPECT_TRUE(m["evidence"]["z"].is_number_float()) << m;
  EXPECT_NE(m["criterion"].get<std::string>().find("held-out"), std::string::npos);
  r = Iloc("build-map --input " + data + " --out " + dir.File("off") +
               " --json --quiet --heading-drift off --refine-weight off",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out)["models"].empty());
  // Forced on: no choice, and the walks differ from off's.
  r = Iloc("build-map --input " + data + " --out " + dir.File("on") +
               " --json --quiet --heading-drift on --refine-weight off",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json on = nlohmann::json::parse(r.out);
  EXPECT_TRUE(on["models"].empty());
  const nlohmann::json off = nlohmann::json::parse(testing::ReadText(dir.File("off/summary.json")));
  EXPECT_NE(on["final_cost"].get<double>(), off["final_cost"].get<double>());
  r = Iloc("build-map --input " + data + " --out " + dir.File("bad") +
               " --heading-drift on --heading-drift-deg 0",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--heading-drift-deg"), std::string::npos) << r.err;
  r = Iloc("build-map --input " + data + " --out " + dir.File("bad") +
               " --heading-drift auto --heading-bias off",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--heading-bias on"), std::string::npos) << r.err;
  // --path-loss auto: the path-loss model first, then the drift, each with
  // its evidence; the map is the chosen model's (one gamma when shared).
  r = Iloc("build-map --input " + data + " --out " + dir.File("pl") +
               " --json --quiet --refine-weight off --path-loss auto",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["models"].size(), 2u) << r.out;
  const nlohmann::json& pl = j["models"][0];
  EXPECT_EQ(pl["model"], "path_loss");
  EXPECT_EQ(j["models"][1]["model"], "heading_drift");
  // The corridor's APs have their own pairs: per-ap (measured z 5.5).
  EXPECT_EQ(pl["chosen"], "per-ap") << pl;
  EXPECT_GT(pl["evidence"]["z"].get<double>(), 2.0) << pl;
  ASSERT_TRUE(pl["evidence"]["shared"].is_number()) << pl;
  ASSERT_TRUE(pl["evidence"]["per-ap"].is_number()) << pl;
  const LandmarkMap made = ReadLandmarkMap(dir.File("pl/map.json"));
  std::set<double> gammas;
  for (const MapAp& ap : made.aps) gammas.insert(ap.path_loss.gamma);
  ASSERT_GE(made.aps.size(), 2u);
  EXPECT_EQ(gammas.size() == 1, pl["chosen"] == "shared") << gammas.size();
  r = Iloc("build-map --input " + data + " --out " + dir.File("bad") + " --path-loss sometimes",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("auto"), std::string::npos) << r.err;
  // Refine holds the map's pairs: nothing for auto to choose between.
  for (const char* flag : {"--path-loss auto", "--device-offsets auto"}) {
    r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
                 dir.File("pl/map.json") + " --out " + dir.File("r.csv") + " " + std::string(flag),
             dir);
    EXPECT_EQ(r.code, 1) << flag;
    EXPECT_NE(r.err.find("build-map chooses it"), std::string::npos) << r.err;
  }
}

TEST(Cli, BuildMapWritesTheMapAndItsProductsAndOthersReadThem) {
  testing::TempDir dir("build_map");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const std::string out = dir.File("map");
  // Drift off: with it on (what auto chooses here: held-out cost 0.494 vs
  // 0.507 per reading, z 3.9 over 37 blocks) the walks fit better (1.11 vs
  // 1.64 m aligned) but walker 3's refine below lands 5.94 m off against
  // 2.21 m (DR 3.68 m): a known case where the held-out criterion and the
  // refine disagree (docs).
  Result r = Iloc("build-map --input " + data + " --truth " + data + "/truth.json --out " + out +
                      " --json --quiet --heading-drift off",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  for (const char* key :
       {"sessions", "aps", "poses", "residuals", "initial_cost", "final_cost", "solve_seconds",
        "usable", "trajectory_rmse_m", "trajectory_rmse_aligned_m", "ap_error_mean_m", "gauge"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["sessions"], 3);
  EXPECT_TRUE(j["usable"].get<bool>());
  // The whole solve phase (model choices and their held-out refinements
  // too) against the map's final solve alone; neither in summary.json.
  EXPECT_GT(j["solve_wall_seconds"].get<double>(), j["solve_seconds"].get<double>());
  {
    const nlohmann::json summary = nlohmann::json::parse(testing::ReadText(out + "/summary.json"));
    EXPECT_FALSE(summary.contains("solve_wall_seconds"));
  }
  {
    // The map records the floor its sessions name; a session of another
    // floor is said by refine and track (JSON warnings and stderr).
    const nlohmann::json m = nlohmann::json::parse(testing::ReadText(out + "/map.json"));
    EXPECT_EQ(m["floor"], "F1");
    EXPECT_EQ(m["building"], "corridor");
    ASSERT_TRUE(WriteWalkOnFloor(data + "/corridor-walker-3.session.jsonl", "F2",
                                 dir.File("other-floor.session.jsonl")));
    const std::string said =
        "session 'corridor-walker-3' was recorded on floor 'F2', the map on floor 'F1'";
    Result o = Iloc("refine --input " + dir.File("other-floor.session.jsonl") + " --map " + out +
                        "/map.json --out " + dir.File("other.csv") + " --json",
                    dir);
    EXPECT_NE(o.err.find(said), std::string::npos) << o.err;
    EXPECT_NE(nlohmann::json::parse(o.out)["warnings"].dump().find(said), std::string::npos);
    // Of another floor and hearing none of the map's APs: not usable, and
    // the floor said first.
    std::string unheard = testing::ReadText(dir.File("other-floor.session.jsonl"));
    for (std::size_t at = unheard.find("02:1c:03:"); at != std::string::npos;
         at = unheard.find("02:1c:03:", at)) {
      unheard.replace(at, 9, "02:ff:03:");
    }
    testing::WriteText(dir.File("unheard.session.jsonl"), unheard);
    o = Iloc("refine --input " + dir.File("unheard.session.jsonl") + " --map " + out +
                 "/map.json --out " + dir.File("unheard.csv") + " --json",
             dir);
    EXPECT_EQ(o.code, 2) << o.err;
    EXPECT_NE(o.err.find(said + ": a map of another floor? None of its readings of the map's "
                                "landmarks could be used: it was not refined against this map"),
              std::string::npos)
        << o.err;
    // Said once on stderr: the warning the message gives is not repeated
    // (the JSON's warnings keep it).
    EXPECT_EQ(o.err.find(said, o.err.find(said) + 1), std::string::npos) << o.err;
    EXPECT_NE(nlohmann::json::parse(o.out)["warnings"].dump().find(said), std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(dir.File("unheard.csv")));
    // The same floor's name in another building: said as such.
    std::string elsewhere = testing::ReadText(data + "/corridor-walker-3.session.jsonl");
    const std::size_t b = elsewhere.find("\"building\":\"corridor\"");
    ASSERT_NE(b, std::string::npos);
    elsewhere.replace(b, 21, "\"building\":\"the-mall\"");
    testing::WriteText(dir.File("other-building.session.jsonl"), elsewhere);
    o = Iloc("refine --input " + dir.File("other-building.session.jsonl") + " --map " + out +
                 "/map.json --out " + dir.File("elsewhere.csv") + " --json",
             dir);
    EXPECT_NE(o.err.find("session 'corridor-walker-3' was recorded in building 'the-mall', the "
                         "map in building 'corridor': a map of another building?"),
              std::string::npos)
        << o.err;
    o = Iloc("track --method multi-user-ekf --format session --input " +
                 dir.File("other-floor.session.jsonl") + " --map " + out + "/ekf_seed.json --json",
             dir);
    ASSERT_EQ(o.code, 0) << o.err;
    EXPECT_NE(o.err.find("iloc track: warning: " + said), std::string::npos) << o.err;
    EXPECT_NE(nlohmann::json::parse(o.out)["warnings"].dump().find(said), std::string::npos);
    // A later session that stops the run (given twice): what was warned of
    // before it is still said, before the error.
    o = Iloc("track --method multi-user-ekf --format session --input " +
                 dir.File("other-floor.session.jsonl") + " " +
                 dir.File("other-floor.session.jsonl") + " --map " + out + "/ekf_seed.json --json",
             dir);
    EXPECT_EQ(o.code, 1) << o.err;
    const std::size_t warned = o.err.find("iloc track: warning: " + said);
    ASSERT_NE(warned, std::string::npos) << o.err;
    EXPECT_GT(o.err.find("is given twice"), warned) << o.err;
    EXPECT_NE(o.err.find("is given twice"), std::string::npos) << o.err;
    // A log of the progress does not count the session that failed as done.
    o = Iloc("track --method multi-user-ekf --format session --input " +
                 dir.File("other-floor.session.jsonl") + " " +
                 dir.File("other-floor.session.jsonl") + " --map " + out +
                 "/ekf_seed.json --progress log",
             dir);
    EXPECT_EQ(o.code, 1) << o.err;
    EXPECT_NE(o.err.find("tracking 1 "), std::string::npos) << o.err;
    EXPECT_EQ(o.err.find(" done in "), std::string::npos) << o.err;
    // A map saved by track keeps the floor.
    o = Iloc("track --method multi-user-ekf --format session --input " + data +
                 "/corridor-walker-3.session.jsonl --map " + out + "/ekf_seed.json --save-map " +
                 dir.File("saved.json") + " --json --quiet",
             dir);
    ASSERT_EQ(o.code, 0) << o.err;
    EXPECT_EQ(nlohmann::json::parse(testing::ReadText(dir.File("saved.json")))["floor"], "F1");
    // The map's own floor: nothing said.
    o = Iloc("track --method multi-user-ekf --format session --input " + data +
                 "/corridor-walker-3.session.jsonl --map " + out + "/ekf_seed.json --json",
             dir);
    EXPECT_EQ(o.err.find("recorded on floor"), std::string::npos) << o.err;
    EXPECT_EQ(nlohmann::json::parse(o.out)["warnings"], nlohmann::json::array());
  }
  EXPECT_LT(j["final_cost"].get<double>(), j["initial_cost"].get<double>());
  // All marks anchored: the walks follow the truth within a few metres.
  EXPECT_LT(j["trajectory_rmse_aligned_m"].get<double>(), 2.0);  // measured 1.64 m
  EXPECT_LT(j["ap_error_mean_m"].get<double>(), 7.0);            // measured 5.88 m
  for (const char* f :
       {"map.json", "ekf_seed.json", "radio_map.json", "trajectories/corridor-walker-1.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
  }
  const std::string csv = testing::ReadText(out + "/trajectories/corridor-walker-2.csv");
  EXPECT_EQ(csv.rfind("t_s,x_m,y_m,dr_x_m,dr_y_m,true_x_m,true_y_m\n", 0), 0u);
  // The multi-user EKF starts from the seed: landmarks known from the start.
  r = Iloc("track --method multi-user-ekf --format session --input " + data +
               "/corridor-walker-3.session.jsonl --map " + out + "/ekf_seed.json --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["landmarks_initialised"].get<int>(), j["aps"].get<int>());
  // iloc locate takes the radio map as training data.
  r = Iloc("locate --method wknn --format radiomap --train " + out +
               "/radio_map.json --test-format session --test " + data +
               "/corridor-walker-1.session.jsonl --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["n"].get<int>(), 0);
  // refine: one session against the map, scored on the marks after the first.
  r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " + out +
               "/map.json --out " + dir.File("w3.csv") + " --json --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json rj = nlohmann::json::parse(r.out);
  EXPECT_EQ(rj["marks_scored"], 22);
  EXPECT_LT(rj["mark_error_mean_m"].get<double>(), rj["dr_mark_error_mean_m"].get<double>());
  EXPECT_TRUE(std::filesystem::exists(dir.File("w3.csv")));
  // Three walks are too few to choose the refinement's RSSI sigma by
  // held-out marks: the summary says so, the map records none, and refine
  // uses its own default.
  bool said = false;
  for (const nlohmann::json& m : j["models"]) {
    if (m["model"] != "refine_rssi_sigma_db") continue;
    said = m["chosen"].get<std::string>().rfind("none: 3 session(s)", 0) == 0;
  }
  EXPECT_TRUE(said) << j["models"].dump();
  EXPECT_EQ(rj["rssi_sigma_from"], "default");
  EXPECT_EQ(rj["rssi_sigma_db"], 4.0);
  // A map that records one: refine uses it, unless --rssi-sigma-db is given.
  nlohmann::json map = nlohmann::json::parse(testing::ReadText(out + "/map.json"));
  map["refine_rssi_sigma_db"] = 16;
  testing::WriteText(dir.File("m16.json"), map.dump());
  for (const std::string& flag : {std::string(""), std::string(" --rssi-sigma-db 4")}) {
    r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
                 dir.File("m16.json") + " --out " + dir.File("w3b.csv") + " --json --quiet" + flag,
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json j16 = nlohmann::json::parse(r.out);
    EXPECT_EQ(j16["rssi_sigma_db"], flag.empty() ? 16.0 : 4.0) << flag;
    EXPECT_EQ(j16["rssi_sigma_from"],
              flag.empty() ? "map (refine_rssi_sigma_db)" : "--rssi-sigma-db")
        << flag;
    // The sigma changes the solve: with 4 dB it is the refine above.
    if (flag.empty()) {
      EXPECT_NE(j16["mark_error_mean_m"], rj["mark_error_mean_m"]);
    } else {
      EXPECT_EQ(j16["mark_error_mean_m"], rj["mark_error_mean_m"]);
    }
  }
  // Chosen for refinements with a floor plan: nothing measured the map's
  // WiFi without one, so the walk is its dead reckoning as it is (the WiFi
  // ignored), and stderr says so (unless --quiet); --rssi-sigma-db solves.
  map["refine_start"] = "particles+plan";
  testing::WriteText(dir.File("m16p.json"), map.dump());
  r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
               dir.File("m16p.json") + " --out " + dir.File("w3p.csv") + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json jp = nlohmann::json::parse(r.out);
  EXPECT_EQ(jp["rssi_sigma_db"], 1000.0);
  EXPECT_EQ(jp["keep_start"], "dead-reckoning as is");
  EXPECT_NE(jp["rssi_sigma_from"].get<std::string>().find("chosen with a floor plan"),
            std::string::npos)
      << jp.dump();
  EXPECT_NE(jp["keep_start_from"].get<std::string>().find("chosen with a floor plan"),
            std::string::npos)
      << jp.dump();
  EXPECT_NEAR(jp["mark_error_mean_m"].get<double>(), jp["dr_mark_error_mean_m"].get<double>(),
              1e-9);
  EXPECT_EQ(r.err.find("uses the default"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("note: the map's refine settings were chosen for refinements with a "
                       "floor plan; nothing measured how its WiFi places a walk without one"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find("did not find its WiFi better"), std::string::npos) << r.err;
  r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
               dir.File("m16p.json") + " --out " + dir.File("w3p.csv") +
               " --json --quiet --rssi-sigma-db 4",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["mark_error_mean_m"], rj["mark_error_mean_m"]);
  map.erase("refine_start");
  // The heading drift likewise: none recorded, refine's own (off); the
  // map's unless --heading-drift or --heading-drift-deg is given.
  EXPECT_EQ(rj["heading_drift_from"], "default");
  EXPECT_EQ(rj["heading_drift_deg_per_sqrt_m"], 0.0);
  map["refine_rssi_sigma_db"] = 4;
  map["refine_heading_drift_deg_per_sqrt_m"] = 12;
  testing::WriteText(dir.File("md.json"), map.dump());
  for (const std::string& flag :
       {std::string(""), std::string(" --heading-drift off"),
        std::string(" --heading-drift-deg 12"), std::string(" --heading-bias off")}) {
    // Without a heading bias there is no drift (it turns the bias).
    const bool no_bias = flag == " --heading-bias off";
    r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
                 dir.File("md.json") + " --out " + dir.File("w3d.csv") + " --json --quiet" + flag,
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json jd = nlohmann::json::parse(r.out);
    EXPECT_NEAR(jd["heading_drift_deg_per_sqrt_m"].get<double>(),
                flag == " --heading-drift off" || no_bias ? 0.0 : 12.0, 1e-9)
        << flag;
    EXPECT_EQ(jd["heading_drift_from"],
              flag.empty() ? std::string("map (refine_heading_drift_deg_per_sqrt_m)")
              : no_bias    ? std::string("default")
                           : flag.substr(1, flag.rfind(' ') - 1))
        << flag;
    if (no_bias) continue;
    // The drift changes the solve; off is the refine above.
    if (flag == " --heading-drift off") {
      EXPECT_EQ(jd["mark_error_mean_m"], rj["mark_error_mean_m"]);
    } else {
      EXPECT_NE(jd["mark_error_mean_m"], rj["mark_error_mean_m"]) << flag;
    }
  }
  // A map whose held-out marks chose the dead reckoning (without a plan):
  // refine keeps it as it is, exactly; a sigma given asks for a solve, and
  // so does --keep-start lowest-cost; particles+plan needs a plan.
  map.erase("refine_heading_drift_deg_per_sqrt_m");
  map["refine_rssi_sigma_db"] = 1000;
  map["refine_start"] = "dead-reckoning as is";
  testing::WriteText(dir.File("mdr.json"), map.dump());
  for (const std::string& flag :
       {std::string(""), std::string(" --rssi-sigma-db 16"),
        std::string(" --keep-start lowest-cost"), std::string(" --heading-error off")}) {
    r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
                 dir.File("mdr.json") + " --out " + dir.File("w3dr.csv") + " --json" + flag,
             dir);
    if (flag == " --heading-error off") {
      // Kept as it is, the walk had no smoothing for the flag to shape: said,
      // in the JSON too.
      ASSERT_EQ(r.code, 0) << r.err;
      const nlohmann::json jh = nlohmann::json::parse(r.out);
      EXPECT_EQ(jh["start_kept_how"], "dead-reckoning as is");
      EXPECT_NE(jh["warnings"].dump().find("--heading-error changed nothing: the walk is its "
                                           "start 'dead-reckoning as is' kept as it is"),
                std::string::npos)
          << jh["warnings"].dump();
      EXPECT_NE(r.err.find("--heading-error changed nothing"), std::string::npos) << r.err;
      continue;
    }
    ASSERT_EQ(r.code, 0) << flag << r.err;
    const nlohmann::json jr = nlohmann::json::parse(r.out);
    EXPECT_TRUE(jr["usable"].get<bool>()) << flag;
    if (flag.empty()) {
      EXPECT_EQ(jr["start_kept_how"], "dead-reckoning as is");
      EXPECT_EQ(jr["keep_start"], "dead-reckoning as is");
      EXPECT_EQ(jr["keep_start_from"], "map (refine_start)");
      EXPECT_NEAR(jr["mark_error_mean_m"].get<double>(), jr["dr_mark_error_mean_m"].get<double>(),
                  1e-9);
      EXPECT_NE(r.err.find("the walk is its dead reckoning through its first mark"),
                std::string::npos)
          << r.err;
    } else {
      EXPECT_EQ(r.err.find("the walk is its dead reckoning"), std::string::npos) << r.err;
      // Where the sigma and the start came from, said as they were used.
      if (flag == " --rssi-sigma-db 16") {
        EXPECT_EQ(jr["rssi_sigma_db"], 16.0);
        EXPECT_EQ(jr["rssi_sigma_from"], "--rssi-sigma-db");
        EXPECT_EQ(jr["keep_start_from"],
                  "map (refine_start 'dead-reckoning as is', refined instead: --rssi-sigma-db "
                  "given)");
      } else {
        EXPECT_EQ(jr["rssi_sigma_db"], 4.0);
        EXPECT_EQ(jr["rssi_sigma_from"],
                  "default (the map's 1000 dB goes with its start 'dead-reckoning as is', which "
                  "--keep-start replaced)");
        EXPECT_EQ(jr["keep_start_from"], "--keep-start");
      }
      EXPECT_NE(jr["start_kept_how"], "dead-reckoning as is") << flag;
      EXPECT_EQ(jr["keep_start"], "lowest-cost") << flag;
      EXPECT_GT(std::abs(jr["mark_error_mean_m"].get<double>() -
                         jr["dr_mark_error_mean_m"].get<double>()),
                1e-6)
          << flag;
    }
  }
  // Anchored at every mark, the walk is not what the choice scored: solved
  // and said; the warning is not an estimate outside its prior (it made the
  // refinement unusable before CheckPriors counted only its own).
  r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
               dir.File("mdr.json") + " --out " + dir.File("w3dr.csv") +
               " --json --quiet --anchors all",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  {
    const nlohmann::json ja = nlohmann::json::parse(r.out);
    EXPECT_NE(ja["start_kept_how"], "dead-reckoning as is");
    EXPECT_NE(ja["warnings"].dump().find("'dead-reckoning as is' does not apply here (more marks "
                                         "than the first are anchors)"),
              std::string::npos)
        << ja["warnings"].dump();
  }
  r = Iloc("refine --input " + data + "/corridor-walker-3.session.jsonl --map " +
               dir.File("mdr.json") + " --out " + dir.File("w3dr.csv") +
               " --quiet --keep-start particles+plan",
           dir);
  EXPECT_EQ(r.code, 1);  // a usage error
  EXPECT_NE(r.err.find("--keep-start particles+plan is a start the floor plan gives"),
            std::string::npos)
      << r.err;
}

// A floor plan beside the inputs (an ILC floor folder holds geojson_map.json
// and floor_info.json beside path_data_files/) is recorded for the report,
// which draws it and says the solve did not use it; none beside them, or
// one given with --floor-plan, records no floor_plan_beside_inputs.
TEST(Cli, BuildMapFindsAFloorPlanBesideItsInputsForTheReport) {
  testing::TempDir dir("plan_beside");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  std::filesystem::create_directories(dir.File("floor/sessions"));
  for (const char* name : {"corridor-walker-1.session.jsonl", "corridor-walker-2.session.jsonl"}) {
    std::filesystem::copy_file(data + "/" + name, dir.File(std::string("floor/sessions/") + name));
  }
  auto build = [&](const std::string& out) {
    const Result r = Iloc("build-map --input " + dir.File("floor/sessions") + " --out " +
                              dir.File(out) + " --quiet --refine-weight off",
                          dir);
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(testing::ReadText(dir.File(out + "/summary.json")));
  };
  const nlohmann::json none = build("m0");
  EXPECT_FALSE(none.contains("floor_plan_beside_inputs"));
  EXPECT_EQ(testing::ReadText(dir.File("m0/report.html")).find("class=\"plan-"), std::string::npos);
  testing::WriteText(dir.File("floor/geojson_map.json"),
                     "{\"type\":\"FeatureCollection\",\"features\":[{\"type\":\"Feature\","
                     "\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[-70,-10],[20,-10],"
                     "[20,40],[-70,40],[-70,-10]]]},\"properties\":{}},{\"type\":\"Feature\","
                     "\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[-40,0],[-30,0],"
                     "[-30,10],[-40,10],[-40,0]]]},\"properties\":{\"name\":\"shop\"}}]}");
  testing::WriteText(dir.File("floor/floor_info.json"),
                     "{\"map_info\": {\"width\": 90, \"height\": 50}}");
  const nlohmann::json found = build("m1");
  ASSERT_TRUE(found.contains("floor_plan_beside_inputs")) << found.dump();
  EXPECT_EQ(found["floor_plan_beside_inputs"],
            std::filesystem::canonical(dir.File("floor")).string());
  EXPECT_FALSE(found.contains("floor_plan"));  // not used in the solve
  const std::string html = testing::ReadText(dir.File("m1/report.html"));
  EXPECT_NE(html.find("class=\"plan-"), std::string::npos);
  EXPECT_NE(html.find("was found beside the inputs"), std::string::npos);
  // The same map with or without the plan beside: the solve did not use it.
  EXPECT_EQ(testing::ReadText(dir.File("m0/map.json")), testing::ReadText(dir.File("m1/map.json")));
}

// A floor plan that names another floor than a session's (the geojson's
// features' "floor", as ILC's do) fits the walk into corridors it never
// walked: track and refine refuse the session (exit 1, naming both floors),
// build-map sets it aside (excluded_sessions, a warning) and maps the rest,
// or refuses when none is left. A session of the plan's floor is tracked.
TEST(Cli, AFloorPlanOfAnotherFloorIsRefusedOrSetAside) {
  testing::TempDir dir("plan_floor");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const std::string walk = data + "/corridor-walker-1.session.jsonl";  // F1
  auto plan = [&](const std::string& name, const std::string& floor) {
    return WriteCorridorPlan(dir, name, floor);
  };
  const std::string f2 = plan("f2", "F2"), f1 = plan("f1", "F1");
  const std::string said =
      "session 'corridor-walker-1' was recorded on floor 'F1', the floor plan " + f2 +
      " is of floor 'F2': a plan of another floor?";
  Result r = Iloc("track --method particle --format session --input " + walk + " --floor-plan " +
                      f2 + " --json",
                  dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(said), std::string::npos) << r.err;
  r = Iloc("track --method particle --format session --input " + walk + " --floor-plan " + f1 +
               " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("a plan of another floor"), std::string::npos) << r.err;
  // refine, against a map of the corridor's walks built without a plan.
  r = Iloc("build-map --input " + data + " --out " + dir.File("m") + " --refine-weight off --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = Iloc("refine --input " + walk + " --map " + dir.File("m/map.json") + " --floor-plan " + f2 +
               " --out " + dir.File("r.csv"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(said), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("r.csv")));
  // build-map: a walk of floor F2 beside walker 1 (F1) over F1's plan is set
  // aside with its reason; F2's plan alone leaves nothing to map.
  ASSERT_TRUE(WriteWalkOnFloor(data + "/corridor-walker-2.session.jsonl", "F2",
                               dir.File("w2.session.jsonl")));
  r = Iloc("build-map --input " + walk + " " + dir.File("w2.session.jsonl") + " --floor-plan " +
               f1 + " --out " + dir.File("b") + " --refine-weight off --json",
           dir);
  // (Walked 55 m west of a plan that spans 90 m east, walker 1's build may
  // not be usable, exit 2: what was set aside is in its report either way.)
  EXPECT_TRUE(r.code == 0 || r.code == 2) << r.code << r.err;
  const nlohmann::json b = nlohmann::json::parse(r.out);
  EXPECT_EQ(b["sessions"], 1) << r.out;  // walker 1 alone was solved
  ASSERT_EQ(b["excluded_sessions"].size(), 1u) << r.out;
  EXPECT_EQ(b["excluded_sessions"][0]["session"], "corridor-walker-2");
  EXPECT_NE(b["excluded_sessions"][0]["reason"].get<std::string>().find(
                "was recorded on floor 'F2', the floor plan " + f1 + " is of floor 'F1'"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.err.find("Set aside: a plan of another floor"), std::string::npos) << r.err;
  r = Iloc("build-map --input " + walk + " --floor-plan " + f2 + " --out " + dir.File("c"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no session was recorded on the floor plan's floor: " + said),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("c")));
}

// --covariance off: build-map says its map's APs carry placeholder
// covariances; refine, which holds the map's own and writes no map, does
// not (a helper found the build's warning in refine's JSON).
TEST(Cli, RefineWithoutCovariancesDoesNotWarnOfTheMapsPlaceholders) {
  testing::TempDir dir("no_cov");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const std::string said = "AP covariances not computed";
  Result r = Iloc("build-map --input " + data + " --out " + dir.File("m") +
                      " --refine-weight off --covariance off --quiet --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(nlohmann::json::parse(r.out)["warnings"].dump().find(said), std::string::npos) << r.out;
  r = Iloc(
      "build-map --input " + data + " --out " + dir.File("m2") + " --refine-weight off --quiet",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = Iloc("refine --input " + data + "/corridor-walker-1.session.jsonl --map " +
               dir.File("m2/map.json") + " --out " + dir.File("r.csv") + " --covariance off --json",
           dir);
  ASSERT_TRUE(r.code == 0 || r.code == 2) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["warnings"].dump().find(said), std::string::npos) << r.out;
}

// The EKF's NIS per session (its innovations against its covariance, each
// reading at its own sigma): in the JSON, and a warning where it is above
// what a consistent filter reaches (an RSSI sigma of 0.5 dB against the
// simulator's shadowing: overconfident); none at the default 5 dB; null
// where the EKF corrected with no reading (the defaults place no landmark
// on the corridor: dead reckoning).
TEST(Cli, TrackSaysWhereTheEkfsInnovationsOutgrowItsCovariance) {
  testing::TempDir dir("nis");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const std::string placed = "track --method ekf-slam --format session --input " + data +
                             " --init-max-sigma-fraction none --json";
  Result r = Iloc(placed + " --rssi-sigma-db 0.5", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  const nlohmann::json& w1 = j["per_session"][0];
  ASSERT_TRUE(w1["nis_mean"].is_number()) << w1;
  EXPECT_GT(w1["nis_readings"].get<int>(), 10);
  EXPECT_GT(w1["nis_mean"].get<double>(), 2.0);
  EXPECT_NE(j["warnings"].dump().find("session 'corridor-walker-1': the EKF's innovations are "
                                      "larger than its covariance predicts (mean NIS"),
            std::string::npos)
      << j["warnings"];
  r = Iloc(placed, dir);
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["per_session"][0]["nis_mean"].get<double>(), 1.0) << j["per_session"][0];
  EXPECT_EQ(j["warnings"].dump().find("mean NIS"), std::string::npos) << j["warnings"];
  r = Iloc("track --method ekf-slam --format session --input " + data + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["per_session"][0]["nis_readings"], 0);
  EXPECT_TRUE(j["per_session"][0]["nis_mean"].is_null()) << j["per_session"][0];
}

// A mark at a time the walk was not recorded (a waypoint an hour after its
// trace ended, 500 m off) is left out by build-map and track, and said:
// it had been scored at the walk's clamped end (and anchored a build).
TEST(Cli, AMarkOutsideTheRecordingIsLeftOut) {
  testing::TempDir dir("late_mark");
  const std::string walk =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  std::istringstream in(testing::ReadText(walk));
  std::ostringstream out;
  std::string line;
  long long last = 0;
  while (std::getline(in, line)) {
    const nlohmann::json r = nlohmann::json::parse(line);
    if (r.contains("t_ns")) last = std::max(last, r["t_ns"].get<long long>());
    if (r.value("k", "") == "end") {
      out << "{\"k\":\"mark\",\"t_ns\":" << last + 3600000000000LL << ",\"x_m\":500,\"y_m\":500}\n";
      nlohmann::json end = r;
      end["marks"] = r["marks"].get<int>() + 1;
      line = end.dump();
    }
    out << line << "\n";
  }
  testing::WriteText(dir.File("late.session.jsonl"), out.str());
  Result a = Iloc("track --method dr --format session --input " + walk + " --json", dir);
  Result b = Iloc(
      "track --method dr --format session --input " + dir.File("late.session.jsonl") + " --json",
      dir);
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  const nlohmann::json ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_EQ(jb["per_session"][0]["mark_errors_m"], ja["per_session"][0]["mark_errors_m"]);
  EXPECT_NE(jb["warnings"].dump().find("no dead reckoning reaches it, so the commands that "
                                       "dead-reckon the walk (build-map, refine, track, pdr, "
                                       "steps) leave it out"),
            std::string::npos)
      << jb["warnings"];
  // Its only mark outside the span: no start, said so.
  std::string only;
  {
    std::istringstream lines(out.str());
    while (std::getline(lines, line)) {
      nlohmann::json r = nlohmann::json::parse(line);
      if (r.value("k", "") == "mark" && r["x_m"] != 500) continue;
      if (r.value("k", "") == "end") r["marks"] = 1;
      only += r.dump() + "\n";
    }
  }
  testing::WriteText(dir.File("only.session.jsonl"), only);
  Result o = Iloc(
      "track --method dr --format session --input " + dir.File("only.session.jsonl") + " --json",
      dir);
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find("has no marks within its IMU's time span (those outside it are left out)"),
            std::string::npos)
      << o.err;
  Result m = Iloc("build-map --input " + dir.File("late.session.jsonl") + " --anchors all --out " +
                      dir.File("m") + " --refine-weight off --json",
                  dir);
  ASSERT_TRUE(m.code == 0 || m.code == 2) << m.err;
  const nlohmann::json jm = nlohmann::json::parse(m.out);
  EXPECT_EQ(jm["per_session"][0]["anchors"], ja["per_session"][0]["mark_errors_m"].size() + 1)
      << m.out;  // every mark of the walk, the late one not
}

// An input that cannot be read (a line broken in the middle of a file) or
// that makes no track (no IMU samples) does not sink the night's build:
// build-map sets it aside, with the file and line, in excluded_sessions and
// warnings, and maps the rest. --set-aside off makes it the error it was;
// so do more than half of the inputs set aside, a file that is no session
// (its header line) and refine's one session (exit 1, nothing written).
TEST(Cli, AnUnreadableInputIsSetAsideAndTheRestMapped) {
  testing::TempDir dir("unreadable");
  namespace fs = std::filesystem;
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // Walker w's file in folder `to`, broken: "line" (line 5 cut mid-record),
  // "imu" (no IMU, and an end record that counts none), "header", or "".
  auto walker = [&](int w, const std::string& to, const std::string& broken) {
    const std::string name = "corridor-walker-" + std::to_string(w) + ".session.jsonl";
    fs::create_directories(dir.path() / to);
    std::ifstream from(data + "/" + name);
    std::ofstream out(dir.File(to + "/" + name));
    std::string line;
    for (int n = 1; std::getline(from, line); ++n) {
      if (broken == "line" && n == 5) line = "{\"k\":\"imu\",\"t_ns\":";
      if (broken == "header" && n == 1) line = "{\"k\":\"imu\"}";
      if (broken == "imu" && line.find("\"k\":\"imu\"") != std::string::npos) continue;
      if (broken == "imu" && line.find("\"k\":\"end\"") != std::string::npos) {
        const std::size_t at = line.find("\"imu\":");
        line.replace(at, line.find(',', at) - at, "\"imu\":0");
      }
      out << line << "\n";
    }
    return dir.File(to + "/" + name);
  };
  const std::string broken = walker(2, "a", "line");
  walker(1, "a", "");
  walker(3, "a", "");
  Result r = Iloc("build-map --input " + dir.File("a") + " --out " + dir.File("m") +
                      " --refine-weight off --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sessions"], 2) << r.out;
  ASSERT_EQ(j["excluded_sessions"].size(), 1u) << r.out;
  EXPECT_EQ(j["excluded_sessions"][0]["session"], "corridor-walker-2");
  const std::string why = j["excluded_sessions"][0]["reason"];
  EXPECT_NE(why.find(broken + ":5: "), std::string::npos) << why;
  EXPECT_NE(why.find("set aside: it could not be read"), std::string::npos) << why;
  EXPECT_NE(j["warnings"].dump().find(broken + ":5: "), std::string::npos) << j["warnings"];
  EXPECT_NE(r.err.find(broken + ":5: "), std::string::npos) << r.err;
  const nlohmann::json summary =
      nlohmann::json::parse(testing::ReadText(dir.File("m/summary.json")));
  EXPECT_EQ(summary["excluded_sessions"], j["excluded_sessions"]);
  // A session that makes no track: set aside too, its file named.
  const std::string no_imu = walker(3, "b", "imu");
  walker(1, "b", "");
  walker(2, "b", "");
  r = Iloc("build-map --input " + dir.File("b") + " --out " + dir.File("n") +
               " --refine-weight off --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["excluded_sessions"].size(), 1u) << r.out;
  EXPECT_EQ(j["excluded_sessions"][0]["session"], "corridor-walker-3");
  EXPECT_NE(
      j["excluded_sessions"][0]["reason"].get<std::string>().find(no_imu + ": session "
                                                                           "'corridor-walker-3': "
                                                                           "no IMU samples"),
      std::string::npos)
      << j["excluded_sessions"][0];
  // --set-aside off: the broken file is the error, naming its line.
  r = Iloc("build-map --input " + dir.File("a") + " --out " + dir.File("off") +
               " --set-aside off --refine-weight off",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(broken + ":5: "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.File("off")));
  // Two of three set aside: too few left, an error naming the first.
  r = Iloc("build-map --input " + broken + " " + no_imu + " " +
               dir.File("a/corridor-walker-1.session.jsonl") + " --out " + dir.File("few"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(broken + ":5: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(2 of 3 inputs could not be read or tracked: too few left to map)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir.File("few")));
  // A file that is no session at all (its header): the wrong input, an error.
  const std::string header = walker(3, "c", "header");
  r = Iloc("build-map --input " + header + " " + dir.File("a/corridor-walker-1.session.jsonl") +
               " " + dir.File("a/corridor-walker-3.session.jsonl") + " --out " + dir.File("h"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(header + ":1: "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.File("h")));
  // refine's one session: the error it was.
  r = Iloc("refine --input " + broken + " --map " + dir.File("m/map.json") + " --out " +
               dir.File("r.csv"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(broken + ":5: "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.File("r.csv")));
}

// Sessions of several floors in one build-map: one plane holds the APs of
// both, so it is said, with the counts per floor and how to build one map
// per floor; a build of one floor says nothing of it.
TEST(Cli, BuildMapOfSessionsOfSeveralFloorsSaysSo) {
  testing::TempDir dir("floors");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  ASSERT_TRUE(WriteWalkOnFloor(data + "/corridor-walker-2.session.jsonl", "F2",
                               dir.File("w2.session.jsonl")));
  const std::string said =
      "the sessions were recorded on 2 floors (F1: 1, F2: 1): the map is one floor's plane";
  Result r = Iloc("build-map --input " + data + "/corridor-walker-1.session.jsonl " +
                      dir.File("w2.session.jsonl") + " --out " + dir.File("m") +
                      " --refine-weight off --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find(said), std::string::npos) << r.err;
  EXPECT_NE(nlohmann::json::parse(r.out)["warnings"].dump().find(said), std::string::npos);
  EXPECT_FALSE(nlohmann::json::parse(testing::ReadText(dir.File("m/map.json"))).contains("floor"));
  r = Iloc("build-map --input " + data + "/corridor-walker-1.session.jsonl " + data +
               "/corridor-walker-2.session.jsonl --out " + dir.File("one") +
               " --refine-weight off --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("one/summary.json")).find("floors ("), std::string::npos);
  // Against a prior map of F1, two walks of F2: one warning for both, not
  // one per session.
  ASSERT_TRUE(WriteWalkOnFloor(data + "/corridor-walker-1.session.jsonl", "F2",
                               dir.File("w1.session.jsonl")));
  r = Iloc("build-map --input " + dir.File("w1.session.jsonl") + " " +
               dir.File("w2.session.jsonl") + " --prior-map " + dir.File("one/map.json") +
               " --out " + dir.File("night") + " --refine-weight off --json",
           dir);
  ASSERT_NE(r.code, 1) << r.err;
  const nlohmann::json night = nlohmann::json::parse(r.out);
  int other = 0;
  for (const nlohmann::json& w : night["warnings"]) {
    other += w.get<std::string>().find("a map of another floor?") != std::string::npos;
  }
  EXPECT_EQ(other, 1) << night["warnings"].dump();
  EXPECT_NE(night["warnings"].dump().find(
                "(and 1 more session(s) recorded on another floor or building than the map's)"),
            std::string::npos)
      << night["warnings"].dump();
}

// A session in which no step is detected (here a walk's header, first mark
// and the samples among its first 40 lines: under a second) is tracked, and
// the warning says its walk stays at its first mark; a walk is not warned.
TEST(Cli, TrackSaysWhenASessionHasNoStep) {
  testing::TempDir dir("no_step");
  const std::string walk =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  std::istringstream in(testing::ReadText(walk));
  std::string line, head;
  int imu = 0, marks = 0;
  for (int i = 0; i < 40 && std::getline(in, line); ++i) {
    const bool is_imu = line.find("\"k\":\"imu\"") != std::string::npos;
    const bool is_mark = line.find("\"k\":\"mark\"") != std::string::npos;
    if (i > 0 && !is_imu && !is_mark) continue;  // the header, marks and samples only
    imu += is_imu;
    marks += is_mark;
    head += line + "\n";
  }
  ASSERT_EQ(marks, 1);
  testing::WriteText(dir.File("cut.session.jsonl"),
                     head + "{\"k\":\"end\",\"imu\":" + std::to_string(imu) +
                         ",\"scans\":0,\"marks\":1,\"readings\":0}\n");
  Result r = Iloc(
      "track --method dr --format session --input " + dir.File("cut.session.jsonl") + " --json",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["per_session"][0]["steps"], 0);
  const std::string said =
      "session 'corridor-walker-1': no step was detected, so its walk stays "
      "at its first mark";
  EXPECT_NE(j["warnings"].dump().find(said), std::string::npos) << r.out;
  EXPECT_NE(r.err.find(said), std::string::npos) << r.err;
  r = Iloc("track --method dr --format session --input " + walk + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("no step was detected"), std::string::npos) << r.err;
}

// EKF SLAM on sessions where no landmark meets the initialisation's bounds
// (the corridor's walkers pass their APs along one line) uses no reading:
// a note says those walks are their dead reckoning, counted; where
// landmarks are placed (the bound off) there is none.
TEST(Cli, EkfSlamThatUsesNoReadingSaysItIsTheDeadReckoning) {
  testing::TempDir dir("ekf_dr");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = Iloc("track --method ekf-slam --format session --input " + data + " --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  for (const nlohmann::json& row : j["per_session"]) EXPECT_EQ(row["readings_used"], 0);
  ASSERT_TRUE(j.contains("notes")) << r.out;
  EXPECT_NE(j["notes"].dump().find("the EKF used no reading on 3 of 3 session(s)"),
            std::string::npos)
      << j["notes"].dump();
  EXPECT_NE(r.err.find("note: the EKF used no reading on 3 of 3"), std::string::npos) << r.err;
  r = Iloc("track --method ekf-slam --format session --input " + data +
               " --json --init-max-sigma-fraction none --scan-weight 0",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json placed = nlohmann::json::parse(r.out);
  for (const nlohmann::json& row : placed["per_session"]) EXPECT_GT(row["readings_used"], 0);
  EXPECT_FALSE(placed.contains("notes")) << placed["notes"].dump();
}

// The simulator's truth.json beside the sessions (iloc simulate writes it
// there) is recorded for the report, which draws the walls and true APs from
// it and says the solve did not use it; --truth is recorded as `truth`; a
// truth.json that is not a truth file is not recorded.
TEST(Cli, BuildMapFindsTheSimulatorTruthBesideItsInputsForTheReport) {
  testing::TempDir dir("truth_beside");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  std::filesystem::create_directories(dir.File("sim"));
  for (const char* name : {"corridor-walker-1.session.jsonl", "corridor-walker-2.session.jsonl"}) {
    std::filesystem::copy_file(data + "/" + name, dir.File(std::string("sim/") + name));
  }
  auto build = [&](const std::string& out, const std::string& extra = "") {
    const Result r = Iloc("build-map --input " + dir.File("sim") + " --out " + dir.File(out) +
                              " --quiet --refine-weight off" + extra,
                          dir);
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(testing::ReadText(dir.File(out + "/summary.json")));
  };
  const std::string walls = "walls in light grey";
  const nlohmann::json none = build("m0");
  EXPECT_FALSE(none.contains("truth_beside_inputs"));
  EXPECT_FALSE(none.contains("truth"));
  EXPECT_EQ(testing::ReadText(dir.File("m0/report.html")).find(walls), std::string::npos);
  // Not a truth file: not recorded, the report as without it.
  testing::WriteText(dir.File("sim/truth.json"), "{\"format\": \"something else\"}");
  EXPECT_FALSE(build("m1").contains("truth_beside_inputs"));
  std::filesystem::copy_file(data + "/truth.json", dir.File("sim/truth.json"),
                             std::filesystem::copy_options::overwrite_existing);
  const nlohmann::json found = build("m2");
  ASSERT_TRUE(found.contains("truth_beside_inputs")) << found.dump();
  EXPECT_EQ(found["truth_beside_inputs"],
            std::filesystem::canonical(dir.File("sim/truth.json")).string());
  EXPECT_FALSE(found.contains("truth"));
  const std::string html = testing::ReadText(dir.File("m2/report.html"));
  EXPECT_NE(html.find(walls), std::string::npos);
  EXPECT_NE(html.find("simulator truth found beside the inputs"), std::string::npos);
  // The solve did not use it: the same map.
  EXPECT_EQ(testing::ReadText(dir.File("m0/map.json")), testing::ReadText(dir.File("m2/map.json")));
  // iloc report remakes the page from summary.json alone.
  Result r = Iloc("report --map " + dir.File("m2") + " --out " + dir.File("again.html"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("again.html")), html);
  // Given with --truth: recorded as truth, no note.
  const nlohmann::json given = build("m3", " --truth " + dir.File("sim/truth.json"));
  EXPECT_EQ(given["truth"], std::filesystem::canonical(dir.File("sim/truth.json")).string());
  EXPECT_FALSE(given.contains("truth_beside_inputs"));
  const std::string html3 = testing::ReadText(dir.File("m3/report.html"));
  EXPECT_NE(html3.find(walls), std::string::npos);
  EXPECT_EQ(html3.find("found beside the inputs"), std::string::npos);
  // Moved away: a note, the page still written, no walls.
  std::filesystem::remove(dir.File("sim/truth.json"));
  r = Iloc("report --map " + dir.File("m2") + " --out " + dir.File("gone.html"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string gone = testing::ReadText(dir.File("gone.html"));
  EXPECT_NE(gone.find("could not be read"), std::string::npos);
  EXPECT_EQ(gone.find(walls), std::string::npos);
}

// build-map's report: every figure, the same page from `iloc report`, and
// a clear error for a damaged output folder.
TEST(Cli, BuildMapWritesAReportAndIlocReportRemakesIt) {
  testing::TempDir dir("report");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const std::string out = dir.File("map");
  Result r = Iloc(
      "build-map --input " + data + " --truth " + data + "/truth.json --out " + out + " --quiet",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string html = testing::ReadText(out + "/report.html");
  auto figures = [](const std::string& page) {
    std::vector<std::string> ids;
    const std::string tag = "<figure data-figure=\"";
    for (std::size_t at = page.find(tag); at != std::string::npos; at = page.find(tag, at + 1)) {
      const std::size_t b = at + tag.size();
      ids.push_back(page.substr(b, page.find('"', b) - b));
    }
    return ids;
  };
  const std::vector<std::string> all = {"floor",      "trajectories", "error-along",
                                        "error-cdf",  "path-loss",    "radio-map",
                                        "similarity", "knn-error",    "convergence"};
  EXPECT_EQ(figures(html), all);
  // One 95 % ellipse per mapped AP in the floor figure.
  const nlohmann::json map = nlohmann::json::parse(testing::ReadText(out + "/map.json"));
  const std::size_t floor_begin = html.find("data-figure=\"floor\"");
  const std::size_t floor_end = html.find("</figure>", floor_begin);
  std::size_t ellipses = 0;
  for (std::size_t at = html.find("<ellipse", floor_begin); at < floor_end;
       at = html.find("<ellipse", at + 1)) {
    ++ellipses;
  }
  EXPECT_EQ(ellipses, map["landmarks"].size());
  // Self-contained: nothing fetched from elsewhere.
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  EXPECT_EQ(html.find("href=\"http"), std::string::npos);
  // iloc report on the same folder and truth writes the same page.
  r = Iloc("report --map " + out + " --truth " + data + "/truth.json --out " +
               dir.File("again.html") + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["figures"].size(), all.size());
  EXPECT_EQ(testing::ReadText(dir.File("again.html")), html);
  // Without the truth, and every mark an anchor, there is no error to show
  // (the sessions copied away from the truth.json beside them).
  std::filesystem::create_directories(dir.File("no_truth"));
  for (const auto& e : std::filesystem::directory_iterator(data)) {
    if (e.path().filename() != "truth.json") {
      std::filesystem::copy_file(e.path(), dir.File("no_truth/" + e.path().filename().string()));
    }
  }
  r = Iloc("build-map --input " + dir.File("no_truth") + " --out " + dir.File("map2") + " --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<std::string> rest = {"floor",      "trajectories", "path-loss",  "radio-map",
                                         "similarity", "knn-error",    "convergence"};
  const std::string no_truth = testing::ReadText(dir.File("map2/report.html"));
  EXPECT_EQ(figures(no_truth), rest);
  EXPECT_EQ(no_truth.find("true position"), std::string::npos);
  EXPECT_NE(html.find("to the true position"), std::string::npos);
  // A damaged file is named with its line; nothing is written.
  std::string readings = testing::ReadText(out + "/readings.csv");
  const std::size_t second = readings.find('\n', readings.find('\n') + 1);
  readings.insert(second + 1, "corridor-walker-1,1.0,ap,nan,0,0,1,-50\n");
  testing::WriteText(out + "/readings.csv", readings);
  r = Iloc("report --map " + out + " --out " + dir.File("bad.html"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("readings.csv:3: column 'value'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("bad.html")));
  r = Iloc("report --map " + dir.File("nowhere") + " --out " + dir.File("bad.html"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("is not a folder"), std::string::npos) << r.err;
  // A floor plan given here is checked as every command checks it (before
  // the folder's files are read).
  r = Iloc("report --map " + out + " --floor-plan " + dir.File("no-plan") + " --out " +
               dir.File("bad.html"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--floor-plan " + dir.File("no-plan") + ": no such folder"),
            std::string::npos)
      << r.err;
  r = Iloc(
      "report --map " + out + " --floor-plan " + out + "/map.json --out " + dir.File("bad.html"),
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("a file; expected the floor's folder"), std::string::npos) << r.err;
  // A folder without the plan's files (the site's, say): named, as refine does.
  r = Iloc("report --map " + out + " --floor-plan " + out + " --out " + dir.File("bad.html"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--floor-plan " + out + ": no floor_info.json in it"), std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("bad.html")));
}

// iloc plan: one build-map command per floor; line K+1 is job K, runnable
// as it stands from any folder.
TEST(Cli, PlanWritesOneBuildMapPerFloorThatRuns) {
  testing::TempDir dir("plan");
  const std::string data = ILOC_TEST_DATA_DIR;
  Result r = Iloc("plan --input " + data + " --out-root " + dir.File("maps") +
                      " --build-flags='--anchors every:2' --iloc " + ILOC_BINARY + " --out " +
                      dir.File("plan.txt") + " --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["count"], 2);  // data/attic (F1) and data/corridor (F1)
  EXPECT_EQ(j["jobs"][0]["building"], "attic");
  EXPECT_EQ(j["jobs"][1]["building"], "corridor");
  EXPECT_EQ(j["jobs"][1]["sessions"], 3);
  const std::string plan = testing::ReadText(dir.File("plan.txt"));
  std::vector<std::string> lines;
  std::istringstream in(plan);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[1].find("--anchors every:2"), std::string::npos) << lines[1];
  int code = 0;
  testing::Run("cd / && " + lines[1], &code);  // job index 1, run from elsewhere
  ASSERT_EQ(code, 0) << lines[1];
  EXPECT_TRUE(std::filesystem::exists(j["jobs"][1]["out"].get<std::string>() + "/map.json"));
  // Build flags that name --progress or --quiet replace the plan's own
  // (a flag given twice would fail every job).
  r = Iloc("plan --input " + data + "/corridor --out-root " + dir.File("maps3") +
               " --build-flags='--progress off --quiet' --iloc " + ILOC_BINARY + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json quiet_jobs = nlohmann::json::parse(r.out);
  ASSERT_EQ(quiet_jobs["count"], 1);
  std::string job;
  for (const auto& a : quiet_jobs["jobs"][0]["argv"]) job += a.get<std::string>() + " ";
  EXPECT_NE(job.find("--progress off --quiet "), std::string::npos) << job;
  EXPECT_EQ(job.find("--progress log"), std::string::npos) << job;
  int quiet_code = 0;
  const std::string quiet_out = testing::Run("cd / && " + job + " 2>&1", &quiet_code);
  EXPECT_EQ(quiet_code, 0) << quiet_out;
  EXPECT_TRUE(std::filesystem::exists(dir.File("maps3/corridor_F1/map.json"))) << quiet_out;
  // The next night: each job warm-starts from its floor's map when there is one.
  r = Iloc("plan --input " + data + "/corridor --out-root " + dir.File("maps2") + " --prior-root " +
               dir.File("maps"),
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("--prior-map " + dir.File("maps") + "/corridor_F1/map.json"),
            std::string::npos)
      << r.out;
  // Distinct names stay distinct jobs ("A B" and "A_B"), and no name
  // leaves the root.
  std::filesystem::create_directories(dir.File("names"));
  const std::string w1 = testing::ReadText(data + "/corridor/corridor-walker-1.session.jsonl");
  int k = 0;
  for (const char* building : {"A B", "A_B", ".."}) {
    std::string text = w1;
    const std::string from = "\"building\":\"corridor\"";
    text.replace(text.find(from), from.size(), std::string("\"building\":\"") + building + "\"");
    const std::string id = "\"id\":\"corridor-walker-1\"";
    text.replace(text.find(id), id.size(), "\"id\":\"w" + std::to_string(k) + "\"");
    testing::WriteText(dir.File("names/w" + std::to_string(k++) + ".session.jsonl"), text);
  }
  r = Iloc("plan --input " + dir.File("names") + " --by building --out-root " + dir.File("root") +
               " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json named = nlohmann::json::parse(r.out);
  ASSERT_EQ(named["count"], 3) << r.out;
  std::set<std::string> outs;
  for (const auto& job : named["jobs"]) {
    const std::string o = job["out"].get<std::string>();
    outs.insert(o);
    EXPECT_EQ(o.rfind(dir.File("root") + "/", 0), 0u) << o;
    EXPECT_EQ(o.find("/.."), std::string::npos) << o;
  }
  EXPECT_EQ(outs.size(), 3u);
  // A bad file fails the plan, not a job later.
  std::filesystem::create_directories(dir.File("bad"));
  testing::WriteText(dir.File("bad/x.session.jsonl"), "{\"format\":\"iloc.session/1\"\n");
  r = Iloc("plan --input " + dir.File("bad") + " --out-root " + dir.File("m"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("x.session.jsonl:"), std::string::npos) << r.err;
}

// What the CLI audit found: each case exits with the right code and says
// what is wrong, and nothing is written where it must not be.
TEST(Cli, BadInputIsRefusedBeforeAnythingIsWritten) {
  testing::TempDir dir("audit");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const std::string w1 = data + "/corridor-walker-1.session.jsonl";
  std::string session = testing::ReadText(w1);
  // A session id that would name a file outside the output folder.
  std::filesystem::create_directories(dir.File("evil"));
  std::string evil = session;
  const std::string id = "\"id\":\"corridor-walker-1\"";
  evil.replace(evil.find(id), id.size(), "\"id\":\"../../evil\"");
  testing::WriteText(dir.File("evil/e.session.jsonl"), evil);
  Result r = Iloc("validate --input " + dir.File("evil"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("e.session.jsonl:1: field 'id'"), std::string::npos) << r.err;
  // An id with a comma and quotes is quoted in the CSVs and read back by the report.
  std::filesystem::create_directories(dir.File("comma"));
  std::string comma = session;
  comma.replace(comma.find(id), id.size(), "\"id\":\"a,b \\\"c\\\"\"");
  testing::WriteText(dir.File("comma/c.session.jsonl"), comma);
  r = Iloc(
      "build-map --input " + dir.File("comma") + " --out " + dir.File("comma_map") + " --quiet",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(testing::ReadText(dir.File("comma_map/marks.csv")).find("\n\"a,b \"\"c\"\"\",0.000,"),
            std::string::npos);
  EXPECT_NE(
      testing::ReadText(dir.File("comma_map/report.html")).find("data-figure=\"trajectories\""),
      std::string::npos);
  // A flag the run does not use is reported, not silently ignored; hex is not a number.
  r = Iloc("track --method dr --format session --input " + w1 + " --range-sigma-m 3", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("--range-sigma-m does not apply here"), std::string::npos) << r.err;
  // Also under --quiet: the command line's mistake, not the data's.
  r = Iloc("track --method dr --format session --input " + w1 + " --range-sigma-m 3 --quiet", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("--range-sigma-m does not apply here"), std::string::npos) << r.err;
  // Dead reckoning keeps to no plan (a new user on F8 had read it silently).
  r = Iloc("track --method dr --format session --input " + w1 + " --floor-plan " +
               WriteCorridorPlan(dir, "plan", "") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("--floor-plan does not apply here and was ignored"), std::string::npos)
      << r.err;
  // build-map: the range model's flags on WiFi, and the nightly flags
  // without a prior map, are said not to apply (a bad value is still an
  // error, before any solve).
  r = Iloc("build-map --input " + w1 + " --out " + dir.File("na") +
               " --quiet --range-sigma-m 1 --moved-threshold-m 5 --changes-near-m 9",
           dir);
  EXPECT_EQ(r.code, 0) << r.err;
  for (const char* flag : {"--range-sigma-m", "--moved-threshold-m", "--changes-near-m"}) {
    EXPECT_NE(r.err.find(std::string(flag) + " does not apply here"), std::string::npos)
        << flag << r.err;
  }
  // What build-map says of the range flags on stderr is in its JSON too,
  // where a nightly job reads the warnings (a flag never read is said only
  // on stderr, after the run: main.cc).
  EXPECT_NE(testing::ReadText(dir.File("na/summary.json"))
                .find("--range-sigma-m does not apply here and was ignored"),
            std::string::npos);
  r = Iloc("build-map --input " + w1 + " --out " + dir.File("na2") + " --moved-threshold-m -1",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--moved-threshold-m"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("na2/map.json")));
  r = Iloc("simulate --scenario venue --duration-s 0x10 --out " + dir.File("hex"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--duration-s: '0x10' is not a number"), std::string::npos) << r.err;
  // A mark 1e308 m away.
  std::string far = session;
  const std::string first_mark = "{\"k\":\"mark\",\"t_ns\":0,\"x_m\":0,";
  far.replace(far.find(first_mark), first_mark.size(), "{\"k\":\"mark\",\"t_ns\":0,\"x_m\":1e308,");
  testing::WriteText(dir.File("far.session.jsonl"), far);
  r = Iloc("validate --input " + dir.File("far.session.jsonl"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("far.session.jsonl:2: mark"), std::string::npos) << r.err;
  // The same session twice would be counted twice.
  r = Iloc("build-map --input " + w1 + " " + w1 + " --out " + dir.File("twice") + " --quiet", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("'corridor-walker-1' is given twice"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("twice/map.json")));
  // No landmark survives: not usable (exit 2), the reason on stderr.
  r = Iloc("build-map --input " + data + " --min-readings 1000000 --out " + dir.File("none") +
               " --quiet --json",
           dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("solution not usable, nothing written: no landmark was mapped"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out)["usable"].get<bool>());
  EXPECT_FALSE(std::filesystem::exists(dir.File("none/map.json")));
  // Without --quiet the other warnings (here the drift that could not be
  // chosen, walks of under 20 s) come first: the verdict is the last line.
  r = Iloc("build-map --input " + data + " --min-readings 1000000 --out " + dir.File("none"), dir);
  EXPECT_EQ(r.code, 2);
  const std::size_t verdict = r.err.rfind("iloc build-map: solution not usable");
  ASSERT_NE(verdict, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\n', verdict), r.err.size() - 1) << r.err;
  EXPECT_NE(r.err.find("walks shorter than 20 s?"), std::string::npos) << r.err;
  // A bad flag value is found before the solve, not after the map is written.
  ASSERT_EQ(Iloc("build-map --input " + data + " --out " + dir.File("m1") + " --quiet", dir).code,
            0);
  r = Iloc("build-map --input " + data + " --prior-map " + dir.File("m1/map.json") +
               " --moved-threshold-m nan --out " + dir.File("m2") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--moved-threshold-m"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("m2/map.json")));
  r = Iloc("refine --input " + w1 + " --map " + dir.File("m1/map.json") + " --out " +
               dir.File("no/such/dir/r.csv"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
  // Maps of the wrong kind, or with a field of the wrong type.
  testing::WriteText(dir.File("range.json"),
                     "{\"format\":\"iloc.map/1\",\"kind\":\"range\",\"landmarks\":[]}");
  r = Iloc("track --method multi-user-ekf --format session --input " + w1 + " --map " +
               dir.File("range.json"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("a range-beacon map, but --format session needs a WiFi RSSI map"),
            std::string::npos)
      << r.err;
  // A truth file of another recording would score nothing, silently.
  for (const std::string& cmd : {"build-map --out " + dir.File("wrong_truth"),
                                 std::string("track --method dr --format session")}) {
    r = Iloc(cmd + " --input " + w1 + " --truth " + std::string(ILOC_TEST_DATA_DIR) +
                 "/attic/truth.json --quiet",
             dir);
    EXPECT_EQ(r.code, 1) << cmd;
    EXPECT_NE(r.err.find("none of its 1 session(s) (attic-survey) is among the input's 1 ("),
              std::string::npos)
        << r.err;
  }
  {  // The session's id, but another recording's times: refused, not
     // silently scored by nothing.
    nlohmann::json other = nlohmann::json::parse(
        testing::ReadText(std::string(ILOC_TEST_DATA_DIR) + "/corridor/truth.json"));
    for (nlohmann::json& st : other["sessions"]) {
      for (nlohmann::json& p : st["trajectory"]) {  // [t_ns, x, y, yaw]
        p[0] = p[0].get<std::int64_t>() + 1000000000000000LL;
      }
    }
    testing::WriteText(dir.File("shifted_truth.json"), other.dump());
    for (const std::string& cmd : {"build-map --out " + dir.File("shifted"),
                                   std::string("track --method dr --format session")}) {
      r = Iloc(cmd + " --input " + w1 + " --truth " + dir.File("shifted_truth.json") + " --quiet",
               dir);
      EXPECT_EQ(r.code, 1) << cmd;
      EXPECT_NE(r.err.find("none of its"), std::string::npos) << r.err;
      EXPECT_NE(r.err.find("true poses falls within the recording"), std::string::npos) << r.err;
    }
    EXPECT_FALSE(std::filesystem::exists(dir.File("shifted/map.json")));
  }
  {  // Many sessions: the list stops and says how many it left out.
    nlohmann::json many = nlohmann::json::parse(
        testing::ReadText(std::string(ILOC_TEST_DATA_DIR) + "/attic/truth.json"));
    const nlohmann::json one = many["sessions"][0];
    many["sessions"] = nlohmann::json::array();
    for (int i = 0; i < 30; ++i) {
      nlohmann::json st = one;
      st["session_id"] = "other-walk-" + std::to_string(i);
      many["sessions"].push_back(st);
    }
    testing::WriteText(dir.File("many_truth.json"), many.dump());
    r = Iloc("track --method dr --format session --input " + w1 + " --truth " +
                 dir.File("many_truth.json"),
             dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("none of its 30 session(s) (other-walk-0, other-walk-1, "),
              std::string::npos)
        << r.err;
    EXPECT_NE(r.err.find(" more) is among the input's 1 ("), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("other-walk-29"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.File("wrong_truth/map.json")));
  // A map that gives the session nothing (no landmark, or every one too
  // uncertain): dead reckoning is not reported as a usable refinement.
  testing::WriteText(dir.File("empty.json"),
                     "{\"format\":\"iloc.map/1\",\"kind\":\"rssi\",\"landmarks\":[]}");
  r = Iloc(
      "build-map --input " + data + " --covariance off --out " + dir.File("nocov") + " --quiet",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  {
    const nlohmann::json nocov = nlohmann::json::parse(r.out);
    EXPECT_EQ(nocov["covariance"], "off");  // and the placeholders are named
    EXPECT_NE(nocov["warnings"].dump().find("covariances not computed"), std::string::npos);
    EXPECT_EQ(nocov["marks_scored"], 0);  // --anchors all: every mark anchors
    EXPECT_FALSE(nocov.contains("mark_error_mean_m"));
  }
  for (const std::string& map : {dir.File("empty.json"), dir.File("nocov/map.json")}) {
    r = Iloc("refine --input " + w1 + " --map " + map + " --anchors first --json --quiet --out " +
                 dir.File("dr.csv"),
             dir);
    EXPECT_EQ(r.code, 2) << map << r.out;
    EXPECT_FALSE(nlohmann::json::parse(r.out)["usable"].get<bool>()) << map;
    EXPECT_NE(r.out.find("no reading of the map's landmarks was used"), std::string::npos) << r.out;
    // The landmarks left out are counted apart: the map's, and the
    // session's own APs the map does not hold (every one, against the
    // empty map).
    if (map == dir.File("empty.json")) {
      EXPECT_NE(r.out.find("(0 in the map, 0 of them left out, and "), std::string::npos) << r.out;
      EXPECT_EQ(r.out.find("and 0 of the session's own APs"), std::string::npos) << r.out;
    } else {
      // Every landmark of the map without covariances is too uncertain.
      const std::size_t at = r.out.find("no reading of the map's landmarks was used (");
      ASSERT_NE(at, std::string::npos);
      int in_map = -1, left_out = -1;
      ASSERT_EQ(std::sscanf(r.out.c_str() + at,
                            "no reading of the map's landmarks was used (%d "
                            "in the map, %d of them left out",
                            &in_map, &left_out),
                2)
          << r.out;
      EXPECT_GT(in_map, 0);
      EXPECT_EQ(left_out, in_map);
    }
    EXPECT_FALSE(std::filesystem::exists(dir.File("dr.csv")));
  }
  testing::WriteText(dir.File("kind.json"),
                     "{\"format\":\"iloc.map/1\",\"kind\":null,\"landmarks\":[]}");
  r = Iloc(
      "refine --input " + w1 + " --map " + dir.File("kind.json") + " --out " + dir.File("r.csv"),
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("kind.json: field 'kind': expected a string"), std::string::npos) << r.err;
  r = Iloc(
      "track --method dr --format session --input " + w1 + " --save-map " + dir.File("dr.json"),
      dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("makes no map"), std::string::npos) << r.err;
  // Nothing to locate with: the APs of the test set are unknown to the training set.
  r = Iloc("locate --method knn --format session --train " + data + " --test " +
               std::string(ILOC_TEST_DATA_DIR) + "/attic --json",
           dir);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.err.find("could not be located"), std::string::npos) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out)["usable"].get<bool>());
  // Binary bytes quoted in an error are escaped, not sent to the terminal.
  testing::WriteText(dir.File("bin.session.jsonl"), std::string("\x7f"
                                                                "ELF\x02\x01\x1b[31m\n",
                                                                11));
  r = Iloc("validate --input " + dir.File("bin.session.jsonl"), dir);
  EXPECT_EQ(r.code, 1);
  for (char c : r.err) {
    EXPECT_TRUE(c == '\n' || (static_cast<unsigned char>(c) >= 0x20 && c != 0x7f))
        << "control byte " << static_cast<int>(c) << " in: " << r.err;
  }
  EXPECT_NE(r.err.find("\\x7f"), std::string::npos) << r.err;
}

TEST(Cli, OutWritesThroughLinksPipesAndDevices) {
  // --out replaced a symlink, a FIFO or a device node with a regular file;
  // now it writes through them (#18).
  testing::TempDir dir("out_through");
  const std::string session =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  const std::string pdr = "pdr --format session --input " + session + " --quiet --out ";
  // stdout of the command is a pipe here (popen): - and a link into
  // /proc/self/fd, which is what /dev/stdout is, feed it. (Our own link, so
  // that a regression replaces a file in the temporary folder, not the
  // machine's /dev/stdout: the old code did that.)
  std::filesystem::create_symlink("/proc/self/fd/1", dir.path() / "stdout");
  for (const std::string& out : {dir.File("stdout"), std::string("-")}) {
    const Result r = Iloc(pdr + out, dir);
    EXPECT_EQ(r.code, 0) << out << ": " << r.err;
    EXPECT_NE(r.out.find("\"format\": \"iloc.pdr/1\""), std::string::npos) << out;
  }
  EXPECT_TRUE(std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "stdout")));
  EXPECT_FALSE(std::filesystem::exists("-"));  // Iloc runs in the test's folder
  // Standard output redirected to a file: the JSON, then the summary line,
  // in that order (opening the link again would have truncated the file).
  int code = 0;
  testing::Run(std::string(ILOC_BINARY) + " pdr --format session --input " + session + " --out " +
                   dir.File("stdout") + " > " + dir.File("redirected.txt"),
               &code);
  EXPECT_EQ(code, 0);
  const std::string redirected = testing::ReadText(dir.File("redirected.txt"));
  EXPECT_EQ(redirected.rfind("{", 0), 0u) << redirected.substr(0, 80);
  EXPECT_NE(redirected.find("segment error mean"), std::string::npos);
  std::filesystem::create_symlink("real.json", dir.path() / "link.json");
  ASSERT_EQ(Iloc(pdr + dir.File("link.json"), dir).code, 0);
  EXPECT_TRUE(
      std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "link.json")));
  EXPECT_NE(testing::ReadText(dir.File("real.json")).find("iloc.pdr/1"), std::string::npos);
  // A full device (our own node, 1:7, so that a regression replaces only a
  // file in the temporary folder): exit 1 naming it, the node kept.
  const std::string full = dir.File("full");
  if (::mknod(full.c_str(), S_IFCHR | 0666, makedev(1, 7)) != 0) {
    GTEST_SKIP() << "cannot make a device node here (not root)";
  }
  const Result r = Iloc(pdr + full, dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(full + ": write failed"), std::string::npos) << r.err;
  EXPECT_TRUE(std::filesystem::is_character_file(full));
}

TEST(Cli, WithJsonAnErrorIsAlsoJsonOnStdout) {
  // A script reading stdout got nothing at all on an error (#18).
  testing::TempDir dir("json_error");
  for (const std::string& args :
       {std::string("validate --input ") + dir.File("missing.jsonl") + " --json",
        std::string("pdr --bogus --json")}) {
    const Result r = Iloc(args, dir);
    EXPECT_EQ(r.code, 1) << args;
    const nlohmann::json j = nlohmann::json::parse(r.out);  // throws if not JSON
    EXPECT_EQ(j["exit"], 1) << args;
    EXPECT_FALSE(j["error"].get<std::string>().empty()) << args;
    // The same message on stderr, after "iloc COMMAND: ".
    EXPECT_NE(r.err.find(j["error"].get<std::string>()), std::string::npos) << r.err;
    EXPECT_EQ(j["command"], args.substr(0, args.find(' ')));
  }
  // Without --json stdout stays empty on an error.
  const Result plain = Iloc("validate --input " + dir.File("missing.jsonl"), dir);
  EXPECT_EQ(plain.code, 1);
  EXPECT_TRUE(plain.out.empty()) << plain.out;
}

TEST(Cli, HelpAndVersionFollowTheExitCodes) {
  testing::TempDir dir("help2");
  Result r = Iloc("help validate", dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--json"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--quiet"), std::string::npos) << r.out;
  r = Iloc("help nosuch", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("unknown command 'nosuch'"), std::string::npos) << r.err;
  r = Iloc("", dir);  // a usage error: help on stderr, nothing on stdout
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find("Commands:"), std::string::npos) << r.err;
  EXPECT_EQ(Iloc("version --bogus", dir).code, 1);
  // Every command's help lists each of its flags with a description.
  r = Iloc("help", dir);
  for (const char* c : {"import", "validate", "info", "simulate", "steps", "pdr", "fit-pathloss",
                        "locate", "track", "build-map", "refine", "report", "plan"}) {
    EXPECT_NE(r.out.find(std::string("  ") + c + " "), std::string::npos) << c;
    const Result h = Iloc(std::string(c) + " --help", dir);
    EXPECT_EQ(h.code, 0) << c;
    // "  --name VALUE   description [default: x]", two spaces at least
    // between the flag and its words, or a long flag alone on its line
    // and its description on the next, indented to column 26.
    const std::regex same_line("  --[a-z][a-z0-9-]*( [^ ]+)?  +[A-Za-z(-].*");
    const std::regex alone("  --[a-z][a-z0-9-]*( [^ ]+)?");
    const std::regex continued(" {26}[A-Za-z(-].*");
    std::istringstream lines(h.out);
    int flags = 0;
    for (std::string line, next; std::getline(lines, line);) {
      if (line.rfind("  --", 0) != 0) continue;
      ++flags;
      if (std::regex_match(line, same_line)) continue;
      EXPECT_TRUE(std::regex_match(line, alone))
          << c << ": not a flag and its description: " << line;
      EXPECT_TRUE(std::getline(lines, next) && std::regex_match(next, continued))
          << c << ": a flag without a description: " << line;
    }
    EXPECT_GT(flags, 1) << c;
  }
}

TEST(Cli, BuildMapRefusesWhatItCannotSolve) {
  testing::TempDir dir("build_map_bad");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  // No anchors, no start, no map: the gauge is free.
  Result r = Iloc("build-map --input " + data + " --anchors none --out " + dir.File("m"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("cannot fix the gauge"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("m/map.json")));
  r = Iloc("build-map --input " + data + " --anchors every:x --out " + dir.File("m"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("every:K"), std::string::npos) << r.err;
  // A survey without IMU cannot be dead-reckoned.
  r = Iloc("build-map --input " + std::string(ILOC_TEST_DATA_DIR) + "/attic --out " + dir.File("m"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no IMU"), std::string::npos) << r.err;
  // A map that is not a map.
  testing::WriteText(dir.File("bad.json"), "{\"format\":\"iloc.map/1\",\"landmarks\":3}");
  r = Iloc("refine --input " + data + "/corridor-walker-1.session.jsonl --map " +
               dir.File("bad.json") + " --out " + dir.File("x.csv"),
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("landmarks"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.csv")));
  // An RSSI level asserted wrongly: not usable, exit 2, nothing written.
  r = Iloc("build-map --input " + data +
               "/corridor-walker-1.session.jsonl --anchors first "
               "--a-dbm -80 --a-sigma-db 0.5 --device-offset-sigma-db 0.5 --json --quiet --out " +
               dir.File("m2"),
           dir);
  EXPECT_EQ(r.code, 2) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["usable"].get<bool>());
  EXPECT_FALSE(j["warnings"].empty());
  EXPECT_FALSE(std::filesystem::exists(dir.File("m2/map.json")));
  // The folder it created is gone again (no empty folder left behind); one
  // that was there before stays, empty as it was.
  EXPECT_FALSE(std::filesystem::exists(dir.File("m2")));
  std::filesystem::create_directories(dir.path() / "m3");
  r = Iloc("build-map --input " + data +
               "/corridor-walker-1.session.jsonl --anchors first "
               "--a-dbm -80 --a-sigma-db 0.5 --device-offset-sigma-db 0.5 --json --quiet --out " +
               dir.File("m3"),
           dir);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(std::filesystem::is_directory(dir.File("m3")));
  // An input error too.
  r = Iloc("build-map --input " + dir.File("nowhere") + " --out " + dir.File("m4"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir.File("m4")));
}

// A disk that fills while build-map writes: files stop growing past a few
// kilobytes (ulimit -f, with SIGXFSZ ignored so that a write fails as on a
// full disk). The run fails naming the file; a folder it made is gone again
// (no empty trajectories/ in it), and a previous build stays byte for byte.
TEST(Cli, BuildMapOnAFullDiskLeavesNothingBehind) {
  testing::TempDir dir("build_map_full");
  const std::string session =
      std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl";
  const std::string full = "trap '' XFSZ; ulimit -f 8; exec ";
  int code = 0;
  testing::Run(full + std::string(ILOC_BINARY) + " build-map --input " + session +
                   " --anchors first --quiet --out " + dir.File("new") + " 2>" +
                   dir.File("new.err"),
               &code);
  EXPECT_NE(code, 0);
  EXPECT_NE(testing::ReadText(dir.File("new.err")).find("write failed: File too large"),
            std::string::npos)
      << testing::ReadText(dir.File("new.err"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("new")));
  // Over a build that stands (the failed run asks for another one).
  const Result r = Iloc(
      "build-map --input " + session + " --anchors first --quiet --out " + dir.File("old"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string map = testing::ReadText(dir.File("old/map.json"));
  const std::string trajectory =
      testing::ReadText(dir.File("old/trajectories/corridor-walker-1.csv"));
  testing::Run(full + std::string(ILOC_BINARY) + " build-map --input " + session +
                   " --anchors all --quiet --out " + dir.File("old") + " 2>" + dir.File("old.err"),
               &code);
  EXPECT_NE(code, 0);
  EXPECT_EQ(testing::ReadText(dir.File("old/map.json")), map);
  EXPECT_EQ(testing::ReadText(dir.File("old/trajectories/corridor-walker-1.csv")), trajectory);
  for (const auto& e : std::filesystem::directory_iterator(dir.File("old"))) {
    EXPECT_NE(e.path().filename().string().rfind(".staging-", 0), 0u) << e.path();
  }
}

TEST(Cli, BuildMapOnPlaza1EstimatesTheRangeCalibration) {
  const std::string plaza = testing::SharedData("plaza");
  if (plaza.empty()) GTEST_SKIP() << "../shared/data/plaza is missing";
  testing::TempDir dir("plaza_map");
  Result r = Iloc("build-map --format plaza --input " + plaza + "/Plaza1 --out " + dir.File("m") +
                      " --json --quiet",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["aps"], 4);
  EXPECT_LT(j["trajectory_rmse_aligned_m"].get<double>(), 0.25);  // measured 0.222
  EXPECT_LT(j["landmark_rmse_aligned_m"].get<double>(), 0.25);    // measured 0.194
  EXPECT_NEAR(j["range_scale"].get<double>(), 1.065, 0.01);
  // Most of the landmark error is a scale: the odometry's (about 0.4 %
  // long), which the estimated range scale cannot tell apart.
  EXPECT_GT(j["similarity_scale"].get<double>(), 0.99);  // measured 0.9959
  EXPECT_LT(j["similarity_scale"].get<double>(), 0.999);
  EXPECT_LT(j["landmark_rmse_similarity_m"].get<double>(), 0.1);  // measured 0.057
  EXPECT_EQ(j["gauge"], "1 known starts");
  EXPECT_EQ(j["covariance"], "joint");  // 4 beacons: the EKF seed has their joint covariance
}

// A usable build's warnings reach stderr (a nightly job's log), unless
// --quiet: here the iteration cap.
TEST(Cli, BuildMapWarnsOnStderrWhenItStopsAtTheIterationCap) {
  testing::TempDir dir("cap");
  const std::string data = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  Result r = Iloc("build-map --input " + data + " --out " + dir.File("m") +
                      " --max-iterations 2 --refine-weight off --json",
                  dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["converged"].get<bool>());
  EXPECT_NE(r.err.find("iloc build-map: warning: the solve stopped at the iteration cap (2)"),
            std::string::npos)
      << r.err;
  r = Iloc("build-map --input " + data + " --out " + dir.File("q") +
               " --max-iterations 2 --refine-weight off --json --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
}

// build-map measures how much the map-seeded EKF should weigh its WiFi on
// held-out walks and records it; track uses it unless --rssi-sigma-db is
// given, and only when tracking as it was measured (with a plan or without),
// saying where its sigma came from.
TEST(Cli, TheSeededEkfWeighsTheMapsWifiAsTheMapMeasured) {
  testing::TempDir dir("ekf_grid");
  ASSERT_EQ(
      Iloc("simulate --scenario venue --seed 3 --sessions 6 --quiet --out " + dir.File("sim"), dir)
          .code,
      0);
  Result r =
      Iloc("build-map --input " + dir.File("sim") + " --out " + dir.File("map") + " --quiet --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json built = nlohmann::json::parse(r.out);
  nlohmann::json choice;
  for (const nlohmann::json& m : built["models"]) {
    if (m["model"] == "ekf_grid_rssi_sigma_db") choice = m;
  }
  ASSERT_TRUE(choice.is_object()) << built["models"].dump();
  const nlohmann::json& ev = choice["evidence"];
  for (const char* k : {"6", "12", "24", "off", "dead_reckoning", "sessions"}) {
    ASSERT_TRUE(ev.contains(k)) << k << " " << ev.dump();
  }
  // The lowest average is the one chosen.
  double lowest = 1e9;
  std::string best;
  for (const char* k : {"6", "12", "24", "off"}) {
    if (ev[k].get<double>() < lowest) lowest = ev[k].get<double>(), best = k;
  }
  EXPECT_EQ(choice["chosen"], best);
  const nlohmann::json map =
      nlohmann::json::parse(testing::ReadText(dir.File("map/ekf_seed.json")));
  ASSERT_TRUE(map.contains("ekf_grid_rssi_sigma_db")) << map.dump().substr(0, 300);
  EXPECT_EQ(map["ekf_grid_with_plan"], false);
  const double chosen = best == "off" ? 0.0 : std::stod(best);
  EXPECT_EQ(map["ekf_grid_rssi_sigma_db"].get<double>(), chosen);
  const std::string walk = dir.File("sim/venue-1.session.jsonl");
  auto track = [&](const std::string& seed, const std::string& more) {
    Result t = Iloc("track --method multi-user-ekf --format session --input " + walk + " --map " +
                        seed + " --json" + more,
                    dir);
    EXPECT_EQ(t.code, 0) << t.err;
    return t.code == 0 ? nlohmann::json::parse(t.out) : nlohmann::json::object();
  };
  nlohmann::json t = track(dir.File("map/ekf_seed.json"), "");
  EXPECT_EQ(t["grid_rssi_sigma_from"], "map (ekf_grid_rssi_sigma_db)");
  if (chosen > 0) {
    EXPECT_EQ(t["grid_rssi_sigma_db"].get<double>(), chosen);
  } else {
    EXPECT_EQ(t["grid_rssi_sigma_db"], "off");
  }
  t = track(dir.File("map/ekf_seed.json"), " --rssi-sigma-db 9");
  EXPECT_EQ(t["grid_rssi_sigma_from"], "--rssi-sigma-db");
  EXPECT_EQ(t["grid_rssi_sigma_db"].get<double>(), 9.0);
  // Measured with a plan: not for tracking without one.
  nlohmann::json edited = map;
  edited["ekf_grid_with_plan"] = true;
  testing::WriteText(dir.File("with_plan.json"), edited.dump());
  {
    Result w = Iloc("track --method multi-user-ekf --format session --input " + walk + " --map " +
                        dir.File("with_plan.json") + " --json",
                    dir);
    ASSERT_EQ(w.code, 0) << w.err;
    t = nlohmann::json::parse(w.out);
    EXPECT_NE(
        w.err.find("warning: the map's ekf_grid_rssi_sigma_db was measured with a floor plan"),
        std::string::npos)
        << w.err;
    // In the JSON too, as refine's and build-map's warnings are.
    EXPECT_NE(t["warnings"].dump().find("ekf_grid_rssi_sigma_db was measured with a floor plan"),
              std::string::npos)
        << t.dump();
  }
  EXPECT_EQ(t["grid_rssi_sigma_from"], "default (the map's was chosen with a floor plan)");
  // Measured to mislead: the map's WiFi is not used (this walk hears no AP
  // the map lacks: no landmark of the filter's own either).
  edited["ekf_grid_with_plan"] = false;
  edited["ekf_grid_rssi_sigma_db"] = 0;
  testing::WriteText(dir.File("off.json"), edited.dump());
  t = track(dir.File("off.json"), "");
  EXPECT_EQ(t["grid_rssi_sigma_db"], "off");
  EXPECT_EQ(t["readings_used"], 0) << t.dump();
  // Said, not silent: a note on stderr and in the JSON.
  EXPECT_NE(t["notes"].dump().find("the map's WiFi is not used"), std::string::npos) << t.dump();
  {
    Result w = Iloc("track --method multi-user-ekf --format session --input " + walk + " --map " +
                        dir.File("off.json"),
                    dir);
    ASSERT_EQ(w.code, 0) << w.err;
    EXPECT_NE(w.err.find("iloc track: note: the map's WiFi is not used"), std::string::npos)
        << w.err;
    // The particles read the same likelihood: where the map measured its
    // WiFi to mislead, a warning says they use it all the same.
    w = Iloc("track --method particle --format session --input " + walk + " --map " +
                 dir.File("off.json"),
             dir);
    ASSERT_EQ(w.code, 0) << w.err;
    EXPECT_NE(w.err.find("warning: the map measured its WiFi to place its own held-out walks no "
                         "better"),
              std::string::npos)
        << w.err;
    // Not where the map measured it worth a sigma.
    w = Iloc("track --method particle --format session --input " + walk + " --map " +
                 dir.File("map/ekf_seed.json"),
             dir);
    ASSERT_EQ(w.code, 0) << w.err;
    EXPECT_EQ(chosen == 0, w.err.find("measured its WiFi to place") != std::string::npos) << w.err;
  }
}

// Two simulated nights of one venue (issue 20): night 1 has its own walkers
// and noise, 5 APs moved by 8 m, 3 removed and 3 added; the same night with
// nothing changed must confirm nothing, and on the changed one every
// confirmed change must be a true one (bench/nightly_eval.sh scores 12
// seeds: docs/map-format.md).
TEST(Cli, TwoSimulatedNightsConfirmOnlyTrueChanges) {
  testing::TempDir dir("two_nights");
  const std::string sim = std::string(ILOC_BINARY) + " simulate --scenario venue --seed 2 --quiet ";
  int code = 0;
  testing::Run(sim + "--out " + dir.File("n0"), &code);
  ASSERT_EQ(code, 0);
  testing::Run(sim + "--night 1 --moved-aps 5 --move-m 8 --removed-aps 3 --added-aps 3 --out " +
                   dir.File("n1"),
               &code);
  ASSERT_EQ(code, 0);
  testing::Run(sim + "--night 1 --out " + dir.File("same"), &code);
  ASSERT_EQ(code, 0);
  Result r =
      Iloc("build-map --input " + dir.File("n0") + " --out " + dir.File("m0") + " --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  auto truth = [&](const std::string& night) {
    std::map<std::string, Eigen::Vector2d> aps;
    const nlohmann::json t =
        nlohmann::json::parse(testing::ReadText(dir.File(night + "/truth.json")));
    for (const auto& a : t["aps"]) {
      aps[a["bssid"].get<std::string>()] =
          Eigen::Vector2d(a["x_m"].get<double>(), a["y_m"].get<double>());
    }
    return aps;
  };
  const auto t0 = truth("n0");
  for (const std::string night : {"n1", "same"}) {
    r = Iloc("build-map --input " + dir.File(night) + " --prior-map " + dir.File("m0/map.json") +
                 " --out " + dir.File("m_" + night) + " --quiet",
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const auto t1 = truth(night);
    const nlohmann::json c =
        nlohmann::json::parse(testing::ReadText(dir.File("m_" + night + "/changes.json")));
    std::size_t confirmed = 0;
    for (const char* kind : {"moved", "removed", "added"}) {
      for (const auto& a : c[kind]) {
        if (a["verdict"] != "confirmed") continue;
        ++confirmed;
        const std::string id = a["id"].get<std::string>();
        const std::string k = kind;
        const bool real = k == "removed" ? t1.count(id) == 0
                          : k == "added" ? t0.count(id) == 0
                                         : t1.count(id) && (t0.at(id) - t1.at(id)).norm() > 1;
        EXPECT_TRUE(real) << night << ": " << kind << " " << id << " confirmed: " << a["reason"];
      }
    }
    if (night == "same") {
      EXPECT_EQ(confirmed, 0u) << c["confirmed"];
    } else {
      EXPECT_GE(c["confirmed"]["removed"].get<int>(), 1) << c["confirmed"];
      EXPECT_GE(c["confirmed"]["added"].get<int>(), 1) << c["confirmed"];
    }
  }
}

TEST(Cli, NightlyRunsReportMovedAndRemovedApsAndLockTheirFolder) {
  testing::TempDir dir("nightly");
  const std::string sim = std::string(ILOC_BINARY) +
                          " simulate --scenario venue --seed 5 "
                          "--sessions 6 --aps 20 --duration-s 400 --width-m 60 --height-m 40 "
                          "--quiet ";
  int code = 0;
  testing::Run(sim + "--out " + dir.File("night1"), &code);
  ASSERT_EQ(code, 0);
  // The next night: the first 4 APs moved by 8 m, the last 2 removed.
  testing::Run(sim + "--moved-aps 4 --move-m 8 --removed-aps 2 --out " + dir.File("night2"), &code);
  ASSERT_EQ(code, 0);
  Result r = Iloc(
      "build-map --input " + dir.File("night1") + " --out " + dir.File("map1") + " --json --quiet",
      dir);
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  // Tonight's folder over the previous night's: refused, nothing read.
  r = Iloc("build-map --input " + dir.File("night2") + " --prior-map " + dir.File("map1/map.json") +
               " --out " + dir.File("map1") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("is the folder of --prior-map"), std::string::npos) << r.err;
  // ... also through a link to its map, or written as map1/.
  std::filesystem::create_symlink(dir.File("map1/map.json"), dir.File("latest.json"));
  r = Iloc("build-map --input " + dir.File("night2") + " --prior-map " + dir.File("latest.json") +
               " --out " + dir.File("map1/") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("is the folder of --prior-map"), std::string::npos) << r.err;
  // The previous map alone (its build folder elsewhere): said on stderr and
  // in the notes; added APs get no verdict, no move is confirmed.
  std::filesystem::create_directories(dir.File("alone"));
  std::filesystem::copy_file(dir.File("map1/map.json"), dir.File("alone/map.json"));
  r = Iloc("build-map --input " + dir.File("night2") + " --prior-map " +
               dir.File("alone/map.json") + " --out " + dir.File("map_alone") + " --json",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: changes.json: added APs have no verdict"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("no build folder beside"), std::string::npos) << r.err;
  {
    const nlohmann::json alone =
        nlohmann::json::parse(testing::ReadText(dir.File("map_alone/changes.json")));
    EXPECT_EQ(alone["confirmed"]["moved"], 0);
    EXPECT_FALSE(alone["confirmed"].contains("added"));
    const nlohmann::json summary =
        nlohmann::json::parse(testing::ReadText(dir.File("map_alone/summary.json")));
    ASSERT_TRUE(summary.contains("notes"));
    EXPECT_NE(summary["notes"].dump().find("no build folder beside"), std::string::npos);
  }
  r = Iloc("build-map --input " + dir.File("night2") + " --prior-map " + dir.File("map1/map.json") +
               " --out " + dir.File("map2") + " --json --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  // What each night heard, for the next night's verdicts on new APs.
  {
    const nlohmann::json s1 =
        nlohmann::json::parse(testing::ReadText(dir.File("map1/summary.json")));
    ASSERT_TRUE(s1["heard"].is_object());
    // Every AP heard: those mapped and those left out.
    EXPECT_EQ(s1["heard"].size(),
              s1["aps"].get<std::size_t>() + s1["aps_left_out"]["total"].get<std::size_t>());
  }
  const nlohmann::json changes =
      nlohmann::json::parse(testing::ReadText(dir.File("map2/changes.json")));
  EXPECT_EQ(changes["format"], "iloc.changes/1");
  std::set<std::string> moved, removed;
  for (const auto& m : changes["moved"]) moved.insert(m["id"].get<std::string>());
  for (const auto& m : changes["removed"]) removed.insert(m["id"].get<std::string>());
  const nlohmann::json truth =
      nlohmann::json::parse(testing::ReadText(dir.File("night1/truth.json")));
  const auto& aps = truth["aps"];
  const std::size_t n = aps.size();
  std::set<std::string> truly_moved, truly_removed;
  for (std::size_t i = 0; i < 4; ++i) truly_moved.insert(aps[i]["bssid"].get<std::string>());
  for (std::size_t i = n - 2; i < n; ++i) truly_removed.insert(aps[i]["bssid"].get<std::string>());
  EXPECT_EQ(moved, truly_moved);  // all four, and nothing that stayed
  EXPECT_EQ(removed, truly_removed);
  EXPECT_TRUE(changes["added"].empty());
  EXPECT_EQ(changes["unchanged"].get<std::size_t>(), n - 6);
  // The evidence build-map writes: a removed AP not heard tonight where
  // tonight walked near it; a moved one heard, all its readings used.
  EXPECT_EQ(changes["thresholds"]["near_radius_m"], 10.0);
  // Both removals confirmed (not heard, walked near); the counts in
  // "confirmed" are the verdicts'.
  std::size_t confirmed_moves = 0;
  for (const auto& m : changes["removed"]) {
    EXPECT_EQ(m["readings_tonight"], 0) << m;
    EXPECT_GT(m["walked_near_m"].get<double>(), 10.0) << m;
    EXPECT_EQ(m["cov_m2"].size(), 3u);
    EXPECT_EQ(m["verdict"], "confirmed") << m;
  }
  for (const auto& m : changes["moved"]) {
    // Heard in the raw scans at least as often as the solve used it (a
    // track keeps a scan's strongest readings only).
    EXPECT_GT(m["readings_used"].get<int>(), 20) << m;
    EXPECT_GE(m["readings_tonight"].get<int>(), m["readings_used"].get<int>()) << m;
    EXPECT_GT(m["walked_near_to_m"].get<double>(), 0.0) << m;
    EXPECT_EQ(m["from_cov_m2"].size(), 3u);
    EXPECT_GT(m["test_blocks"].get<int>(), 3) << m;
    confirmed_moves += m["verdict"] == "confirmed";
  }
  EXPECT_EQ(changes["confirmed"]["removed"], changes["removed"].size());
  EXPECT_EQ(changes["confirmed"]["moved"], confirmed_moves);
  EXPECT_GE(confirmed_moves, 1u);
  // Rerun on the same inputs: the same map, byte for byte.
  r = Iloc(
      "build-map --input " + dir.File("night1") + " --out " + dir.File("map1b") + " --json --quiet",
      dir);
  ASSERT_EQ(r.code, 0);
  for (const char* f : {"map.json", "ekf_seed.json", "radio_map.json", "marks.csv", "readings.csv",
                        "convergence.csv", "trajectories/venue-1.csv"}) {
    EXPECT_EQ(testing::ReadText(dir.File("map1/") + f), testing::ReadText(dir.File("map1b/") + f))
        << f;
  }
  nlohmann::json s1 = nlohmann::json::parse(testing::ReadText(dir.File("map1/summary.json")));
  nlohmann::json s2 = nlohmann::json::parse(testing::ReadText(dir.File("map1b/summary.json")));
  EXPECT_FALSE(s1.contains("solve_seconds"));  // timings only on stdout
  for (nlohmann::json* s : {&s1, &s2}) {       // the folder's name
    s->erase("out");
    (*s)["options"].erase("out");
  }
  EXPECT_EQ(s1, s2);
  // A folder another run holds (here this test, with flock) is refused;
  // the message names the holder's pid from the file.
  {
    const int held = ::open(dir.File("map1/.iloc.lock").c_str(), O_RDWR | O_CREAT, 0644);
    ASSERT_GE(held, 0);
    ASSERT_EQ(::flock(held, LOCK_EX | LOCK_NB), 0);
    ASSERT_EQ(::write(held, "4242\n", 5), 5);
    r = Iloc("build-map --input " + dir.File("night1") + " --out " + dir.File("map1"), dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("another iloc run (pid 4242)"), std::string::npos) << r.err;
    ::close(held);
  }
  // A lock file left behind (its pid alive or not, nobody holds it: a pid
  // file would have been refused for pid 1) is taken, and removed at the end.
  testing::WriteText(dir.File("map1/.iloc.lock"), "1\n");
  r = Iloc("build-map --input " + dir.File("night1") + " --out " + dir.File("map1") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("map1/.iloc.lock")));
  // A run killed while it works (a scheduler's SIGTERM, as soon as its lock
  // is there): it dies of the signal, and takes its lock file and the
  // folder it made (still empty: outputs come at the end) with it.
  {
    int code = 0;
    const std::string killed = dir.File("killed");
    const std::string out = testing::Run(
        "sh -c '" + std::string(ILOC_BINARY) + " build-map --input " + dir.File("night1") +
            " --out " + killed + " --quiet >/dev/null 2>&1 & p=$!; i=0; while [ ! -e " + killed +
            "/.iloc.lock ] && [ $i -lt 3000 ]; do sleep 0.01; i=$((i+1)); done; kill -TERM $p; "
            "wait $p; echo $?' 2>/dev/null",
        &code);
    EXPECT_EQ(out, "143\n");  // 128 + SIGTERM: killed mid-run, not finished
    EXPECT_FALSE(std::filesystem::exists(killed + "/.iloc.lock"));
    EXPECT_FALSE(std::filesystem::exists(killed));
  }
  // Killed while it writes (as soon as it says "writing"): the outputs are
  // whole or absent, never a staging folder left half-written; it still
  // dies of the signal when the signal came during the write.
  {
    int code = 0;
    const std::string late = dir.File("late");
    const std::string out = testing::Run(
        "sh -c '" + std::string(ILOC_BINARY) + " build-map --input " + dir.File("night1") +
            " --out " + late + " --progress log >/dev/null 2>" + dir.File("late.err") +
            " & p=$!; i=0; while ! grep -q \"writing \" " + dir.File("late.err") +
            " 2>/dev/null && [ $i -lt 6000 ]; do sleep 0.005; i=$((i+1)); done; kill -TERM $p; "
            "wait $p; echo $?' 2>/dev/null",
        &code);
    EXPECT_TRUE(out == "143\n" || out == "0\n") << out;
    std::size_t staging = 0;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(late, ec)) {
      staging += e.path().filename().string().rfind(".staging", 0) == 0;
    }
    EXPECT_EQ(staging, 0u);
    EXPECT_TRUE(std::filesystem::exists(late + "/map.json"));
    EXPECT_TRUE(std::filesystem::exists(late + "/summary.json"));
    EXPECT_FALSE(std::filesystem::exists(late + "/.iloc.lock"));
  }
  // A run started with SIGHUP ignored (nohup) keeps ignoring it: the
  // hang-up does not stop it, and it writes its map.
  {
    int code = 0;
    const std::string kept = dir.File("nohup");
    const std::string out = testing::Run(
        "sh -c 'trap \"\" HUP; " + std::string(ILOC_BINARY) + " build-map --input " +
            dir.File("night1") + " --out " + kept +
            " --quiet >/dev/null 2>&1 & p=$!; i=0; while [ ! -e " + kept +
            "/.iloc.lock ] && [ $i -lt 3000 ]; do sleep 0.01; i=$((i+1)); done; kill -HUP $p; "
            "sleep 0.05; if [ -e " +
            kept +
            "/.iloc.lock ]; then echo held; fi; "
            "wait $p; echo $?' 2>/dev/null",
        &code);
    // Its lock is still there after the hang-up (not taken away by a
    // handler), and the run ends well.
    EXPECT_EQ(out, "held\n0\n");
    EXPECT_TRUE(std::filesystem::exists(kept + "/map.json"));
    EXPECT_FALSE(std::filesystem::exists(kept + "/.iloc.lock"));
  }
  // The folder is replaced as a whole. A night's run into map2 (which holds
  // changes.json) that cannot write its trajectories leaves map2 as it was;
  // a later run without --prior-map leaves no stale changes.json behind.
  const std::string map2 = testing::ReadText(dir.File("map2/map.json"));
  const std::string summary2 = testing::ReadText(dir.File("map2/summary.json"));
  std::filesystem::remove_all(dir.File("map2/trajectories"));
  testing::WriteText(dir.File("map2/trajectories"), "in the way\n");
  r = Iloc("build-map --input " + dir.File("night1") + " --out " + dir.File("map2") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("trajectories"), std::string::npos) << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("map2/map.json")), map2);
  EXPECT_EQ(testing::ReadText(dir.File("map2/summary.json")), summary2);
  EXPECT_TRUE(std::filesystem::exists(dir.File("map2/changes.json")));
  std::filesystem::remove(dir.File("map2/trajectories"));
  // A folder where a file goes: refused before anything moves.
  std::filesystem::remove(dir.File("map2/radio_map.json"));
  std::filesystem::create_directories(dir.File("map2/radio_map.json/x"));
  r = Iloc("build-map --input " + dir.File("night1") + " --out " + dir.File("map2") + " --quiet",
           dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("radio_map.json: is not a file"), std::string::npos) << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("map2/map.json")), map2);
  EXPECT_EQ(testing::ReadText(dir.File("map2/summary.json")), summary2);
  std::filesystem::remove_all(dir.File("map2/radio_map.json"));
  // A user's own file inside trajectories/ survives the folder's replacement.
  std::filesystem::create_directories(dir.File("map2/trajectories"));
  testing::WriteText(dir.File("map2/trajectories/notes.txt"), "mine\n");
  // Leftovers of runs that died are removed (the lock is held: no live run
  // owns them); nothing in them is moved in. A user's folder named like a
  // session CSV inside trajectories/ is left alone.
  for (const char* d :
       {"map2/.staging-999999999", "map2/.previous-999999999", "map2/trajectories/mine.csv"}) {
    std::filesystem::create_directories(dir.File(d));
  }
  testing::WriteText(dir.File("map2/.staging-999999999/changes.json"), "{}\n");
  testing::WriteText(dir.File("map2/.previous-999999999/report.html"), "old\n");
  ASSERT_TRUE(std::filesystem::exists(dir.File("map2/.staging-999999999/changes.json")));
  r = Iloc("build-map --input " + dir.File("night1") + " --out " + dir.File("map2") + " --quiet",
           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(testing::ReadText(dir.File("map2/trajectories/notes.txt")), "mine\n");
  EXPECT_FALSE(std::filesystem::exists(dir.File("map2/.staging-999999999")));
  EXPECT_FALSE(std::filesystem::exists(dir.File("map2/.previous-999999999")));
  EXPECT_TRUE(std::filesystem::is_directory(dir.File("map2/trajectories/mine.csv")));
  EXPECT_EQ(testing::ReadText(dir.File("map2/map.json")),
            testing::ReadText(dir.File("map1/map.json")));
  EXPECT_FALSE(std::filesystem::exists(dir.File("map2/changes.json")));
  for (const auto& e : std::filesystem::directory_iterator(dir.File("map2"))) {
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();  // no staging or backup left
  }
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

// track reads ILC traces itself (--format ilc) as iloc import writes them:
// the same walk, the same figures (new user: only session files were read).
TEST(Cli, TrackReadsIlcTracesAsImportWritesThem) {
  const std::string floor = testing::SharedData("ilc/site2/F3");
  if (floor.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("track_ilc");
  std::string trace;
  for (const auto& e : std::filesystem::directory_iterator(floor + "/path_data_files")) {
    if (e.path().extension() == ".txt" && (trace.empty() || e.path().string() < trace)) {
      trace = e.path().string();
    }
  }
  ASSERT_FALSE(trace.empty());
  Result r =
      Iloc("import --format ilc --input " + trace + " --out " + dir.File("s") + " --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* method : {"dr", "particle"}) {
    const std::string plan = std::string(method) == "particle" ? " --floor-plan " + floor : "";
    r = Iloc(std::string("track --method ") + method + " --format ilc --input " + trace + plan +
                 " --json --quiet",
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json ilc = nlohmann::json::parse(r.out);
    r = Iloc(std::string("track --method ") + method + " --format session --input " +
                 dir.File("s") + plan + " --json --quiet",
             dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json session = nlohmann::json::parse(r.out);
    EXPECT_EQ(ilc["session"], session["session"]) << method;
    EXPECT_GT(ilc["marks_scored"].get<int>(), 0) << method;
    EXPECT_EQ(ilc["mark_error_mean_m"], session["mark_error_mean_m"]) << method;
  }
}

}  // namespace
}  // namespace iloc
