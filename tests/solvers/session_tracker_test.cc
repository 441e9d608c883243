// Causal tracking of sessions (solvers/session_tracker.h), the scores it is
// reported by (core/scoring.h) and the CSV module (io/csv.h).

#include "iloc/solvers/session_tracker.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "iloc/core/errors.h"
#include "iloc/core/scoring.h"
#include "iloc/io/csv.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/session_io.h"
#include "iloc/solvers/seeded_ekf_choice.h"
#include "test_util.h"

namespace iloc {
namespace {

Session Walker(int n) {
  return ReadSession(std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-" +
                     std::to_string(n) + ".session.jsonl");
}

// The corridor's landmarks are placed only without the default bound on
// their sigma against their distance (SessionFilterDefaults: the walkers
// pass them along one line), so tests of what the filter does with them
// lift it.
SessionTrackerOptions Placing() {
  SessionTrackerOptions o;
  o.filter.init.max_sigma_fraction = std::numeric_limits<double>::infinity();
  return o;
}

// The corridor's true APs as a map (every `every`-th), each with a 0.5 m
// spread.
LandmarkMap TrueCorridorMap(std::size_t every = 1) {
  const GroundTruth truth =
      ReadGroundTruth(std::string(ILOC_TEST_DATA_DIR) + "/corridor/truth.json");
  LandmarkMap map;
  for (std::size_t i = 0; i < truth.aps.size(); i += every) {
    MapAp m;
    m.id = truth.aps[i].bssid;
    m.xy_m = {truth.aps[i].x_m, truth.aps[i].y_m};
    m.covariance_m2 = Eigen::Matrix2d::Identity() * 0.25;
    m.path_loss = {truth.aps[i].a_dbm, truth.aps[i].gamma};
    map.aps.push_back(m);
  }
  return map;
}

TEST(SessionTracker, DeadReckoningReadsNoWifiAndTheFilterDoes) {
  const Session s = Walker(1);
  SessionTrackerOptions o = Placing();
  o.method = TrackMethod::kDeadReckoning;
  const SessionTrack dr = SessionTracker(o, nullptr, nullptr).Track(s);
  o.method = TrackMethod::kEkfSlam;
  const SessionTrack ekf = SessionTracker(o, nullptr, nullptr).Track(s);
  for (const SessionTrack* t : {&dr, &ekf}) {
    ASSERT_EQ(t->t_ns.size(), t->steps);
    ASSERT_EQ(t->covariance.size(), t->steps);
    EXPECT_GT(t->steps, 10u);
    // At the first mark the track is the mark.
    EXPECT_LT((t->PositionAt(s.marks.front().t_ns, nullptr) -
               Eigen::Vector2d(s.marks.front().x_m, s.marks.front().y_m))
                  .norm(),
              1e-9);
    EXPECT_EQ(MarkErrorsM(*t, s).size(), s.marks.size() - 1);
  }
  EXPECT_EQ(dr.readings_used, 0u);
  EXPECT_EQ(dr.landmarks_initialised, 0u);
  EXPECT_GT(ekf.readings_used, 10u);
  EXPECT_GT(ekf.landmarks_initialised, 0u);
  // The WiFi moved the path: the two tracks differ.
  EXPECT_GT((dr.xy_m.back() - ekf.xy_m.back()).norm(), 0.05);
}

// Without a map the heading bias is held (SessionTrackerOptions::
// heading_bias): the filter's estimate is the same whatever its sigma, and
// each reported covariance carries the turn about the first mark,
// sigma^2 J J^T with J = perp(x - x0); estimated (on), the bias moves the
// path.
TEST(SessionTracker, AHeldHeadingBiasIsTheTurnAboutTheFirstMarkInTheCovariance) {
  // Away from the origin, so that a turn about it is not one about the
  // first mark.
  Session s = Walker(1);
  for (MarkedLocation& m : s.marks) {
    m.x_m += 25.0;
    m.y_m -= 40.0;
  }
  SessionTrackerOptions o = Placing();
  o.method = TrackMethod::kEkfSlam;
  o.filter.heading_bias_sigma_rad = 0.2;
  SessionTracker held_tracker(o, nullptr, nullptr);
  const SessionTrack held = held_tracker.Track(s);
  o.filter.heading_bias_sigma_rad = 1e-9;
  SessionTracker bare_tracker(o, nullptr, nullptr);
  const SessionTrack bare = bare_tracker.Track(s);
  o.filter.heading_bias_sigma_rad = 0.2;
  o.heading_bias = StateSwitch::kOn;
  const SessionTrack estimated = SessionTracker(o, nullptr, nullptr).Track(s);
  ASSERT_GT(held.readings_used, 10u);
  ASSERT_EQ(held.xy_m.size(), bare.xy_m.size());
  const Eigen::Vector2d x0 = held.start_xy_m;
  double far = 0;
  for (std::size_t i = 0; i < held.xy_m.size(); ++i) {
    EXPECT_LT((held.xy_m[i] - bare.xy_m[i]).norm(), 1e-9);
    const Eigen::Vector2d j(-(held.xy_m[i].y() - x0.y()), held.xy_m[i].x() - x0.x());
    const Eigen::Matrix2d turn = 0.04 * j * j.transpose();
    EXPECT_LT((held.covariance[i] - bare.covariance[i] - turn).cwiseAbs().maxCoeff(), 1e-6);
    far = std::max(far, j.norm());
  }
  ASSERT_GT(far, 5.0);  // the walk leaves its first mark
  EXPECT_LT((held.start_xy_m - Eigen::Vector2d(s.marks.front().x_m, s.marks.front().y_m)).norm(),
            1e-12);
  // The final pose (after the scans past the last step; this walk ends
  // 1-2 m from its first mark) carries its turn too: rank one.
  const Eigen::Matrix2d d = held.final_covariance - bare.final_covariance;
  EXPECT_GT(d.trace(), 0.04 * 0.5 * 0.5);
  EXPECT_LT(d.trace(), 0.04 * far * far);
  EXPECT_LT(std::abs(d.determinant()), 1e-6 * d.trace() * d.trace());
  // The map it leaves: each landmark it placed turns with it.
  const LandmarkMap held_map = held_tracker.MadeMap(), bare_map = bare_tracker.MadeMap();
  ASSERT_FALSE(held_map.aps.empty());
  ASSERT_EQ(held_map.aps.size(), bare_map.aps.size());
  for (std::size_t i = 0; i < held_map.aps.size(); ++i) {
    const Eigen::Vector2d l = held_map.aps[i].xy_m - x0;
    const Eigen::Vector2d j_l(-l.y(), l.x());
    EXPECT_LT((held_map.aps[i].covariance_m2 - bare_map.aps[i].covariance_m2 -
               0.04 * j_l * j_l.transpose())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-6);
  }
  double moved = 0;
  for (std::size_t i = 0; i < held.xy_m.size(); ++i) {
    moved = std::max(moved, (estimated.xy_m[i] - held.xy_m[i]).norm());
  }
  EXPECT_GT(moved, 0.05);
}

TEST(SessionTracker, MultiUserContinuesFromThePreviousSessionsMap) {
  SessionTrackerOptions o = Placing();
  o.method = TrackMethod::kMultiUserEkf;
  SessionTracker multi(o, nullptr, nullptr);
  const SessionTrack a = multi.Track(Walker(1));
  EXPECT_EQ(multi.MadeMap().aps.size(), a.landmarks_initialised);
  const SessionTrack b = multi.Track(Walker(2));
  o.method = TrackMethod::kEkfSlam;
  SessionTracker single(o, nullptr, nullptr);
  (void)single.Track(Walker(1));
  const SessionTrack c = single.Track(Walker(2));
  // The second session starts from the first one's landmarks, or from none.
  for (const auto& [id, xy] : a.landmarks) EXPECT_EQ(b.landmarks.count(id), 1u) << id;
  EXPECT_GT(b.landmarks.size(), c.landmarks.size());
  EXPECT_TRUE(multi.has_map());
  // The made map says which readings and sessions placed and corrected each
  // landmark: both walkers for some, and no more than its walkers.
  const std::string w1 = Walker(1).id, w2 = Walker(2).id;
  std::size_t by_both = 0;
  for (const MapAp& ap : multi.MadeMap().aps) {
    EXPECT_GE(ap.readings, static_cast<std::size_t>(o.filter.init.min_observations)) << ap.id;
    ASSERT_FALSE(ap.sessions.empty()) << ap.id;
    for (const std::string& id : ap.sessions) EXPECT_TRUE(id == w1 || id == w2) << id;
    by_both += ap.sessions.size() == 2;
  }
  EXPECT_GT(by_both, 0u);
  // A single-user map is its last session's.
  for (const MapAp& ap : single.MadeMap().aps) {
    EXPECT_EQ(ap.sessions, std::vector<std::string>{w2}) << ap.id;
    EXPECT_GE(ap.readings, static_cast<std::size_t>(o.filter.init.min_observations)) << ap.id;
  }
}

// With the grid against a map, the map's landmarks are held as the map
// has them, while the landmarks the filter places are corrected reading by
// reading, in the session that placed them and in the next ones.
TEST(SessionTracker, TheGridHoldsTheMapAndRefinesWhatTheFilterPlaced) {
  const GroundTruth truth =
      ReadGroundTruth(std::string(ILOC_TEST_DATA_DIR) + "/corridor/truth.json");
  const LandmarkMap map = TrueCorridorMap(2);  // every other: the filter places some of the rest
  SessionTrackerOptions o = Placing();
  o.method = TrackMethod::kMultiUserEkf;
  ASSERT_TRUE(o.UsesGrid(true));
  SessionTracker tracker(o, &map, nullptr);
  const SessionTrack a = tracker.Track(Walker(1));
  const SessionTrack b = tracker.Track(Walker(2));
  ASSERT_GT(a.landmarks_placed, 0u);
  for (const MapAp& ap : map.aps) {
    ASSERT_EQ(b.landmarks.count(ap.id), 1u) << ap.id;
    EXPECT_EQ(b.landmarks.at(ap.id), ap.xy_m) << ap.id;  // held
  }
  double moved = 0;  // the first session's own landmarks, in the second
  for (const auto& [id, xy] : a.landmarks) {
    if (map.Find(id) != nullptr) continue;
    ASSERT_EQ(b.landmarks.count(id), 1u) << id;
    moved = std::max(moved, (b.landmarks.at(id) - xy).norm());
  }
  EXPECT_GT(moved, 0.01);
  // The same readings by the readings' update move the map's landmarks.
  o.scan_update = ScanUpdate::kReadings;
  SessionTracker readings(o, &map, nullptr);
  const SessionTrack r = readings.Track(Walker(1));
  double map_moved = 0;
  for (const MapAp& ap : map.aps) {
    if (r.landmarks.count(ap.id) > 0) {
      map_moved = std::max(map_moved, (r.landmarks.at(ap.id) - ap.xy_m).norm());
    }
  }
  EXPECT_GT(map_moved, 0.01);
  // The grid reads a map: not for one session alone, nor without a map.
  o.scan_update = ScanUpdate::kGrid;
  EXPECT_THROW(SessionTracker(o, nullptr, nullptr), std::invalid_argument);
  o.method = TrackMethod::kEkfSlam;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("scan_update"), std::string::npos) << error;
}

// The seeded EKF's WiFi weight, chosen by what it does for held-out walks:
// against a map of the true APs the WiFi helps and a sigma is chosen, no
// worse than the dead reckoning; against the same map with every AP 25 m
// off it misleads, and "off" (the map's WiFi not used) is chosen.
TEST(ChooseSeededEkfWifi, TheMapsWifiWeighsWhatItDoesForHeldOutWalks) {
  FoldMap fold{TrueCorridorMap(), {}};
  std::map<std::string, Session> sessions;
  for (int n = 1; n <= 3; ++n) {
    Session s = Walker(n);
    ASSERT_GE(s.marks.size(), 2u);
    fold.held_out.push_back(s.id);
    sessions[s.id] = std::move(s);
  }
  SeededEkfWifiOptions options;
  options.min_sessions = 3;
  auto evidence = [](const ModelChoice& c, const std::string& key) {
    for (const auto& [k, v] : c.evidence) {
      if (k == key) return v;
    }
    ADD_FAILURE() << "no evidence " << key;
    return std::nan("");
  };
  ModelChoice right;
  const double sigma =
      ChooseSeededEkfWifi(sessions, {fold}, SessionTrackerOptions{}, nullptr, options, &right);
  EXPECT_EQ(right.model, "ekf_grid_rssi_sigma_db");
  EXPECT_GT(sigma, 0) << right.chosen;
  EXPECT_LT(evidence(right, right.chosen), evidence(right, "dead_reckoning"));
  EXPECT_EQ(evidence(right, "sessions"), 3.0);
  // No harm, when asked (no_harm_z > 0; 0, the default, is the lowest
  // average): off unless a sigma beats it by no_harm_z standard errors of
  // the paired differences; asked for more than these walks show, off.
  EXPECT_GT(evidence(right, "z_off_vs_chosen"), 0.0);
  EXPECT_EQ(evidence(right, "z_off_vs_chosen"), evidence(right, "z_off_vs_lowest"));
  SeededEkfWifiOptions strict = options;
  strict.no_harm_z = 1e6;
  ModelChoice kept;
  EXPECT_EQ(ChooseSeededEkfWifi(sessions, {fold}, SessionTrackerOptions{}, nullptr, strict, &kept),
            0.0)
      << kept.chosen;
  EXPECT_EQ(kept.chosen, "off");
  EXPECT_EQ(evidence(kept, "z_off_vs_chosen"), 0.0);
  EXPECT_LT(evidence(kept, right.chosen), evidence(kept, "off"));
  // A bar the lowest clears: the lowest.
  strict.no_harm_z = 0.5 * evidence(right, "z_off_vs_lowest");
  ASSERT_GT(strict.no_harm_z, 0.0);
  ModelChoice cleared;
  EXPECT_EQ(
      ChooseSeededEkfWifi(sessions, {fold}, SessionTrackerOptions{}, nullptr, strict, &cleared),
      sigma)
      << cleared.chosen;
  EXPECT_EQ(cleared.chosen, right.chosen);
  FoldMap off = fold;
  for (MapAp& ap : off.map.aps) ap.xy_m.x() += 25.0;
  ModelChoice wrong;
  EXPECT_EQ(ChooseSeededEkfWifi(sessions, {off}, SessionTrackerOptions{}, nullptr, options, &wrong),
            0.0)
      << wrong.chosen;
  EXPECT_EQ(wrong.chosen, "off");
  EXPECT_LT(evidence(wrong, "off"), evidence(wrong, "6"));
  // Too few held-out walks: no choice, and why.
  options.min_sessions = 4;
  ModelChoice none;
  EXPECT_EQ(ChooseSeededEkfWifi(sessions, {fold}, SessionTrackerOptions{}, nullptr, options, &none),
            -1.0);
  EXPECT_EQ(none.chosen.rfind("none: 3 held-out session(s)", 0), 0u) << none.chosen;
  options.no_harm_z = -1;
  EXPECT_THROW(
      ChooseSeededEkfWifi(sessions, {fold}, SessionTrackerOptions{}, nullptr, options, &none),
      std::invalid_argument);
  options.no_harm_z = 2;
  options.rssi_sigma_db = {12.0, 6.0};
  EXPECT_THROW(
      ChooseSeededEkfWifi(sessions, {fold}, SessionTrackerOptions{}, nullptr, options, &none),
      std::invalid_argument);
}

TEST(SessionTracker, TheAutoSwitchesFollowTheirRules) {
  SessionTrackerOptions o;
  LandmarkMap map;
  map.device_offsets_db["phone"] = 3.0;
  // RSSI form: the landmarks' power, and with it the device's offset, unless
  // the map already knows this device's.
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").estimate_landmark_power);
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").estimate_rssi_offset);
  // Multi-user against a map: the grid takes the scans in and profiles each
  // one's offset, none in the state. Not for one session alone, nor for the
  // particles or dead reckoning, even when asked.
  EXPECT_FALSE(o.UsesGrid(true));  // ekf-slam
  o.method = TrackMethod::kMultiUserEkf;
  EXPECT_TRUE(o.UsesGrid(true));
  EXPECT_FALSE(o.UsesGrid(false));
  EXPECT_FALSE(o.FilterFor(&map, "other").estimate_rssi_offset);
  for (TrackMethod m : {TrackMethod::kParticle, TrackMethod::kDeadReckoning}) {
    SessionTrackerOptions other = o;
    other.method = m;
    other.scan_update = ScanUpdate::kGrid;
    EXPECT_FALSE(other.UsesGrid(true)) << ToString(m);
  }
  SessionTrackerOptions on = o;
  on.rssi_offset = StateSwitch::kOn;  // refused against a map (the grid), taken without one
  EXPECT_THROW(SessionTracker(on, &map, nullptr), std::invalid_argument);
  EXPECT_NO_THROW(SessionTracker(on, nullptr, nullptr));
  o.scan_update = ScanUpdate::kReadings;
  EXPECT_TRUE(o.FilterFor(&map, "other").estimate_rssi_offset);
  EXPECT_FALSE(o.FilterFor(&map, "phone").estimate_rssi_offset);
  o.rssi_offset = StateSwitch::kOn;
  EXPECT_TRUE(o.FilterFor(&map, "phone").estimate_rssi_offset);
  // Ranges: neither, whatever the filter's own fields say.
  o = {};
  o.measurement = RssiMeasurement::kRange;
  o.filter.estimate_rssi_offset = true;
  o.filter.estimate_landmark_power = true;
  EXPECT_FALSE(o.FilterFor(nullptr, "phone").estimate_landmark_power);
  EXPECT_FALSE(o.FilterFor(nullptr, "phone").estimate_rssi_offset);
  // The sessions' filter waits for more readings than RangeSlamOptions{}.
  EXPECT_GT(o.filter.init.min_observations, RangeSlamOptions{}.init.min_observations);
  // The odometry scale: in the state unless off; auto estimates it where
  // something measures it (multi-user with a map's landmarks, or the
  // landmarks' power held) and considers it elsewhere (ekf-slam takes only
  // a map's path loss; dead reckoning reads nothing); on estimates it, off
  // leaves it out, whatever the map and the filter's own fields say.
  o = {};
  o.filter.estimate_odometry_scale = false;
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").estimate_odometry_scale);
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").odometry_scale_consider);
  EXPECT_EQ(o.FilterFor(nullptr, "phone").odometry_scale_sigma, o.odometry_scale_consider_sigma);
  o.method = TrackMethod::kEkfSlam;
  EXPECT_TRUE(o.FilterFor(&map, "phone").odometry_scale_consider);
  o.method = TrackMethod::kMultiUserEkf;
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").odometry_scale_consider);
  EXPECT_FALSE(o.FilterFor(&map, "phone").odometry_scale_consider);
  EXPECT_EQ(o.FilterFor(&map, "phone").odometry_scale_sigma, o.filter.odometry_scale_sigma);
  o.landmark_power = StateSwitch::kOff;
  EXPECT_FALSE(o.FilterFor(nullptr, "phone").odometry_scale_consider);
  o.method = TrackMethod::kDeadReckoning;
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").odometry_scale_consider);
  o = {};
  o.odometry_scale = StateSwitch::kOn;
  o.filter.odometry_scale_consider = true;
  EXPECT_TRUE(o.FilterFor(nullptr, "phone").estimate_odometry_scale);
  EXPECT_FALSE(o.FilterFor(nullptr, "phone").odometry_scale_consider);
  o.odometry_scale = StateSwitch::kOff;
  o.filter.estimate_odometry_scale = true;
  EXPECT_FALSE(o.FilterFor(&map, "phone").estimate_odometry_scale);
  // The heading bias: auto estimates it only where a map's landmarks
  // measure the turn (multi-user with a map) and holds it elsewhere (out of
  // the state, its sigma the reported turn's); on estimates it, off puts it
  // nowhere.
  o = {};
  const double sigma = o.filter.heading_bias_sigma_rad;
  ASSERT_GT(sigma, 0);
  for (TrackMethod m : {TrackMethod::kDeadReckoning, TrackMethod::kEkfSlam}) {
    o.method = m;
    for (const LandmarkMap* with :
         {static_cast<const LandmarkMap*>(nullptr), static_cast<const LandmarkMap*>(&map)}) {
      EXPECT_EQ(o.FilterFor(with, "phone").heading_bias_sigma_rad, 0);
      EXPECT_EQ(o.HeldTurnSigma(with), sigma);
    }
  }
  o.method = TrackMethod::kMultiUserEkf;
  EXPECT_EQ(o.HeldTurnSigma(nullptr), sigma);
  EXPECT_EQ(o.FilterFor(&map, "phone").heading_bias_sigma_rad, sigma);
  EXPECT_EQ(o.HeldTurnSigma(&map), 0);
  o.heading_bias = StateSwitch::kOn;
  EXPECT_EQ(o.FilterFor(nullptr, "phone").heading_bias_sigma_rad, sigma);
  EXPECT_EQ(o.HeldTurnSigma(nullptr), 0);
  o.heading_bias = StateSwitch::kOff;
  EXPECT_EQ(o.FilterFor(&map, "phone").heading_bias_sigma_rad, 0);
  EXPECT_EQ(o.HeldTurnSigma(nullptr), 0);
}

// Against a map of the true APs, a scan's readings weigh together as
// scan_weight readings: the same readings correct the pose, and it keeps a
// wider covariance than when each reading counts on its own.
TEST(SessionTracker, AScansReadingsWeighTogetherAsScanWeightReadings) {
  const LandmarkMap map = TrueCorridorMap();
  SessionTrackerOptions o;
  o.method = TrackMethod::kMultiUserEkf;
  o.landmark_power = StateSwitch::kOff;
  o.scan_update = ScanUpdate::kReadings;  // the grid weighs a scan as one look by itself
  o.scan_weight = 0;
  const SessionTrack each = SessionTracker(o, &map, nullptr).Track(Walker(1));
  o.scan_weight = 1;
  const SessionTrack one = SessionTracker(o, &map, nullptr).Track(Walker(1));
  ASSERT_GT(each.readings_used, 20u);
  EXPECT_EQ(one.readings_used + one.readings_gated, each.readings_used + each.readings_gated);
  double wider = 0;
  for (std::size_t i = 0; i < each.covariance.size(); ++i) {
    wider += one.covariance[i].trace() > each.covariance[i].trace();
  }
  EXPECT_GT(wider, 0.9 * static_cast<double>(each.covariance.size()));
  EXPECT_GT(one.final_covariance.trace(), 2 * each.final_covariance.trace());
  o.scan_weight = -1;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("scan_weight"), std::string::npos) << error;
}

TEST(SessionTracker, InvalidOptionsAreRefusedNamingTheField) {
  auto refused = [](const SessionTrackerOptions& o, const std::string& field) {
    std::string error;
    if (o.IsValid(&error)) return false;
    EXPECT_NE(error.find(field), std::string::npos) << error;
    return true;
  };
  SessionTrackerOptions o;
  EXPECT_TRUE(o.IsValid(nullptr));
  o.path_loss.gamma = 9;
  EXPECT_TRUE(refused(o, "path_loss.gamma"));
  o = {};
  o.rssi_sigma_db = 0;
  EXPECT_TRUE(refused(o, "rssi_sigma_db"));
  o = {};
  o.walkable_sigma_m = std::nan("");
  EXPECT_TRUE(refused(o, "walkable_sigma_m"));
  o = {};
  o.ekf_walkable_sigma_m = 0;
  EXPECT_TRUE(refused(o, "ekf_walkable_sigma_m"));
  o = {};
  o.filter.gate = -1;
  EXPECT_TRUE(refused(o, "filter.gate"));
  o = {};
  o.particles.particles = 1;
  EXPECT_TRUE(refused(o, "particles.particles"));
  // The filter's noise within what describes a walk.
  o = {};
  o.filter.odometry_scale_sigma = 1e200;
  EXPECT_TRUE(refused(o, "filter.odometry_scale_sigma"));
  o = {};
  o.filter.heading_error_length_m = 0.01;
  EXPECT_TRUE(refused(o, "filter.heading_error_length_m"));
  o = {};
  o.filter.heading_bias_sigma_rad = 2.0;  // beyond 90 deg
  EXPECT_TRUE(refused(o, "filter.heading_bias_sigma_rad"));
  o = {};
  o.heading_error.max_length_m = 5000;
  EXPECT_TRUE(refused(o, "heading_error.min_length_m, max_length_m"));
  o = {};
  o.filter.init.max_sigma_m = std::numeric_limits<double>::infinity();  // no limit
  EXPECT_TRUE(o.IsValid(nullptr));
  o.filter.init.max_sigma_m = 0.001;
  EXPECT_TRUE(refused(o, "filter.init.max_sigma_m"));
  o = {};
  o.filter.init.min_spread_m = -1;
  EXPECT_TRUE(refused(o, "filter.init.min_spread_m"));
  o = {};
  o.measurement = RssiMeasurement::kRange;
  o.rssi_offset = StateSwitch::kOn;
  EXPECT_TRUE(refused(o, "rssi_offset"));
  o = {};
  o.measurement = RssiMeasurement::kRange;
  o.landmark_power = StateSwitch::kOn;
  EXPECT_TRUE(refused(o, "landmark_power"));
  EXPECT_THROW(SessionTracker(o, nullptr, nullptr), std::invalid_argument);
  // Particles need something to match against.
  o = {};
  o.method = TrackMethod::kParticle;
  EXPECT_THROW(SessionTracker(o, nullptr, nullptr), std::invalid_argument);
  // A session without marks has no start.
  Session no_marks = Walker(1);
  no_marks.marks.clear();
  SessionTracker t(SessionTrackerOptions{}, nullptr, nullptr);
  EXPECT_THROW(t.Track(no_marks), std::invalid_argument);
}

TEST(SessionTracker, ScoredAgainstTruthEachPoseWeighsByItsCovariance) {
  const std::string dir = std::string(ILOC_TEST_DATA_DIR) + "/corridor";
  const GroundTruth truth = ReadGroundTruth(dir + "/truth.json");
  const Session s = Walker(1);
  const SessionTruth* st = nullptr;
  for (const SessionTruth& c : truth.sessions) {
    if (c.session_id == s.id) st = &c;
  }
  ASSERT_NE(st, nullptr);
  SessionTracker tracker(Placing(), nullptr, nullptr);
  const SessionTrack t = tracker.Track(s);
  const SessionTrackTruthScore score = ScoreAgainstTruth(t, *st, truth.aps);
  EXPECT_GT(score.poses, 100u);
  EXPECT_EQ(score.input.est.size(), score.poses);
  // The corridor's APs that the filter placed, each scored.
  ASSERT_FALSE(score.landmark_errors_m.empty());
  for (std::size_t i = 0; i < score.input.landmarks.size(); ++i) {
    EXPECT_NEAR(score.landmark_errors_m[i],
                (score.input.landmarks[i].first - score.input.landmarks[i].second).norm(), 1e-12);
  }
  // The track moved by a known d as the truth: at each pose the NEES is
  // d' C^-1 d with that pose's covariance.
  const Eigen::Vector2d d(0.3, -0.2);
  SessionTruth shifted = *st;
  shifted.trajectory.clear();
  double nees = 0;
  std::size_t inside = 0;
  for (std::size_t k = 0; k < t.t_ns.size(); ++k) {
    TruePose p;
    p.t_ns = t.t_ns[k];
    p.x_m = t.xy_m[k].x() + d.x();
    p.y_m = t.xy_m[k].y() + d.y();
    shifted.trajectory.push_back(p);
    const double q = d.dot(t.covariance[k].inverse() * d);
    nees += q;
    inside += q <= 4.0;
  }
  const SessionTrackTruthScore moved = ScoreAgainstTruth(t, shifted, {});
  ASSERT_EQ(moved.poses, t.t_ns.size());
  EXPECT_NEAR(moved.nees_mean, nees / t.t_ns.size(), 1e-9 * nees);
  EXPECT_DOUBLE_EQ(moved.inside_2sigma_pct, 100.0 * inside / t.t_ns.size());
  EXPECT_GT(moved.nees_mean, 0.0);
}

TEST(SessionTrack, PositionsBetweenPosesAreInterpolated) {
  SessionTrack t;
  t.start_t_ns = 0;
  t.start_xy_m = {0, 0};
  t.t_ns = {10, 20};
  t.xy_m = {{1, 0}, {1, 2}};
  t.covariance = {Eigen::Matrix2d::Identity() * 4, Eigen::Matrix2d::Identity() * 9};
  t.has_covariance = true;
  Eigen::Matrix2d cov;
  EXPECT_TRUE(t.PositionAt(5, &cov).isApprox(Eigen::Vector2d(0.5, 0)));  // from the start
  EXPECT_EQ(cov(0, 0), 4);                                               // the next pose's
  EXPECT_TRUE(t.PositionAt(15, &cov).isApprox(Eigen::Vector2d(1, 1)));
  EXPECT_EQ(cov(0, 0), 9);
  EXPECT_TRUE(t.PositionAt(20, nullptr).isApprox(Eigen::Vector2d(1, 2)));
  EXPECT_TRUE(t.PositionAt(99, nullptr).isApprox(Eigen::Vector2d(1, 2)));  // held after
  EXPECT_TRUE(t.PositionAt(-5, nullptr).isApprox(Eigen::Vector2d(0, 0)));  // before: the start
  t.has_covariance = false;
  (void)t.PositionAt(15, &cov);
  EXPECT_TRUE(cov.isIdentity());
}

TEST(SessionTracker, TheMadeMapCarriesThePowerTheFilterEstimated) {
  SessionTrackerOptions o = Placing();
  o.path_loss = {-45.0, 2.5};
  SessionTracker tracker(o, nullptr, nullptr);
  EXPECT_FALSE(tracker.has_map());
  EXPECT_TRUE(tracker.MadeMap().aps.empty());
  const SessionTrack t = tracker.Track(Walker(1));
  const LandmarkMap m = tracker.MadeMap();
  ASSERT_EQ(m.aps.size(), t.landmarks.size());
  ASSERT_FALSE(m.aps.empty());
  bool some_power_moved = false;
  for (const MapAp& ap : m.aps) {
    EXPECT_TRUE(ap.xy_m.isApprox(t.landmarks.at(ap.id))) << ap.id;
    EXPECT_EQ(ap.path_loss.gamma, 2.5);  // the options' exponent
    some_power_moved = some_power_moved || std::abs(ap.path_loss.a_dbm + 45.0) > 0.1;
  }
  EXPECT_TRUE(some_power_moved);  // each landmark's estimated power
  // The phone's offset, estimated in the state; a later session of the
  // same phone that reads no WiFi keeps it.
  ASSERT_EQ(m.device_offsets_db.count(Walker(1).DeviceKey()), 1u);
  const double offset = m.device_offsets_db.at(Walker(1).DeviceKey());
  EXPECT_NE(offset, 0.0);
  EXPECT_NEAR(offset, t.rssi_offset_db, 1e-12);
  Session deaf = Walker(1);
  deaf.id += "-deaf";
  deaf.scans.clear();
  {
    SessionTrackerOptions mo = o;
    mo.method = TrackMethod::kMultiUserEkf;
    SessionTracker multi(mo, nullptr, nullptr);
    const SessionTrack first = multi.Track(Walker(1));
    const SessionTrack d = multi.Track(deaf);
    EXPECT_EQ(d.readings_used, 0u);
    EXPECT_EQ(d.landmarks_placed, 0u);
    EXPECT_NEAR(multi.MadeMap().device_offsets_db.at(Walker(1).DeviceKey()), first.rssi_offset_db,
                1e-12);
  }
  // Each landmark's readings: those that placed it (at least init's number)
  // and the corrections.
  std::size_t readings = 0;
  for (const MapAp& ap : m.aps) readings += ap.readings;
  EXPECT_GE(readings, t.readings_used +
                          m.aps.size() * static_cast<std::size_t>(o.filter.init.min_observations));
  // Without the power in the state: the options' pair.
  o.landmark_power = StateSwitch::kOff;
  SessionTracker plain(o, nullptr, nullptr);
  (void)plain.Track(Walker(1));
  for (const MapAp& ap : plain.MadeMap().aps) EXPECT_EQ(ap.path_loss.a_dbm, -45.0) << ap.id;
}

TEST(Scores, AlignmentTakesOutTheGaugeAndTheScale) {
  ScoreInput in;
  const double c = std::cos(0.3), s = std::sin(0.3);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d p(i, (i % 5) * 0.7);
    in.est.push_back(p);
    // The truth: the estimate turned, moved and 1.25 times as large.
    in.truth.push_back(1.25 * Eigen::Vector2d(c * p.x() - s * p.y(), s * p.x() + c * p.y()) +
                       Eigen::Vector2d(3, -2));
  }
  in.landmarks.push_back({in.est[3], in.truth[3]});
  const Scores sc = Score(in);
  ASSERT_TRUE(sc.has_trajectory);
  ASSERT_TRUE(sc.has_landmarks);
  EXPECT_GT(sc.trajectory_rmse_m, 1.0);
  EXPECT_GT(sc.trajectory_rmse_aligned_m, 0.1);  // a rigid alignment leaves the scale
  EXPECT_LT(sc.trajectory_rmse_similarity_m, 1e-9);
  EXPECT_NEAR(sc.similarity_scale, 1.25, 1e-9);
  EXPECT_LT(sc.landmark_rmse_similarity_m, 1e-9);
  EXPECT_NEAR(sc.final_error_m, (in.est.back() - in.truth.back()).norm(), 1e-12);
  EXPECT_FALSE(Score(ScoreInput{}).has_trajectory);
  in.truth.pop_back();
  EXPECT_THROW(Score(in), std::invalid_argument);
}

TEST(Csv, FieldsRoundTripThroughQuoting) {
  for (const std::string f : {"plain", "a,b", "say \"hi\"", "line\nbreak", ""}) {
    std::vector<std::string> fields;
    ASSERT_TRUE(SplitCsvLine(CsvField(f) + "," + CsvField("x"), &fields));
    ASSERT_EQ(fields.size(), 2u);
    EXPECT_EQ(fields[0], f);
  }
  EXPECT_EQ(CsvField("plain"), "plain");
  EXPECT_EQ(CsvField("a,b"), "\"a,b\"");
  EXPECT_EQ(CsvQuoted("12"), "\"12\"");
  EXPECT_EQ(CsvQuoted("say \"hi\""), "\"say \"\"hi\"\"\"");
  std::vector<std::string> fields;
  EXPECT_FALSE(SplitCsvLine("\"open,1", &fields));
}

TEST(Csv, TablesNameTheFileLineAndColumn) {
  testing::TempDir dir("csv");
  testing::WriteText(dir.File("ok.csv"), "id,x\n\"a,b\",1.5\n\nc,2\n");
  const CsvTable t = ReadCsvTable(dir.File("ok.csv"));
  ASSERT_EQ(t.rows.size(), 2u);
  EXPECT_EQ(t.rows[0][0], "a,b");
  EXPECT_EQ(t.lines[1], 4u);  // the empty line is skipped, not renumbered
  EXPECT_EQ(t.Number(1, t.Column("x")), 2.0);
  EXPECT_EQ(t.Column("y", false), -1);
  EXPECT_THROW(t.Number(0, t.Column("y", false)), std::out_of_range);
  EXPECT_THROW(t.Number(2, 0), std::out_of_range);
  auto message = [](auto f) {
    try {
      f();
    } catch (const ParseError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { t.Column("y"); }).find("no column 'y'"), std::string::npos);
  testing::WriteText(dir.File("bad.csv"), "id,x\na,1\nb,nan\n");
  const CsvTable b = ReadCsvTable(dir.File("bad.csv"));
  const std::string m = message([&] { b.Number(1, 1); });
  EXPECT_NE(m.find("bad.csv:3"), std::string::npos) << m;
  EXPECT_NE(m.find("column 'x'"), std::string::npos) << m;
  testing::WriteText(dir.File("short.csv"), "id,x\na\n");
  EXPECT_NE(message([&] { ReadCsvTable(dir.File("short.csv")); }).find("short.csv:2"),
            std::string::npos);
  testing::WriteText(dir.File("quote.csv"), "id,x\n\"a,1\n");
  EXPECT_NE(message([&] { ReadCsvTable(dir.File("quote.csv")); }).find("quote is not closed"),
            std::string::npos);
}

}  // namespace
}  // namespace iloc
