// Refinement against a held map, and the RSSI sigma chosen for it by
// held-out marks (solvers/refine.h).

#include "iloc/solvers/refine.h"

#include "iloc/core/angles.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/solvers/track_builder.h"

#include <gtest/gtest.h>

#include <set>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "test_util.h"

namespace iloc {
namespace {

// Walks over one 30 m x 20 m room with five APs (a lawnmower path, a node
// every metre, every AP read at every node, marks every 10 nodes). Each
// walk's odometry has its own step scale (0.85-1.15) and 5 cm per node of
// noise. RSSI = model + white noise of white_db + an offset per walk and AP
// of walk_ap_db, held along the walk: the body, the phone's pocket, a door
// shut that day, which every reading of that AP on that walk shares.
// heading_walk_rad: the odometry's heading drifts, a random walk of this
// much per node (a gyro's bias, a magnetic disturbance).
std::vector<Track> MakeWalks(std::uint64_t seed, int walks, double white_db, double walk_ap_db,
                             double heading_walk_rad = 0.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  struct Ap {
    std::string id;
    Eigen::Vector2d xy;
    double a_dbm, gamma;
  };
  // One path-loss pair for all, as refine's shared pair assumes: the only
  // error a walk's readings share is walk_ap_db.
  const std::vector<Ap> aps = {{"ap0", {2, 3}, -40, 3.0},
                               {"ap1", {27, 4}, -40, 3.0},
                               {"ap2", {15, 17}, -40, 3.0},
                               {"ap3", {4, 18}, -40, 3.0},
                               {"ap4", {26, 16}, -40, 3.0}};
  std::vector<Track> tracks;
  for (int w = 0; w < walks; ++w) {
    std::vector<Eigen::Vector2d> truth;
    for (int row = 0; row < 5; ++row) {
      for (int i = 0; i <= 30; ++i) truth.push_back({row % 2 == 0 ? i : 30 - i, 2.0 + 4.0 * row});
    }
    if (w % 2 == 1) std::reverse(truth.begin(), truth.end());
    const double scale = 0.85 + 0.3 * (w % 4) / 3.0;
    std::vector<double> offset;
    for (std::size_t a = 0; a < aps.size(); ++a) offset.push_back(walk_ap_db * n01(rng));
    Track t;
    t.id = "walk" + std::to_string(w);
    t.device = "phone";
    Eigen::Vector2d dr = truth.front();
    double heading = 0.0;
    for (std::size_t k = 0; k < truth.size(); ++k) {
      if (k > 0) {
        heading += heading_walk_rad * n01(rng);
        dr += scale * (Eigen::Rotation2Dd(heading) * (truth[k] - truth[k - 1])) +
              0.05 * Eigen::Vector2d(n01(rng), n01(rng));
        t.delta_covariance_m2.push_back(0.05 * 0.05 * Eigen::Matrix2d::Identity() * 2.0);
      }
      t.node_t_ns.push_back(static_cast<TimeNs>(k) * kNsPerSecond);
      t.dr_xy_m.push_back(dr);
      t.dr_t_ns.push_back(t.node_t_ns.back());
      t.dr_path_xy_m.push_back(dr);
      for (std::size_t a = 0; a < aps.size(); ++a) {
        const double d = std::max((truth[k] - aps[a].xy).norm(), 0.1);
        t.readings.push_back(
            {static_cast<int>(k), aps[a].id,
             aps[a].a_dbm - 10 * aps[a].gamma * std::log10(d) + offset[a] + white_db * n01(rng)});
      }
      if (k % 10 == 0) t.marks.push_back({static_cast<int>(k), truth[k]});
    }
    // Placed through its first mark, as TrackFromSession places a walk.
    const Eigen::Vector2d shift = t.marks.front().xy_m - t.dr_xy_m.front();
    for (auto& p : t.dr_xy_m) p += shift;
    for (auto& p : t.dr_path_xy_m) p += shift;
    tracks.push_back(std::move(t));
  }
  return tracks;
}

MapBuilderOptions Build() {
  MapBuilderOptions o;
  o.threads = 1;
  o.record_convergence = false;
  return o;
}

// The walks' room as a floor plan, with a metre's margin.
FloorPlan Room() {
  FloorPlan room;
  room.width_m = 32;
  room.height_m = 22;
  room.outline = {Polygon{Ring{{-1, -1}, {31, -1}, {31, 21}, {-1, 21}}}};
  return room;
}

// A map of walks 1..n-1 (no refine choice) and the last walk, held out.
struct HeldOut {
  Track held;
  MapBuildResult built;
};
HeldOut MapOfAllButTheLast(std::uint64_t seed, int walks, double walk_ap_db) {
  std::vector<Track> w = MakeWalks(seed, walks, 4.0, walk_ap_db);
  HeldOut h{w.back(), {}};
  w.pop_back();
  MapBuilderOptions o = Build();
  o.choose_refine_rssi_sigma = false;
  h.built = BuildMap(w, o);
  return h;
}

// The sigma alone (no heading drift candidates).
RefineWeightOptions SigmaOnly() {
  RefineWeightOptions w;
  w.heading_drift_candidates_deg.clear();
  return w;
}

double Evidence(const ModelChoice& m, const std::string& key) {
  for (const auto& [k, v] : m.evidence) {
    if (k == key) return v;
  }
  ADD_FAILURE() << "no evidence '" << key << "'";
  return 0;
}

std::string Text(const ModelChoice& m) {
  std::string s = m.chosen + ":";
  for (const auto& [k, v] : m.evidence) s += " " + k + "=" + std::to_string(v);
  return s;
}

const std::string kDeadReckoning = LandmarkMap::kRefineDeadReckoningAsIs;

// The sigma chosen without a plan (0: none); *start gets the start chosen
// ("lowest-cost" or the dead reckoning kept as it is).
double Chosen(const std::vector<Track>& tracks, ModelChoice* m, std::string* start = nullptr,
              RefineWeightOptions w = SigmaOnly()) {
  std::vector<ModelChoice> choices;
  const RefineChoice r = ChooseRefineSettings(tracks, Build(), {}, {}, w, &choices);
  // Without a floor plan and drift candidates: the sigma and the start.
  EXPECT_EQ(choices.size(), 2u);
  EXPECT_LT(r.heading_drift_rad_per_sqrt_m, 0.0);
  *m = choices.at(0);
  if (start != nullptr) *start = choices.at(1).chosen;
  EXPECT_EQ(choices.at(1).model, "refine_start");
  if (r.rssi_sigma_db > 0) {
    // The map records a start without a plan only when it is the dead
    // reckoning (LandmarkMap::RefineChosenWithPlan stays false).
    EXPECT_EQ(r.start, choices.at(1).chosen == kDeadReckoning ? kDeadReckoning : "");
    // No harm: the dead reckoning kept as it is unless another beats it by
    // w.no_harm_z standard errors.
    if (choices.at(1).chosen != kDeadReckoning) {
      EXPECT_GE(Evidence(*m, "z_kept_as_is_vs_chosen"), w.no_harm_z) << Text(*m);
    } else {
      EXPECT_EQ(r.rssi_sigma_db, 1000.0);
    }
  }
  return r.rssi_sigma_db;
}

// Independent 4 dB readings: each weighs about what its noise says; a
// sigma that treats them as almost worthless places the walks worse.
TEST(RefineWeight, IndependentReadingsKeepASmallSigma) {
  ModelChoice m;
  const double sigma = Chosen(MakeWalks(7, 8, 4.0, 0.0), &m);
  RecordProperty("choice", Text(m));
  EXPECT_LE(sigma, 8.0) << Text(m);
  EXPECT_EQ(m.model, "refine_rssi_sigma_db");
  EXPECT_EQ(Evidence(m, "sessions"), 8.0);
  EXPECT_LT(Evidence(m, m.chosen), Evidence(m, "32"));
  // The WiFi fixes each walk's step scale: better than dead reckoning.
  EXPECT_LT(Evidence(m, "4"), 0.5 * Evidence(m, "dead_reckoning"));
}

// The same walks with a 6 dB offset per walk and AP shared by all its
// readings: at 4 dB, hundreds of readings that agree on the wrong level
// pull the walk; held-out marks ask for a larger sigma, which places most
// walks better than the per-reading noise would.
TEST(RefineWeight, ReadingsThatShareAnErrorWeighLess) {
  ModelChoice m;
  const double sigma = Chosen(MakeWalks(7, 8, 4.0, 6.0), &m);
  RecordProperty("choice", Text(m));
  EXPECT_GE(sigma, 16.0) << Text(m);
  EXPECT_LT(Evidence(m, m.chosen), Evidence(m, "4"));
  EXPECT_GE(Evidence(m, "sessions_better_than_smallest_sigma"), 5.0) << Text(m);
}

// Offsets per walk and AP so large that the map's WiFi misleads: the
// choice falls back to the dead reckoning kept as it is, which places the
// walks exactly as their odometry does.
TEST(RefineWeight, WiFiThatMisleadsFallsBackToDeadReckoning) {
  ModelChoice m;
  std::string start;
  const double sigma = Chosen(MakeWalks(7, 8, 4.0, 40.0), &m, &start);
  RecordProperty("choice", Text(m));
  EXPECT_EQ(start, kDeadReckoning) << Text(m);
  EXPECT_EQ(sigma, 1000.0) << Text(m);
  EXPECT_NEAR(Evidence(m, kDeadReckoning), Evidence(m, "dead_reckoning"), 1e-5);
  EXPECT_LT(Evidence(m, kDeadReckoning), Evidence(m, "32"));
}

// No harm without a plan: 25 dB offsets per walk and AP, where 1000 dB's
// held-out average is the lowest, 0.2 % below the dead reckoning's, but
// within the noise of the paired differences: the dead reckoning kept as it
// is stays unless another is better by no_harm_z (2) standard errors. The
// lowest average (no_harm_z 0, the rule before) takes 1000 dB; "always the
// lowest" fails this test.
TEST(RefineWeight, ALeadWithinTheNoiseKeepsTheDeadReckoning) {
  const std::vector<Track> walks = MakeWalks(19, 8, 4.0, 25.0);
  ModelChoice m;
  std::string start;
  EXPECT_EQ(Chosen(walks, &m, &start), 1000.0) << Text(m);
  EXPECT_EQ(start, kDeadReckoning) << Text(m);
  EXPECT_LT(Evidence(m, "1000"), Evidence(m, kDeadReckoning)) << Text(m);
  EXPECT_EQ(Evidence(m, "z_kept_as_is_vs_chosen"), 0.0);
  const double z_lowest = Evidence(m, "z_kept_as_is_vs_lowest");
  EXPECT_GT(z_lowest, 0.0);
  EXPECT_LT(z_lowest, RefineWeightOptions().no_harm_z);
  RefineWeightOptions lowest = SigmaOnly();
  lowest.no_harm_z = 0;
  EXPECT_EQ(Chosen(walks, &m, &start, lowest), 1000.0) << Text(m);
  EXPECT_EQ(start, "lowest-cost");
  EXPECT_EQ(Evidence(m, "z_kept_as_is_vs_chosen"), z_lowest);
}

// The held-out sessions are refined by several workers; the choice and
// its evidence do not depend on how many.
TEST(RefineWeight, TheSameChoiceOnOneThreadOrTwo) {
  const std::vector<Track> walks = MakeWalks(7, 8, 4.0, 6.0);
  std::vector<ModelChoice> one, two;
  MapBuilderOptions o = Build();
  const RefineChoice a = ChooseRefineSettings(walks, o, {}, {}, {}, &one);
  o.threads = 2;
  const RefineChoice b = ChooseRefineSettings(walks, o, {}, {}, {}, &two);
  EXPECT_EQ(a.rssi_sigma_db, b.rssi_sigma_db);
  EXPECT_EQ(a.heading_drift_rad_per_sqrt_m, b.heading_drift_rad_per_sqrt_m);
  // The sigma, the start and the heading drift.
  ASSERT_EQ(one.size(), 3u);
  ASSERT_EQ(two.size(), 3u);
  // (Ceres on two threads sums the map's Jacobians in another order: the
  // errors agree to rounding.)
  for (std::size_t m = 0; m < one.size(); ++m) {
    EXPECT_EQ(one[m].chosen, two[m].chosen);
    ASSERT_EQ(one[m].evidence.size(), two[m].evidence.size());
    for (std::size_t i = 0; i < one[m].evidence.size(); ++i) {
      EXPECT_EQ(one[m].evidence[i].first, two[m].evidence[i].first);
      EXPECT_NEAR(one[m].evidence[i].second, two[m].evidence[i].second,
                  1e-6 * (1 + std::abs(one[m].evidence[i].second)))
          << one[m].evidence[i].first;
    }
  }
}

// Walks whose odometry heading drifts (2 degrees per node, a random walk):
// a refinement that models only a constant bias bends each walk's long
// legs off the marks; held-out marks choose a drift, which places them
// better. "Never a drift" fails this test.
TEST(RefineWeight, AHeadingThatDriftsIsModelled) {
  std::vector<ModelChoice> choices;
  const RefineChoice r = ChooseRefineSettings(MakeWalks(7, 8, 4.0, 0.0, 2.0 * kPi / 180), Build(),
                                              {}, {}, {}, &choices);
  ASSERT_EQ(choices.size(), 3u);
  const ModelChoice& m = choices[2];
  RecordProperty("choice", Text(m));
  EXPECT_EQ(m.model, "refine_heading_drift");
  EXPECT_NE(m.chosen, "off") << Text(m);
  EXPECT_GT(r.heading_drift_rad_per_sqrt_m, 0.0);
  EXPECT_LT(Evidence(m, m.chosen), 0.9 * Evidence(m, "off")) << Text(m);
  // No harm: off unless a drift is better by no_harm_z standard errors.
  EXPECT_GE(Evidence(m, "z_off_vs_chosen"), RefineWeightOptions().no_harm_z) << Text(m);
  // "off" is the chosen sigma's own error.
  EXPECT_EQ(Evidence(m, "off"), Evidence(choices[0], choices[0].chosen));
  EXPECT_EQ(Evidence(m, "sessions"), 8.0);
}

// The same walks without drift: a large drift only loosens the walk's
// shape, and is not chosen. "Always the largest drift" fails this test.
TEST(RefineWeight, AHeadingThatDoesNotDriftIsNotGivenALargeDrift) {
  std::vector<ModelChoice> choices;
  const RefineChoice r =
      ChooseRefineSettings(MakeWalks(7, 8, 4.0, 0.0), Build(), {}, {}, {}, &choices);
  ASSERT_EQ(choices.size(), 3u);
  const ModelChoice& m = choices[2];
  RecordProperty("choice", Text(m));
  EXPECT_LT(r.heading_drift_rad_per_sqrt_m, 12.0 * kPi / 180) << Text(m);
  EXPECT_NE(m.chosen, "12") << Text(m);
  if (m.chosen != "off") {
    EXPECT_GE(Evidence(m, "z_off_vs_chosen"), RefineWeightOptions().no_harm_z) << Text(m);
  }
  EXPECT_GT(Evidence(m, "12"), Evidence(m, "off")) << Text(m);
}

// With a floor plan the start policy is chosen with the sigma, over ten
// candidates, on two threads; what the map records applies only to
// refinements with a plan, as it was measured.
TEST(RefineWeight, WithAFloorPlanTheStartIsChosenTooAndAppliesWithAPlanOnly) {
  const WalkableGrid grid(Room(), 0.25, 5.0);
  MapBuilderOptions o = Build();
  o.walkable = &grid;
  o.threads = 2;
  std::vector<ModelChoice> choices;
  const RefineChoice r =
      ChooseRefineSettings(MakeWalks(7, 8, 4.0, 6.0), o, {}, {}, SigmaOnly(), &choices);
  ASSERT_EQ(choices.size(), 2u);
  EXPECT_EQ(choices[0].model, "refine_rssi_sigma_db");
  EXPECT_EQ(choices[1].model, "refine_start");
  ASSERT_GT(r.rssi_sigma_db, 0) << choices[0].chosen;
  const std::set<std::string> starts = {"lowest-cost", "particles+plan", "particles+plan+wifi",
                                        "particles+plan as is", "particles+plan+wifi as is"};
  EXPECT_TRUE(starts.count(r.start)) << r.start;
  EXPECT_EQ(choices[1].chosen, r.start);
  for (const char* key : {"4 lowest-cost", "4 particles+plan", "4 particles+plan+wifi",
                          "1000 lowest-cost", "1000 particles+plan", "1000 particles+plan+wifi",
                          "particles+plan as is", "particles+plan+wifi as is"}) {
    Evidence(choices[0], key);  // present
  }
  // No harm: the particles' path (RefineWeightOptions::no_harm_start) kept
  // as it is, unless the candidate chosen beats it by no_harm_z standard errors;
  // then that candidate has the lowest average of those that do (a start
  // kept as it is has no sigma in its key).
  const std::string kept = SigmaOnly().no_harm_start + " as is";
  const bool as_is = r.start.size() > 6 && r.start.substr(r.start.size() - 6) == " as is";
  const std::string chosen_key = as_is ? r.start : choices[0].chosen + " " + r.start;
  const double z = Evidence(choices[0], "z_kept_as_is_vs_chosen");
  if (r.start == kept) {
    EXPECT_EQ(z, 0.0);
  } else {
    EXPECT_GE(z, RefineWeightOptions().no_harm_z) << r.start;
    EXPECT_LT(Evidence(choices[0], chosen_key), Evidence(choices[0], kept));
  }
  LandmarkMap map;
  map.refine_rssi_sigma_db = 16;
  map.refine_start = "particles+plan";
  RefineOptions with_plan, without;
  with_plan.solver.walkable = &grid;
  EXPECT_TRUE(MapSettingsApply(map, with_plan));
  EXPECT_EQ(RefineRssiSigmaDb(map, with_plan), 16.0);
  EXPECT_EQ(RefineStartFrom(map, with_plan), "particles+plan");
  // A start kept as it is was scored at the largest sigma: that sigma goes
  // with that start only, not with another start the caller asks for.
  map.refine_start = "particles+plan as is";
  map.refine_rssi_sigma_db = 1000;
  EXPECT_EQ(RefineRssiSigmaDb(map, with_plan), 1000.0);
  RefineOptions other_start = with_plan;
  other_start.use_map_start = false;
  EXPECT_EQ(RefineRssiSigmaDb(map, other_start), other_start.solver.rssi_sigma_db);
  map.refine_start = "particles+plan";
  map.refine_rssi_sigma_db = 16;
  EXPECT_FALSE(MapSettingsApply(map, without));
  // Without a plan nothing measured the map's WiFi: the dead reckoning is
  // kept, at the largest sigma (the WiFi ignored).
  EXPECT_EQ(RefineStartFrom(map, without), LandmarkMap::kRefineDeadReckoningAsIs);
  EXPECT_EQ(RefineRssiSigmaDb(map, without), RefineWeightOptions().candidates_db.back());
  // Chosen without a plan: the reverse (with a plan the particles' path
  // over it and the map's WiFi as it is, MapSettingsWithoutThePlan);
  // "lowest-cost" (a choice made with a plan) is the empty policy.
  map.refine_start.clear();
  EXPECT_TRUE(MapSettingsApply(map, without));
  EXPECT_FALSE(MapSettingsApply(map, with_plan));
  EXPECT_EQ(RefineStartFrom(map, with_plan), kPlanOnlyFallbackStart);
  map.refine_start = "lowest-cost";
  EXPECT_EQ(RefineStartFrom(map, with_plan), "");
  // The drift as the sigma: where the settings apply, unless told not to,
  // and not without a heading bias (the drift turns it).
  map.refine_heading_drift_rad_per_sqrt_m = 0.1;
  EXPECT_EQ(RefineHeadingDrift(map, with_plan), 0.1);
  EXPECT_EQ(RefineHeadingDrift(map, without), without.solver.heading_drift_sigma_rad_per_sqrt_m);
  with_plan.use_map_heading_drift = false;
  EXPECT_EQ(RefineHeadingDrift(map, with_plan),
            with_plan.solver.heading_drift_sigma_rad_per_sqrt_m);
  with_plan.use_map_heading_drift = true;
  with_plan.solver.estimate_heading_bias = false;
  EXPECT_EQ(RefineHeadingDrift(map, with_plan),
            with_plan.solver.heading_drift_sigma_rad_per_sqrt_m);
  with_plan.solver.estimate_heading_bias = true;
  map.refine_heading_drift_rad_per_sqrt_m = -1;  // none recorded
  EXPECT_EQ(RefineHeadingDrift(map, with_plan),
            with_plan.solver.heading_drift_sigma_rad_per_sqrt_m);
}

// Invalid settings are refused, naming the field (issue 17:
// RefineWeightOptions had no IsValid; drifts that were not > 0 were dropped
// silently).
TEST(RefineWeight, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(RefineWeightOptions().IsValid(&error)) << error;
  EXPECT_TRUE(SigmaOnly().IsValid(&error)) << error;  // no drift candidates
  const char* name = "RefineWeightOptions";
  RefineWeightOptions o;
  o.candidates_db.clear();
  EXPECT_TRUE(Refuses(o, name, "candidates_db"));
  o = {};
  o.candidates_db = {4, 0};
  EXPECT_TRUE(Refuses(o, name, "candidates_db"));
  o.candidates_db = {4, std::numeric_limits<double>::infinity()};
  EXPECT_TRUE(Refuses(o, name, "candidates_db"));
  o.candidates_db = {4, 5000};  // beyond the sigma a solve takes (and a map records)
  EXPECT_TRUE(Refuses(o, name, "candidates_db"));
  o = {};
  o.heading_drift_candidates_deg = {3, -6};
  EXPECT_TRUE(Refuses(o, name, "heading_drift_candidates_deg"));
  o = {};
  o.no_harm_start = "lowest-cost";  // not a path kept as it is
  EXPECT_TRUE(Refuses(o, name, "no_harm_start"));
  o = {};
  o.no_harm_z = -1;
  EXPECT_TRUE(Refuses(o, name, "no_harm_z"));
  o.no_harm_z = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(Refuses(o, name, "no_harm_z"));
  o = {};
  o.folds = 1;
  o.min_sessions = 1;
  EXPECT_TRUE(Refuses(o, name, "folds"));
  o = {};
  o.folds = 3;
  o.min_sessions = 2;  // a fold without a session
  EXPECT_TRUE(Refuses(o, name, "min_sessions"));
  // The choice refuses them (it made no choice for one fold, and dropped
  // a drift that was not > 0).
  std::vector<ModelChoice> choices;
  EXPECT_THROW(ChooseRefineSettings({}, Build(), {}, {}, o, &choices), std::invalid_argument);
  o = SigmaOnly();
  o.heading_drift_candidates_deg = {0};
  EXPECT_THROW(ChooseRefineSettings({}, Build(), {}, {}, o, &choices), std::invalid_argument);
}

// The particles' settings are checked only where the particles run: with
// a floor plan and global_start.
TEST(RefineOptions, ParticleSettingsMatterOnlyWhereTheParticlesRun) {
  FloorPlan plan;
  plan.width_m = 10;
  plan.height_m = 10;
  plan.outline = {Polygon{Ring{{0, 0}, {10, 0}, {10, 10}, {0, 10}}}};
  const WalkableGrid grid(plan, 0.5, 1.0);
  RefineOptions o;
  o.particles.matcher.particles = 1;  // invalid
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;  // no plan: no particles
  o.solver.walkable = &grid;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("particles"), std::string::npos) << error;
  o.global_start = false;
  EXPECT_TRUE(o.IsValid(&error)) << error;
}

TEST(RefineWeight, TooFewMarkedSessionsMakeNoChoice) {
  ModelChoice m;
  EXPECT_EQ(Chosen(MakeWalks(7, 3, 4.0, 0.0), &m), 0.0);
  EXPECT_NE(m.chosen.find("3 session(s) with two marks or more (4 needed)"), std::string::npos)
      << m.chosen;
}

// BuildMap records the choice in the map; RefineTrack uses the map's sigma
// unless told not to.
TEST(RefineWeight, TheMapCarriesItsSigmaToTheRefinement) {
  std::vector<Track> walks = MakeWalks(7, 9, 4.0, 6.0);
  const Track held = walks.back();
  walks.pop_back();
  MapBuilderOptions o = Build();
  o.choose_refine_rssi_sigma = true;
  const MapBuildResult r = BuildMap(walks, o);
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.message;
  ASSERT_GE(r.summary.models.size(), 3u);
  EXPECT_EQ(r.summary.models[r.summary.models.size() - 3].model, "refine_rssi_sigma_db");
  EXPECT_EQ(r.summary.models[r.summary.models.size() - 2].model, "refine_start");
  EXPECT_EQ(r.summary.models.back().model, "refine_heading_drift");
  EXPECT_GT(r.map.refine_rssi_sigma_db, 4.0);
  EXPECT_GE(r.map.refine_heading_drift_rad_per_sqrt_m, 0.0);
  RefineOptions ro;
  ro.solver.threads = 1;
  EXPECT_EQ(RefineRssiSigmaDb(r.map, ro), r.map.refine_rssi_sigma_db);
  ro.use_map_rssi_sigma = false;
  EXPECT_EQ(RefineRssiSigmaDb(r.map, ro), ro.solver.rssi_sigma_db);
  ro.use_map_rssi_sigma = true;
  const MapBuildResult refined = RefineTrack(held, r.map, ro);
  ASSERT_TRUE(refined.summary.IsSolutionUsable()) << refined.summary.message;
  ASSERT_EQ(refined.tracks.size(), 1u);
  // Refine's own defaults: the first mark is the only anchor.
  EXPECT_EQ(refined.tracks.front().anchor_marks, std::vector<std::size_t>{0});
}

// A map whose held-out marks chose the dead reckoning (without a plan):
// refine keeps the walk's dead reckoning through its first mark exactly,
// reported along its path; a caller who gives its own sigma gets a solve.
// The choice applies without a plan only. A map whose settings were chosen
// with a plan keeps the dead reckoning too, refined without one.
TEST(RefineWeight, ADeadReckoningKeptAsIsIsTheDeadReckoning) {
  const HeldOut h = MapOfAllButTheLast(7, 5, 6.0);
  const Track& held = h.held;
  ASSERT_TRUE(h.built.summary.IsSolutionUsable()) << h.built.summary.message;
  LandmarkMap map = h.built.map;
  map.refine_rssi_sigma_db = 1000;
  map.refine_start = kDeadReckoning;
  map.refine_heading_drift_rad_per_sqrt_m = 0;
  EXPECT_FALSE(map.RefineChosenWithPlan());
  RefineOptions ro;
  ro.solver.threads = 1;
  EXPECT_TRUE(MapSettingsApply(map, ro));
  EXPECT_EQ(RefineStartFrom(map, ro), kDeadReckoning);
  const MapBuildResult kept = RefineTrack(held, map, ro);
  ASSERT_TRUE(kept.summary.IsSolutionUsable()) << kept.summary.message;
  ASSERT_EQ(kept.tracks.size(), 1u);
  EXPECT_EQ(kept.summary.start_kept_how, kDeadReckoning);
  EXPECT_TRUE(kept.summary.start_kept_unsolved);
  const RefinedTrack& t = kept.tracks.front();
  double moved = 0;
  for (std::size_t k = 0; k < held.node_t_ns.size(); ++k) {
    const TimeNs tm = held.node_t_ns[k];
    EXPECT_NEAR((t.PositionAt(tm) - t.DeadReckoningAt(tm)).norm(), 0.0, 1e-9) << k;
    EXPECT_NEAR((t.PositionAt(tm) - held.dr_xy_m[k]).norm(), 0.0, 1e-9) << k;
  }
  EXPECT_EQ(t.step_scale, 1.0);
  EXPECT_EQ(t.heading_bias_radians, 0.0);
  // Given a sigma of its own, the refinement solves (the lowest cost): the
  // walk moves off its dead reckoning.
  ro.use_map_rssi_sigma = false;
  ro.solver.rssi_sigma_db = 8;
  EXPECT_EQ(RefineStartFrom(map, ro), "");
  const MapBuildResult solved = RefineTrack(held, map, ro);
  ASSERT_TRUE(solved.summary.IsSolutionUsable()) << solved.summary.message;
  EXPECT_FALSE(solved.summary.start_kept_unsolved);
  for (std::size_t k = 0; k < held.node_t_ns.size(); ++k) {
    const TimeNs tm = held.node_t_ns[k];
    moved = std::max(moved, (solved.tracks.front().PositionAt(tm) - held.dr_xy_m[k]).norm());
  }
  EXPECT_GT(moved, 0.5);
  // Chosen without a plan: not for a refinement with one.
  const WalkableGrid grid(Room(), 0.25, 5.0);
  RefineOptions with_plan;
  with_plan.solver.walkable = &grid;
  EXPECT_FALSE(MapSettingsApply(map, with_plan));
  EXPECT_FALSE(MapSettingsForThePlanOnly(map, with_plan));
  EXPECT_FALSE(MapSettingsForThePlanOnly(map, ro));
  // With one, nothing measured the map's WiFi over a plan: the particles'
  // path over the plan and the map's WiFi as it is (what every map built
  // with a plan on site2 chose), not a solve at the default sigma; given a
  // sigma or a start of the caller's, those.
  EXPECT_TRUE(MapSettingsWithoutThePlan(map, with_plan));
  EXPECT_FALSE(MapSettingsWithoutThePlan(map, RefineOptions()));  // no plan
  EXPECT_EQ(RefineStartFrom(map, with_plan), kPlanOnlyFallbackStart);
  EXPECT_EQ(RefineRssiSigmaDb(map, with_plan), RefineWeightOptions().candidates_db.back());
  with_plan.solver.threads = 1;
  const MapBuildResult over = RefineTrack(held, map, with_plan);
  EXPECT_EQ(over.summary.start_kept_how, kPlanOnlyFallbackStart);
  EXPECT_TRUE(over.summary.start_kept_unsolved);
  // Here (one room, little WiFi) that path is far from both the dead
  // reckoning and the plan's particles: the agreement check flags it.
  EXPECT_FALSE(over.summary.IsSolutionUsable());
  EXPECT_NE(over.summary.message.find("far from both estimates"), std::string::npos)
      << over.summary.message;
  {
    RefineOptions own = with_plan;
    own.use_map_rssi_sigma = false;  // --rssi-sigma-db
    EXPECT_FALSE(MapSettingsWithoutThePlan(map, own));
    EXPECT_EQ(RefineStartFrom(map, own), own.solver.refine_start_from);
    EXPECT_EQ(RefineRssiSigmaDb(map, own), own.solver.rssi_sigma_db);
    own = with_plan;
    own.use_map_start = false;  // --keep-start
    EXPECT_FALSE(MapSettingsWithoutThePlan(map, own));
    EXPECT_EQ(RefineStartFrom(map, own), own.solver.refine_start_from);
    // A soft map (--hold soft) keeps no start as it is: solved, at the
    // default sigma, not the WiFi ignored.
    own = with_plan;
    own.hold_map = false;
    EXPECT_FALSE(MapSettingsWithoutThePlan(map, own));
    EXPECT_FALSE(MapSettingsForThePlanOnly(map, own));
    EXPECT_EQ(RefineStartFrom(map, own), own.solver.refine_start_from);
    EXPECT_EQ(RefineRssiSigmaDb(map, own), own.solver.rssi_sigma_db);
  }

  // Chosen with a plan and refined without one: nothing measured the map's
  // WiFi without a plan, so the walk is its dead reckoning as it is, not a
  // solve at the default sigma; given a sigma, it is solved.
  LandmarkMap plan_map = h.built.map;
  plan_map.refine_rssi_sigma_db = 1000;
  plan_map.refine_start = "particles+plan+wifi as is";
  ASSERT_TRUE(plan_map.RefineChosenWithPlan());
  RefineOptions no_plan;
  no_plan.solver.threads = 1;
  EXPECT_FALSE(MapSettingsApply(plan_map, no_plan));
  EXPECT_TRUE(MapSettingsForThePlanOnly(plan_map, no_plan));
  EXPECT_FALSE(MapSettingsForThePlanOnly(plan_map, with_plan));
  EXPECT_FALSE(MapSettingsWithoutThePlan(plan_map, with_plan));
  EXPECT_FALSE(MapSettingsWithoutThePlan(plan_map, no_plan));
  EXPECT_EQ(RefineStartFrom(plan_map, no_plan), kDeadReckoning);
  EXPECT_EQ(RefineRssiSigmaDb(plan_map, no_plan), RefineWeightOptions().candidates_db.back());
  const MapBuildResult as_is = RefineTrack(held, plan_map, no_plan);
  ASSERT_TRUE(as_is.summary.IsSolutionUsable()) << as_is.summary.message;
  EXPECT_EQ(as_is.summary.start_kept_how, kDeadReckoning);
  for (std::size_t k = 0; k < held.node_t_ns.size(); ++k) {
    EXPECT_NEAR((as_is.tracks.front().PositionAt(held.node_t_ns[k]) - held.dr_xy_m[k]).norm(), 0.0,
                1e-9)
        << k;
  }
  no_plan.use_map_rssi_sigma = false;  // --rssi-sigma-db
  no_plan.solver.rssi_sigma_db = 8;
  EXPECT_EQ(RefineStartFrom(plan_map, no_plan), "");
  no_plan.use_map_rssi_sigma = true;
  no_plan.use_map_start = false;  // --keep-start
  EXPECT_EQ(RefineStartFrom(plan_map, no_plan), no_plan.solver.refine_start_from);
}

// A path kept as it is was scored placed through the first mark alone: a
// refinement anchored at every mark is solved from it instead (it would
// miss them), with a warning; with the plan's particles and without a plan's
// dead reckoning alike.
TEST(RefineWeight, APathKeptAsIsIsRefinedWhereMoreMarksAreAnchors) {
  const HeldOut h = MapOfAllButTheLast(7, 5, 6.0);
  const Track& held = h.held;
  const MapBuildResult& built = h.built;
  ASSERT_TRUE(built.summary.IsSolutionUsable()) << built.summary.message;
  const WalkableGrid grid(Room(), 0.25, 5.0);
  for (const bool plan : {true, false}) {
    RefineOptions ro;
    ro.solver.threads = 1;
    ro.solver.rssi_sigma_db = 16;
    ro.use_map_start = false;
    ro.use_map_rssi_sigma = false;
    ro.use_map_heading_drift = false;
    ro.solver.walkable = plan ? &grid : nullptr;
    ro.solver.refine_start_from = plan ? "particles+plan as is" : kDeadReckoning;
    const MapBuildResult kept = RefineTrack(held, built.map, ro);
    ASSERT_TRUE(kept.summary.IsSolutionUsable()) << plan << kept.summary.message;
    EXPECT_TRUE(kept.summary.start_kept_unsolved) << plan;
    EXPECT_TRUE(kept.summary.warnings.empty()) << plan;
    ro.solver.anchors.kind = AnchorPolicy::kAll;  // refine's default is kFirst
    const MapBuildResult solved = RefineTrack(held, built.map, ro);
    EXPECT_FALSE(solved.summary.start_kept_unsolved) << plan;
    bool said = false;
    for (const std::string& w : solved.summary.warnings) {
      said |= w.find("does not apply here (more marks than the first are anchors)") !=
              std::string::npos;
    }
    EXPECT_TRUE(said) << plan;
    if (!solved.summary.IsSolutionUsable()) continue;
    // Its marks, now anchors, are held.
    const RefinedTrack& t = solved.tracks.front();
    for (const auto& m : held.marks) {
      EXPECT_LT((t.PositionAt(held.node_t_ns[static_cast<std::size_t>(m.node)]) - m.xy_m).norm(),
                2.0)
          << plan;
    }
  }
}

}  // namespace
}  // namespace iloc
