#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "iloc/radio/evaluation.h"
#include "iloc/radio/locators.h"
#include "iloc/radio/path_loss.h"
#include "iloc/radio/path_loss_fit.h"
#include "test_util.h"

namespace iloc {
namespace {

TEST(PathLoss, ForwardInverseAndThesisForm) {
  const PathLossParams p{-40.0, 3.0};
  EXPECT_DOUBLE_EQ(PredictRssiDbm(1.0, p.a_dbm, p.gamma), -40.0);
  EXPECT_DOUBLE_EQ(PredictRssiDbm(10.0, p.a_dbm, p.gamma), -70.0);
  EXPECT_DOUBLE_EQ(PredictRssiDbm(0.0, p.a_dbm, p.gamma), -40.0 - 30.0 * std::log10(kMinDistanceM));
  for (double d : {0.5, 3.0, 17.0, 60.0}) {
    EXPECT_NEAR(DistanceFromRssiM(PredictRssiDbm(d, p.a_dbm, p.gamma), p), d, 1e-9 * d);
  }
  // 1 dB of noise at 10 m and gamma 3: 10 ln(10) / 30 = 0.77 m.
  EXPECT_NEAR(DistanceSigmaM(-70, p, 1.0), 10 * std::log(10.0) / 30, 1e-12);
  // The thesis's fit (P_t -46 dBm, d0 30 m, gamma 5.2, 2.4 GHz) in both forms.
  const ThesisPathLoss t{-46.0, 30.0, 5.2, 2437};
  const PathLossParams r = ToReference(t);
  for (double d : {2.0, 30.0, 45.0}) {
    const double thesis =
        t.pt_dbm + ThesisK(t.d0_m, t.freq_mhz) - 10 * t.gamma * std::log10(d / t.d0_m);
    EXPECT_NEAR(PredictRssiDbm(d, r.a_dbm, r.gamma), thesis, 1e-9);
  }
  EXPECT_NEAR(ToThesis(r, 30.0, 2437).pt_dbm, -46.0, 1e-9);
  // K = -20 log10(4 pi d0 / lambda): d0 = 1 m at 2437 MHz is about -40.2 dB.
  EXPECT_NEAR(ThesisK(1.0, 2437), -40.18, 0.01);
}

// Readings of APs at known positions from a model with noise.
std::vector<RangeSample> Synthetic(const std::vector<PathLossParams>& aps, double sigma_db,
                                   unsigned seed, int n) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(1.0, 40.0);
  std::normal_distribution<double> noise(0.0, sigma_db);
  std::vector<RangeSample> out;
  for (int i = 0; i < n; ++i) {
    const int ap = i % static_cast<int>(aps.size());
    const double d = dist(rng);
    out.push_back({ap, d, PredictRssiDbm(d, aps[ap].a_dbm, aps[ap].gamma) + noise(rng)});
  }
  return out;
}

TEST(FitPathLossGrid, RecoversNoiselessParameters) {
  const std::vector<RangeSample> s = Synthetic({{-42.0, 3.5}}, 0.0, 1, 500);
  const PathLossFit f = FitPathLossGrid(s);
  EXPECT_NEAR(f.global.gamma, 3.5, 1e-6);
  EXPECT_NEAR(f.global.a_dbm, -42.0, 1e-6);
  EXPECT_NEAR(f.distance.sd_m, 0.0, 1e-6);
  EXPECT_NEAR(f.sigma_db, 0.0, 1e-6);
  EXPECT_THROW(FitPathLossGrid({}), std::invalid_argument);
}

// Invalid settings are refused, naming the field (issue 17: GridFitOptions
// had no IsValid, so a step of 0 searched for ever).
TEST(FitPathLossGrid, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(GridFitOptions().IsValid(&error)) << error;
  const char* name = "GridFitOptions";
  GridFitOptions o;
  o.gamma_min = 0;
  EXPECT_TRUE(Refuses(o, name, "gamma_min"));
  o = {};
  o.gamma_max = 1.0;  // below gamma_min
  EXPECT_TRUE(Refuses(o, name, "gamma_max"));
  o = {};
  o.gamma_step = 0;
  EXPECT_TRUE(Refuses(o, name, "gamma_step"));
  o = {};
  o.a_min_dbm = std::nan("");
  EXPECT_TRUE(Refuses(o, name, "a_min_dbm"));
  o = {};
  o.a_max_dbm = -90;  // below a_min_dbm
  EXPECT_TRUE(Refuses(o, name, "a_max_dbm"));
  o = {};
  o.a_step_db = -0.5;
  EXPECT_TRUE(Refuses(o, name, "a_step_db"));
  o = {};
  o.gamma_step = 1e-9;  // 4.5e9 gammas
  EXPECT_TRUE(Refuses(o, name, "at most 1e7 points"));
  o = {};
  o.max_range_m = -1;
  EXPECT_TRUE(Refuses(o, name, "max_range_m"));
  o = {};
  o.max_abs_mean_m = 0;
  EXPECT_TRUE(Refuses(o, name, "max_abs_mean_m"));
  // FitPathLossGrid refuses them.
  const std::vector<RangeSample> s = Synthetic({{-42.0, 3.5}}, 0.0, 1, 50);
  o = {};
  o.a_step_db = 0;
  EXPECT_THROW(FitPathLossGrid(s, o), std::invalid_argument);
}

TEST(DistanceErrors, MaxRangeDelimiterDropsFarEstimates) {
  const std::vector<RangeSample> s = {{0, 1.0, -40.0}, {0, 100.0, -100.0}};
  EXPECT_EQ(DistanceErrors(s, {{-40.0, 3.0}}).n, 2u);
  EXPECT_EQ(DistanceErrors(s, {{-40.0, 3.0}}, 50.0).n, 1u);
}

TEST(KnnLocator, NearestPrototypeAndFloorVote) {
  RadioDataset train;
  train.ap_ids = {"a", "b", "c"};
  train.ap_xy.assign(3, std::nullopt);
  train.has_floors = train.has_buildings = true;
  auto add = [&](double x, double y, int floor, std::vector<double> rssi) {
    RadioSample s;
    s.x_m = x;
    s.y_m = y;
    s.floor = floor;
    s.location = std::to_string(x) + "," + std::to_string(y) + "," + std::to_string(floor);
    s.rssi_dbm = rssi;
    train.samples.push_back(s);
  };
  add(0, 0, 0, {-40, -70, kNotHeard});
  add(10, 0, 0, {-70, -40, -80});
  add(0, 10, 1, {kNotHeard, -80, -40});
  add(1, 10, 1, {kNotHeard, -82, -42});
  for (RssiRepresentation rep : {RssiRepresentation::kDbm, RssiRepresentation::kPowed}) {
    for (SignalMetric m :
         {SignalMetric::kEuclidean, SignalMetric::kManhattan, SignalMetric::kSorensen}) {
      KnnOptions o;
      o.k = 1;
      o.representation = rep;
      o.metric = m;
      const KnnLocator nearest(train, o);
      const LocationEstimate e = nearest.Locate({-71, -41, -79});
      ASSERT_TRUE(e.valid);
      EXPECT_EQ(e.x_m, 10);
      EXPECT_EQ(e.y_m, 0);
    }
  }
  // k = 3: two of the three nearest are on floor 1; the position is their mean.
  KnnOptions o;
  o.k = 3;
  o.weighted = false;
  const KnnLocator knn(train, o);
  const LocationEstimate e = knn.Locate({kNotHeard, -81, -41});
  EXPECT_EQ(e.floor, 1);
  EXPECT_TRUE(e.classified);
  EXPECT_NEAR(e.x_m, 0.5, 1e-9);
  EXPECT_NEAR(e.y_m, 10, 1e-9);
  EXPECT_FALSE(knn.Locate({kNotHeard, kNotHeard, kNotHeard}).valid);
}

// Invalid settings are refused, naming the field (issue 17: KnnOptions had
// no IsValid; only k was checked).
TEST(KnnLocator, InvalidOptionsAreRefusedNamingTheField) {
  using testing::Refuses;
  std::string error;
  EXPECT_TRUE(KnnOptions().IsValid(&error)) << error;
  const char* name = "KnnOptions";
  KnnOptions o;
  o.k = 0;
  EXPECT_TRUE(Refuses(o, name, "k must be at least 1"));
  o = {};
  o.weight_power = -1;
  EXPECT_TRUE(Refuses(o, name, "weight_power"));
  o = {};
  o.powed_exponent = 0;
  EXPECT_TRUE(Refuses(o, name, "powed_exponent"));
  o = {};
  o.missing_dbm = 0;  // not heard must be weaker than any reading
  EXPECT_TRUE(Refuses(o, name, "missing_dbm"));
  o.missing = MissingPolicy::kWeakestSeen;  // missing_dbm unused
  EXPECT_TRUE(o.IsValid(&error)) << error;
  // KnnLocator refuses them.
  RadioDataset train;
  train.ap_ids = {"a"};
  train.ap_xy.assign(1, std::nullopt);
  RadioSample sample;
  sample.rssi_dbm = {-50};
  train.samples.push_back(sample);
  EXPECT_NO_THROW(KnnLocator(train, KnnOptions()));
  o = {};
  o.powed_exponent = std::nan("");
  EXPECT_THROW(KnnLocator(train, o), std::invalid_argument);
}

// Building and floor labels that cannot steer a locator (#18): numbered
// row by row, or never matching the test set's, are set aside (0 in both
// sets, has_* false); plausible ones are kept.
TEST(TrustLabels, RowNumbersAndLabelsTheTestNeverHasAreSetAside) {
  auto make = [](int buildings, int per_building, bool row_numbers) {
    RadioDataset d;
    d.name = "train";
    d.ap_ids = {"a"};
    d.ap_xy.assign(1, std::nullopt);
    d.has_floors = d.has_buildings = true;
    int row = 0;
    for (int b = 0; b < buildings; ++b) {
      for (int i = 0; i < per_building; ++i, ++row) {
        RadioSample s;
        s.x_m = 100.0 * b + i;
        s.y_m = 0;
        s.building = row_numbers ? row : b;
        s.floor = i % 2;
        s.location =
            std::to_string(s.building) + "/" + std::to_string(s.floor) + "/" + std::to_string(i);
        s.rssi_dbm = {-50.0 - i};
        d.samples.push_back(s);
      }
    }
    return d;
  };
  RadioDataset train = make(3, 20, false), test = make(3, 4, false);
  test.name = "test";
  LabelCheck c = TrustLabels(&train, &test);
  EXPECT_TRUE(c.buildings_trusted && c.floors_trusted && c.warnings.empty());
  EXPECT_TRUE(train.has_buildings);
  EXPECT_EQ(train.samples.back().building, 2);
  // Row numbers: 60 labels for 60 positions.
  train = make(3, 20, true);
  c = TrustLabels(&train, &test);
  EXPECT_FALSE(c.buildings_trusted);
  EXPECT_TRUE(c.floors_trusted);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("60 distinct building labels for 60 reference positions in train"),
            std::string::npos)
      << c.warnings[0];
  EXPECT_FALSE(train.has_buildings || test.has_buildings);
  EXPECT_TRUE(train.has_floors);
  for (const RadioSample& s : train.samples) EXPECT_EQ(s.building, 0);
  for (const RadioSample& s : test.samples) EXPECT_EQ(s.building, 0);
  EXPECT_EQ(train.samples.back().location, "0/1/19");
  // A test set whose buildings (7, 8) the training set never has.
  train = make(3, 20, false);
  test = make(2, 4, false);
  test.name = "test";
  for (RadioSample& s : test.samples) s.building += 7;
  c = TrustLabels(&train, &test);
  EXPECT_FALSE(c.buildings_trusted);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("8 of 8 test samples (test) carry a building label the training"),
            std::string::npos)
      << c.warnings[0];
  EXPECT_TRUE(c.floors_trusted);
  // Floors numbered row by row: the floor field of each location id goes.
  train = make(1, 20, false);
  for (std::size_t i = 0; i < train.samples.size(); ++i) {
    RadioSample& s = train.samples[i];
    s.floor = static_cast<int>(i);
    s.location = "0/" + std::to_string(i) + "/" + std::to_string(i);
  }
  c = TrustLabels(&train, nullptr);
  EXPECT_TRUE(c.buildings_trusted);
  EXPECT_FALSE(c.floors_trusted);
  EXPECT_FALSE(train.has_floors);
  EXPECT_EQ(train.samples[7].location, "0/0/7");
  EXPECT_EQ(train.samples[7].floor, 0);
}

std::vector<std::optional<Eigen::Vector2d>> Square() {
  return {Eigen::Vector2d(0, 0), Eigen::Vector2d(20, 0), Eigen::Vector2d(20, 20),
          Eigen::Vector2d(0, 20), std::nullopt};
}

std::vector<double> Readings(const Eigen::Vector2d& p, const PathLossParams& pl) {
  std::vector<double> r;
  for (const auto& ap : Square()) {
    r.push_back(ap ? PredictRssiDbm((p - *ap).norm(), pl.a_dbm, pl.gamma) : -50.0);
  }
  return r;
}

TEST(ApKnnLocator, MeanOfTheLoudestApsWithPositions) {
  const ApKnnLocator two(Square(), 2);
  // Closest to (0, 0), then (20, 0); AP 5 is loud but has no position.
  const LocationEstimate e = two.Locate({-40, -50, -80, -60, -20});
  EXPECT_NEAR(e.x_m, 10, 1e-12);
  EXPECT_NEAR(e.y_m, 0, 1e-12);
}

TEST(LinearLateration, ExactDistancesGiveTheExactPosition) {
  const PathLossParams pl{-40, 2.5};
  const Eigen::Vector2d truth(6.5, 13.25);
  for (int n : {3, 4}) {
    const LinearLaterationLocator lat(Square(), {pl}, n);
    const LocationEstimate e = lat.Locate(Readings(truth, pl));
    ASSERT_TRUE(e.valid);
    EXPECT_NEAR(e.x_m, truth.x(), 1e-6) << n;
    EXPECT_NEAR(e.y_m, truth.y(), 1e-6) << n;
  }
  EXPECT_THROW(LinearLaterationLocator(Square(), {pl}, 2), std::invalid_argument);
}

TEST(LinearLateration, CollinearApsFallBackToTheCentroid) {
  const std::vector<std::optional<Eigen::Vector2d>> line = {
      Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 0), Eigen::Vector2d(20, 0)};
  const LinearLaterationLocator lat(line, {{-40, 2.5}}, 3);
  const LocationEstimate e = lat.Locate({-50, -55, -60});
  ASSERT_TRUE(e.valid);
  EXPECT_NEAR(e.x_m, 10, 1e-9);  // the ap-knn centroid of the three
  EXPECT_NEAR(e.y_m, 0, 1e-9);
}

TEST(Evaluation, WithinRadiusAndHitRates) {
  std::vector<LocateRecord> r(4);
  const double errors[4] = {0.0, 0.5, 2.5, 12.0};
  for (int i = 0; i < 4; ++i) {
    r[i].error_m = errors[i];
    r[i].estimate.valid = r[i].estimate.classified = true;
    r[i].estimate.floor = i == 3 ? 1 : 0;
  }
  const ErrorSummary s = Summarise(r, true, true);
  EXPECT_EQ(s.n, 4u);
  EXPECT_DOUBLE_EQ(s.mean_m, 15.0 / 4);
  EXPECT_DOUBLE_EQ(s.median_m, 1.5);
  EXPECT_DOUBLE_EQ(s.within_pct[0], 25);
  EXPECT_DOUBLE_EQ(s.within_pct[1], 50);
  EXPECT_DOUBLE_EQ(s.within_pct[3], 75);
  EXPECT_DOUBLE_EQ(s.within_pct[10], 75);
  EXPECT_DOUBLE_EQ(s.floor_hit_pct, 75);
  // A locator that gave up counts as a miss, not as nothing.
  r[0].error_m = std::nan("");
  r[0].estimate.valid = false;
  EXPECT_TRUE(std::isinf(Summarise(r, false, false).p90_m));
  const std::vector<double> a = {-50, kNotHeard, -60}, b = {-54, -70, kNotHeard};
  const std::vector<double> m = MeanRssi({&a, &b});
  EXPECT_DOUBLE_EQ(m[0], -52);
  EXPECT_DOUBLE_EQ(m[1], -70);
  EXPECT_DOUBLE_EQ(m[2], -60);
}

}  // namespace
}  // namespace iloc
