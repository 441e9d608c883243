#include "iloc/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "iloc/core/angles.h"
#include "iloc/io/session_io.h"
#include "iloc/sim/scenarios.h"
#include "iloc/radio/path_loss.h"
#include "test_util.h"

namespace iloc {
namespace {

constexpr std::uint64_t kSeed = 7;

std::string Text(const Session& s) {
  std::ostringstream out;
  WriteSession(out, s);
  return out.str();
}

// The true position at time t (linear interpolation of the 10 Hz truth).
Eigen::Vector2d TrueXy(const SessionTruth& truth, TimeNs t) {
  const auto& tr = truth.trajectory;
  auto it = std::lower_bound(tr.begin(), tr.end(), t,
                             [](const TruePose& p, TimeNs v) { return p.t_ns < v; });
  if (it == tr.begin()) return {it->x_m, it->y_m};
  if (it == tr.end()) return {tr.back().x_m, tr.back().y_m};
  const TruePose& b = *it;
  const TruePose& a = *(it - 1);
  const double w = static_cast<double>(t - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  return {a.x_m + w * (b.x_m - a.x_m), a.y_m + w * (b.y_m - a.y_m)};
}

double PathLength(const SessionTruth& truth) {
  double length = 0;
  for (std::size_t i = 1; i < truth.trajectory.size(); ++i) {
    length += std::hypot(truth.trajectory[i].x_m - truth.trajectory[i - 1].x_m,
                         truth.trajectory[i].y_m - truth.trajectory[i - 1].y_m);
  }
  return length;
}

TEST(Simulator, SameSeedSameBytesOtherSeedOtherData) {
  const Simulation a = Simulate(MakeScenario("corridor", kSeed), kSeed);
  const Simulation b = Simulate(MakeScenario("corridor", kSeed), kSeed);
  const Simulation c = Simulate(MakeScenario("corridor", kSeed + 1), kSeed + 1);
  ASSERT_EQ(a.sessions.size(), 3u);
  for (std::size_t i = 0; i < a.sessions.size(); ++i) {
    EXPECT_EQ(Text(a.sessions[i]), Text(b.sessions[i]));
    EXPECT_NE(Text(a.sessions[i]), Text(c.sessions[i]));
  }
}

TEST(Simulator, ThesisSimMatchesTheThesisScenario) {
  const Simulation sim = Simulate(MakeScenario("thesis-sim", kSeed), kSeed);
  ASSERT_EQ(sim.sessions.size(), 1u);
  EXPECT_EQ(sim.truth.aps.size(), 10u);
  EXPECT_EQ(sim.truth.building.max_x_m, 50);
  EXPECT_EQ(sim.truth.building.max_y_m, 40);
  // One 72 m route walked 10 times at 0.8 m a step: about 900 steps.
  const SessionTruth& truth = sim.truth.sessions[0];
  EXPECT_GT(truth.step_t_ns.size(), 850u);
  EXPECT_LT(truth.step_t_ns.size(), 950u);
  EXPECT_NEAR(PathLength(truth), 720, 40);
  // About one scan per step.
  const double per_step = static_cast<double>(sim.sessions[0].scans.size()) /
                          static_cast<double>(truth.step_t_ns.size());
  EXPECT_GT(per_step, 0.9);
  EXPECT_LT(per_step, 1.2);
}

TEST(Simulator, StepsMatchPathLengthAndStepLength) {
  const Simulation sim = Simulate(MakeScenario("corridor", kSeed), kSeed);
  for (const SessionTruth& truth : sim.truth.sessions) {
    const double expected = PathLength(truth) / truth.step_length_m;
    EXPECT_NEAR(static_cast<double>(truth.step_t_ns.size()), expected, 0.08 * expected)
        << truth.session_id;
  }
}

TEST(Simulator, AccelerometerShowsGravityAtRestAndOneBouncePerStep) {
  const Simulation sim = Simulate(MakeScenario("thesis-sim", kSeed), kSeed);
  const Session& s = sim.sessions[0];
  const SessionTruth& truth = sim.truth.sessions[0];
  // Standing still for the first 2 s: |a| is gravity within the device's
  // scale error, the linear acceleration is noise.
  double norm = 0, lin = 0;
  int n = 0;
  for (const ImuSample& m : s.imu) {
    if (m.t_ns >= s.imu.front().t_ns + SecondsToNs(1.9)) break;
    norm += m.accel_mps2.norm();
    lin += m.linear_accel_mps2.norm();
    ++n;
  }
  EXPECT_NEAR(norm / n, 9.81, 0.25);
  EXPECT_LT(lin / n, 0.15);
  // Vertical acceleration in the earth frame (device -> earth by the
  // phone's rotation vector, exact here: no magnetic disturbances) rises
  // through +0.5 m/s^2 once per step (with hysteresis against noise).
  std::size_t crossings = 0;
  bool low = true;
  for (const ImuSample& m : s.imu) {
    const double up = (m.rotation * m.accel_mps2).z() - norm / n;
    if (low && up > 0.5) {
      ++crossings;
      low = false;
    } else if (!low && up < -0.3) {
      low = true;
    }
  }
  EXPECT_NEAR(static_cast<double>(crossings), static_cast<double>(truth.step_t_ns.size()),
              0.03 * truth.step_t_ns.size());
}

TEST(Simulator, GyroscopeIntegratesToTheTrueHeadingChange) {
  const Simulation sim = Simulate(MakeScenario("thesis-sim", kSeed), kSeed);
  const Session& s = sim.sessions[0];
  const SessionTruth& truth = sim.truth.sessions[0];
  // Bias from the standing phase, then integrate the earth-frame yaw rate
  // over 40 s of walking (two corners).
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  int n = 0;
  for (; n < 90; ++n) bias += s.imu[n].gyro_radps;
  bias /= n;
  const TimeNs t0 = s.imu.front().t_ns + SecondsToNs(3.0);
  const TimeNs t1 = t0 + SecondsToNs(40.0);
  double yaw_change = 0;
  for (std::size_t k = 1; k < s.imu.size(); ++k) {
    if (s.imu[k].t_ns <= t0 || s.imu[k].t_ns > t1) continue;
    const double dt = NsToSeconds(s.imu[k].t_ns - s.imu[k - 1].t_ns);
    yaw_change += (s.imu[k].rotation * (s.imu[k].gyro_radps - bias)).z() * dt;
  }
  // Unwrapped true change: sum the wrapped increments.
  double true_change = 0;
  for (std::size_t i = 1; i < truth.trajectory.size(); ++i) {
    if (truth.trajectory[i].t_ns <= t0 || truth.trajectory[i].t_ns > t1) continue;
    true_change +=
        NormalizeAngle(truth.trajectory[i].yaw_radians - truth.trajectory[i - 1].yaw_radians);
  }
  EXPECT_GT(std::abs(true_change), kPi / 2);  // the interval has turns
  EXPECT_NEAR(yaw_change, true_change, 0.06);
}

TEST(Simulator, MagnetometerPointsNorthWithoutDisturbances) {
  // thesis-sim has no disturbances: the phone's rotation vector is the true
  // attitude, and the field it maps to the earth frame points north with
  // the configured dip.
  const Scenario sc = MakeScenario("thesis-sim", kSeed);
  const Simulation sim = Simulate(sc, kSeed);
  double worst = 0, sum = 0;
  for (const ImuSample& m : sim.sessions[0].imu) {
    const Eigen::Vector3d b = m.rotation * m.mag_ut;
    const double error = std::abs(std::atan2(b.x(), b.y()));
    worst = std::max(worst, error);
    sum += error;
    EXPECT_NEAR(std::atan2(-b.z(), std::hypot(b.x(), b.y())), DegreesToRadians(sc.imu.dip_degrees),
                DegreesToRadians(3));
  }
  // 0.5 uT noise on a 25 uT horizontal field is about 1.1 degrees rms.
  EXPECT_LT(sum / sim.sessions[0].imu.size(), DegreesToRadians(1.5));
  EXPECT_LT(worst, DegreesToRadians(6));
}

TEST(Simulator, MagneticDisturbancesBendTheFieldLocally) {
  // The field's magnitude does not depend on the phone's attitude: it is
  // the earth's 50 uT far from disturbances and departs near them.
  const Scenario sc = MakeScenario("corridor", kSeed);
  const Simulation sim = Simulate(sc, kSeed);
  const Session& s = sim.sessions[0];
  const SessionTruth& truth = sim.truth.sessions[0];
  double far_worst = 0, near_worst = 0;
  std::size_t k = 0;
  for (const TruePose& p : truth.trajectory) {
    while (k + 1 < s.imu.size() && s.imu[k].t_ns < p.t_ns) ++k;
    double nearest = 1e9;
    for (const MagneticDisturbance& d : sc.imu.disturbances) {
      nearest = std::min(nearest, std::hypot(p.x_m - d.x_m, p.y_m - d.y_m));
    }
    const double deviation = std::abs(s.imu[k].mag_ut.norm() - sc.imu.earth_field_ut);
    if (nearest > 8) far_worst = std::max(far_worst, deviation);
    if (nearest < 0.5) near_worst = std::max(near_worst, deviation);
  }
  EXPECT_LT(far_worst, 2.5);
  EXPECT_GT(near_worst, 10.0);
}

TEST(Simulator, RssiFollowsThePathLossModelWithTheStatedNoise) {
  const Simulation sim = Simulate(MakeScenario("thesis-sim", kSeed), kSeed);
  const Session& s = sim.sessions[0];
  const SessionTruth& truth = sim.truth.sessions[0];
  const double offset = sim.truth.device_offsets_db.at(s.device.id);
  double sum = 0, sum2 = 0;
  std::size_t n = 0;
  for (const WifiScan& scan : s.scans) {
    const Eigen::Vector2d xy = TrueXy(truth, scan.t_ns);
    for (const WifiReading& r : scan.readings) {
      EXPECT_GE(r.rssi_dbm, -95.0);  // nothing below the sensitivity floor
      const TrueAp* ap = nullptr;
      for (const TrueAp& a : sim.truth.aps) {
        if (a.bssid == r.bssid) ap = &a;
      }
      ASSERT_NE(ap, nullptr);
      const double predicted = PredictRssiDbm(sim.truth.building, *ap, xy.x(), xy.y());
      if (predicted < -85) continue;  // away from the floor's censoring
      const double e = r.rssi_dbm - predicted;
      sum += e;
      sum2 += e * e;
      ++n;
    }
  }
  ASSERT_GT(n, 2000u);
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  // thesis-sim: shadowing 2 dB (uncorrelated) + temporal 1 dB + rounding.
  EXPECT_NEAR(mean, offset, 0.3);
  EXPECT_NEAR(sd, std::sqrt(4.0 + 1.0 + 1.0 / 12), 0.3);
}

TEST(Simulator, ScansKeepTheirIntervalAndSomeReadingsAreStale) {
  const Scenario sc = MakeScenario("corridor", kSeed);
  const Simulation sim = Simulate(sc, kSeed);
  std::size_t stale = 0, readings = 0;
  for (const Session& s : sim.sessions) {
    for (std::size_t i = 1; i < s.scans.size(); ++i) {
      const double dt = NsToSeconds(s.scans[i].t_ns - s.scans[i - 1].t_ns);
      EXPECT_GE(dt, sc.radio.scan_interval_min_s - 0.03);
      EXPECT_LE(dt, sc.radio.scan_interval_max_s + 0.03);
    }
    for (const WifiScan& scan : s.scans) {
      for (const WifiReading& r : scan.readings) {
        ++readings;
        EXPECT_LE(r.last_seen_t_ns, scan.t_ns);
        if (scan.t_ns - r.last_seen_t_ns > SecondsToNs(1.0)) ++stale;
      }
    }
  }
  EXPECT_GT(stale, 0u);
  EXPECT_LT(stale, readings / 5);
}

TEST(Simulator, CorridorHasThreeWalkersWith23MarksOnTheRoute) {
  const Simulation sim = Simulate(MakeScenario("corridor", kSeed), kSeed);
  ASSERT_EQ(sim.sessions.size(), 3u);
  std::set<std::string> devices;
  for (std::size_t i = 0; i < 3; ++i) {
    const Session& s = sim.sessions[i];
    devices.insert(s.device.id);
    ASSERT_EQ(s.marks.size(), 23u);
    // Marks are where the walker truly was, at the route's points.
    for (const MarkedLocation& m : s.marks) {
      const Eigen::Vector2d xy = TrueXy(sim.truth.sessions[i], m.t_ns);
      EXPECT_LT(std::hypot(xy.x() - m.x_m, xy.y() - m.y_m), 0.2);
    }
    EXPECT_NEAR(s.marks.front().x_m, 0, 0.01);
    EXPECT_NEAR(s.marks[11].x_m, -55, 0.5);
    EXPECT_NEAR(s.marks[11].y_m, 23, 0.5);
    EXPECT_LT(std::hypot(s.marks.back().x_m, s.marks.back().y_m), 0.5);
  }
  EXPECT_EQ(devices.size(), 3u);
}

TEST(Simulator, AtticIsA212PointSurveyWithFourScansEach) {
  const Simulation sim = Simulate(MakeScenario("attic", kSeed), kSeed);
  ASSERT_EQ(sim.sessions.size(), 1u);
  const Session& s = sim.sessions[0];
  EXPECT_TRUE(s.imu.empty());
  EXPECT_EQ(s.marks.size(), 212u);
  EXPECT_EQ(s.scans.size(), 848u);
  EXPECT_EQ(sim.truth.aps.size(), 9u);
  std::set<std::pair<int, int>> cells;
  for (const MarkedLocation& m : s.marks) {
    EXPECT_GT(m.x_m, 0);
    EXPECT_LT(m.x_m, 35);
    EXPECT_GT(m.y_m, 0);
    EXPECT_LT(m.y_m, 7);
    cells.insert({static_cast<int>(m.x_m), static_cast<int>(m.y_m)});
  }
  EXPECT_EQ(cells.size(), 212u);
  // Strongest readings in the survey are in the thesis's range.
  double strongest = -200;
  for (const WifiScan& scan : s.scans) {
    for (const WifiReading& r : scan.readings) strongest = std::max(strongest, r.rssi_dbm);
  }
  EXPECT_GT(strongest, -40);
}

TEST(Simulator, VenueHonoursItsSizeOptions) {
  VenueOptions v;
  v.sessions = 3;
  v.aps = 25;
  v.duration_s = 60;
  v.width_m = 80;
  v.height_m = 60;
  v.imu_rate_hz = 20;
  const Simulation sim = Simulate(MakeScenario("venue", kSeed, v), kSeed);
  ASSERT_EQ(sim.sessions.size(), 3u);
  EXPECT_EQ(sim.truth.aps.size(), 25u);
  std::set<std::string> ids;
  for (const Session& s : sim.sessions) {
    ids.insert(s.id);
    const double duration = NsToSeconds(s.EndTime() - s.StartTime());
    EXPECT_NEAR(duration, 60, 12) << s.id;
    const double rate = (s.imu.size() - 1) / NsToSeconds(s.imu.back().t_ns - s.imu.front().t_ns);
    EXPECT_NEAR(rate, 20, 0.01);
    for (const TruePose& p : sim.truth.sessions[0].trajectory) {
      EXPECT_GE(p.x_m, -1);
      EXPECT_LE(p.x_m, 81);
      EXPECT_GE(p.y_m, -1);
      EXPECT_LE(p.y_m, 61);
    }
    EXPECT_GE(s.marks.size(), 3u);
  }
  EXPECT_EQ(ids.size(), 3u);
}

TEST(Simulator, RejectsInconsistentScenarios) {
  Scenario sc = MakeScenario("thesis-sim", kSeed);
  sc.walks[0].route_xy_m = {1, 2};
  EXPECT_THROW(Simulate(sc, kSeed), std::invalid_argument);
  sc = MakeScenario("thesis-sim", kSeed);
  sc.imu.rate_hz = 0;
  EXPECT_THROW(Simulate(sc, kSeed), std::invalid_argument);
  VenueOptions v;
  v.aps = 0;
  EXPECT_THROW(MakeScenario("venue", kSeed, v), std::invalid_argument);
  EXPECT_THROW(MakeScenario("moon-base", kSeed), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17: RadioOptions and
// ImuOptions had no IsValid; Simulate checked the rate and scan interval).
TEST(Simulator, InvalidRadioAndImuOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(RadioOptions().IsValid(&error)) << error;
  EXPECT_TRUE(ImuOptions().IsValid(&error)) << error;
  const char* radio = "RadioOptions";
  RadioOptions r;
  r.shadowing_sigma_db = -1;
  EXPECT_TRUE(Refuses(r, radio, "shadowing_sigma_db"));
  r = {};
  r.shadowing_correlation_m = std::nan("");
  EXPECT_TRUE(Refuses(r, radio, "shadowing_correlation_m"));
  r = {};
  r.temporal_sigma_db = -2;
  EXPECT_TRUE(Refuses(r, radio, "temporal_sigma_db"));
  r = {};
  r.sensitivity_dbm = -std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Refuses(r, radio, "sensitivity_dbm"));
  r = {};
  r.drop_probability = 1.5;
  EXPECT_TRUE(Refuses(r, radio, "drop_probability"));
  r = {};
  r.stale_probability = -0.1;
  EXPECT_TRUE(Refuses(r, radio, "stale_probability"));
  r = {};
  r.scan_interval_min_s = 0;
  EXPECT_TRUE(Refuses(r, radio, "scan_interval_min_s"));
  r = {};
  r.scan_interval_max_s = 1.0;  // below min
  EXPECT_TRUE(Refuses(r, radio, "scan_interval_max_s"));
  r = {};
  r.device_offset_sigma_db = -3;
  EXPECT_TRUE(Refuses(r, radio, "device_offset_sigma_db"));
  const char* imu = "ImuOptions";
  ImuOptions i;
  i.rate_hz = 0;
  EXPECT_TRUE(Refuses(i, imu, "rate_hz"));
  i = {};
  i.gyro_noise_radps = -0.005;
  EXPECT_TRUE(Refuses(i, imu, "gyro_noise_radps"));
  i = {};
  i.earth_field_ut = 0;
  EXPECT_TRUE(Refuses(i, imu, "earth_field_ut"));
  i = {};
  i.dip_degrees = 100;
  EXPECT_TRUE(Refuses(i, imu, "dip_degrees"));
  i = {};
  i.declination_degrees = std::nan("");
  EXPECT_TRUE(Refuses(i, imu, "declination_degrees"));
  i = {};
  i.gravity_mps2 = -9.81;
  EXPECT_TRUE(Refuses(i, imu, "gravity_mps2"));
  i = {};
  i.disturbances = {{0, 0, 2.0, 10, 0, 0}, {0, 0, 0.0, 10, 0, 0}};
  EXPECT_TRUE(Refuses(i, imu, "disturbances[1].radius_m"));
  i.disturbances = {{0, 0, 2.0, std::nan(""), 0, 0}};
  EXPECT_TRUE(Refuses(i, imu, "disturbances[0]"));
  // Simulate refuses them, naming the scenario.
  Scenario sc;
  sc.name = "empty";
  EXPECT_NO_THROW(Simulate(sc, kSeed));
  sc.radio.drop_probability = 2;
  try {
    Simulate(sc, kSeed);
    ADD_FAILURE() << "accepted drop_probability 2";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scenario empty: RadioOptions: drop_probability"),
              std::string::npos)
        << e.what();
  }
  sc = Scenario{};
  sc.imu.dip_degrees = std::nan("");
  EXPECT_THROW(Simulate(sc, kSeed), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17: VenueOptions had
// no IsValid).
TEST(Simulator, InvalidVenueOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(VenueOptions().IsValid(&error)) << error;
  const char* name = "VenueOptions";
  VenueOptions v;
  v.sessions = 0;
  EXPECT_TRUE(Refuses(v, name, "sessions"));
  v = {};
  v.aps = 0;
  EXPECT_TRUE(Refuses(v, name, "aps"));
  v = {};
  v.duration_s = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Refuses(v, name, "duration_s"));
  v = {};
  v.width_m = std::nan("");
  EXPECT_TRUE(Refuses(v, name, "width_m"));
  v = {};
  v.height_m = -80;
  EXPECT_TRUE(Refuses(v, name, "height_m"));
  v = {};
  v.corridor_spacing_m = 3;
  EXPECT_TRUE(Refuses(v, name, "corridor_spacing_m"));
  v = {};
  v.corridor_spacing_m = 100;  // wider than the 80 m floor
  EXPECT_TRUE(Refuses(v, name, "corridor_spacing_m must be at most width_m and height_m"));
  v = {};
  v.imu_rate_hz = 0;
  EXPECT_TRUE(Refuses(v, name, "imu_rate_hz"));
  v = {};
  v.scan_interval_s = -3;
  EXPECT_TRUE(Refuses(v, name, "scan_interval_s"));
  // What a simulated floor can be (and what fits in memory).
  v = {};
  v.duration_s = 5;
  EXPECT_TRUE(Refuses(v, name, "duration_s must be within [10, 7200]"));
  v = {};
  v.imu_rate_hz = 2000;
  EXPECT_TRUE(Refuses(v, name, "imu_rate_hz must be within [1, 1000]"));
  v = {};
  v.sessions = 20000;
  EXPECT_TRUE(Refuses(v, name, "sessions must be within [1, 10000]"));
  v = {};
  v.move_m = 2e4;
  EXPECT_TRUE(Refuses(v, name, "move_m"));
  v = {};
  v.moved_aps = -1;
  EXPECT_TRUE(Refuses(v, name, "moved_aps"));
  v = {};
  v.removed_aps = -1;
  EXPECT_TRUE(Refuses(v, name, "removed_aps"));
  v = {};
  v.moved_aps = 30;
  v.removed_aps = 11;  // 41 of 40
  EXPECT_TRUE(Refuses(v, name, "moved_aps + removed_aps"));
  v = {};
  v.move_m = std::nan("");
  EXPECT_TRUE(Refuses(v, name, "move_m"));
  v = {};
  v.added_aps = -1;
  EXPECT_TRUE(Refuses(v, name, "added_aps"));
  v = {};
  v.night = -1;
  EXPECT_TRUE(Refuses(v, name, "night"));
  // MakeScenario refuses them for the venue (the other scenarios do not read them).
  v = {};
  v.scan_interval_s = std::numeric_limits<double>::infinity();
  EXPECT_THROW(MakeScenario("venue", kSeed, v), std::invalid_argument);
  EXPECT_NO_THROW(MakeScenario("attic", kSeed, v));
}

// A later night of the same venue: the same building, APs, shadowing and
// phones, its own walkers, routes and noise; night 0 is the seed's own.
// Added APs get BSSIDs no earlier night had.
TEST(Simulator, ALaterNightHasItsOwnWalkersOverTheSameVenue) {
  VenueOptions v;
  v.sessions = 2;
  v.duration_s = 60;
  const Simulation n0 = Simulate(MakeScenario("venue", kSeed, v), kSeed);
  v.night = 1;
  const Scenario s1 = MakeScenario("venue", kSeed, v);
  const Simulation n1 = Simulate(s1, kSeed);
  EXPECT_EQ(s1.first_session_stream, 1000001u);
  ASSERT_EQ(n1.truth.aps.size(), n0.truth.aps.size());
  for (std::size_t i = 0; i < n0.truth.aps.size(); ++i) {
    EXPECT_EQ(n1.truth.aps[i].bssid, n0.truth.aps[i].bssid);
    EXPECT_EQ(n1.truth.aps[i].x_m, n0.truth.aps[i].x_m);
  }
  EXPECT_EQ(n1.truth.device_offsets_db, n0.truth.device_offsets_db);
  ASSERT_EQ(n1.sessions.size(), 2u);
  EXPECT_EQ(n1.sessions[0].id, "venue-n1-1");
  EXPECT_EQ(n0.sessions[0].id, "venue-1");
  // Other walks: they start elsewhere or later, and read other values.
  ASSERT_FALSE(n0.sessions[0].scans.empty());
  ASSERT_FALSE(n1.sessions[0].scans.empty());
  ASSERT_FALSE(n0.truth.sessions[0].trajectory.empty());
  ASSERT_FALSE(n1.truth.sessions[0].trajectory.empty());
  const TruePose& a = n0.truth.sessions[0].trajectory.front();
  const TruePose& b = n1.truth.sessions[0].trajectory.front();
  EXPECT_TRUE(a.x_m != b.x_m || a.y_m != b.y_m || a.t_ns != b.t_ns);
  auto rssi_sum = [](const Session& x) {
    double sum = 0;
    for (const WifiScan& scan : x.scans) {
      for (const WifiReading& r : scan.readings) sum += r.rssi_dbm;
    }
    return sum;
  };
  EXPECT_NE(rssi_sum(n1.sessions[0]), rssi_sum(n0.sessions[0]));
  EXPECT_NE(rssi_sum(n0.sessions[0]), 0.0);
  // Night 0 given explicitly is the seed's own, bit for bit.
  v.night = 0;
  const Simulation again = Simulate(MakeScenario("venue", kSeed, v), kSeed);
  EXPECT_EQ(again.sessions[0].imu.size(), n0.sessions[0].imu.size());
  EXPECT_EQ(again.sessions[0].imu.back().accel_mps2, n0.sessions[0].imu.back().accel_mps2);
  // Added APs: after the others, with new indices.
  v.added_aps = 2;
  const Scenario added = MakeScenario("venue", kSeed, v);
  ASSERT_EQ(added.aps.size(), 42u);
  EXPECT_EQ(added.aps[40].bssid, "02:1c:04:00:00:28");  // index 40
  EXPECT_EQ(added.aps[39].x_m, n0.truth.aps[39].x_m);
}

TEST(PredictRssi, LogDistanceMinusWalls) {
  Building b;
  b.walls.push_back({5, -10, 5, 10, 6.0});
  TrueAp ap;
  ap.x_m = 0;
  ap.y_m = 0;
  ap.a_dbm = -40;
  ap.gamma = 3;
  EXPECT_NEAR(PredictRssiDbm(b, ap, 1, 0), -40, 1e-12);
  EXPECT_NEAR(PredictRssiDbm(b, ap, 0, 4), -40 - 30 * std::log10(4.0), 1e-12);
  EXPECT_NEAR(PredictRssiDbm(b, ap, 10, 0), -40 - 30 - 6, 1e-12);  // one wall
  EXPECT_NEAR(PredictRssiDbm(b, ap, 0, 0), -40 - 30 * std::log10(0.5), 1e-12);
}

}  // namespace
}  // namespace iloc
