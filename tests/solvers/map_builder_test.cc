// The offline solver on small synthetic scenes whose truth is known.

#include "iloc/solvers/map_builder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <random>
#include <set>

#include <nlohmann/json.hpp>

#include "iloc/core/alignment.h"
#include "iloc/core/angles.h"
#include "iloc/core/errors.h"
#include "iloc/filters/range_slam.h"
#include "iloc/io/map_io.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/io/session_io.h"
#include "iloc/motion/orientation.h"
#include "iloc/motion/pdr.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/solvers/build_outputs.h"
#include "iloc/solvers/fingerprint_table.h"
#include "iloc/solvers/global_start.h"
#include "iloc/solvers/map_changes.h"
#include "iloc/sim/scenarios.h"
#include "iloc/sim/simulator.h"
#include "iloc/solvers/track_builder.h"
#include "test_util.h"

namespace iloc {
namespace {

struct SceneAp {
  std::string id;
  Eigen::Vector2d xy;
  double a_dbm, gamma;
};

struct Scene {
  std::vector<SceneAp> aps;
  std::vector<Eigen::Vector2d> truth;  // per node
  Track track;
};

// A walker on a lawnmower path over a 30 m x 20 m room (a node every 1 m),
// odometry = truth x `scale` + N(0, 0.05 m) per node, RSSI = model + N(0,
// sigma_db). Marks every `mark_every` nodes. `line` walks one straight line.
Scene MakeScene(std::uint64_t seed, double sigma_db, double scale = 1.0, int mark_every = 10,
                bool line = false, MeasurementKind kind = MeasurementKind::kRssi) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  Scene sc;
  sc.aps = {{"ap0", {2, 3}, -38, 2.6},
            {"ap1", {27, 4}, -42, 3.1},
            {"ap2", {15, 17}, -40, 2.8},
            {"ap3", {4, 18}, -36, 3.4},
            {"ap4", {26, 16}, -41, 2.9}};
  for (int row = 0; row < (line ? 1 : 5); ++row) {
    const double y = line ? 10.0 : 2.0 + 4.0 * row;
    for (int i = 0; i <= 30; ++i) {
      const double x = row % 2 == 0 ? i : 30 - i;
      sc.truth.push_back({x, y});
    }
  }
  Track& t = sc.track;
  t.id = "walk";
  t.device = "phone";
  t.kind = kind;
  Eigen::Vector2d dr = sc.truth.front();
  for (std::size_t k = 0; k < sc.truth.size(); ++k) {
    if (k > 0) {
      dr += scale * (sc.truth[k] - sc.truth[k - 1]) + 0.05 * Eigen::Vector2d(n01(rng), n01(rng));
      t.delta_covariance_m2.push_back(0.05 * 0.05 * Eigen::Matrix2d::Identity() * 2.0);
    }
    t.node_t_ns.push_back(static_cast<TimeNs>(k) * kNsPerSecond);
    t.dr_xy_m.push_back(dr);
    t.dr_t_ns.push_back(t.node_t_ns.back());
    t.dr_path_xy_m.push_back(dr);
    for (const SceneAp& ap : sc.aps) {
      const double d = (sc.truth[k] - ap.xy).norm();
      const double v =
          kind == MeasurementKind::kRssi
              ? ap.a_dbm - 10 * ap.gamma * std::log10(std::max(d, 0.1)) + sigma_db * n01(rng)
              : d + sigma_db * n01(rng);
      t.readings.push_back({static_cast<int>(k), ap.id, v});
    }
    if (static_cast<int>(k) % mark_every == 0)
      t.marks.push_back({static_cast<int>(k), sc.truth[k]});
  }
  return sc;
}

MapBuilderOptions QuietOptions() {
  MapBuilderOptions o;
  o.rssi_sigma_db = 2.0;
  o.threads = 1;
  return o;
}

TEST(MapBuilder, RecoversApsAndPathLossWithinTheirCovariance) {
  const Scene sc = MakeScene(11, 2.0);
  const MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  ASSERT_EQ(r.map.aps.size(), sc.aps.size());
  EXPECT_TRUE(r.summary.covariance_ok);
  for (const SceneAp& ap : sc.aps) {
    const MapAp* m = r.map.Find(ap.id);
    ASSERT_NE(m, nullptr);
    const Eigen::Vector2d e = m->xy_m - ap.xy;
    // 2 dB over ~155 readings: well under a metre, and inside the
    // solver's own 99.9 % ellipse (chi-square 2 dof: 13.8).
    EXPECT_LT(e.norm(), 1.0) << ap.id;
    EXPECT_LT(e.dot(m->covariance_m2.inverse() * e), 13.8) << ap.id;
    EXPECT_NEAR(m->path_loss.gamma, ap.gamma, 0.35) << ap.id;
    EXPECT_NEAR(m->path_loss.a_dbm, ap.a_dbm, 2.5) << ap.id;
    EXPECT_EQ(m->readings, sc.truth.size());
  }
  // The refined walk is closer to the truth than the dead reckoning.
  double dr = 0, refined = 0;
  for (std::size_t k = 0; k < sc.truth.size(); ++k) {
    dr += (sc.track.dr_xy_m[k] - sc.truth[k]).squaredNorm();
    refined += (r.tracks[0].node_xy_m[k] - sc.truth[k]).squaredNorm();
  }
  EXPECT_LT(refined, dr);
  EXPECT_GT(r.summary.rssi_residuals, 0u);
  EXPECT_LT(r.summary.final_cost, r.summary.initial_cost);
}

// The covariance does not follow the heap's layout: ceres::Covariance
// orders parameter blocks by address, so before ContiguousCopy the same
// build, its blocks allocated elsewhere (here after other allocations),
// could give a joint covariance that differed in its last digits (the Slurm
// test's serial and array runs did, one byte of ekf_seed.json).
TEST(MapBuilder, TheSameBuildGivesTheSameCovarianceWhereverItsBlocksLie) {
  Scene a = MakeScene(11, 2.0), b = MakeScene(12, 2.0);
  b.track.id = "walk-b";
  const MapBuildResult first = BuildMap({a.track, b.track}, QuietOptions());
  ASSERT_TRUE(first.summary.covariance_ok);
  ASSERT_GT(first.map.joint_covariance_m2.size(), 0);
  std::vector<std::vector<double>> in_the_way;
  std::mt19937 rng(3);
  for (int round = 0; round < 6; ++round) {
    // Blocks of many sizes left allocated and some freed: the next build's
    // vectors land elsewhere, in another order.
    for (int k = 0; k < 200; ++k) in_the_way.emplace_back(1 + rng() % 700, 1.0);
    for (std::size_t k = 0; k < in_the_way.size(); k += 3)
      std::vector<double>().swap(in_the_way[k]);
    const MapBuildResult again = BuildMap({a.track, b.track}, QuietOptions());
    ASSERT_EQ(again.map.joint_covariance_m2.rows(), first.map.joint_covariance_m2.rows());
    // Bit for bit (the maps are written to 10 digits).
    EXPECT_TRUE(again.map.joint_covariance_m2 == first.map.joint_covariance_m2)
        << "round " << round;
  }
}

// More APs than a joint covariance is computed for: the marginals only, and
// a warning that says so (the EKF seed's landmarks start uncorrelated).
TEST(MapBuilder, MoreApsThanTheJointCovarianceTakesIsWarnedOf) {
  Scene a = MakeScene(11, 2.0);
  const MapBuildResult joint = BuildMap({a.track}, QuietOptions());
  ASSERT_GT(joint.map.aps.size(), 2u);
  ASSERT_GT(joint.map.joint_covariance_m2.size(), 0);
  for (const std::string& w : joint.summary.warnings)
    EXPECT_EQ(w.find("of a joint covariance"), std::string::npos) << w;
  MapBuilderOptions o = QuietOptions();
  o.max_joint_covariance_aps = 2;
  const MapBuildResult marginal = BuildMap({a.track}, o);
  EXPECT_EQ(marginal.map.joint_covariance_m2.size(), 0);
  bool warned = false;
  for (const std::string& w : marginal.summary.warnings)
    warned |= w.find("more than the 2 of a joint covariance") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(MapBuilder, RecordsEachApsPathToItsSolution) {
  const Scene sc = MakeScene(11, 2.0);
  MapBuilderOptions o = QuietOptions();
  const MapBuildResult r = BuildMap({sc.track}, o);
  ASSERT_TRUE(r.summary.IsSolutionUsable());
  const ConvergenceTrace& c = r.convergence;
  ASSERT_EQ(c.ids.size(), r.summary.aps);
  // Iteration 0 (the start) and one entry per iteration after it.
  ASSERT_EQ(c.ap_xy_m.size(), r.summary.fine.iterations.size());
  ASSERT_EQ(c.cost.size(), c.ap_xy_m.size());
  EXPECT_NEAR(c.cost.front(), r.summary.initial_cost, 1e-9 * r.summary.initial_cost);
  EXPECT_NEAR(c.cost.back(), r.summary.final_cost, 1e-9 * r.summary.initial_cost);
  double start = 0, end = 0;
  for (std::size_t a = 0; a < c.ids.size(); ++a) {
    const MapAp* m = r.map.Find(c.ids[a]);
    ASSERT_NE(m, nullptr);
    EXPECT_EQ(c.ap_xy_m.back()[a], m->xy_m) << c.ids[a];  // the last entry is the answer
    const SceneAp& truth = *std::find_if(sc.aps.begin(), sc.aps.end(),
                                         [&](const SceneAp& ap) { return ap.id == c.ids[a]; });
    start += (c.ap_xy_m.front()[a] - truth.xy).norm();
    end += (c.ap_xy_m.back()[a] - truth.xy).norm();
  }
  EXPECT_LT(end, start);  // the solve moved them towards the truth
  // Off: nothing recorded, the same answer.
  o.record_convergence = false;
  const MapBuildResult quiet = BuildMap({sc.track}, o);
  EXPECT_TRUE(quiet.convergence.ap_xy_m.empty());
  EXPECT_EQ(quiet.map.aps.front().xy_m, r.map.aps.front().xy_m);
}

TEST(MapBuilder, DenseAndSparseLinearSolversAgree) {
  const Scene sc = MakeScene(12, 2.0);
  MapBuilderOptions o = QuietOptions();
  o.compute_covariance = false;
  const MapBuildResult sparse = BuildMap({sc.track}, o);
  o.linear_solver = ceres::DENSE_QR;
  const MapBuildResult dense = BuildMap({sc.track}, o);
  ASSERT_TRUE(sparse.summary.IsSolutionUsable());
  ASSERT_TRUE(dense.summary.IsSolutionUsable());
  for (std::size_t i = 0; i < sparse.map.aps.size(); ++i) {
    EXPECT_LT((sparse.map.aps[i].xy_m - dense.map.aps[i].xy_m).norm(), 1e-4);
    EXPECT_NEAR(sparse.map.aps[i].path_loss.gamma, dense.map.aps[i].path_loss.gamma, 1e-4);
  }
  EXPECT_NEAR(sparse.summary.final_cost, dense.summary.final_cost,
              1e-6 * sparse.summary.final_cost);
}

TEST(MapBuilder, GaugeNeedsAnchorsAStartOrAMap) {
  Scene sc = MakeScene(13, 2.0);
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("none");
  try {
    BuildMap({sc.track}, o);
    FAIL() << "no gauge should throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("use --anchors first"), std::string::npos) << e.what();
  }
  // Without any mark, --anchors cannot help: the message does not say it can.
  Track unmarked = sc.track;
  unmarked.marks.clear();
  try {
    BuildMap({unmarked}, QuietOptions());
    FAIL() << "no gauge should throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no session has a marked location"), std::string::npos)
        << e.what();
    EXPECT_EQ(std::string(e.what()).find("--anchors"), std::string::npos) << e.what();
  }
  // A known start fixes it.
  sc.track.known_start_xy_m = sc.truth.front();
  const MapBuildResult with_start = BuildMap({sc.track}, o);
  EXPECT_TRUE(with_start.summary.IsSolutionUsable());
  EXPECT_NE(with_start.summary.gauge.find("known start"), std::string::npos);
  EXPECT_LT((with_start.tracks[0].node_xy_m[0] - sc.truth.front()).norm(), 0.2);
  // Anchors fix it, and the marks not used as anchors are left for scoring.
  o.anchors = AnchorPolicy::Parse("first-last");
  const MapBuildResult anchored = BuildMap({MakeScene(13, 2.0).track}, o);
  EXPECT_EQ(anchored.tracks[0].anchor_marks.size(), 2u);
  EXPECT_NE(anchored.summary.gauge.find("2 anchors"), std::string::npos);
}

TEST(MapBuilder, EstimatesAStepScaleWhenAnchorsFixTheScale) {
  // The odometry says every metre is 0.8 m: the scale is 1.25.
  const Scene sc = MakeScene(14, 2.0, 0.8, 30);
  const MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable());
  EXPECT_NEAR(r.tracks[0].step_scale, 1.25, 0.03);
}

TEST(MapBuilder, AnRssiLevelThatDoesNotFitIsReportedNotUsed) {
  // The phone reads 20 dB low, but A and the offset are asserted to within
  // 1 dB and gamma to [2.5, 3.5]: nothing can take the 20 dB without going
  // far outside its prior. Flagged, not usable.
  Scene sc = MakeScene(23, 2.0, 1.0, 1000);
  for (TrackReading& r : sc.track.readings) r.value -= 20.0;
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("first");
  o.path_loss_a_sigma_db = 1.0;
  o.device_offset_sigma_db = 1.0;
  o.gamma_min = 2.5;  // and gamma cannot take the 10 dB either
  o.gamma_max = 3.5;
  o.initial_path_loss = {-39.5, 3.0};
  const MapBuildResult r = BuildMap({sc.track}, o);
  EXPECT_FALSE(r.summary.IsSolutionUsable());
  ASSERT_FALSE(r.summary.warnings.empty());
  EXPECT_NE(r.summary.message.find("far outside their priors"), std::string::npos)
      << r.summary.message;
  // Told the right level, the same readings are fine.
  o.initial_path_loss = {-59.5, 3.0};
  const MapBuildResult ok = BuildMap({sc.track}, o);
  EXPECT_TRUE(ok.summary.IsSolutionUsable()) << ok.summary.message;
  EXPECT_NEAR(ok.map.device_offsets_db.at("phone"), 0.0, 2.0);
  EXPECT_LT(ok.summary.median_radio_residual_sigmas, 1.0);
}

TEST(MapBuilder, ReadingsFarNoisierThanAssumedAreReported) {
  // 12 dB of noise where 2 dB is assumed: the robust loss would quietly
  // ignore most readings; the median residual says so instead.
  const Scene sc = MakeScene(24, 12.0);
  const MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  EXPECT_GT(r.summary.median_radio_residual_sigmas, 2.0);
  EXPECT_FALSE(r.summary.IsSolutionUsable());
  EXPECT_NE(r.summary.message.find("do not fit"), std::string::npos) << r.summary.message;
  MapBuilderOptions o = QuietOptions();
  o.rssi_sigma_db = 12.0;
  EXPECT_TRUE(BuildMap({sc.track}, o).summary.IsSolutionUsable());
}

TEST(MapBuilder, HeadingDriftFollowsAWanderingHeadingThatOneBiasCannot) {
  // The dead reckoning's heading turns steadily, 0 to 0.5 rad over the
  // 155 m walk (a drifting gyro); marks every 30 nodes are anchors.
  Scene sc = MakeScene(21, 2.0, 1.0, 30);
  Track& t = sc.track;
  const std::size_t n = sc.truth.size();
  Eigen::Vector2d dr = sc.truth.front();
  for (std::size_t k = 1; k < n; ++k) {
    const Eigen::Rotation2Dd turn(0.5 * static_cast<double>(k) / static_cast<double>(n));
    dr += turn * (sc.truth[k] - sc.truth[k - 1]);
    t.dr_xy_m[k] = dr;
    t.dr_path_xy_m[k] = dr;
  }
  MapBuilderOptions o = QuietOptions();
  auto error = [&](const MapBuildResult& r) {
    double e = 0;
    for (std::size_t k = 0; k < n; ++k) e += (r.tracks[0].node_xy_m[k] - sc.truth[k]).norm() / n;
    return e;
  };
  const MapBuildResult constant = BuildMap({t}, o);
  // 0.5 rad over 155 m is 0.04 rad per square-root metre.
  o.heading_drift_sigma_rad_per_sqrt_m = 0.04;
  const MapBuildResult drifting = BuildMap({t}, o);
  ASSERT_TRUE(constant.summary.IsSolutionUsable());
  ASSERT_TRUE(drifting.summary.IsSolutionUsable()) << drifting.summary.FullReport();
  EXPECT_LT(error(drifting), 0.6 * error(constant))
      << error(drifting) << " m with drift, " << error(constant) << " m with one bias";
  // One drift per displacement, the first held: n - 1 more blocks; off, none.
  EXPECT_EQ(drifting.summary.fine.num_parameter_blocks,
            constant.summary.fine.num_parameter_blocks + static_cast<int>(n) - 1);
  EXPECT_EQ(drifting.summary.fine.num_parameter_blocks_reduced,
            constant.summary.fine.num_parameter_blocks_reduced + static_cast<int>(n) - 2);
  std::string why;
  o.estimate_heading_bias = false;  // the drift turns the bias: not without it
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("estimate_heading_bias"), std::string::npos) << why;
  o.estimate_heading_bias = true;
  o.heading_drift_sigma_rad_per_sqrt_m = -0.1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("heading_drift"), std::string::npos) << why;
}

TEST(MapBuilder, HoldsTheStepScaleWhereARangeScaleWouldAbsorbIt) {
  // Ranges with an estimated scale and only a known start: a smaller walk
  // with longer ranges fits the same, so the step scale is held at 1.
  Scene sc = MakeScene(22, 0.1, 0.8, 1000, false, MeasurementKind::kRange);
  sc.track.known_start_xy_m = sc.truth.front();
  MapBuilderOptions o = QuietOptions();
  o.range_sigma_m = 0.1;
  o.estimate_range_calibration = true;
  const MapBuildResult r = BuildMap({sc.track}, o);
  ASSERT_TRUE(r.summary.IsSolutionUsable());
  EXPECT_EQ(r.tracks[0].step_scale, 1.0);
  // The range scale takes the odometry's: ranges look 1.25 x too long.
  EXPECT_NEAR(r.map.range_scale, 1.25, 0.03);
  // Without the range calibration the ranges fix the scale of the walk.
  o.estimate_range_calibration = false;
  const MapBuildResult fixed = BuildMap({sc.track}, o);
  EXPECT_NEAR(fixed.tracks[0].step_scale, 1.25, 0.03);
}

TEST(MapBuilder, PreviousMapAsPriorHeldOrSoft) {
  const Scene a = MakeScene(15, 2.0);
  const MapBuildResult first = BuildMap({a.track}, QuietOptions());
  ASSERT_TRUE(first.summary.IsSolutionUsable());
  // A second walk whose dead reckoning drifts (scale 0.9), anchored only at
  // its start, refined against the first map.
  Scene b = MakeScene(16, 2.0, 0.9);
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("first");
  PriorMap held{&first.map, true};
  const MapBuildResult refined = BuildMap({b.track}, o, held);
  ASSERT_TRUE(refined.summary.IsSolutionUsable()) << refined.summary.FullReport();
  EXPECT_NE(refined.summary.gauge.find("prior map (held)"), std::string::npos);
  for (const MapAp& ap : refined.map.aps) {
    EXPECT_EQ(ap.xy_m, first.map.Find(ap.id)->xy_m) << "a held AP moved";
  }
  double dr = 0, err = 0;
  for (std::size_t k = 0; k < b.truth.size(); ++k) {
    dr += (b.track.dr_xy_m[k] - b.truth[k]).norm() / b.truth.size();
    err += (refined.tracks[0].node_xy_m[k] - b.truth[k]).norm() / b.truth.size();
  }
  EXPECT_LT(err, 0.5 * dr) << "refined " << err << " m, dead reckoning " << dr << " m";
  EXPECT_NEAR(refined.tracks[0].step_scale, 1 / 0.9, 0.05);
  // Soft: the APs may move, but stay within their prior.
  PriorMap soft{&first.map, false};
  const MapBuildResult s = BuildMap({b.track}, o, soft);
  ASSERT_TRUE(s.summary.IsSolutionUsable());
  for (const MapAp& ap : s.map.aps) {
    const MapAp* p = first.map.Find(ap.id);
    const Eigen::Vector2d d = ap.xy_m - p->xy_m;
    EXPECT_LT(d.dot(p->covariance_m2.inverse() * d), 13.8) << ap.id;
  }
}

// Device offsets: only what was estimated is written, and a nightly map
// keeps the devices of its prior that nobody walked with tonight.
TEST(MapBuilder, DeviceOffsetsAreWrittenOnlyWhenEstimatedOrKnown) {
  const Scene a = MakeScene(15, 2.0);
  Track silent = MakeScene(17, 2.0).track;  // a second phone that heard nothing
  silent.id = "silent";
  silent.device = "phone-b";
  silent.readings.clear();
  const MapBuildResult first = BuildMap({a.track, silent}, QuietOptions());
  ASSERT_TRUE(first.summary.IsSolutionUsable()) << first.summary.FullReport();
  EXPECT_EQ(first.map.device_offsets_db.count("phone"), 1u);
  EXPECT_EQ(first.map.device_offsets_db.count("phone-b"), 0u) << "0 dB would read as estimated";
  LandmarkMap prior = first.map;
  prior.device_offsets_db["phone-c"] = 7.5;  // walked on an earlier night
  Scene b = MakeScene(16, 2.0);
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("first");
  const MapBuildResult next = BuildMap({b.track}, o, PriorMap{&prior, false});
  ASSERT_TRUE(next.summary.IsSolutionUsable());
  EXPECT_EQ(next.map.device_offsets_db.at("phone-c"), 7.5);
  EXPECT_EQ(next.map.device_offsets_db.count("phone"), 1u);
}

// iloc refine's default: one (A, gamma) for the session against the held
// map, started from the map's medians. A second walk with the same phone
// (its offset held at the map's value) reads 5 dB weak, as a phone held
// differently would: the shared pair takes the level; the map's own pairs
// held would read the walk 5 dB too far away.
TEST(MapBuilder, RefineFitsOnePathLossPairForTheSessionAgainstAHeldMap) {
  const Scene a = MakeScene(21, 2.0);
  const MapBuildResult first = BuildMap({a.track}, QuietOptions());
  ASSERT_TRUE(first.summary.IsSolutionUsable());
  Scene b = MakeScene(22, 2.0, 0.95);
  for (TrackReading& r : b.track.readings) r.value -= 5.0;
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("first");
  const PriorMap held{&first.map, true};
  auto error = [&](const MapBuildResult& r) {
    double e = 0;
    for (std::size_t k = 0; k < b.truth.size(); ++k) {
      e += (r.tracks[0].node_xy_m[k] - b.truth[k]).norm() / b.truth.size();
    }
    return e;
  };
  MapBuilderOptions shared = o;
  shared.per_ap_path_loss = false;
  const MapBuildResult one = BuildMap({b.track}, shared, held);
  ASSERT_TRUE(one.summary.IsSolutionUsable()) << one.summary.FullReport();
  // The pair predicts the map's median level less the 5 dB (at 7 m, a
  // typical distance here; A and gamma trade along the walk's distances).
  ASSERT_FALSE(one.map.aps.empty());
  auto at7 = [](const PathLossParams& p) { return p.a_dbm - 10 * p.gamma * std::log10(7.0); };
  std::vector<double> levels;
  for (const MapAp& ap : first.map.aps) levels.push_back(at7(ap.path_loss));
  std::sort(levels.begin(), levels.end());
  EXPECT_NEAR(at7(one.map.aps[0].path_loss), levels[levels.size() / 2] - 5.0, 1.5);
  const MapBuildResult own = BuildMap({b.track}, o, held);
  EXPECT_LT(error(one), error(own))
      << "shared " << error(one) << " m, the map's pairs " << error(own) << " m";
}

TEST(MapBuilder, AnApThatMovedSinceThePriorMapIsReleasedTheOthersHeld) {
  const Scene a = MakeScene(15, 2.0);
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("every:10");
  const MapBuildResult first = BuildMap({a.track}, o);
  ASSERT_TRUE(first.summary.IsSolutionUsable());
  // The next night: ap2 moved 8 m (from (15, 17) to (15, 9)); the walk reads
  // it there. The others stayed.
  Scene b = MakeScene(16, 2.0);
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  const Eigen::Vector2d moved_to(15, 9);
  for (TrackReading& r : b.track.readings) {
    if (r.landmark != "ap2") continue;
    const double d = (b.truth[static_cast<std::size_t>(r.node)] - moved_to).norm();
    r.value = -40 - 10 * 2.8 * std::log10(std::max(d, 0.1)) + 2.0 * n01(rng);
  }
  PriorMap prior{&first.map, false};
  const MapBuildResult night = BuildMap({b.track}, o, prior);
  ASSERT_TRUE(night.summary.IsSolutionUsable()) << night.summary.FullReport();
  EXPECT_EQ(night.released, std::vector<std::string>{"ap2"});
  EXPECT_LT((night.map.Find("ap2")->xy_m - moved_to).norm(), 1.5);
  for (const MapAp& ap : night.map.aps) {
    if (ap.id == "ap2") continue;
    const MapAp* p = first.map.Find(ap.id);
    const Eigen::Vector2d d = ap.xy_m - p->xy_m;
    EXPECT_LT(d.dot(p->covariance_m2.inverse() * d), 13.8) << ap.id;
  }
  // Without the release the prior holds it back, short of where it went.
  prior.release_moved = false;
  const MapBuildResult held = BuildMap({b.track}, o, prior);
  EXPECT_TRUE(held.released.empty());
  EXPECT_GT((held.map.Find("ap2")->xy_m - moved_to).norm(),
            (night.map.Find("ap2")->xy_m - moved_to).norm());
}

TEST(MapBuilder, ReportsApsSeenOnceOrFromALine) {
  Scene sc = MakeScene(17, 2.0);
  sc.track.readings.push_back({3, "seen-once", -60});
  MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  ASSERT_EQ(r.dropped.size(), 1u);
  EXPECT_EQ(r.dropped[0].id, "seen-once");
  EXPECT_NE(r.dropped[0].reason.find("read 1 times"), std::string::npos) << r.dropped[0].reason;
  EXPECT_EQ(r.map.Find("seen-once"), nullptr);
  // A straight walk cannot tell an AP from its mirror image: all left out,
  // and with nothing left to solve for but the walk, it says so.
  const Scene line = MakeScene(18, 2.0, 1.0, 10, true);
  r = BuildMap({line.track}, QuietOptions());
  EXPECT_EQ(r.dropped.size(), line.aps.size());
  for (const DroppedLandmark& d : r.dropped) {
    EXPECT_NE(d.reason.find("too close to a line"), std::string::npos) << d.reason;
  }
  EXPECT_TRUE(r.map.aps.empty());
  EXPECT_FALSE(r.summary.IsSolutionUsable());
  EXPECT_NE(r.summary.message.find("no landmark was mapped"), std::string::npos)
      << r.summary.message;
  // Both reports carry it, for people reading a log.
  EXPECT_NE(r.summary.BriefReport().find("no landmark was mapped"), std::string::npos)
      << r.summary.BriefReport();
  EXPECT_NE(r.summary.FullReport().find("no landmark was mapped"), std::string::npos);
}

// Several sessions form one problem: APs merged by BSSID across them, one
// offset per device, the reports counting what went in.
TEST(MapBuilder, SessionsShareTheirApsAndEachDeviceHasItsOffset) {
  const Scene a = MakeScene(31, 2.0);
  Scene b = MakeScene(32, 2.0);
  b.track.id = "walk-b";
  b.track.device = "phone-b";
  for (TrackReading& r : b.track.readings) r.value += 4.0;  // phone b reads 4 dB strong
  const MapBuildResult r = BuildMap({a.track, b.track}, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  EXPECT_EQ(r.map.aps.size(), a.aps.size());  // each AP once, not once per session
  for (const MapAp& ap : r.map.aps) {
    EXPECT_EQ(ap.sessions.size(), 2u) << ap.id;
    EXPECT_EQ(ap.readings, 2 * a.track.readings.size() / a.aps.size()) << ap.id;
  }
  EXPECT_EQ(r.summary.sessions, 2u);
  EXPECT_EQ(r.summary.rssi_residuals, a.track.readings.size() + b.track.readings.size());
  // The offsets' difference is the phones' (their common level trades with
  // the APs' A; 2 dB noise, about 150 readings each).
  EXPECT_NEAR(r.map.device_offsets_db.at("phone-b") - r.map.device_offsets_db.at("phone"), 4.0,
              0.6);
  const std::string brief = r.summary.BriefReport();
  EXPECT_NE(brief.find("2 sessions"), std::string::npos) << brief;
  EXPECT_NE(brief.find(std::to_string(a.aps.size()) + " APs"), std::string::npos) << brief;
  EXPECT_NE(r.summary.FullReport().find("gauge"), std::string::npos) << r.summary.FullReport();
}

// No veto: one trace whose readings fit no model (a phone on another floor:
// every value random) and one AP whose level is absurd (+40 dBm at 1 m, 80
// dB above the others: 5.3 sigma of the 15 dB prior on A) are set aside with
// their reasons, and the map is built from the rest. Without setting aside,
// either makes the whole build not usable.
TEST(MapBuilder, AnAbsurdTraceAndAnAbsurdApAreSetAsideNotFatal) {
  std::vector<Track> tracks;
  for (std::uint64_t seed : {41, 42, 43}) {
    Scene sc = MakeScene(seed, 2.0);
    sc.track.id = "walk-" + std::to_string(seed);
    // apX at (15, 10) reads as if it sent +40 dBm at 1 m.
    for (std::size_t k = 0; k < sc.truth.size(); ++k) {
      const double d = std::max(0.1, (sc.truth[k] - Eigen::Vector2d(15, 10)).norm());
      sc.track.readings.push_back({static_cast<int>(k), "apX", 40.0 - 30.0 * std::log10(d)});
    }
    tracks.push_back(sc.track);
  }
  Scene bad = MakeScene(44, 2.0);
  bad.track.id = "elsewhere";
  std::mt19937 rng(45);
  std::uniform_real_distribution<double> u(-95.0, -30.0);
  for (TrackReading& r : bad.track.readings) r.value = u(rng);
  tracks.push_back(bad.track);

  const MapBuildResult r = BuildMap(tracks, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  ASSERT_EQ(r.excluded_sessions.size(), 1u);
  EXPECT_EQ(r.excluded_sessions[0].id, "elsewhere");
  EXPECT_NE(r.excluded_sessions[0].reason.find("do not fit"), std::string::npos)
      << r.excluded_sessions[0].reason;
  ASSERT_EQ(r.excluded_aps.size(), 1u);
  EXPECT_EQ(r.excluded_aps[0].id, "apX");
  EXPECT_NE(r.excluded_aps[0].reason.find("path loss"), std::string::npos)
      << r.excluded_aps[0].reason;
  EXPECT_EQ(r.excluded_aps[0].readings, 3 * 155u);  // the three sessions' readings of it
  EXPECT_EQ(r.map.Find("apX"), nullptr);
  EXPECT_EQ(r.map.aps.size(), 5u);
  EXPECT_EQ(r.summary.sessions, 3u);
  EXPECT_EQ(r.tracks.size(), 3u);
  EXPECT_GE(r.summary.rounds, 2u);
  for (const RefinedTrack& t : r.tracks) {
    EXPECT_NE(t.id, "elsewhere");
    EXPECT_LT(t.median_radio_residual_sigmas, 1.0) << t.id;
    EXPECT_EQ(t.radio_readings, 5 * 155u) << t.id;  // apX's readings are not in the solve
  }
  const Scene truth = MakeScene(41, 2.0);
  for (const SceneAp& ap : truth.aps) {
    ASSERT_NE(r.map.Find(ap.id), nullptr) << ap.id;
    EXPECT_LT((r.map.Find(ap.id)->xy_m - ap.xy).norm(), 1.0) << ap.id;
  }
  MapBuilderOptions veto = QuietOptions();
  veto.set_aside_outliers = false;
  const MapBuildResult v = BuildMap(tracks, veto);
  EXPECT_FALSE(v.summary.IsSolutionUsable());
  EXPECT_TRUE(v.excluded_sessions.empty());
  EXPECT_EQ(v.summary.rounds, 1u);
}

// Step scales no prior excuses (odometry of 0.35 m per metre walked: 2.9)
// are set aside together, in one round, and the rest is mapped.
TEST(MapBuilder, ImplausibleStepScalesAreSetAsideInOneRound) {
  std::vector<Track> tracks;
  for (std::uint64_t seed : {61, 62, 63, 64, 65}) {
    Scene sc = MakeScene(seed, 2.0, seed >= 64 ? 0.35 : 1.0);
    sc.track.id = "walk-" + std::to_string(seed);
    tracks.push_back(sc.track);
  }
  const MapBuildResult r = BuildMap(tracks, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  ASSERT_EQ(r.excluded_sessions.size(), 2u);
  for (const ExcludedSession& e : r.excluded_sessions) {
    EXPECT_TRUE(e.id == "walk-64" || e.id == "walk-65") << e.id;
    EXPECT_NE(e.reason.find("implausible"), std::string::npos) << e.reason;
  }
  EXPECT_EQ(r.summary.rounds, 2u);  // one solve, one round of setting aside
  EXPECT_EQ(r.summary.sessions, 3u);
}

// Plaza1 (a robot's real odometry and UWB ranges to 4 beacons): heading
// drift on or off is chosen by held-out ranges. Its wheel heading is nearly
// exact, and off is chosen; with a heading random walk of 0.3 degrees per
// square-root metre added to its odometry (13 degrees over its 1.86 km), on
// is chosen, and the map and walk stay within the issue's bounds where a
// constant bias alone does not. Measured: clean 0.222 / 0.192 m; drifted,
// chosen on 0.331 / 0.158 m, bias only 0.803 / 0.317 m. (A larger walk is
// still chosen on but leaves the bounds: 0.5 deg 0.63 m, 1 deg 1.46 m, the
// drift in the gaps between ranges being unobservable.)
struct PlazaScores {
  double trajectory_m = 0, landmarks_m = 0;
  std::string drift;
};
PlazaScores ScorePlaza(const PlazaData& d, const MapBuilderOptions& o) {
  const MapBuildResult r = BuildMap({TrackFromPlaza(d, "Plaza1")}, o);
  EXPECT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  PlazaScores s;
  if (!r.summary.models.empty()) s.drift = r.summary.models[0].chosen;
  std::vector<Eigen::Vector2d> est, truth;
  for (const TruePose& p : d.truth) {
    est.push_back(r.tracks[0].PositionAt(p.t_ns));
    truth.push_back({p.x_m, p.y_m});
  }
  auto rmse = [](const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
    const Rigid2d T = AlignRigid2d(a, b);
    double e = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
      e += (T.R * a[i] + T.t - b[i]).squaredNorm() / a.size();
    return std::sqrt(e);
  };
  s.trajectory_m = rmse(est, truth);
  std::vector<Eigen::Vector2d> ap, ap_truth;
  for (const auto& [id, xy] : d.beacons) {
    const MapAp* m = r.map.Find(std::to_string(id));
    if (m == nullptr) continue;
    ap.push_back(m->xy_m);
    ap_truth.push_back(xy);
  }
  EXPECT_EQ(ap.size(), d.beacons.size());
  s.landmarks_m = rmse(ap, ap_truth);
  return s;
}

TEST(MapBuilderRealData, PlazaHeadingDriftIsChosenByHeldOutRanges) {
  const std::string dir = testing::SharedData("plaza");
  if (dir.empty()) GTEST_SKIP() << "../shared/data/plaza is missing";
  const PlazaData d = ReadPlaza(dir + "/Plaza1");
  MapBuilderOptions o;
  o.estimate_range_calibration = true;  // as build-map does for Plaza
  o.choose_heading_drift = true;
  const PlazaScores clean = ScorePlaza(d, o);
  EXPECT_EQ(clean.drift, "off");
  EXPECT_LE(clean.trajectory_m, 0.25);  // the issue's bounds
  EXPECT_LE(clean.landmarks_m, 0.20);
  PlazaData drifted = d;
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double sigma = 0.3 * 3.14159265358979323846 / 180.0;
  for (std::size_t k = 0; k < drifted.odo_dtheta_rad.size(); ++k) {
    drifted.odo_dtheta_rad[k] += sigma * std::sqrt(std::abs(drifted.odo_distance_m[k])) * n01(rng);
  }
  const PlazaScores chosen = ScorePlaza(drifted, o);
  EXPECT_EQ(chosen.drift, "on");
  EXPECT_LE(chosen.trajectory_m, 0.40);
  EXPECT_LE(chosen.landmarks_m, 0.25);
  MapBuilderOptions bias_only = o;
  bias_only.choose_heading_drift = false;
  const PlazaScores constant = ScorePlaza(drifted, bias_only);
  EXPECT_GT(constant.trajectory_m, 0.40);  // a constant bias cannot follow the walk
  EXPECT_GT(constant.landmarks_m, chosen.landmarks_m);
}

// Per-AP or shared path loss, chosen by held-out readings: the scene's APs
// have their own pairs (A -36..-42 dBm, gamma 2.6..3.4) and per-AP is
// chosen; the same walk with every AP at one pair chooses shared. Either
// way the map is the chosen model's own solve, and the evidence says why.
const ModelChoice* FindModel(const MapBuildResult& r, const std::string& name) {
  for (const ModelChoice& m : r.summary.models) {
    if (m.model == name) return &m;
  }
  return nullptr;
}
double Evidence(const ModelChoice& m, const std::string& key) {
  for (const auto& [k, v] : m.evidence) {
    if (k == key) return v;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

TEST(MapBuilder, PathLossPerApOrSharedIsChosenByHeldOutReadings) {
  MapBuilderOptions o = QuietOptions();
  o.choose_path_loss = true;
  o.choose_device_offsets = true;  // one phone: not chosen, and said
  o.choose_heading_drift = true;   // chosen after both, on the chosen model
  Scene own = MakeScene(61, 2.0);
  Scene one = own;
  std::mt19937 rng(62);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (TrackReading& r : one.track.readings) {
    const auto ap = std::find_if(one.aps.begin(), one.aps.end(),
                                 [&](const SceneAp& a) { return a.id == r.landmark; });
    const double d = (one.truth[static_cast<std::size_t>(r.node)] - ap->xy).norm();
    r.value = -40.0 - 30.0 * std::log10(std::max(d, 0.1)) + 2.0 * n01(rng);
  }
  for (const Scene* sc : {&own, &one}) {
    const bool per_ap = sc == &own;
    SCOPED_TRACE(per_ap ? "own pairs" : "one pair");
    const MapBuildResult r = BuildMap({sc->track}, o);
    ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
    ASSERT_EQ(r.summary.models.size(), 3u);
    EXPECT_EQ(r.summary.models[0].model, "path_loss");  // first: the others use it
    EXPECT_EQ(r.summary.models[1].model, "device_offsets");
    EXPECT_EQ(r.summary.models[1].criterion.rfind("not chosen: one device", 0), 0u);
    EXPECT_EQ(r.summary.models[2].model, "heading_drift");
    const ModelChoice* m = FindModel(r, "path_loss");
    ASSERT_NE(m, nullptr);
    EXPECT_EQ(m->chosen, per_ap ? "per-ap" : "shared");
    const double z = Evidence(*m, "z");
    if (per_ap) {
      EXPECT_GT(z, 2.0);
      EXPECT_LT(Evidence(*m, "per-ap"), Evidence(*m, "shared"));
    } else {
      EXPECT_LT(z, 2.0);
    }
    EXPECT_GE(Evidence(*m, "blocks"), 2.0);
    // The map is that model's: the same as a build told to use it.
    MapBuilderOptions told = o;
    told.choose_path_loss = false;
    told.per_ap_path_loss = per_ap;
    const MapBuildResult t = BuildMap({sc->track}, told);
    ASSERT_EQ(r.map.aps.size(), t.map.aps.size());
    std::set<double> gammas;
    for (std::size_t i = 0; i < r.map.aps.size(); ++i) {
      EXPECT_LT((r.map.aps[i].xy_m - t.map.aps[i].xy_m).norm(), 1e-6) << r.map.aps[i].id;
      gammas.insert(r.map.aps[i].path_loss.gamma);
    }
    EXPECT_EQ(gammas.size(), per_ap ? r.map.aps.size() : 1u);
  }
}

// Device offsets on or off, chosen by held-out readings with two phones:
// one reading 8 dB stronger than the other chooses on, and the offset is
// found; two phones alike choose off, the offsets held at 0 dB (and not
// written). One phone is not chosen for, and models says why.
TEST(MapBuilder, DeviceOffsetsAreChosenByHeldOutReadings) {
  MapBuilderOptions o = QuietOptions();
  o.choose_device_offsets = true;
  for (const double offset : {8.0, 0.0}) {
    SCOPED_TRACE(offset);
    Scene a = MakeScene(71, 2.0), b = MakeScene(72, 2.0);
    a.track.id = "walk-a";
    b.track.id = "walk-b";
    b.track.device = "phone-b";
    for (TrackReading& r : b.track.readings) r.value += offset;
    const MapBuildResult r = BuildMap({a.track, b.track}, o);
    ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
    const ModelChoice* m = FindModel(r, "device_offsets");
    ASSERT_NE(m, nullptr);
    EXPECT_EQ(m->chosen, offset > 0 ? "on" : "off");
    EXPECT_EQ(offset > 0, Evidence(*m, "z") > 2.0) << Evidence(*m, "z");
    if (offset > 0) {
      ASSERT_EQ(r.map.device_offsets_db.size(), 2u);
      EXPECT_NEAR(r.map.device_offsets_db.at("phone-b") - r.map.device_offsets_db.at("phone"),
                  offset, 1.0);
    } else {
      EXPECT_TRUE(r.map.device_offsets_db.empty());  // held at 0 dB, not estimated
    }
  }
  // One phone: nothing to choose, and models says so.
  const MapBuildResult one = BuildMap({MakeScene(71, 2.0).track}, o);
  const ModelChoice* m = FindModel(one, "device_offsets");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->chosen, "on");
  EXPECT_NE(m->criterion.find("not chosen: one device"), std::string::npos) << m->criterion;
  EXPECT_EQ(one.map.device_offsets_db.size(), 1u);
}

// When what does not fit is most of the input, the model is wrong: nothing
// is set aside, the solution is not usable, and the message says why.
TEST(MapBuilder, SettingAsideStopsWhenTooLittleWouldBeLeft) {
  Scene bad = MakeScene(46, 2.0);
  std::mt19937 rng(47);
  std::uniform_real_distribution<double> u(-95.0, -30.0);
  for (TrackReading& r : bad.track.readings) r.value = u(rng);
  const MapBuildResult r = BuildMap({bad.track}, QuietOptions());
  EXPECT_FALSE(r.summary.IsSolutionUsable());
  EXPECT_TRUE(r.excluded_sessions.empty());
  EXPECT_TRUE(r.excluded_aps.empty());
  EXPECT_NE(r.summary.message.find("session(s) would leave too few"), std::string::npos)
      << r.summary.message;
  // One session: the message is its reason, said once.
  EXPECT_EQ(r.summary.message.find("; the first: "), std::string::npos) << r.summary.message;
}

// A prior the data contradicts is loosened, not held: a phone whose compass
// is 1 rad off (5 sigma of the 0.2 rad heading-bias prior), its marks all
// anchored, keeps its session; the bias is recovered and the loosening
// reported with its evidence. Without setting aside, it is not usable.
TEST(MapBuilder, AHeadingBiasTheDataContradictsLoosensItsPrior) {
  Scene sc = MakeScene(48, 2.0);
  const Eigen::Rotation2Dd R(1.0);
  const Eigen::Vector2d o = sc.track.dr_xy_m.front();
  for (Eigen::Vector2d& p : sc.track.dr_xy_m) p = o + R * (p - o);
  for (Eigen::Vector2d& p : sc.track.dr_path_xy_m) p = o + R * (p - o);
  const MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  ASSERT_EQ(r.loosened.size(), 1u);
  EXPECT_EQ(r.loosened[0].what, "heading_bias");
  EXPECT_GT(r.loosened[0].sigmas, 4.0);
  EXPECT_DOUBLE_EQ(r.loosened[0].sigma_to, 2.5 * r.loosened[0].sigma_from);
  EXPECT_TRUE(r.excluded_sessions.empty());
  EXPECT_NEAR(r.tracks[0].heading_bias_radians, -1.0, 0.05);
  // Usable, and said: a warning names the loosened prior.
  EXPECT_TRUE(std::any_of(r.summary.warnings.begin(), r.summary.warnings.end(),
                          [](const std::string& w) {
                            return w.find("heading_bias prior was loosened") != std::string::npos;
                          }))
      << r.summary.FullReport();
  MapBuilderOptions veto = QuietOptions();
  veto.set_aside_outliers = false;
  EXPECT_FALSE(BuildMap({sc.track}, veto).summary.IsSolutionUsable());
}

// One walk marked once: RSSI cannot see the map turned about that mark, so
// the turn is the dead reckoning's (its heading bias held at 0), even when
// that heading is 0.3 rad off; said in the notes. With a second mark
// elsewhere the turn is seen and the bias undoes it.
TEST(MapBuilder, ATurnNoMeasurementSeesIsHeldAtTheDeadReckonings) {
  Scene sc = MakeScene(52, 2.0, 1.0, 1000);
  ASSERT_EQ(sc.track.marks.size(), 1u);
  const Eigen::Rotation2Dd R(0.3);
  const Eigen::Vector2d o = sc.track.dr_xy_m.front();
  for (Eigen::Vector2d& p : sc.track.dr_xy_m) p = o + R * (p - o);
  for (Eigen::Vector2d& p : sc.track.dr_path_xy_m) p = o + R * (p - o);
  const MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  EXPECT_NEAR(r.tracks[0].heading_bias_radians, 0.0, 2e-3);
  auto has_note = [](const MapBuildResult& m) {
    return std::any_of(m.summary.notes.begin(), m.summary.notes.end(), [](const std::string& n) {
      return n.find("turn about its one anchored place is held") != std::string::npos;
    });
  };
  EXPECT_TRUE(has_note(r)) << r.summary.FullReport();
  // The map turned with the dead reckoning: each AP near its true place
  // turned by 0.3 rad about the mark.
  for (const SceneAp& ap : sc.aps) {
    const auto it = std::find_if(r.map.aps.begin(), r.map.aps.end(),
                                 [&](const MapAp& m) { return m.id == ap.id; });
    ASSERT_NE(it, r.map.aps.end()) << ap.id;
    EXPECT_LT((it->xy_m - (o + R * (ap.xy - o))).norm(), 1.0) << ap.id;
  }
  // The hold sets where the solve stops, not how sure the map is of its
  // turn: the AP farthest from the mark is uncertain across the line to it
  // by about its distance times the heading prior (11.5 degrees), not by
  // the hold's 1e-3 rad.
  const MapAp* far = nullptr;
  for (const MapAp& m : r.map.aps) {
    if (far == nullptr || (m.xy_m - o).norm() > (far->xy_m - o).norm()) far = &m;
  }
  ASSERT_NE(far, nullptr);
  const Eigen::Vector2d along = (far->xy_m - o).normalized();
  const Eigen::Vector2d across(-along.y(), along.x());
  const double d = (far->xy_m - o).norm();
  EXPECT_GT(std::sqrt(across.dot(far->covariance_m2 * across)), 0.1 * d) << d;
  // A second mark at the far end: the turn is seen.
  sc.track.marks.push_back({static_cast<int>(sc.truth.size()) - 1, sc.truth.back()});
  const MapBuildResult two = BuildMap({sc.track}, QuietOptions());
  ASSERT_TRUE(two.summary.IsSolutionUsable()) << two.summary.FullReport();
  EXPECT_NEAR(two.tracks[0].heading_bias_radians, -0.3, 0.03);
  EXPECT_FALSE(has_note(two));
}

// Two walks marked once, at one place, one of them turned 0.2 rad: their
// shared APs show the turn between them, and the turn of both together is
// held where their heading biases average 0 (not at the first walk's).
TEST(MapBuilder, TheHeldTurnIsTheWalksMeanHeading) {
  Scene a = MakeScene(53, 2.0, 1.0, 1000), b = MakeScene(54, 2.0, 1.0, 1000);
  b.track.id = "walk-b";
  const Eigen::Rotation2Dd R(0.2);
  const Eigen::Vector2d o = b.track.dr_xy_m.front();
  for (Eigen::Vector2d& p : b.track.dr_xy_m) p = o + R * (p - o);
  for (Eigen::Vector2d& p : b.track.dr_path_xy_m) p = o + R * (p - o);
  const MapBuildResult r = BuildMap({a.track, b.track}, QuietOptions());
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  ASSERT_EQ(r.tracks.size(), 2u);
  const double ba = r.tracks[0].heading_bias_radians, bb = r.tracks[1].heading_bias_radians;
  EXPECT_NEAR(ba + bb, 0.0, 4e-3);
  EXPECT_NEAR(bb - ba, -0.2, 0.03);
  EXPECT_GT(ba, 0.07);
}

// A refine whose step scale is beyond what a step counter can be wrong by
// (the odometry says 0.35 m per metre walked: a scale of 2.9) is not usable,
// loosened prior or not, and says it is implausible.
TEST(MapBuilder, ARefineWithAnImplausibleStepScaleIsNotUsable) {
  const Scene a = MakeScene(50, 2.0);
  const MapBuildResult map = BuildMap({a.track}, QuietOptions());
  ASSERT_TRUE(map.summary.IsSolutionUsable());
  const Scene b = MakeScene(51, 2.0, 0.35);
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("first-last");
  o.per_ap_path_loss = false;
  const MapBuildResult r = BuildMap({b.track}, o, PriorMap{&map.map, true});
  EXPECT_FALSE(r.summary.IsSolutionUsable());
  EXPECT_NE(r.summary.message.find("implausible"), std::string::npos) << r.summary.FullReport();
  // A plausible one (0.8 m per metre: 1.25) on the same map is usable.
  const Scene c = MakeScene(52, 2.0, 0.8);
  const MapBuildResult ok = BuildMap({c.track}, o, PriorMap{&map.map, true});
  EXPECT_TRUE(ok.summary.IsSolutionUsable()) << ok.summary.FullReport();
  EXPECT_NEAR(ok.tracks[0].step_scale, 1.25, 0.1);  // measured 1.18 (the prior pulls towards 1)
}

// The refinement's particle starts read the session as `iloc track --method
// particle` does (ParticleInputFromSession: PDR from the first mark, each
// scan's fresh readings), not the track's dead reckoning from the session's
// start and its readings grouped by node: with the same seed, the starts'
// nodes lie on the matcher's own path over that input, with the plan alone
// and with the map's WiFi.
TEST(MapBuilder, ParticleStartsReadTheSessionAsTrackDoes) {
  const Simulation sim = Simulate(MakeScenario("corridor", 7), 7);
  const Session& s = sim.sessions.front();
  ASSERT_FALSE(s.marks.empty());
  LandmarkMap map;
  for (const TrueAp& ap : sim.truth.aps) {
    MapAp m;
    m.id = ap.bssid;
    m.xy_m = {ap.x_m, ap.y_m};
    m.path_loss = {ap.a_dbm, ap.gamma};
    map.aps.push_back(m);
  }
  FloorPlan plan;
  plan.width_m = 80;
  plan.height_m = 40;
  plan.outline = {Polygon{Ring{{-62, -5}, {10, -5}, {10, 29}, {-62, 29}}}};
  const WalkableGrid grid(plan, 0.25, 5.0);
  TrackFromSessionOptions to;
  to.node_every_s = 1.0;
  EXPECT_FALSE(TrackFromSession(s, to).particle_input.has_value());  // off by default
  to.keep_particle_input = true;
  Track t = TrackFromSession(s, to);
  ASSERT_TRUE(t.particle_input.has_value());
  // The track's dead reckoning turned by 0.3 rad about the first mark: the
  // same paths, their heading bias about that dead reckoning 0.3 rad less.
  Track turned = t;
  const Eigen::Rotation2Dd R(0.3);
  const Eigen::Vector2d pivot(s.marks.front().x_m, s.marks.front().y_m);
  for (Eigen::Vector2d& p : turned.dr_path_xy_m) p = pivot + R * (p - pivot);
  for (Eigen::Vector2d& p : turned.dr_xy_m) p = pivot + R * (p - pivot);
  ASSERT_EQ(AddParticleStarts(grid, &map, {}, &t), 2u);
  ASSERT_EQ(AddParticleStarts(grid, &map, {}, &turned), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_NEAR(turned.starts[k].heading_bias_radians, t.starts[k].heading_bias_radians - 0.3, 1e-6)
        << t.starts[k].how;
    EXPECT_LT((turned.starts[k].node_xy_m.back() - t.starts[k].node_xy_m.back()).norm(), 1e-9);
  }
  // What the track command runs.
  PdrOptions po;
  po.heading.source = DefaultHeadingSource(s.imu);
  const MarkedLocation& m0 = s.marks.front();
  const ParticleInput in =
      ParticleInputFromSession(s, RunPdr(s, po, m0.t_ns, m0.x_m, m0.y_m), -80.0);
  ASSERT_FALSE(in.scans.empty());
  const WifiEvidence wifi = WifiEvidenceFromMap(in.scans, map, t.device);
  for (const Track::Start& st : t.starts) {
    const bool with_wifi = st.how == "particles+plan+wifi";
    const MapMatchedPath path = MatchParticles(in.steps, in.start_t_ns, in.start_xy_m,
                                               {&grid, with_wifi ? &wifi : nullptr});
    ASSERT_EQ(st.node_xy_m.size(), t.num_nodes());
    std::size_t compared = 0;
    for (std::size_t n = 0; n < t.num_nodes(); ++n) {
      if (t.node_t_ns[n] <= in.start_t_ns) continue;
      const TimeNs tn = t.node_t_ns[n];
      const std::size_t k =
          std::upper_bound(path.t_ns.begin(), path.t_ns.end(), tn) - path.t_ns.begin();
      Eigen::Vector2d want = path.xy_m.back();  // held after the last step
      if (k < path.t_ns.size()) {
        // As track reports it: from the mark (not the particles' mean
        // start) to the first step.
        const Eigen::Vector2d a = k == 1 ? Eigen::Vector2d(m0.x_m, m0.y_m) : path.xy_m[k - 1];
        const double f = static_cast<double>(tn - path.t_ns[k - 1]) /
                         static_cast<double>(path.t_ns[k] - path.t_ns[k - 1]);
        want = a + f * (path.xy_m[k] - a);
      }
      EXPECT_LT((st.node_xy_m[n] - want).norm(), 1e-6) << st.how << " node " << n;
      ++compared;
    }
    EXPECT_GT(compared, 10u) << st.how;
  }
}

// Global, then local: a walk whose compass is 60 degrees off (beyond the
// dead-reckoning starts' +-30) along the serpentine corridors of the scene
// (walls between the rows), with the floor plan only (its scans read none
// of the map's APs). From the dead reckoning the smoother stays in a wrong
// basin; the particles over the plan find the corridors, their path is a
// further start, and the lowest cost keeps it.
TEST(MapBuilder, ParticleStartsLetTheRefinementLeaveTheWrongBasin) {
  const Scene a = MakeScene(53, 2.0);
  const MapBuildResult map = BuildMap({a.track}, QuietOptions());
  ASSERT_TRUE(map.summary.IsSolutionUsable());
  FloorPlan plan;
  plan.width_m = 30;
  plan.height_m = 20;
  auto box = [](double x0, double y0, double x1, double y1) {
    return Polygon{Ring{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}};
  };
  plan.outline = {box(-1, 1, 31, 19)};
  // Walls between the rows (y = 2, 6, 10, 14, 18), open at alternate ends.
  for (int row = 0; row < 4; ++row) {
    const double y = 4.0 + 4.0 * row;
    plan.obstacles.push_back(row % 2 == 0 ? box(-1, y - 1, 29, y + 1) : box(1, y - 1, 31, y + 1));
  }
  const WalkableGrid grid(plan, 0.25, 5.0);
  Scene b = MakeScene(54, 2.0);
  b.track.readings.clear();
  const Eigen::Rotation2Dd R(60.0 * 3.14159265358979323846 / 180.0);
  const Eigen::Vector2d o0 = b.track.dr_xy_m.front();
  for (Eigen::Vector2d& p : b.track.dr_xy_m) p = o0 + R * (p - o0);
  for (Eigen::Vector2d& p : b.track.dr_path_xy_m) p = o0 + R * (p - o0);
  Track t = b.track;
  ParticleStartOptions ps;
  ps.matcher.heading_bias_sigma_rad = 1.5;  // the compass is known to be unreliable
  ASSERT_EQ(AddParticleStarts(grid, &map.map, ps, &t), 1u);  // no scan: the plan only
  ASSERT_EQ(t.starts.size(), 1u);
  ASSERT_EQ(t.starts[0].node_xy_m.size(), t.num_nodes());
  EXPECT_LT((t.starts[0].node_xy_m.front() - b.truth.front()).norm(), 1e-9);  // the first mark
  MapBuilderOptions o = QuietOptions();
  o.anchors = AnchorPolicy::Parse("first");
  o.per_ap_path_loss = false;
  o.walkable = &grid;
  auto error = [&](const MapBuildResult& r) {
    double e = 0;
    for (std::size_t k = 0; k < b.truth.size(); ++k) {
      e += (r.tracks[0].node_xy_m[k] - b.truth[k]).norm() / b.truth.size();
    }
    return e;
  };
  // The particles found the compass's 60 degrees (their bias, about -60).
  EXPECT_LT(t.starts[0].heading_bias_radians, -0.5);
  const MapBuildResult without = BuildMap({b.track}, o, PriorMap{&map.map, true});
  ASSERT_TRUE(without.summary.fine.IsSolutionUsable());
  const MapBuildResult with = BuildMap({t}, o, PriorMap{&map.map, true});
  ASSERT_TRUE(with.summary.IsSolutionUsable()) << with.summary.FullReport();
  EXPECT_EQ(with.summary.starts_tried, without.summary.starts_tried + 1);
  EXPECT_LT(with.summary.final_cost, without.summary.final_cost);
  EXPECT_EQ(with.summary.start_kept_how, "particles+plan");
  EXPECT_LT(error(with), 1.0) << "with the particle start " << error(with) << " m, without "
                              << error(without) << " m";
  EXPECT_GT(error(without), 3.0) << "without " << error(without) << " m";
  // Kept from the particles' path alone: one solve after the dead
  // reckoning's, and that solution kept.
  o.refine_start_from = "particles+plan";
  const MapBuildResult alone = BuildMap({t}, o, PriorMap{&map.map, true});
  ASSERT_TRUE(alone.summary.IsSolutionUsable()) << alone.summary.FullReport();
  EXPECT_EQ(alone.summary.starts_tried, 2u);
  EXPECT_EQ(alone.summary.start_kept_how, "particles+plan");
  EXPECT_LT(error(alone), 1.0);
  // Kept as it is: the particles' path itself, no local solve; its cost
  // (under this model) is above what the solve from it reaches.
  o.refine_start_from = "particles+plan as is";
  const MapBuildResult as_is = BuildMap({t}, o, PriorMap{&map.map, true});
  ASSERT_TRUE(as_is.summary.IsSolutionUsable()) << as_is.summary.FullReport();
  EXPECT_EQ(as_is.summary.starts_tried, 2u);
  EXPECT_EQ(as_is.summary.start_kept_how, "particles+plan as is");
  // No solve made it: what the summary says of convergence is not the
  // discarded dead reckoning's solve's (here capped at one iteration).
  EXPECT_TRUE(as_is.summary.start_kept_unsolved);
  EXPECT_FALSE(alone.summary.start_kept_unsolved);
  // And it is reported along the start's own path, as `iloc track` reports
  // the particles, not along the dead reckoning bent through its nodes: a
  // path with a pose between each two, 0.25 m aside, is followed there.
  {
    Track dense = t;
    Track::Start& st = dense.starts[0];
    ASSERT_GE(st.path_t_ns.size(), 10u);
    std::vector<TimeNs> pt;
    std::vector<Eigen::Vector2d> pxy;
    for (std::size_t k = 0; k + 1 < st.path_t_ns.size(); ++k) {
      pt.push_back(st.path_t_ns[k]);
      pxy.push_back(st.path_xy_m[k]);
      pt.push_back((st.path_t_ns[k] + st.path_t_ns[k + 1]) / 2);
      pxy.push_back((st.path_xy_m[k] + st.path_xy_m[k + 1]) / 2 + Eigen::Vector2d(0, 0.25));
    }
    st.path_t_ns = pt;
    st.path_xy_m = pxy;
    const MapBuildResult kept = BuildMap({dense}, o, PriorMap{&map.map, true});
    ASSERT_TRUE(kept.summary.start_kept_unsolved);
    for (std::size_t k = 0; k < pt.size(); ++k) {
      EXPECT_LT((kept.tracks[0].PositionAt(pt[k]) - pxy[k]).norm(), 1e-9) << k;
    }
    EXPECT_TRUE(alone.tracks[0].kept_path_t_ns.empty());  // solved: its nodes
  }
  // The walk heard none of the map's APs (no scan here), so there is no
  // start over the plan and the WiFi: asked for, the path over the plan is
  // that path, not the dead reckoning's multi-start.
  o.refine_start_from = "particles+plan+wifi as is";
  const MapBuildResult wifi_as_is = BuildMap({t}, o, PriorMap{&map.map, true});
  ASSERT_TRUE(wifi_as_is.summary.IsSolutionUsable()) << wifi_as_is.summary.FullReport();
  EXPECT_EQ(wifi_as_is.summary.start_kept_how, "particles+plan as is");
  EXPECT_TRUE(wifi_as_is.summary.start_kept_unsolved);
  ASSERT_EQ(wifi_as_is.tracks[0].node_xy_m.size(), as_is.tracks[0].node_xy_m.size());
  for (std::size_t k = 0; k < as_is.tracks[0].node_xy_m.size(); ++k) {
    EXPECT_EQ(wifi_as_is.tracks[0].node_xy_m[k], as_is.tracks[0].node_xy_m[k]) << k;
  }
  o.refine_start_from = "particles+plan+wifi";
  const MapBuildResult wifi_alone = BuildMap({t}, o, PriorMap{&map.map, true});
  ASSERT_TRUE(wifi_alone.summary.IsSolutionUsable()) << wifi_alone.summary.FullReport();
  EXPECT_EQ(wifi_alone.summary.start_kept_how, "particles+plan");
  EXPECT_EQ(wifi_alone.summary.final_cost, alone.summary.final_cost);
  {
    MapBuilderOptions capped = o;
    capped.refine_start_from = "particles+plan as is";
    capped.max_iterations = 1;
    const MapBuildResult one = BuildMap({t}, capped, PriorMap{&map.map, true});
    // The dead reckoning's solve, which it replaced, did stop at the cap.
    EXPECT_EQ(one.summary.fine.termination_type, ceres::NO_CONVERGENCE);
    EXPECT_TRUE(one.summary.start_kept_unsolved);
    EXPECT_TRUE(one.summary.converged);
    for (const std::string& w : one.summary.warnings) {
      EXPECT_EQ(w.find("iteration cap"), std::string::npos) << w;
    }
    capped.refine_start_from = "particles+plan";  // solved: the cap is its own
    const MapBuildResult solved = BuildMap({t}, capped, PriorMap{&map.map, true});
    EXPECT_FALSE(solved.summary.start_kept_unsolved);
    EXPECT_FALSE(solved.summary.converged);
  }
  ASSERT_EQ(as_is.tracks[0].node_xy_m.size(), t.starts[0].node_xy_m.size());
  for (std::size_t k = 0; k < t.starts[0].node_xy_m.size(); ++k) {
    EXPECT_EQ(as_is.tracks[0].node_xy_m[k], t.starts[0].node_xy_m[k]) << k;
  }
  EXPECT_GT(as_is.summary.final_cost, alone.summary.final_cost);
  EXPECT_NEAR(as_is.tracks[0].heading_bias_radians, t.starts[0].heading_bias_radians, 1e-12);
  o.refine_start_from = "particles+plan as it was";
  EXPECT_THROW(BuildMap({t}, o, PriorMap{&map.map, true}), std::invalid_argument);
  o.refine_start_from = "particles+plan";
  // Without that start (no particles run), the lowest cost of the others.
  const MapBuildResult none = BuildMap({b.track}, o, PriorMap{&map.map, true});
  EXPECT_EQ(none.summary.starts_tried, without.summary.starts_tried);
  EXPECT_EQ(none.summary.final_cost, without.summary.final_cost);
}

// A solve that stops at the iteration cap says so (converged false, a
// warning); one that converges does not.
TEST(MapBuilder, TheIterationCapIsAWarning) {
  const Scene sc = MakeScene(49, 2.0);
  MapBuilderOptions o = QuietOptions();
  o.multi_start = MapBuilderOptions::MultiStart::kOff;  // one start: its single stage's two steps
  const MapBuildResult full = BuildMap({sc.track}, o);
  ASSERT_TRUE(full.summary.IsSolutionUsable()) << full.summary.FullReport();
  EXPECT_TRUE(full.summary.converged);
  for (const std::string& w : full.summary.warnings)
    EXPECT_EQ(w.find("iteration cap"), std::string::npos) << w;
  o.max_iterations = 2;
  const MapBuildResult capped = BuildMap({sc.track}, o);
  EXPECT_FALSE(capped.summary.converged);
  EXPECT_TRUE(std::any_of(
      capped.summary.warnings.begin(), capped.summary.warnings.end(),
      [](const std::string& w) { return w.find("iteration cap (2)") != std::string::npos; }))
      << capped.summary.FullReport();
  // With how much it was still falling: two steps from the start fall far.
  for (const std::string& w : capped.summary.warnings) {
    const std::size_t at = w.find("over its last 2 steps its lowest cost fell by ");
    if (w.find("iteration cap") == std::string::npos) continue;
    ASSERT_NE(at, std::string::npos) << w;
    EXPECT_GT(std::stod(w.substr(at + 46)), 1.0) << w;
  }
  // Its count is the steps taken, as the cap counts them: Ceres' iteration
  // 0 (the start's evaluation) is not one.
  EXPECT_EQ(capped.summary.iterations(), 2u);
  EXPECT_EQ(capped.summary.fine.iterations.size(), 3u);
  EXPECT_NE(capped.summary.BriefReport().find(" in 2 iterations"), std::string::npos)
      << capped.summary.BriefReport();
  EXPECT_EQ(full.summary.iterations() + 1, full.summary.fine.iterations.size());
  // summary.json's library part says the same.
  const nlohmann::json j = nlohmann::json::parse(BuildSummaryJson(capped));
  EXPECT_EQ(j["iterations"].get<std::size_t>(), 2u);
  EXPECT_FALSE(j["converged"].get<bool>());
  EXPECT_EQ(j["aps"].get<std::size_t>(), capped.map.aps.size());
  EXPECT_EQ(j["per_session"].size(), capped.tracks.size());
  EXPECT_EQ(j["usable"].get<bool>(), capped.summary.IsSolutionUsable());
  EXPECT_EQ(j["warnings"].size(), capped.summary.warnings.size());
}

// thesis-sim's one walk for `seed`, and options that anchor it at its first
// mark alone (single-threaded: the same answer every run).
Track ThesisSimWalk(std::uint64_t seed) {
  const Simulation sim = Simulate(MakeScenario("thesis-sim", seed), seed);
  EXPECT_EQ(sim.sessions.size(), 1u);
  return TrackFromSession(sim.sessions.front(), TrackFromSessionOptions());
}

MapBuilderOptions FirstMarkOnly() {
  MapBuilderOptions o;
  o.threads = 1;
  o.anchors = AnchorPolicy::Parse("first");
  return o;
}

// A joint solve from trilaterated starts can converge in another basin: on
// thesis-sim seed 4 an AP ends metres from where its readings put it, the
// walk bent to fit. Each AP searched for over the region its readings
// cover, with everything else held, is moved, and the solve from there
// converges at a lower cost, which is kept; the APs are nearer the truth.
// Where every AP already sits in its basin nothing moves and the answer is
// the same.
TEST(MapBuilder, ReseedingLeavesTheBasinAJointSolveSettledIn) {
  const Simulation sim = Simulate(MakeScenario("thesis-sim", 4), 4);
  const Track t = ThesisSimWalk(4);
  MapBuilderOptions o = FirstMarkOnly();
  o.multi_start = MapBuilderOptions::MultiStart::kOff;  // the one start re-seeded or not
  o.reseed_rounds = 0;
  const MapBuildResult off = BuildMap({t}, o);
  o.reseed_rounds = 2;
  const MapBuildResult on = BuildMap({t}, o);
  ASSERT_TRUE(off.summary.IsSolutionUsable()) << off.summary.FullReport();
  ASSERT_TRUE(on.summary.IsSolutionUsable()) << on.summary.FullReport();
  ASSERT_TRUE(off.summary.converged);
  EXPECT_EQ(off.summary.aps_reseeded, 0u);
  EXPECT_EQ(off.summary.reseed_solves, 0u);
  EXPECT_GT(on.summary.aps_reseeded, 0u);
  EXPECT_GE(on.summary.reseed_solves, 1u);
  EXPECT_LT(on.summary.final_cost, off.summary.final_cost - 10.0)
      << off.summary.final_cost << " -> " << on.summary.final_cost;
  EXPECT_TRUE(on.summary.converged);
  // One trace: the kept solve's iterations follow the first's, and the APs'
  // recorded paths keep step with them (convergence.csv).
  EXPECT_GT(on.summary.fine.iterations.size(), off.summary.fine.iterations.size());
  EXPECT_EQ(on.convergence.ap_xy_m.size(), on.summary.fine.iterations.size());
  EXPECT_EQ(on.convergence.cost.size(), on.summary.fine.iterations.size());
  EXPECT_EQ(off.convergence.ap_xy_m.size(), off.summary.fine.iterations.size());
  auto ap_error = [&](const MapBuildResult& r) {
    double sum = 0;
    std::size_t n = 0;
    for (const TrueAp& ap : sim.truth.aps) {
      for (const MapAp& m : r.map.aps) {
        if (m.id != ap.bssid) continue;
        sum += (m.xy_m - Eigen::Vector2d(ap.x_m, ap.y_m)).norm();
        ++n;
      }
    }
    EXPECT_EQ(n, sim.truth.aps.size());
    return sum / static_cast<double>(std::max<std::size_t>(1, n));
  };
  EXPECT_LT(ap_error(on), 0.8 * ap_error(off)) << ap_error(off) << " -> " << ap_error(on);

  const Scene sc = MakeScene(49, 2.0);
  MapBuilderOptions q = QuietOptions();
  q.multi_start = MapBuilderOptions::MultiStart::kOff;
  q.reseed_rounds = 0;
  const MapBuildResult plain = BuildMap({sc.track}, q);
  q.reseed_rounds = 2;
  const MapBuildResult again = BuildMap({sc.track}, q);
  EXPECT_EQ(again.summary.aps_reseeded, 0u);
  EXPECT_EQ(again.summary.reseed_solves, 0u);  // no round tried, none rejected
  EXPECT_EQ(again.summary.final_cost, plain.summary.final_cost);
  ASSERT_EQ(again.map.aps.size(), plain.map.aps.size());
  for (std::size_t i = 0; i < plain.map.aps.size(); ++i) {
    EXPECT_EQ(again.map.aps[i].xy_m, plain.map.aps[i].xy_m) << plain.map.aps[i].id;
  }
}

// Two starts, the lower cost kept: on thesis-sim seed 5 the solve from the
// trilaterated APs settles in a basin the coarse stage avoids; with both
// starts the build keeps the coarse one's solution, whichever runs first,
// and reports it. Where both reach the same cost the first is kept.
TEST(MapBuilder, TwoStartsKeepTheLowerCost) {
  const Track t = ThesisSimWalk(5);
  MapBuilderOptions o = FirstMarkOnly();
  o.reseed_rounds = 0;
  o.multi_start = MapBuilderOptions::MultiStart::kOff;
  const MapBuildResult plain = BuildMap({t}, o);
  o.coarse_to_fine = true;
  const MapBuildResult coarse = BuildMap({t}, o);
  o.coarse_to_fine = false;
  o.multi_start = MapBuilderOptions::MultiStart::kOn;
  const MapBuildResult both = BuildMap({t}, o);
  o.coarse_to_fine = true;
  const MapBuildResult both_coarse_first = BuildMap({t}, o);
  for (const MapBuildResult* r : {&plain, &coarse, &both, &both_coarse_first}) {
    ASSERT_TRUE(r->summary.IsSolutionUsable()) << r->summary.FullReport();
  }
  // The basin: the coarse start ends clearly lower.
  ASSERT_LT(coarse.summary.final_cost, plain.summary.final_cost - 10.0)
      << plain.summary.final_cost << " vs " << coarse.summary.final_cost;
  EXPECT_EQ(plain.summary.starts_tried, 0u);
  for (const MapBuildResult* r : {&both, &both_coarse_first}) {
    EXPECT_EQ(r->summary.starts_tried, 2u);
    EXPECT_EQ(r->summary.start_kept_how, "coarse-to-fine");
    EXPECT_NEAR(r->summary.final_cost, coarse.summary.final_cost, 1e-6 * coarse.summary.final_cost);
    // The kept start's own stages and trace.
    EXPECT_FALSE(r->summary.coarse.iterations.empty());
    EXPECT_EQ(r->convergence.cost.size(), r->summary.fine.iterations.size());
    EXPECT_EQ(r->convergence.ap_xy_m.size(), r->summary.fine.iterations.size());
    ASSERT_EQ(r->map.aps.size(), coarse.map.aps.size());
    for (std::size_t i = 0; i < coarse.map.aps.size(); ++i) {
      EXPECT_LT((r->map.aps[i].xy_m - coarse.map.aps[i].xy_m).norm(), 1e-3) << coarse.map.aps[i].id;
    }
  }
  // Auto (the default): this walk, anchored at its first mark alone, gets
  // both starts, each re-seeded; held at every mark it gets one, as it is.
  MapBuilderOptions a = FirstMarkOnly();
  const MapBuildResult first_only = BuildMap({t}, a);
  EXPECT_EQ(first_only.summary.starts_tried, 2u);
  EXPECT_GE(first_only.summary.reseed_solves, 1u);
  EXPECT_LE(first_only.summary.final_cost, coarse.summary.final_cost * (1.0 + 1e-6));
  a.anchors = AnchorPolicy::Parse("all");
  const MapBuildResult every = BuildMap({t}, a);
  a.multi_start = MapBuilderOptions::MultiStart::kOff;
  a.reseed_rounds = 0;
  const MapBuildResult every_one = BuildMap({t}, a);
  EXPECT_EQ(every.summary.starts_tried, 0u);
  EXPECT_EQ(every.summary.reseed_solves, 0u);
  EXPECT_EQ(every.summary.final_cost, every_one.summary.final_cost);
  EXPECT_EQ(both.summary.start_kept, 1u);               // the second start
  EXPECT_EQ(both_coarse_first.summary.start_kept, 0u);  // the first
  // The kept start's own counts: the coarse start's, as run alone.
  EXPECT_EQ(both.summary.iterations(), coarse.summary.iterations());
  EXPECT_EQ(both_coarse_first.summary.iterations(), coarse.summary.iterations());

  // A problem with one basin: both starts end at the same cost, and the
  // first is kept (the same map as one start alone).
  const Scene sc = MakeScene(33, 2.0);
  MapBuilderOptions q = QuietOptions();
  q.multi_start = MapBuilderOptions::MultiStart::kOff;
  q.reseed_rounds = 0;  // the starts alone
  const MapBuildResult one = BuildMap({sc.track}, q);
  q.multi_start = MapBuilderOptions::MultiStart::kOn;
  const MapBuildResult two = BuildMap({sc.track}, q);
  ASSERT_TRUE(two.summary.IsSolutionUsable()) << two.summary.FullReport();
  EXPECT_EQ(two.summary.starts_tried, 2u);
  EXPECT_EQ(two.summary.start_kept, 0u);
  EXPECT_EQ(two.summary.start_kept_how, "trilaterated");
  EXPECT_EQ(two.summary.final_cost, one.summary.final_cost);
  // The first's stages and trace restored: one stage, its iterations.
  EXPECT_TRUE(two.summary.coarse.iterations.empty());
  EXPECT_EQ(two.summary.iterations(), one.summary.iterations());
  EXPECT_EQ(two.convergence.cost.size(), two.summary.fine.iterations.size());
  EXPECT_EQ(two.convergence.cost, one.convergence.cost);
  ASSERT_EQ(two.map.aps.size(), one.map.aps.size());
  for (std::size_t i = 0; i < one.map.aps.size(); ++i) {
    EXPECT_EQ(two.map.aps[i].xy_m, one.map.aps[i].xy_m) << one.map.aps[i].id;
  }
}

// Loose sigmas and held path loss first, then the model: the same answer
// as one stage on a problem that does not need it, reported as two stages.
TEST(MapBuilder, CoarseToFineReachesTheSameSolution) {
  const Scene sc = MakeScene(33, 2.0);
  MapBuilderOptions o = QuietOptions();
  o.multi_start = MapBuilderOptions::MultiStart::kOff;  // each schedule alone
  const MapBuildResult one = BuildMap({sc.track}, o);
  o.coarse_to_fine = true;
  const MapBuildResult two = BuildMap({sc.track}, o);
  ASSERT_TRUE(two.summary.IsSolutionUsable()) << two.summary.FullReport();
  EXPECT_FALSE(two.summary.coarse.iterations.empty());
  EXPECT_TRUE(one.summary.coarse.iterations.empty());
  ASSERT_EQ(one.map.aps.size(), two.map.aps.size());
  for (std::size_t i = 0; i < one.map.aps.size(); ++i) {
    EXPECT_LT((one.map.aps[i].xy_m - two.map.aps[i].xy_m).norm(), 0.05) << one.map.aps[i].id;
  }
  EXPECT_NEAR(one.summary.final_cost, two.summary.final_cost, 1e-3 * one.summary.final_cost);
}

TEST(MapBuilder, RangesWithACalibration) {
  // Ranges read 5 % long plus 0.3 m: scale and offset are recovered.
  Scene sc = MakeScene(19, 0.1, 1.0, 1000, false, MeasurementKind::kRange);
  for (TrackReading& r : sc.track.readings) r.value = 1.05 * r.value + 0.3;
  sc.track.known_start_xy_m = sc.truth.front();
  sc.track.known_start_heading = true;
  MapBuilderOptions o = QuietOptions();
  o.range_sigma_m = 0.1;
  o.estimate_range_calibration = true;
  const MapBuildResult r = BuildMap({sc.track}, o);
  ASSERT_TRUE(r.summary.IsSolutionUsable()) << r.summary.FullReport();
  EXPECT_NEAR(r.map.range_scale, 1.05, 0.01);
  EXPECT_NEAR(r.map.range_offset_m, 0.3, 0.1);
  for (const SceneAp& ap : sc.aps) EXPECT_LT((r.map.Find(ap.id)->xy_m - ap.xy).norm(), 0.3);
}

// Invalid settings are refused, naming the field (issue 17:
// ParticleStartOptions had no IsValid).
TEST(MapBuilder, InvalidParticleStartOptionsAreRefusedNamingTheField) {
  std::string error;
  EXPECT_TRUE(ParticleStartOptions().IsValid(&error)) << error;
  ParticleStartOptions o;
  o.matcher.particles = 1;
  EXPECT_TRUE(testing::Refuses(o, "ParticleStartOptions: matcher: ", "particles"));
  o = {};
  o.with_wifi = false;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  // AddParticleStarts refuses them.
  FloorPlan plan;
  plan.width_m = 32;
  plan.height_m = 22;
  plan.outline = {Polygon{Ring{{-1, -1}, {31, -1}, {31, 21}, {-1, 21}}}};
  const WalkableGrid grid(plan, 0.5, 5.0);
  const Track walk = MakeScene(55, 2.0).track;
  Track t = walk;
  ASSERT_EQ(AddParticleStarts(grid, nullptr, o, &t), 1u);  // the plan only
  t = walk;
  o.matcher.walkable_sigma_m = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(AddParticleStarts(grid, nullptr, o, &t), std::invalid_argument);
  EXPECT_TRUE(t.starts.empty());
  // Up front, also for a track it would add nothing to (no mark).
  Track unmarked = walk;
  unmarked.marks.clear();
  EXPECT_THROW(AddParticleStarts(grid, nullptr, o, &unmarked), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17:
// MapChangeOptions had no IsValid; AddChangeEvidence checked part of it).
TEST(MapChanges, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(MapChangeOptions().IsValid(&error)) << error;
  const char* name = "MapChangeOptions";
  MapChangeOptions o;
  o.min_move_m = -1;
  EXPECT_TRUE(Refuses(o, name, "min_move_m"));
  o = {};
  o.min_mahalanobis2 = std::nan("");
  EXPECT_TRUE(Refuses(o, name, "min_mahalanobis2"));
  o = {};
  o.near_radius_m = 0;
  EXPECT_TRUE(Refuses(o, name, "near_radius_m"));
  o = {};
  o.gone_walked_near_m = -10;
  EXPECT_TRUE(Refuses(o, name, "gone_walked_near_m"));
  o = {};
  o.confirm_block_s = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(Refuses(o, name, "confirm_block_s"));
  o = {};
  o.confirm_z = 0;
  EXPECT_TRUE(Refuses(o, name, "confirm_z"));
  o = {};
  o.confirm_min_blocks = 0;
  EXPECT_TRUE(Refuses(o, name, "confirm_min_blocks"));
  o = {};
  o.min_move_m = 0;  // every significant displacement is a move
  o.min_mahalanobis2 = 0;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  // CompareMaps, AddChangeEvidence and WriteMapChanges refuse them.
  const LandmarkMap empty;
  MapChanges c = CompareMaps(empty, empty);
  o = {};
  o.min_move_m = std::nan("");
  EXPECT_THROW(CompareMaps(empty, empty, o), std::invalid_argument);
  EXPECT_THROW(AddChangeEvidence({}, {}, empty, o, &c), std::invalid_argument);
  testing::TempDir dir("changes_invalid");
  WriteMapChanges(dir.File("ok.json"), c, "prev/map.json", MapChangeOptions());
  EXPECT_THROW(WriteMapChanges(dir.File("bad.json"), c, "prev/map.json", o), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir.File("bad.json")));
}

TEST(MapBuilder, RejectsInvalidOptionsAndTracks) {
  MapBuilderOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error));
  o.rssi_sigma_db = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("rssi_sigma_db"), std::string::npos);
  o.rssi_sigma_db = 1000;  // the WiFi ignored: refine's largest candidate
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.rssi_sigma_db = 0.1;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.rssi_sigma_db = 0.09;
  EXPECT_FALSE(o.IsValid(&error));
  o.rssi_sigma_db = 5000;  // beyond what a map file may record for refine
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("[0.1, 1000]"), std::string::npos) << error;
  o = MapBuilderOptions();
  o.initial_path_loss.gamma = 0.5 * o.gamma_min;  // would start outside its own prior's range
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("initial_path_loss.gamma"), std::string::npos) << error;
  o = MapBuilderOptions();
  o.gamma_max = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(o.IsValid(&error));
  for (double tolerance : {0.0, 1.0, std::nan("")}) {
    o = MapBuilderOptions();
    o.function_tolerance = tolerance;
    EXPECT_FALSE(o.IsValid(&error)) << tolerance;
    EXPECT_NE(error.find("function_tolerance"), std::string::npos) << error;
  }
  o = MapBuilderOptions();
  o.reseed_rounds = -2;  // -1 is auto
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("reseed_rounds"), std::string::npos) << error;
  for (double gain : {-1.0, std::nan("")}) {
    o = MapBuilderOptions();
    o.reseed_min_gain = gain;
    EXPECT_FALSE(o.IsValid(&error)) << gain;
    EXPECT_NE(error.find("reseed_min_gain"), std::string::npos) << error;
  }
  EXPECT_THROW(BuildMap({}, MapBuilderOptions()), std::invalid_argument);
  // The other option structs a library caller can set say what is wrong too.
  PriorMap prior;
  EXPECT_TRUE(prior.IsValid(&error));
  prior.covariance_scale = 0;
  EXPECT_FALSE(prior.IsValid(&error));
  EXPECT_NE(error.find("covariance_scale"), std::string::npos);
  {
    const Scene first = MakeScene(20, 2.0);
    const MapBuildResult m = BuildMap({first.track}, QuietOptions());
    prior.map = &m.map;
    prior.loss_scale = 1;
    try {
      BuildMap({first.track}, QuietOptions(), prior);
      ADD_FAILURE() << "a zero covariance scale was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("covariance_scale"), std::string::npos) << e.what();
    }
  }
  TrackFromSessionOptions ts;
  EXPECT_TRUE(ts.IsValid(&error));
  ts.step_length_sigma_m = std::nan("");
  EXPECT_FALSE(ts.IsValid(&error));
  EXPECT_NE(error.find("step_length_sigma_m"), std::string::npos);
  TrackFromPlazaOptions tp;
  EXPECT_TRUE(tp.IsValid(&error));
  tp.min_sigma_m = 0;
  EXPECT_FALSE(tp.IsValid(&error));
  EXPECT_THROW(TrackFromPlaza(PlazaData{{1.0}, {0.5}, {0.0}, {}, 0, {}, {}}, "p", tp),
               std::invalid_argument);
  FingerprintTableOptions fo;
  EXPECT_TRUE(fo.IsValid(&error));
  fo.grid_m = 0;
  EXPECT_FALSE(fo.IsValid(&error));
  EXPECT_THROW(MakeFingerprintTable(MapBuildResult(), {}, fo), std::invalid_argument);
  // The size build-map checks before it solves: (10 + 2 x 5) / 1 cells a side, 3 APs.
  FingerprintTableOptions one_m;
  one_m.grid_m = 1;
  EXPECT_DOUBLE_EQ(FingerprintGridValues({0, 0}, {10, 10}, 3, one_m), 20.0 * 20.0 * 3.0);
  // A walk over 10 km at 1 m cells would be 1e8 cells times every AP.
  MapBuildResult wide;
  wide.map.aps.resize(1);
  wide.map.aps[0].id = "a";
  wide.tracks.resize(1);
  wide.tracks[0].node_xy_m = {{0, 0}, {1e4, 1e4}};
  fo.grid_m = 1;
  try {
    MakeFingerprintTable(wide, {}, fo);
    ADD_FAILURE() << "a 1e8-cell radio map was attempted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("coarser grid"), std::string::npos) << e.what();
  }
  Scene sc = MakeScene(20, 2.0);
  sc.track.readings[5].value = std::nan("");
  try {
    BuildMap({sc.track}, QuietOptions());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
  }
  EXPECT_THROW(AnchorPolicy::Parse("every:0"), std::invalid_argument);
  EXPECT_THROW(AnchorPolicy::Parse("some"), std::invalid_argument);
  EXPECT_TRUE(AnchorPolicy::Parse("every:3").IsAnchor(6, 10));
  EXPECT_FALSE(AnchorPolicy::Parse("every:3").IsAnchor(7, 10));
}

// Session -> track: nodes strictly in time, every mark on the node at its
// time (two marks at one time share it), and each odometry covariance at
// least the floor, growing with the steps between its nodes.
TEST(TrackFromSession, NodesAtMarksAndCovariancesFromTheSteps) {
  Session s =
      ReadSession(std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl");
  ASSERT_GE(s.marks.size(), 3u);
  MarkedLocation twin = s.marks[1];
  twin.x_m += 0.5;  // marked twice at one time
  s.marks.insert(s.marks.begin() + 2, twin);
  TrackFromSessionOptions o;
  const Track t = TrackFromSession(s, o);
  for (std::size_t k = 1; k < t.node_t_ns.size(); ++k)
    ASSERT_LT(t.node_t_ns[k - 1], t.node_t_ns[k]);
  ASSERT_EQ(t.marks.size(), s.marks.size());
  for (std::size_t i = 0; i < s.marks.size(); ++i) {
    EXPECT_EQ(t.node_t_ns[static_cast<std::size_t>(t.marks[i].node)], s.marks[i].t_ns) << i;
  }
  EXPECT_EQ(t.marks[1].node, t.marks[2].node);
  ASSERT_EQ(t.delta_covariance_m2.size(), t.node_t_ns.size() - 1);
  const double floor = o.min_sigma_m * o.min_sigma_m;
  double longest = 0, longest_trace = 0, shortest = 1e9, shortest_trace = 0;
  for (std::size_t k = 0; k + 1 < t.node_t_ns.size(); ++k) {
    const Eigen::Matrix2d& c = t.delta_covariance_m2[k];
    EXPECT_GE(c.trace(), 2 * floor - 1e-12);
    EXPECT_GT(c.determinant(), 0);
    const double walked = (t.dr_xy_m[k + 1] - t.dr_xy_m[k]).norm();
    if (walked > longest) std::tie(longest, longest_trace) = std::make_pair(walked, c.trace());
    if (walked < shortest) std::tie(shortest, shortest_trace) = std::make_pair(walked, c.trace());
  }
  EXPECT_GT(longest, shortest);
  EXPECT_GT(longest_trace, shortest_trace);
  // Marked at one time but 2 m apart: one mark is wrong, and it is said.
  s.marks[2].x_m += 1.5;
  try {
    TrackFromSession(s, o);
    ADD_FAILURE() << "contradictory marks accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("marks 1 and 2 are at one time"), std::string::npos)
        << e.what();
  }
}

// The odometry's heading error as the session measures it (the EKF's
// EstimateHeadingError): each displacement's covariance is the floor, the
// steps' own noise (step length, the measured floor on the heading) and
// the measured Gauss-Markov error, sigma^2 exp(-|s_i - s_j| / length)
// between its steps i, j (s the distance walked), recomputed here from the
// PDR steps; off, every step's heading sigma alone.
TEST(TrackFromSession, TheMeasuredHeadingErrorIsCorrelatedWithinADisplacement) {
  const Session s =
      ReadSession(std::string(ILOC_TEST_DATA_DIR) + "/corridor/corridor-walker-1.session.jsonl");
  TrackFromSessionOptions o;
  ASSERT_TRUE(o.measure_heading_error);
  const Track t = TrackFromSession(s, o);
  PdrOptions po = o.pdr;
  po.heading.source = DefaultHeadingSource(s.imu);
  ASSERT_NE(po.heading.source, HeadingSource::kGyro);
  const PdrTrajectory pdr = RunPdr(s, po, s.StartTime(), 0.0, 0.0);
  const HeadingErrorEstimate he = EstimateHeadingError(s.imu, pdr, o.heading_error);
  ASSERT_TRUE(he.valid);
  EXPECT_EQ(t.heading_error_from, "measured");
  EXPECT_EQ(t.heading_error_sigma_rad, he.sigma_rad);
  EXPECT_EQ(t.heading_error_length_m, he.length_m);
  auto white = [](const PdrStep& st, double sl, double sh) {
    Eigen::Matrix2d j;
    j << std::cos(st.yaw_radians), -st.length_m * std::sin(st.yaw_radians),
        std::sin(st.yaw_radians), st.length_m * std::cos(st.yaw_radians);
    return Eigen::Matrix2d(j * Eigen::Vector2d(sl * sl, sh * sh).asDiagonal() * j.transpose());
  };
  std::size_t step = 0, correlated = 0;
  while (step < pdr.steps.size() && pdr.steps[step].t_ns <= t.node_t_ns.front()) ++step;
  for (std::size_t k = 0; k + 1 < t.node_t_ns.size(); ++k) {
    Eigen::Matrix2d want = o.min_sigma_m * o.min_sigma_m * Eigen::Matrix2d::Identity();
    std::vector<const PdrStep*> in;
    for (; step < pdr.steps.size() && pdr.steps[step].t_ns <= t.node_t_ns[k + 1]; ++step) {
      in.push_back(&pdr.steps[step]);
      want += white(pdr.steps[step], o.step_length_sigma_m, o.measured_heading_floor_radians);
    }
    double si = 0;
    for (const PdrStep* a : in) {
      si += a->length_m;
      double sj = 0;
      for (const PdrStep* b : in) {
        sj += b->length_m;
        const Eigen::Vector2d ja =
            a->length_m * Eigen::Vector2d(-std::sin(a->yaw_radians), std::cos(a->yaw_radians));
        const Eigen::Vector2d jb =
            b->length_m * Eigen::Vector2d(-std::sin(b->yaw_radians), std::cos(b->yaw_radians));
        want += he.sigma_rad * he.sigma_rad * std::exp(-std::abs(si - sj) / he.length_m) * ja *
                jb.transpose();
      }
    }
    correlated += in.size() >= 2;
    EXPECT_LT((t.delta_covariance_m2[k] - want).cwiseAbs().maxCoeff(), 1e-9 * want.norm()) << k;
  }
  EXPECT_GT(correlated, 5u);
  // Off: the per-step heading sigma, independent, for every session.
  o.measure_heading_error = false;
  const Track off = TrackFromSession(s, o);
  EXPECT_EQ(off.heading_error_from, "off");
  EXPECT_EQ(off.heading_error_sigma_rad, 0.0);
  ASSERT_EQ(off.delta_covariance_m2.size(), t.delta_covariance_m2.size());
  double apart = 0;
  for (std::size_t k = 0; k < t.delta_covariance_m2.size(); ++k) {
    apart = std::max(apart, (off.delta_covariance_m2[k] - t.delta_covariance_m2[k]).norm());
  }
  EXPECT_GT(apart, 1e-3);
  // Without a gyroscope nothing measures it: the per-step sigma, as off.
  o.measure_heading_error = true;
  Session no_gyro = s;
  for (ImuSample& x : no_gyro.imu) x.fields &= static_cast<std::uint8_t>(~kImuGyro);
  o.measure_heading_error = false;
  const Track off_no_gyro = TrackFromSession(no_gyro, o);
  o.measure_heading_error = true;
  const Track unmeasured = TrackFromSession(no_gyro, o);
  EXPECT_EQ(unmeasured.heading_error_from, "not measured");
  EXPECT_EQ(unmeasured.heading_sigma_per_step_rad, o.heading_sigma_radians);
  EXPECT_EQ(t.heading_sigma_per_step_rad, o.measured_heading_floor_radians);
  ASSERT_EQ(unmeasured.delta_covariance_m2.size(), off_no_gyro.delta_covariance_m2.size());
  for (std::size_t k = 0; k < unmeasured.delta_covariance_m2.size(); ++k) {
    EXPECT_EQ(unmeasured.delta_covariance_m2[k], off_no_gyro.delta_covariance_m2[k]) << k;
  }
  o.measured_heading_floor_radians = 0;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("measured_heading_floor_radians"), std::string::npos) << error;
}

// Plaza: each odometry row adds its along-track (distance sigma) and
// cross-track (heading sigma x length) variance; hand-computed on a straight
// drive along x.
TEST(TrackFromPlaza, OdometryCovarianceIsTheRowsNoise) {
  PlazaData d;
  for (int k = 1; k <= 10; ++k) {
    d.odo_t_s.push_back(k);
    d.odo_distance_m.push_back(0.5);
    d.odo_dtheta_rad.push_back(0.0);
  }
  d.ranges = {{0.5, 1, 3.0}, {4.0, 1, 4.0}, {10.0, 1, 5.0}};
  TrackFromPlazaOptions o;
  const Track t = TrackFromPlaza(d, "p", o);
  ASSERT_EQ(t.node_t_ns.size(), 4u);  // the start, then the three range times
  ASSERT_EQ(t.delta_covariance_m2.size(), 3u);
  const double along = o.distance_sigma_m + o.distance_sigma_fraction * 0.5;
  const double cross = 0.5 * (o.heading_sigma_per_m * 0.5 + 1e-4);
  const double floor = o.min_sigma_m * o.min_sigma_m;
  // Each row counts in the interval it ends in: rows end at 1, 2, ..., 10 s,
  // the nodes are at 0 (the start), 0.5, 4 and 10 s.
  const int rows[] = {0, 4, 6};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Matrix2d& c = t.delta_covariance_m2[static_cast<std::size_t>(k)];
    EXPECT_NEAR(c(0, 0), floor + rows[k] * along * along, 1e-12) << k;
    EXPECT_NEAR(c(1, 1), floor + rows[k] * cross * cross, 1e-12) << k;
    EXPECT_NEAR(c(0, 1), 0, 1e-12) << k;
  }
  EXPECT_NEAR(t.dr_xy_m.back().x(), 5.0, 1e-9);
  EXPECT_EQ(t.readings.size(), 3u);
}

// A radio map's AP ids are keyed as sessions key them; two spellings of one
// MAC are one id twice, refused by name.
TEST(RadioMapFile, KeysMacsAsSessionsDoAndRefusesOneTwice) {
  testing::TempDir dir("radiomap_ids");
  RadioDataset t;
  t.name = "t";
  t.ap_ids = {"AA-BB-CC-00-11-22", "ap-lobby"};
  t.ap_xy = {std::nullopt, std::nullopt};
  WriteRadioMapFile(dir.File("r.json"), t);
  const RadioDataset back = ReadRadioMapFile(dir.File("r.json"));
  ASSERT_EQ(back.ap_ids.size(), 2u);
  EXPECT_EQ(back.ap_ids[0], "aa:bb:cc:00:11:22");
  EXPECT_EQ(back.ap_ids[1], "ap-lobby");
  t.ap_ids = {"AA:BB:CC:00:11:22", "aa:bb:cc:00:11:22"};
  WriteRadioMapFile(dir.File("twice.json"), t);
  try {
    ReadRadioMapFile(dir.File("twice.json"));
    ADD_FAILURE() << "one MAC twice was read";
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("appears twice"), std::string::npos) << e.what();
  }
}

TEST(MapBuilder, MapFileRoundTripKeepsEverything) {
  const Scene sc = MakeScene(21, 2.0);
  MapBuildResult r = BuildMap({sc.track}, QuietOptions());
  r.map.refine_rssi_sigma_db = 16;
  r.map.refine_start = "particles+plan";
  r.map.refine_heading_drift_rad_per_sqrt_m = 6.0 * kPi / 180;
  r.map.ekf_grid_rssi_sigma_db = 12;
  r.map.ekf_grid_with_plan = true;
  r.map.floor = "F7";
  r.map.building = "site2";
  testing::TempDir dir("map");
  WriteLandmarkMap(dir.File("map.json"), r.map);
  const LandmarkMap back = ReadLandmarkMap(dir.File("map.json"));
  EXPECT_EQ(back.floor, "F7");
  EXPECT_EQ(back.building, "site2");
  // Without a plan the dead reckoning kept as it is is the one start.
  r.map.refine_start = LandmarkMap::kRefineDeadReckoningAsIs;
  WriteLandmarkMap(dir.File("dr.json"), r.map);
  EXPECT_EQ(ReadLandmarkMap(dir.File("dr.json")).refine_start, "dead-reckoning as is");
  EXPECT_FALSE(ReadLandmarkMap(dir.File("dr.json")).RefineChosenWithPlan());
  EXPECT_EQ(back.ekf_grid_rssi_sigma_db, 12.0);
  EXPECT_TRUE(back.ekf_grid_with_plan);
  EXPECT_EQ(back.refine_rssi_sigma_db, 16.0);
  EXPECT_EQ(back.refine_start, "particles+plan");
  EXPECT_NEAR(back.refine_heading_drift_rad_per_sqrt_m, 6.0 * kPi / 180, 1e-15);
  ASSERT_EQ(back.aps.size(), r.map.aps.size());
  for (std::size_t i = 0; i < back.aps.size(); ++i) {
    EXPECT_EQ(back.aps[i].id, r.map.aps[i].id);
    EXPECT_NEAR((back.aps[i].xy_m - r.map.aps[i].xy_m).norm(), 0, 1e-9);
    EXPECT_NEAR((back.aps[i].covariance_m2 - r.map.aps[i].covariance_m2).norm(), 0, 1e-9);
    EXPECT_NEAR(back.aps[i].path_loss.gamma, r.map.aps[i].path_loss.gamma, 1e-12);
    EXPECT_EQ(back.aps[i].sessions, r.map.aps[i].sessions);
  }
  EXPECT_EQ(back.device_offsets_db, r.map.device_offsets_db);
  ASSERT_EQ(back.joint_covariance_m2.rows(), 2 * static_cast<Eigen::Index>(r.map.aps.size()));
  EXPECT_NEAR((back.joint_covariance_m2 - r.map.joint_covariance_m2).norm(), 0, 1e-9);
  // The EKF's view keeps the joint covariance.
  EXPECT_NEAR((ToSlamMap(back).covariance - r.map.joint_covariance_m2).norm(), 0, 1e-9);
  // A bad landmark is refused by the field's name. Each map has one landmark.
  auto refused = [&](const std::string& kind, const std::string& landmark,
                     const std::string& field) {
    testing::WriteText(dir.File("bad.json"),
                       "{\"format\":\"iloc.map/1\"" + kind +
                           ",\"landmarks\":[{\"id\":\"a\",\"x_m\":1,\"y_m\":2" + landmark + "}]}");
    try {
      ReadLandmarkMap(dir.File("bad.json"));
      ADD_FAILURE() << "read: " << landmark;
    } catch (const ParseError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  refused("", ",\"cov_m2\":[1,2,1]", "landmarks[0].cov_m2");
  // The refinement's sigma: a positive number, or the field is named.
  refused(",\"refine_rssi_sigma_db\":0", ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3",
          "refine_rssi_sigma_db");
  refused(",\"refine_rssi_sigma_db\":\"16\"", ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3",
          "refine_rssi_sigma_db");
  refused(",\"refine_rssi_sigma_db\":1e6", ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3",
          "refine_rssi_sigma_db");
  refused(",\"kind\":\"range\",\"refine_rssi_sigma_db\":16", ",\"cov_m2\":[1,0,1]",
          "refine_rssi_sigma_db");
  refused(",\"refine_start\":\"best\"", ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3",
          "refine_start");
  refused(",\"floor\":3", ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3", "floor");
  // The refinement's heading drift: degrees in [0, 180], in an rssi map.
  for (const char* bad : {"-1", "181", "\"6\"", "null"}) {
    refused(std::string(",\"refine_heading_drift_deg_per_sqrt_m\":") + bad,
            ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3", "refine_heading_drift_deg_per_sqrt_m");
  }
  refused(",\"kind\":\"range\",\"refine_heading_drift_deg_per_sqrt_m\":6", ",\"cov_m2\":[1,0,1]",
          "refine_heading_drift_deg_per_sqrt_m");
  // The seeded EKF's grid sigma: 0 (off) or a sigma, beside whether it was
  // chosen with a plan; neither alone.
  const std::string lm = ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3";
  for (const char* bad : {"-1", "0.05", "1e6", "\"12\""}) {
    refused(std::string(",\"ekf_grid_rssi_sigma_db\":") + bad + ",\"ekf_grid_with_plan\":false", lm,
            "ekf_grid_rssi_sigma_db");
  }
  refused(",\"ekf_grid_rssi_sigma_db\":12", lm, "ekf_grid_with_plan");
  refused(",\"ekf_grid_rssi_sigma_db\":12,\"ekf_grid_with_plan\":1", lm, "ekf_grid_with_plan");
  refused(",\"ekf_grid_with_plan\":true", lm, "needs ekf_grid_rssi_sigma_db");
  refused(",\"kind\":\"range\",\"ekf_grid_rssi_sigma_db\":0,\"ekf_grid_with_plan\":false",
          ",\"cov_m2\":[1,0,1]", "ekf_grid_rssi_sigma_db");
  {
    testing::WriteText(dir.File("off.json"),
                       "{\"format\":\"iloc.map/1\",\"ekf_grid_rssi_sigma_db\":0,"
                       "\"ekf_grid_with_plan\":false,\"landmarks\":[{\"id\":\"a\",\"x_m\":1,"
                       "\"y_m\":2" +
                           lm + "}]}");
    const LandmarkMap off = ReadLandmarkMap(dir.File("off.json"));
    EXPECT_EQ(off.ekf_grid_rssi_sigma_db, 0.0);
    EXPECT_FALSE(off.ekf_grid_with_plan);
  }
  // Chosen with the sigma: not without it.
  refused(",\"refine_heading_drift_deg_per_sqrt_m\":6",
          ",\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3", "needs refine_rssi_sigma_db");
  // Degrees written as read (a hand-edited 0.9 is not 0.9000000000000001).
  LandmarkMap edited = back;
  edited.refine_heading_drift_rad_per_sqrt_m = 0.9 * kPi / 180;
  WriteLandmarkMap(dir.File("edited.json"), edited);
  EXPECT_NE(testing::ReadText(dir.File("edited.json"))
                .find("\"refine_heading_drift_deg_per_sqrt_m\": 0.9,"),
            std::string::npos);
  // Unknown fields and a missing covariance are refused by name, not read as
  // a default (a misspelt key would be a 1 m^2 prior nobody stated).
  refused(",\"kind\":\"range\"", ",\"cov_m2\":[1,0,1],\"colour\":\"red\"", "landmarks[0].colour");
  refused(",\"kind\":\"range\"", ",\"cov\":[1,0,1]", "landmarks[0].cov");
  refused(",\"kind\":\"range\"", "", "landmarks[0].cov_m2");
  // An RSSI map's MAC ids are keyed as sessions key them.
  testing::WriteText(
      dir.File("upper.json"),
      "{\"format\":\"iloc.map/1\",\"landmarks\":[{\"id\":\"AA-BB-CC-00-11-2F\",\"x_m\":1,"
      "\"y_m\":2,\"cov_m2\":[1,0,1],\"a_dbm\":-40,\"gamma\":3}]}");
  EXPECT_EQ(ReadLandmarkMap(dir.File("upper.json")).aps.at(0).id, "aa:bb:cc:00:11:2f");
  // An RSSI map's landmark without its path-loss model, not read with a
  // default A or gamma (silently wrong ranges).
  refused(",\"kind\":\"rssi\"", ",\"cov_m2\":[1,0,1],\"gamma\":3", "landmarks[0].a_dbm");
  refused(",\"kind\":\"rssi\"", ",\"cov_m2\":[1,0,1],\"a_dbm\":-40", "landmarks[0].gamma");
}

TEST(FingerprintTable, PredictedCellsFollowTheMapAndWalkCellsAverageTheReadings) {
  MapBuildResult r;
  MapAp ap;
  ap.id = "a";
  ap.xy_m = {0, 0};
  ap.path_loss = {-40, 2};
  r.map.aps = {ap};
  r.map.device_offsets_db["phone"] = 3.0;
  RefinedTrack t;
  t.id = "s";
  t.node_t_ns = {0, 10 * kNsPerSecond};
  t.node_xy_m = {{9.1, 0.1}, {9.9, 0.9}};  // one 2 m cell: [8, 10) x [0, 2) after the margin
  t.dr_t_ns = t.node_t_ns;
  t.dr_path_xy_m = t.node_xy_m;
  r.tracks = {t};
  Session s;
  s.id = "s";
  s.device.id = "phone";
  for (int k = 0; k < 3; ++k) {
    WifiScan w;
    w.t_ns = k * 4 * kNsPerSecond;
    w.readings.push_back({"a", "", -60.0 - k, 2437, w.t_ns});
    s.scans.push_back(w);
  }
  FingerprintTableOptions o;
  o.grid_m = 2.0;
  o.margin_m = 4.0;
  const RadioDataset table = MakeFingerprintTable(r, {{"s", s}}, o);
  ASSERT_EQ(table.ap_ids, std::vector<std::string>{"a"});
  int grid = 0, walk = 0;
  for (const RadioSample& p : table.samples) {
    if (p.location.rfind("grid:", 0) == 0) {
      ++grid;
      const double d = std::hypot(p.x_m, p.y_m);
      EXPECT_NEAR(p.rssi_dbm[0], -40 - 20 * std::log10(d), 1e-9) << p.location;
    } else {
      ++walk;
      // Three readings (-60, -61, -62) less the device's +3 dB.
      EXPECT_NEAR(p.rssi_dbm[0], -64.0, 1e-9);
      EXPECT_NEAR(p.x_m, 10.1, 1e-9);
    }
  }
  EXPECT_EQ(walk, 1);
  EXPECT_GT(grid, 0);
}

TEST(MapChanges, MovedMeansFarAndSignificantUnderBothCovariances) {
  auto ap = [](const std::string& id, double x, double sigma) {
    MapAp a;
    a.id = id;
    a.xy_m = {x, 0};
    a.covariance_m2 = sigma * sigma * Eigen::Matrix2d::Identity();
    return a;
  };
  LandmarkMap before, after;
  before.aps = {ap("far-sure", 0, 0.5), ap("far-unsure", 0, 5), ap("near-sure", 0, 0.1),
                ap("gone", 0, 1)};
  after.aps = {ap("far-sure", 4, 0.5), ap("far-unsure", 4, 5), ap("near-sure", 1, 0.1),
               ap("new", 3, 1)};
  const MapChanges c = CompareMaps(before, after);  // 3 m and chi-square 13.8
  ASSERT_EQ(c.moved.size(), 1u);
  EXPECT_EQ(c.moved[0].id, "far-sure");
  EXPECT_NEAR(c.moved[0].distance_m, 4.0, 1e-12);
  EXPECT_NEAR(c.moved[0].mahalanobis2, 16.0 / 0.5, 1e-9);
  ASSERT_EQ(c.kept.size(), 2u);  // 4 m inside sigma 5 m; 1 m under the 3 m flag
  ASSERT_EQ(c.added.size(), 1u);
  EXPECT_EQ(c.added[0].id, "new");
  ASSERT_EQ(c.removed.size(), 1u);
  EXPECT_EQ(c.removed[0].id, "gone");
}

// A map's AP for the change tests: at (x, y), read `readings` times, with
// the variances `var` (m^2) along x and y.
MapAp ChangeTestAp(const std::string& id, double x, double y, std::size_t readings,
                   const Eigen::Vector2d& var) {
  MapAp a;
  a.id = id;
  a.xy_m = {x, y};
  a.covariance_m2 = var.asDiagonal();
  a.readings = readings;
  return a;
}

// The evidence of each change (issue 20): tonight's walk along y = 0 from
// x = 0 to 40 passes one gone AP (20, 3) and not the other (20, 50); one AP
// heard 3 times is gone all the same (left out of the map), an AP moved from
// (0, 0) to (40, 30) is walked near where it was and not where it went.
TEST(MapChanges, EvidenceSaysHowFarTonightWalkedNearEachChangeAndItsReadings) {
  auto ap = [](const std::string& id, double x, double y, std::size_t readings) {
    return ChangeTestAp(id, x, y, readings, {0.25, 0.36});
  };
  LandmarkMap before, after;
  before.aps = {ap("passed", 20, 3, 90), ap("far", 20, 50, 90), ap("quiet", 30, 0, 90),
                ap("moved", 0, 0, 90)};
  after.aps = {ap("moved", 40, 30, 70), ap("new", 10, 0, 25)};
  RefinedTrack walk;
  for (int i = 0; i <= 40; ++i) walk.node_xy_m.push_back({i, 0});
  Track t;
  t.id = "s";
  for (int i = 0; i < 3; ++i) t.readings.push_back({i, "quiet", -90});
  for (int i = 0; i < 72; ++i) t.readings.push_back({i, "moved", -60});
  for (int i = 0; i < 25; ++i) t.readings.push_back({i, "new", -50});
  MapChangeOptions o;
  o.near_radius_m = 10;
  MapChanges c = CompareMaps(before, after, o);
  EXPECT_FALSE(c.has_evidence);
  AddChangeEvidence({t}, {walk}, after, o, &c);
  EXPECT_TRUE(c.has_evidence);
  std::map<std::string, ChangeEvidence> removed;
  for (const ChangedMapAp& a : c.removed) removed[a.id] = a.evidence;
  ASSERT_EQ(removed.size(), 3u);
  // The chord of the 10 m circle 3 m off the walk: 2 sqrt(100 - 9) m.
  EXPECT_NEAR(removed["passed"].walked_near_m, 2 * std::sqrt(91.0), 1e-9);
  EXPECT_EQ(removed["passed"].readings_heard, 0u);
  EXPECT_EQ(removed["far"].walked_near_m, 0.0);
  EXPECT_EQ(removed["far"].readings_heard, 0u);
  // 10 m each side, clipped at the walk's end at x = 40.
  EXPECT_NEAR(removed["quiet"].walked_near_m, 20.0, 1e-9);
  EXPECT_EQ(removed["quiet"].readings_heard, 3u);
  EXPECT_EQ(removed["quiet"].readings_used, 0u);
  ASSERT_EQ(c.moved.size(), 1u);
  const MovedAp& m = c.moved[0];
  EXPECT_NEAR(m.evidence.walked_near_m, 10.0, 1e-9);  // from x = 0 (the walk's start) to 10
  EXPECT_EQ(m.evidence.walked_near_to_m, 0.0);        // (40, 30) is 30 m off the walk
  EXPECT_EQ(m.evidence.readings_heard, 72u);
  EXPECT_EQ(m.evidence.readings_used, 70u);  // tonight's map's count
  EXPECT_EQ(m.from_cov_m2(1, 1), 0.36);
  EXPECT_EQ(m.to_cov_m2(0, 0), 0.25);
  ASSERT_EQ(c.added.size(), 1u);
  EXPECT_NEAR(c.added[0].evidence.walked_near_m, 20.0, 1e-9);
  EXPECT_EQ(c.added[0].evidence.readings_heard, 25u);
  EXPECT_EQ(c.added[0].evidence.readings_used, 25u);
  // A smaller radius: less of the walk is near.
  o.near_radius_m = 5;
  AddChangeEvidence({t}, {walk}, after, o, &c);
  EXPECT_NEAR(c.removed[0].evidence.walked_near_m, 2 * std::sqrt(16.0), 1e-9);
  // Written only with the evidence, with the radius.
  testing::TempDir dir("changes_evidence");
  WriteMapChanges(dir.File("changes.json"), c, "prev/map.json", o);
  const nlohmann::json j = nlohmann::json::parse(testing::ReadText(dir.File("changes.json")));
  EXPECT_EQ(j["format"], "iloc.changes/1");
  EXPECT_EQ(j["thresholds"]["near_radius_m"], 5.0);
  EXPECT_EQ(j["removed"][2]["readings_tonight"], 3);
  EXPECT_EQ(j["removed"][2]["readings_used"], 0);
  EXPECT_NEAR(j["removed"][2]["walked_near_m"].get<double>(), 10.0, 1e-9);
  EXPECT_EQ(j["moved"][0]["from_cov_m2"], nlohmann::json({0.25, 0.0, 0.36}));
  EXPECT_EQ(j["moved"][0]["walked_near_to_m"], 0.0);
  c.has_evidence = false;
  WriteMapChanges(dir.File("changes.json"), c, "prev/map.json", o);
  const nlohmann::json bare = nlohmann::json::parse(testing::ReadText(dir.File("changes.json")));
  EXPECT_FALSE(bare["removed"][0].contains("walked_near_m"));
  EXPECT_FALSE(bare["thresholds"].contains("near_radius_m"));
}

// An added AP is new only when the previous night walked near tonight's
// position and did not hear it: "left" was heard and left out then, "far"
// was where the previous night never went, "new" is new. The previous night
// is read from beside its map.json (summary.json's heard, trajectories/,
// readings.csv), also through a link to it.
TEST(MapChanges, AddedApsAreNewOnlyWhereThePreviousNightWalkedAndHeardNothing) {
  auto ap = [](const std::string& id, double x, double y) {
    return ChangeTestAp(id, x, y, 30, {0.25, 0.25});
  };
  LandmarkMap before, after;
  before.aps = {ap("kept", 0, 0), ap("other", 5, 5)};
  after.aps = {ap("kept", 0, 0), ap("other", 5, 5), ap("left", 20, 2), ap("far", 20, 60),
               ap("new", 30, -3)};
  testing::TempDir dir("previous_night");
  std::filesystem::create_directories(dir.File("prev/trajectories"));
  testing::WriteText(dir.File("prev/summary.json"), R"({"heard": {"left": 4, "kept": 90}})");
  // The previous night walked y = 0 from x = 0 to 40.
  std::string csv = "t_s,x_m,y_m,dr_x_m,dr_y_m\n";
  for (int i = 0; i <= 40; ++i) csv += std::to_string(i) + "," + std::to_string(i) + ",0,0,0\n";
  testing::WriteText(dir.File("prev/trajectories/a.csv"), csv);
  // Its readings: the device's offset (2 dB: predicted less the law) comes
  // off; a landmark not in its map is skipped.
  const double law =
      PredictRssiDbm(10.0, before.aps[0].path_loss.a_dbm, before.aps[0].path_loss.gamma);
  testing::WriteText(dir.File("prev/readings.csv"),
                     "session,t_s,landmark,value,x_m,y_m,distance_m,predicted\n"
                     "a,1.5,kept,-60.00,10.000,0.000,10.000," +
                         std::to_string(law + 2.0) +
                         "\n"
                         "a,2.5,other,-70.00,11.000,0.000,10.000,-71.00\n");
  const PreviousNight previous = ReadPreviousNight(dir.File("prev/map.json"), before, {"kept"});
  ASSERT_TRUE(previous.present);
  EXPECT_TRUE(previous.readings_note.empty()) << previous.readings_note;
  ASSERT_EQ(previous.readings.size(), 1u);  // "other" is in its map but not asked for
  ASSERT_EQ(previous.readings.at("kept").size(), 1u);
  EXPECT_NEAR(previous.readings.at("kept")[0].value, -62.0, 1e-5);
  EXPECT_EQ(previous.readings.at("kept")[0].xy_m, Eigen::Vector2d(10, 0));
  EXPECT_EQ(previous.readings.at("kept")[0].t_s, 1.5);
  EXPECT_EQ(previous.gamma.at("kept"), before.aps[0].path_loss.gamma);
  EXPECT_TRUE(ReadPreviousNight(dir.File("prev/map.json"), before).readings.empty());
  EXPECT_EQ(ReadPreviousNight(dir.File("prev/map.json"), before, {"kept", "other"})
                .readings.at("other")
                .size(),
            1u);
  // Through a link to its map.json: the folder the map is in.
  testing::WriteText(dir.File("prev/map.json"), "{}");  // what the link names
  std::filesystem::create_directories(dir.File("latest"));
  std::filesystem::create_symlink(dir.File("prev/map.json"), dir.File("latest/map.json"));
  EXPECT_TRUE(ReadPreviousNight(dir.File("latest/map.json"), before).present);
  // A bad row: its file and line named, the moves' readings dropped, the
  // rest (heard, walks) kept.
  testing::WriteText(dir.File("prev/readings.csv"),
                     "session,t_s,landmark,value,x_m,y_m,distance_m,predicted\n"
                     "a,1.5,kept,-60.00,ten,0.000,10.000,-60\n");
  const PreviousNight bad_row = ReadPreviousNight(dir.File("prev/map.json"), before, {"kept"});
  EXPECT_TRUE(bad_row.present);
  EXPECT_TRUE(bad_row.readings.empty());
  EXPECT_NE(bad_row.readings_note.find("readings.csv:2"), std::string::npos)
      << bad_row.readings_note;
  EXPECT_NE(bad_row.readings_note.find("column 'x_m'"), std::string::npos);
  EXPECT_EQ(bad_row.heard.at("left"), 4u);
  testing::WriteText(dir.File("prev/readings.csv"), "");
  EXPECT_NE(ReadPreviousNight(dir.File("prev/map.json"), before, {"kept"})
                .readings_note.find("no header row"),
            std::string::npos);
  EXPECT_EQ(previous.heard.at("left"), 4u);
  ASSERT_EQ(previous.walks.size(), 1u);
  EXPECT_EQ(previous.walks[0].size(), 41u);
  // No folder beside the map, or one from a build that did not record what
  // it heard: nothing known, and why.
  const PreviousNight none = ReadPreviousNight(dir.File("elsewhere/map.json"), before);
  EXPECT_FALSE(none.present);
  EXPECT_NE(none.missing.find("no build folder beside"), std::string::npos) << none.missing;
  std::filesystem::create_directories(dir.File("old/trajectories"));
  testing::WriteText(dir.File("old/summary.json"), R"({"dropped": []})");
  const PreviousNight old = ReadPreviousNight(dir.File("old/map.json"), before);
  EXPECT_FALSE(old.present);
  EXPECT_NE(old.missing.find("does not say what that night heard"), std::string::npos);

  RefinedTrack walk;
  for (int i = 0; i <= 40; ++i) walk.node_xy_m.push_back({i, 1});
  Track t;
  t.id = "s";
  MapChangeOptions o;
  MapChanges c = CompareMaps(before, after, o);
  AddChangeEvidence({t}, {walk}, after, o, &c, nullptr, &previous);
  std::map<std::string, ChangeEvidence> added;
  for (const ChangedMapAp& a : c.added) added[a.id] = a.evidence;
  ASSERT_EQ(added.size(), 3u);
  EXPECT_EQ(added["left"].verdict, "unconfirmed");
  EXPECT_EQ(added["left"].readings_previous, 4u);
  EXPECT_EQ(added["far"].verdict, "unconfirmed");
  EXPECT_EQ(added["far"].walked_near_previous_m, 0.0);
  EXPECT_EQ(added["new"].verdict, "confirmed") << added["new"].reason;
  // The chord of the 10 m circle 3 m off the walk.
  EXPECT_NEAR(added["new"].walked_near_previous_m, 2 * std::sqrt(91.0), 1e-9);
  EXPECT_EQ(CountConfirmed(c.added), 1u);
  WriteMapChanges(dir.File("changes.json"), c, "prev/map.json", o);
  const nlohmann::json j = nlohmann::json::parse(testing::ReadText(dir.File("changes.json")));
  EXPECT_EQ(j["confirmed"]["added"], 1);
  // Without the previous night, added APs have no verdict (as before).
  MapChanges bare = CompareMaps(before, after, o);
  AddChangeEvidence({t}, {walk}, after, o, &bare);
  EXPECT_TRUE(bare.added[0].evidence.verdict.empty());
  // A summary.json that is not JSON, or whose heard is not counts, is an
  // error naming the file.
  testing::WriteText(dir.File("prev/summary.json"), R"({"heard": {"left": -1}})");
  try {
    ReadPreviousNight(dir.File("prev/map.json"), before);
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("'heard.left'"), std::string::npos) << e.what();
  }
  testing::WriteText(dir.File("prev/summary.json"), "{");
  try {
    ReadPreviousNight(dir.File("prev/map.json"), before);
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("summary.json"), std::string::npos) << e.what();
  }
}

// The verdicts: a gone AP is confirmed only when tonight walked near it and
// did not hear it; a moved AP only when tonight's readings alone place it at
// tonight's position rather than the previous one. A walk of 181 s at 1 m/s
// along y = 0 that turns at x = 30 after 30 s to pace up and down between
// y = 0 and 30 (or goes straight on), a
// reading every second of an AP whose true position is `truth`, 4 dB of
// noise; tonight's map says the AP is at (30, 8), last night's at (30, -8).
TEST(MapChanges, VerdictsConfirmOnlyWhatTonightsEvidenceShows) {
  auto ap = [](const std::string& id, double x, double y) {
    return ChangeTestAp(id, x, y, 60, {0.25, 0.25});
  };
  // `previous`: the previous night's readings of the mover, in its walk
  // (the same route) where the previous map's AP is (30, -8).
  auto night = [&](const Eigen::Vector2d& truth, std::uint32_t seed, bool turn = true,
                   bool range = false, const PreviousNight* previous = nullptr) {
    LandmarkMap before, after;
    before.kind = after.kind = range ? MeasurementKind::kRange : MeasurementKind::kRssi;
    before.aps = {ap("mover", 30, -8), ap("passed", 20, 3), ap("far", 20, 50), ap("heard", 40, 2)};
    after.aps = {ap("mover", 30, 8)};
    RefinedTrack walk;
    walk.id = "s";
    Track t;
    t.id = "s";
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 4.0);
    for (int i = 0; i <= 180; ++i) {
      const int u = (i - 30) % 60;
      walk.node_xy_m.push_back(turn && i > 30 ? Eigen::Vector2d(30, u <= 30 ? u : 60 - u)
                                              : Eigen::Vector2d(i, 0));
      t.node_t_ns.push_back(static_cast<TimeNs>(i) * 1000000000);
      const double d = std::max((walk.node_xy_m.back() - truth).norm(), 1.0);
      t.readings.push_back({i, "mover",
                            range ? d + 0.25 * noise(rng)  // 1 m of noise
                                  : -40 - 30 * std::log10(d) + noise(rng)});
      if (i % 20 == 0) t.readings.push_back({i, "heard", -85});
    }
    MapChangeOptions o;
    MapChanges c = CompareMaps(before, after, o);
    AddChangeEvidence({t}, {walk}, after, o, &c, nullptr, previous);
    return c;
  };
  // The previous night's readings (offsets already off) of an AP at `truth`
  // along the same walk, with its gamma.
  auto previous_night = [](const Eigen::Vector2d& truth, std::uint32_t seed, bool range = false) {
    PreviousNight p;
    p.present = true;
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 4.0);
    for (int i = 0; i <= 180; ++i) {
      const int u = (i - 30) % 60;
      const Eigen::Vector2d at =
          i > 30 ? Eigen::Vector2d(30, u <= 30 ? u : 60 - u) : Eigen::Vector2d(i, 0);
      const double d = std::max((at - truth).norm(), 1.0);
      p.readings["mover"].push_back(
          {"p", 100.0 + i, at,
           range ? d + 0.25 * noise(rng) : -40 - 30 * std::log10(d) + noise(rng)});
    }
    p.gamma["mover"] = 3.0;
    return p;
  };
  // Really moved to (30, 8): tonight's readings alone say so, and the
  // previous night's (which follow (30, -8)) say it was at (30, -8).
  const PreviousNight moved_then = previous_night({30, -8}, 2);
  MapChanges c = night({30, 8}, 1, true, false, &moved_then);
  ASSERT_EQ(c.moved.size(), 1u);
  EXPECT_EQ(c.moved[0].evidence.verdict, "confirmed") << c.moved[0].evidence.reason;
  // Without the previous night's readings tonight's cannot tell a move from
  // a previous estimate that was off: not confirmed, and the reason says so.
  MapChanges alone = night({30, 8}, 1);
  EXPECT_EQ(alone.moved[0].evidence.verdict, "unconfirmed");
  EXPECT_GT(alone.moved[0].evidence.test_z, 3.0);
  EXPECT_NE(alone.moved[0].evidence.reason.find("no readings of it from the previous night"),
            std::string::npos)
      << alone.moved[0].evidence.reason;
  EXPECT_EQ(c.moved[0].evidence.test_blocks, 19u);  // 181 s in blocks of 10 s
  EXPECT_GT(c.moved[0].evidence.test_z, 3.0);
  EXPECT_GT(c.moved[0].evidence.test_gain_db2, 0.0);
  // Still where it was (the readings follow (30, -8)), whatever the map says.
  MapChanges still = night({30, -8}, 1);
  EXPECT_EQ(still.moved[0].evidence.verdict, "unconfirmed");
  EXPECT_LT(still.moved[0].evidence.test_z, 0.0);
  // Ranges (a beacon map): the distances themselves, nothing profiled.
  const PreviousNight ranged_then = previous_night({30, -8}, 2, true);
  MapChanges ranged = night({30, 8}, 1, true, true, &ranged_then);
  EXPECT_EQ(ranged.moved[0].evidence.verdict, "confirmed") << ranged.moved[0].evidence.reason;
  EXPECT_NE(ranged.moved[0].evidence.reason.find("m^2 better per block"), std::string::npos);
  EXPECT_EQ(night({30, -8}, 1, true, true).moved[0].evidence.verdict, "unconfirmed");
  // With the previous night's readings: a real move (they follow (30, -8))
  // stays confirmed; an AP that was at (30, 8) both nights, which the
  // previous map put at (30, -8), is not: its readings then fit tonight's
  // position as well.
  MapChanges both = night({30, 8}, 1, true, false, &moved_then);
  EXPECT_EQ(both.moved[0].evidence.verdict, "confirmed") << both.moved[0].evidence.reason;
  EXPECT_EQ(both.moved[0].evidence.previous_test_blocks, 19u);
  EXPECT_GT(both.moved[0].evidence.previous_test_z, 3.0);
  const PreviousNight there_then = previous_night({30, 8}, 2);
  MapChanges bad_map = night({30, 8}, 1, true, false, &there_then);
  EXPECT_EQ(bad_map.moved[0].evidence.verdict, "unconfirmed");
  EXPECT_LT(bad_map.moved[0].evidence.previous_test_z, 0.0);
  EXPECT_NE(bad_map.moved[0].evidence.reason.find("the previous map may have placed it badly"),
            std::string::npos)
      << bad_map.moved[0].evidence.reason;
  // A position the readings cannot tell from the previous one: a straight
  // walk along y = 0 hears (30, 8) and (30, -8) alike (the mirror image).
  MapChanges mirror = night({30, 8}, 1, false);
  EXPECT_EQ(mirror.moved[0].evidence.verdict, "unconfirmed") << mirror.moved[0].evidence.reason;
  std::map<std::string, ChangeEvidence> removed;
  for (const ChangedMapAp& a : c.removed) removed[a.id] = a.evidence;
  EXPECT_EQ(removed["passed"].verdict, "confirmed");  // 19.5 m walked within 10 m, not heard
  EXPECT_EQ(removed["far"].verdict, "unconfirmed");   // nothing walked near
  EXPECT_NE(removed["far"].reason.find("only 0.0 m walked"), std::string::npos);
  EXPECT_EQ(removed["heard"].verdict, "unconfirmed");  // heard 10 times
  EXPECT_EQ(removed["heard"].reason, "heard 10 times tonight but not mapped");
  // Heard in tonight's raw scans (beyond the strongest a track keeps): not
  // gone, though the tracks never read it.
  {
    LandmarkMap before, after;
    before.aps = {ap("cut", 20, 3)};
    RefinedTrack walk;
    walk.id = "s";
    for (int i = 0; i <= 40; ++i) walk.node_xy_m.push_back({i, 0});
    Track t;
    t.id = "s";
    MapChanges cut = CompareMaps(before, after, MapChangeOptions());
    AddChangeEvidence({t}, {walk}, after, MapChangeOptions(), &cut);
    EXPECT_EQ(cut.removed[0].evidence.verdict, "confirmed");
    const std::map<std::string, std::size_t> raw = {{"cut", 7}};
    AddChangeEvidence({t}, {walk}, after, MapChangeOptions(), &cut, &raw);
    EXPECT_EQ(cut.removed[0].evidence.verdict, "unconfirmed");
    EXPECT_EQ(cut.removed[0].evidence.readings_heard, 7u);
    MapChangeOptions bad;
    bad.confirm_block_s = std::nan("");
    EXPECT_THROW(AddChangeEvidence({t}, {walk}, after, bad, &cut), std::invalid_argument);
  }
  EXPECT_EQ(CountConfirmed(c.removed), 1u);
  EXPECT_EQ(CountConfirmed(c.moved), 1u);
  // Written: each verdict and reason, the counts, the test's figures.
  testing::TempDir dir("changes_verdicts");
  WriteMapChanges(dir.File("changes.json"), c, "prev/map.json", MapChangeOptions());
  const nlohmann::json j = nlohmann::json::parse(testing::ReadText(dir.File("changes.json")));
  EXPECT_EQ(j["confirmed"]["removed"], 1);
  EXPECT_EQ(j["confirmed"]["moved"], 1);
  EXPECT_EQ(j["moved"][0]["verdict"], "confirmed");
  EXPECT_EQ(j["moved"][0]["test_blocks"], 19);
  EXPECT_EQ(j["thresholds"]["confirm_z"], 3.0);
  EXPECT_EQ(j["removed"][0]["verdict"], "confirmed");
}

}  // namespace
}  // namespace iloc
