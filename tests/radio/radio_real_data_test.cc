// The radio figures on the shared WiFi sets (docs/radio.md) with the
// defaults, as bounds measured plus a margin. Each skips without the data.

#include <gtest/gtest.h>

#include "iloc/io/wifi_datasets.h"
#include "iloc/radio/evaluation.h"
#include "iloc/solvers/path_loss_fit_ls.h"
#include "iloc/solvers/radio_locators.h"
#include "test_util.h"

namespace iloc {
namespace {

ErrorSummary Score(const std::string& method, const RadioDataset& train, const RadioDataset& test,
                   bool average = false) {
  LocatorSpec spec;
  spec.method = method;
  const auto locator = MakeLocator(spec, train);
  return Summarise(EvaluateLocator(*locator, AlignAps(test, train), average), train.has_buildings,
                   train.has_floors);
}

TEST(SharedZip, ExtractedOnFirstUseAndOnlyOnce) {
  // What lets a ../shared that appears after configuring be picked up: the
  // test extracts the zip when its folder is not there yet.
  testing::TempDir dir("zip");
  testing::WriteText(dir.File("a.csv"), "x,y\n1,2\n");
  int code = 0;
  testing::Run("cd " + testing::ShellQuote(dir.path().string()) + " && " +
                   testing::ShellQuote(ILOC_CMAKE_COMMAND) + " -E tar cf a.zip --format=zip a.csv",
               &code);
  ASSERT_EQ(code, 0);
  const std::filesystem::path dest = dir.path() / "out" / "a";
  EXPECT_EQ(testing::ExtractZipOnce(dir.File("a.zip"), dest), "");
  EXPECT_EQ(testing::ReadText((dest / "a.csv").string()), "x,y\n1,2\n");
  // Done once: a second call leaves an edited file alone.
  testing::WriteText((dest / "a.csv").string(), "edited");
  EXPECT_EQ(testing::ExtractZipOnce(dir.File("a.zip"), dest), "");
  EXPECT_EQ(testing::ReadText((dest / "a.csv").string()), "edited");
  // A damaged archive is an error that names it, and leaves no folder.
  testing::WriteText(dir.File("bad.zip"), "not a zip");
  const std::string error = testing::ExtractZipOnce(dir.File("bad.zip"), dir.path() / "out" / "b");
  EXPECT_NE(error.find("bad.zip"), std::string::npos) << error;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out" / "b"));
}

TEST(RadioRealData, UjiIndoorLocValidation) {
  const std::string dir = testing::SharedZip("wifi/ujiindoorloc/UJIIndoorLoc.zip");
  if (dir.empty()) GTEST_SKIP() << "../shared/data/wifi/ujiindoorloc/UJIIndoorLoc.zip is missing";
  ASSERT_TRUE(std::filesystem::exists(dir + "/trainingData.csv")) << dir;
  const RadioDataset train = ReadUjiIndoorLoc(dir + "/trainingData.csv");
  const RadioDataset test = ReadUjiIndoorLoc(dir + "/validationData.csv");
  const ErrorSummary s = Score("wknn", train, test);
  EXPECT_EQ(s.n, 1111u);
  EXPECT_LT(s.mean_m, 6.8);  // measured 6.48 m; EvAAL 2015 kNN baseline 8.46 m
  EXPECT_GE(s.building_hit_pct, 99.5);
  EXPECT_GT(s.floor_hit_pct, 94.0);  // measured 95.3 %
}

// Labels that cannot be trusted (#18): UJIIndoorLoc's training set with its
// BuildingID numbered row by row, as one public set's averaged file has it.
// Voted on as buildings, each neighbour is its own and the estimate is one
// neighbour's position; set aside (TrustLabels), the neighbours are chosen
// by position, and the error is close to that with the true labels.
TEST(RadioRealData, UjiWithRowNumberedBuildingsSetsThemAside) {
  const std::string dir = testing::SharedZip("wifi/ujiindoorloc/UJIIndoorLoc.zip");
  if (dir.empty()) GTEST_SKIP() << "../shared/data/wifi/ujiindoorloc/UJIIndoorLoc.zip is missing";
  const RadioDataset good = ReadUjiIndoorLoc(dir + "/trainingData.csv");
  RadioDataset test = ReadUjiIndoorLoc(dir + "/validationData.csv");
  std::vector<RadioSample> every_4th;  // 278 of the 1111, to keep the three runs short
  for (std::size_t i = 0; i < test.samples.size(); i += 4) every_4th.push_back(test.samples[i]);
  test.samples = std::move(every_4th);
  RadioDataset train = good;
  for (std::size_t i = 0; i < train.samples.size(); ++i) {
    train.samples[i].building = static_cast<int>(i);
  }
  const ErrorSummary trusting = Score("wknn", train, test);
  RadioDataset good_copy = good, test_copy = test;
  EXPECT_TRUE(TrustLabels(&good_copy, &test_copy).warnings.empty());  // the true labels pass
  const LabelCheck check = TrustLabels(&train, &test);
  EXPECT_FALSE(check.buildings_trusted);
  EXPECT_TRUE(check.floors_trusted);
  ASSERT_EQ(check.warnings.size(), 1u);
  EXPECT_NE(check.warnings[0].find("look like row numbers"), std::string::npos)
      << check.warnings[0];
  EXPECT_FALSE(train.has_buildings);
  const ErrorSummary aside = Score("wknn", train, test);
  const ErrorSummary truth = Score("wknn", good, test);
  EXPECT_LT(aside.building_hit_pct, 0);  // not scored
  // All 1111 measured: 7.34 m voted on the row numbers, 6.48 m set aside
  // and with the true labels.
  EXPECT_LT(aside.mean_m, 0.93 * trusting.mean_m)
      << "set aside " << aside.mean_m << " m, trusted " << trusting.mean_m << " m";
  EXPECT_LT(aside.mean_m, 1.02 * truth.mean_m)
      << "set aside " << aside.mean_m << " m, true labels " << truth.mean_m << " m";
}

TEST(RadioRealData, SodIndoorLocBeatsPlain3Nn) {
  const std::string root = testing::SharedData("wifi/sodindoorloc");
  if (root.empty()) GTEST_SKIP() << "../shared/data/wifi/sodindoorloc is missing";
  const std::string aps = root + "/ap_positions_derived.csv";
  const RadioDataset ctr = ReadSodIndoorLoc(root + "/CETC331/Training_CETC331.csv", aps);
  const RadioDataset cte = ReadSodIndoorLoc(root + "/CETC331/Testing_CETC331.csv", aps);
  EXPECT_LT(Score("wknn", ctr, cte).mean_m, 2.6);  // measured 2.44; plain 3-NN 3.00
  const RadioDataset htr = ReadSodIndoorLoc(root + "/HCXY/Training_HCXY_All_Avg.csv", aps);
  const RadioDataset hte = ReadSodIndoorLoc(root + "/HCXY/Testing_HCXY_All.csv", aps);
  EXPECT_LT(Score("wknn", htr, hte).mean_m, 1.85);  // measured 1.70; plain 3-NN 2.29
  // The robust lateration beats the linear one (measured 6.01 against
  // 14.03 m), and holds its own figure.
  const double robust = Score("lateration-robust", ctr, cte).mean_m;
  EXPECT_LT(robust, Score("lateration", ctr, cte).mean_m);
  EXPECT_LT(robust, 6.4);
}

TEST(RadioRealData, MannheimSingleAndAveraged) {
  const std::string extracted = testing::SharedZip("wifi/mannheim/offline.final.trace.zip");
  const std::string root = testing::SharedData("wifi/mannheim");
  if (root.empty() || extracted.empty()) GTEST_SKIP() << "../shared/data/wifi/mannheim is missing";
  const std::string offline = extracted + "/offline.final.trace.txt";
  ASSERT_TRUE(std::filesystem::exists(offline)) << offline;
  const RadioDataset train = ReadMannheim(offline, root + "/accessPointLocations.txt");
  const RadioDataset test =
      ReadMannheim(root + "/online.final.trace.txt", root + "/accessPointLocations.txt");
  EXPECT_LT(Score("wknn", train, test).mean_m, 2.7);        // measured 2.49
  EXPECT_LT(Score("wknn", train, test, true).mean_m, 2.4);  // averaged per spot
  const double robust = Score("lateration-robust", train, test).mean_m;
  EXPECT_LT(robust, Score("lateration", train, test).mean_m);
  EXPECT_LT(robust, 6.6);  // measured 6.20
}

TEST(RadioRealData, FengPathLossExponentGrowsWithoutLineOfSight) {
  const std::string root = testing::SharedData("wifi/feng");
  if (root.empty()) GTEST_SKIP() << "../shared/data/wifi/feng is missing";
  double gamma[3];
  int i = 0;
  for (const char* scene : {"lecture_theatre", "office", "corridor"}) {
    const RadioDataset d =
        ReadFeng(root + "/database_" + scene + "_train.csv", root + "/AP_position.txt");
    gamma[i++] = FitPathLossLeastSquares(RangeSamples(d), d.NumAps()).global.gamma;
  }
  // LOS < mixed < NLOS, and each near its measured value (1.62, 2.18,
  // 3.41): a shift of all three fails.
  EXPECT_LT(gamma[0], gamma[1]);
  EXPECT_LT(gamma[1], gamma[2]);
  EXPECT_NEAR(gamma[0], 1.62, 0.1);
  EXPECT_NEAR(gamma[1], 2.18, 0.1);
  EXPECT_NEAR(gamma[2], 3.41, 0.1);
}

}  // namespace
}  // namespace iloc
