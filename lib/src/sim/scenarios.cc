// The named scenarios (iloc/sim/scenarios.h, docs/simulator.md).

#include "iloc/sim/scenarios.h"

#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

#include "iloc/core/angles.h"
#include "internal/random.h"

namespace iloc {
namespace {

using internal::Rng;

// Locally administered MACs, the same for an AP index in every seed (so
// nightly runs of one scenario with different seeds share AP identities).
std::string Bssid(int scenario_code, int index) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "02:1c:%02x:00:%02x:%02x", scenario_code, (index >> 8) & 0xff,
                index & 0xff);
  return buf;
}

void AddWall(Building* b, double x0, double y0, double x1, double y1, double db) {
  b->walls.push_back({x0, y0, x1, y1, db});
}

void AddOutline(Building* b, double db) {
  AddWall(b, b->min_x_m, b->min_y_m, b->max_x_m, b->min_y_m, db);
  AddWall(b, b->max_x_m, b->min_y_m, b->max_x_m, b->max_y_m, db);
  AddWall(b, b->max_x_m, b->max_y_m, b->min_x_m, b->max_y_m, db);
  AddWall(b, b->min_x_m, b->max_y_m, b->min_x_m, b->min_y_m, db);
}

TrueAp MakeAp(int code, int index, double x, double y, double a_dbm, double gamma, Rng* rng) {
  static const int kFreqs[] = {2412, 2437, 2462, 5180, 5220, 5745};
  TrueAp ap;
  ap.bssid = Bssid(code, index);
  ap.ssid = "iloc-sim";
  ap.x_m = x;
  ap.y_m = y;
  ap.a_dbm = a_dbm;
  ap.gamma = gamma;
  ap.freq_mhz = kFreqs[rng->Index(6)];
  return ap;
}

std::vector<double> Concat(std::vector<double> route, int times) {
  std::vector<double> out = route;
  for (int i = 1; i < times; ++i) {
    out.insert(out.end(), route.begin() + 2, route.end());
  }
  return out;
}

Scenario ThesisSim(std::uint64_t seed) {
  Rng rng = Rng::Derive(seed, 1000);
  Scenario sc;
  sc.name = "thesis-sim";
  sc.building.name = "thesis-sim";
  sc.building.max_x_m = 50;
  sc.building.max_y_m = 40;
  int index = 0;
  for (double y : {10.0, 30.0}) {
    for (double x : {5.0, 15.0, 25.0, 35.0, 45.0}) {
      sc.aps.push_back(MakeAp(1, index++, x, y, -40.0, 3.0, &rng));
    }
  }
  // The thesis's simulation is idealised: low noise, a scan at every step.
  sc.radio.shadowing_sigma_db = 2.0;
  sc.radio.shadowing_correlation_m = 0.0;
  sc.radio.temporal_sigma_db = 1.0;
  sc.radio.drop_probability = 0.0;
  sc.radio.stale_probability = 0.0;
  sc.radio.scan_interval_min_s = 0.5;
  sc.radio.scan_interval_max_s = 0.6;
  WalkPlan walk;
  walk.session_id = "thesis-sim-walk";
  walk.walker_id = "walker-1";
  walk.device_id = "sim-phone-a";
  // A 72 m loop (90 steps of 0.8 m), walked 10 times: about 900 steps.
  walk.route_xy_m = Concat({14, 12, 36, 12, 36, 26, 14, 26, 14, 12}, 10);
  walk.step_length_m = 0.8;
  walk.cadence_hz = 1.8;
  sc.walks.push_back(walk);
  return sc;
}

Scenario Attic(std::uint64_t seed) {
  Rng rng = Rng::Derive(seed, 1001);
  Scenario sc;
  sc.name = "attic";
  sc.building.name = "attic";
  sc.building.max_x_m = 35;
  sc.building.max_y_m = 7;
  AddOutline(&sc.building, 10.0);
  // Gypsum block walls close off a small room at each end (door at y 5-6.5).
  AddWall(&sc.building, 4, 0, 4, 5, 4.0);
  AddWall(&sc.building, 31, 0, 31, 5, 4.0);
  const double ap_xy[9][2] = {{0.5, 0.5},  {0.5, 6.5},  {9.0, 0.3},  {17.5, 6.7}, {26.0, 0.3},
                              {34.5, 0.5}, {34.5, 6.5}, {17.5, 3.5}, {9.0, 6.7}};
  for (int i = 0; i < 9; ++i) {
    sc.aps.push_back(MakeAp(2, i, ap_xy[i][0], ap_xy[i][1], rng.Uniform(-38.0, -32.0),
                            rng.Uniform(3.2, 4.0), &rng));
  }
  sc.radio.shadowing_sigma_db = 3.0;
  sc.radio.shadowing_correlation_m = 1.5;
  sc.radio.temporal_sigma_db = 2.5;
  sc.radio.scan_interval_min_s = 2.0;
  sc.radio.scan_interval_max_s = 4.0;
  // 1 m^2 cells; not on the two walls, not under the central obstruction
  // (a stair well), not the two chimneys, not the four corners: 212 reference points,
  // surveyed in a boustrophedon.
  SurveyPlan survey;
  survey.session_id = "attic-survey";
  survey.device_id = "sim-phone-a";
  survey.scans_per_point = 4;
  for (int i = 0; i < 35; ++i) {
    for (int jj = 0; jj < 7; ++jj) {
      const int j = i % 2 == 0 ? jj : 6 - jj;
      const bool wall = (i == 4 || i == 30) && j < 5;
      const bool obstruction = i >= 15 && i <= 19 && j >= 3 && j <= 5;
      const bool corner = (i == 0 || i == 34) && (j == 0 || j == 6);
      const bool door_blocked = (i == 4 || i == 30) && j == 6;
      const bool chimney = (i == 10 || i == 25) && j == 3;
      if (wall || obstruction || corner || door_blocked || chimney) continue;
      survey.points_xy_m.push_back(i + 0.5);
      survey.points_xy_m.push_back(j + 0.5);
    }
  }
  sc.surveys.push_back(survey);
  return sc;
}

Scenario Corridor(std::uint64_t seed) {
  Rng rng = Rng::Derive(seed, 1002);
  Scenario sc;
  sc.name = "corridor";
  sc.building.name = "corridor";
  // The thesis's coordinates: start at (0, 0), the far end at (-55, 23).
  sc.building.min_x_m = -60;
  sc.building.min_y_m = -3;
  sc.building.max_x_m = 8;
  sc.building.max_y_m = 27;
  // Office walls along both corridors (3 dB), an office wall every 4 m.
  auto wall = [&](double x0, double y0, double x1, double y1) {
    AddWall(&sc.building, x0, y0, x1, y1, 3.0);
  };
  wall(-1.5, -2, -1.5, 17.5);
  wall(1.5, -2, 1.5, 20.5);
  wall(-57, 17.5, -1.5, 17.5);
  wall(-57, 20.5, 1.5, 20.5);
  for (double y = 2; y < 17; y += 4) {
    wall(1.5, y, 6, y);
    wall(-1.5, y, -6, y);
  }
  for (double x = -54; x < -2; x += 4) {
    wall(x, 20.5, x, 25);
    wall(x, 17.5, x, 13);
  }
  int index = 0;
  const double ap_xy[12][2] = {{3.5, 1},  {-3.5, 9}, {3.5, 15}, {-6, 23},  {-14, 15}, {-22, 23},
                               {-30, 15}, {-38, 23}, {-44, 15}, {-50, 23}, {-56, 15}, {-20, 15.5}};
  for (const auto& xy : ap_xy) {
    sc.aps.push_back(
        MakeAp(3, index++, xy[0], xy[1], rng.Uniform(-42.0, -34.0), rng.Uniform(2.4, 3.4), &rng));
  }
  // Reinforced concrete: strong local fields (up to ~40 uT).
  sc.imu.disturbances = {{0.0, 12.0, 1.5, 25, -20, 10},
                         {-20.0, 19.0, 2.0, -30, 15, -10},
                         {-38.0, 19.0, 1.5, 10, -40, 5},
                         {-55.0, 21.0, 1.5, 30, 20, 0}};
  // 12 marked points out, 11 back: the thesis's 23 marked locations.
  const std::vector<double> forward = {0,   0,  0,   5,  0,   14, 0,   19, -8,  19, -17, 19,
                                       -26, 19, -34, 19, -41, 19, -48, 19, -55, 19, -55, 23};
  std::vector<double> route = forward;
  for (int i = static_cast<int>(forward.size()) / 2 - 2; i >= 0; --i) {
    route.push_back(forward[2 * i]);
    route.push_back(forward[2 * i + 1]);
  }
  const double step_m[3] = {0.70, 0.78, 0.85};
  const double cadence_hz[3] = {1.95, 1.85, 1.70};
  const double pitch_deg[3] = {15, 25, 35};
  const char* phones[3] = {"sim-phone-a", "sim-phone-b", "sim-phone-c"};
  for (int w = 0; w < 3; ++w) {
    WalkPlan plan;
    plan.session_id = "corridor-walker-" + std::to_string(w + 1);
    plan.walker_id = "walker-" + std::to_string(w + 1);
    plan.device_id = phones[w];
    plan.route_xy_m = route;
    plan.step_length_m = step_m[w];
    plan.cadence_hz = cadence_hz[w];
    plan.pitch_degrees = pitch_deg[w];
    plan.start_time_s = 1000.0 * w;
    sc.walks.push_back(plan);
  }
  return sc;
}

Scenario Venue(std::uint64_t seed, const VenueOptions& v) {
  std::string error;
  if (!v.IsValid(&error)) throw std::invalid_argument("venue: " + error);
  Rng rng = Rng::Derive(seed, 1003);
  Scenario sc;
  sc.name = "venue";
  sc.building.name = "venue";
  sc.building.max_x_m = v.width_m;
  sc.building.max_y_m = v.height_m;
  sc.imu.rate_hz = v.imu_rate_hz;
  sc.radio.scan_interval_min_s = v.scan_interval_s * 2.0 / 3.0;
  sc.radio.scan_interval_max_s = v.scan_interval_s * 4.0 / 3.0;
  AddOutline(&sc.building, 10.0);
  const double s = v.corridor_spacing_m;
  const int nx = static_cast<int>(std::floor(v.width_m / s));
  const int ny = static_cast<int>(std::floor(v.height_m / s));
  // Corridors along x = i s and y = j s; rooms between them with 4 dB walls
  // 1.5 m off the corridor centre lines.
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) {
      const double x0 = i * s + 1.5, x1 = (i + 1) * s - 1.5;
      const double y0 = j * s + 1.5, y1 = (j + 1) * s - 1.5;
      AddWall(&sc.building, x0, y0, x1, y0, 4.0);
      AddWall(&sc.building, x1, y0, x1, y1, 4.0);
      AddWall(&sc.building, x1, y1, x0, y1, 4.0);
      AddWall(&sc.building, x0, y1, x0, y0, 4.0);
    }
  }
  for (int i = 0; i < v.aps; ++i) {
    sc.aps.push_back(MakeAp(4, i, rng.Uniform(0.5, v.width_m - 0.5),
                            rng.Uniform(0.5, v.height_m - 0.5), rng.Uniform(-45.0, -35.0),
                            rng.Uniform(2.0, 3.5), &rng));
  }
  // Changes since an earlier night (nightly runs): the first moved_aps APs
  // moved by move_m in a direction of their own, the last removed_aps gone.
  // A stream of their own, so everything else stays as it was.
  Rng change = Rng::Derive(seed, 1004);
  for (int i = 0; i < v.moved_aps; ++i) {
    const double dir = change.Uniform(0.0, 2 * kPi);
    TrueAp& ap = sc.aps[static_cast<std::size_t>(i)];
    ap.x_m = std::clamp(ap.x_m + v.move_m * std::cos(dir), 0.5, v.width_m - 0.5);
    ap.y_m = std::clamp(ap.y_m + v.move_m * std::sin(dir), 0.5, v.height_m - 0.5);
  }
  sc.aps.resize(sc.aps.size() - static_cast<std::size_t>(v.removed_aps));
  for (int i = 0; i < v.added_aps; ++i) {
    sc.aps.push_back(MakeAp(4, v.aps + i, change.Uniform(0.5, v.width_m - 0.5),
                            change.Uniform(0.5, v.height_m - 0.5), change.Uniform(-45.0, -35.0),
                            change.Uniform(2.0, 3.5), &change));
  }
  const int spots = std::max(1, static_cast<int>(v.width_m * v.height_m / 400));
  for (int i = 0; i < spots; ++i) {
    const double strength = rng.Uniform(15.0, 40.0);
    const double dir = rng.Uniform(0.0, 2 * kPi);
    sc.imu.disturbances.push_back({std::round(rng.Uniform(0, nx)) * s,
                                   std::round(rng.Uniform(0, ny)) * s, rng.Uniform(1.0, 2.5),
                                   strength * std::cos(dir), strength * std::sin(dir),
                                   rng.Uniform(-10.0, 10.0)});
  }
  // Random walks on the corridor grid (no immediate backtracking), long
  // enough for the duration; a mark at every intersection. A later night
  // draws its walkers from a stream of its own (night 0 goes on with the
  // layout's, as it always did), and its sessions' noise too.
  // (A stream id above any session's: night N's sessions take 1 + 1e6 N on.)
  Rng night_rng = Rng::Derive(seed, (1ULL << 40) + static_cast<std::uint64_t>(v.night));
  Rng& walk_rng = v.night == 0 ? rng : night_rng;
  sc.first_session_stream = 1 + 1000000ULL * static_cast<std::uint64_t>(v.night);
  const std::string night = v.night == 0 ? "" : "n" + std::to_string(v.night) + "-";
  for (int w = 0; w < v.sessions; ++w) {
    WalkPlan plan;
    plan.session_id = "venue-" + night + std::to_string(w + 1);
    plan.walker_id = "walker-" + night + std::to_string(w + 1);
    plan.device_id = "sim-phone-" + std::string(1, static_cast<char>('a' + w % 4));
    plan.step_length_m = walk_rng.Uniform(0.65, 0.85);
    plan.cadence_hz = walk_rng.Uniform(1.65, 2.0);
    plan.pitch_degrees = walk_rng.Uniform(10.0, 35.0);
    plan.start_time_s = 3600.0 * w + 86400.0 * v.night;
    const double target_m =
        std::max(0.0, v.duration_s - 2 * plan.stand_s) * plan.step_length_m * plan.cadence_hz;
    int ci = static_cast<int>(walk_rng.Index(nx + 1));
    int cj = static_cast<int>(walk_rng.Index(ny + 1));
    int pi = -1, pj = -1;
    double length = 0;
    plan.route_xy_m = {ci * s, cj * s};
    while (length < target_m || plan.route_xy_m.size() < 4) {
      const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
      int options[4], n_options = 0;
      for (int d = 0; d < 4; ++d) {
        const int ni = ci + di[d], nj = cj + dj[d];
        if (ni < 0 || ni > nx || nj < 0 || nj > ny) continue;
        if (ni == pi && nj == pj) continue;
        options[n_options++] = d;
      }
      const int d = options[walk_rng.Index(n_options)];
      pi = ci;
      pj = cj;
      ci += di[d];
      cj += dj[d];
      const double remaining = target_m - length;
      if (remaining < s && plan.route_xy_m.size() >= 4) {
        // End part-way along the last corridor.
        plan.route_xy_m.push_back(pi * s + di[d] * std::max(remaining, 1.0));
        plan.route_xy_m.push_back(pj * s + dj[d] * std::max(remaining, 1.0));
        break;
      }
      plan.route_xy_m.push_back(ci * s);
      plan.route_xy_m.push_back(cj * s);
      length += s;
    }
    sc.walks.push_back(plan);
  }
  return sc;
}

}  // namespace

bool VenueOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "VenueOptions: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto within = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
  // The bounds are what a simulated floor can be (and what fits in memory).
  if (sessions < 1 || sessions > 10000) return fail("sessions must be within [1, 10000]");
  if (aps < 1 || aps > 65535) return fail("aps must be within [1, 65535]");
  if (!positive(duration_s)) return fail("duration_s must be finite and > 0");
  if (!within(duration_s, 10, 7200)) return fail("duration_s must be within [10, 7200] s");
  if (!positive(width_m)) return fail("width_m must be finite and > 0");
  if (!within(width_m, 10, 1e4)) return fail("width_m must be within [10, 1e4] m");
  if (!positive(height_m)) return fail("height_m must be finite and > 0");
  if (!within(height_m, 10, 1e4)) return fail("height_m must be within [10, 1e4] m");
  if (!(corridor_spacing_m >= 4 && std::isfinite(corridor_spacing_m))) {
    return fail("corridor_spacing_m must be finite and >= 4 m");
  }
  if (corridor_spacing_m > width_m || corridor_spacing_m > height_m) {
    return fail(
        "corridor_spacing_m must be at most width_m and height_m (the floor holds one "
        "corridor block)");
  }
  if (!positive(imu_rate_hz)) return fail("imu_rate_hz must be finite and > 0");
  if (!within(imu_rate_hz, 1, 1000)) return fail("imu_rate_hz must be within [1, 1000] Hz");
  if (!positive(scan_interval_s)) return fail("scan_interval_s must be finite and > 0");
  if (!within(scan_interval_s, 0.1, 600))
    return fail("scan_interval_s must be within [0.1, 600] s");
  if (moved_aps < 0) return fail("moved_aps must be >= 0");
  if (removed_aps < 0) return fail("removed_aps must be >= 0");
  if (moved_aps > aps - removed_aps) return fail("moved_aps + removed_aps must be at most aps");
  if (added_aps < 0 || added_aps > 65535 - aps) {
    return fail("added_aps must be >= 0, and aps + added_aps at most 65535");
  }
  if (night < 0 || night > 1000) return fail("night must be within [0, 1000]");
  if (!(std::isfinite(move_m) && move_m >= 0 && move_m <= 1e4))
    return fail("move_m must be finite and within [0, 1e4] m");
  return true;
}

std::vector<std::string> ScenarioNames() { return {"thesis-sim", "attic", "corridor", "venue"}; }

Scenario MakeScenario(const std::string& name, std::uint64_t seed, const VenueOptions& venue) {
  if (name == "thesis-sim") return ThesisSim(seed);
  if (name == "attic") return Attic(seed);
  if (name == "corridor") return Corridor(seed);
  if (name == "venue") return Venue(seed, venue);
  std::string known;
  for (const std::string& n : ScenarioNames()) known += " " + n;
  throw std::invalid_argument("unknown scenario '" + name + "' (known:" + known + ")");
}

}  // namespace iloc
