#include "iloc/io/ground_truth_io.h"

#include <gtest/gtest.h>

#include "iloc/core/errors.h"
#include "test_util.h"

namespace iloc {
namespace {

GroundTruth SmallTruth() {
  GroundTruth t;
  t.scenario = "unit";
  t.seed = 42;
  t.shadowing_sigma_db = 3.5;
  t.building.name = "b";
  t.building.min_x_m = -1;
  t.building.max_x_m = 10;
  t.building.max_y_m = 5;
  t.building.walls.push_back({0, 0, 10, 0, 4.5});
  t.aps.push_back({"02:1c:00:00:00:01", "net", 1.5, 2.5, -41.25, 2.75, 2437});
  t.device_offsets_db["phone-a"] = -2.5;
  SessionTruth s;
  s.session_id = "s1";
  s.walker_id = "w1";
  s.step_length_m = 0.72;
  s.step_t_ns = {100, 600000000};
  s.trajectory = {{0, 1, 2, 0.5}, {100000000, 1.1, 2.2, -3.0}};
  t.sessions.push_back(s);
  return t;
}

TEST(GroundTruthIo, RoundTrips) {
  testing::TempDir dir("gt");
  const std::string path = dir.File("truth.json");
  WriteGroundTruth(path, SmallTruth());
  const GroundTruth t = ReadGroundTruth(path);
  EXPECT_EQ(t.scenario, "unit");
  EXPECT_EQ(t.seed, 42u);
  EXPECT_EQ(t.building.min_x_m, -1);
  ASSERT_EQ(t.building.walls.size(), 1u);
  EXPECT_EQ(t.building.walls[0].attenuation_db, 4.5);
  ASSERT_EQ(t.aps.size(), 1u);
  EXPECT_EQ(t.aps[0].a_dbm, -41.25);
  EXPECT_EQ(t.aps[0].gamma, 2.75);
  EXPECT_EQ(t.device_offsets_db.at("phone-a"), -2.5);
  ASSERT_EQ(t.sessions.size(), 1u);
  EXPECT_EQ(t.sessions[0].step_t_ns[1], 600000000);
  EXPECT_EQ(t.sessions[0].trajectory[1].yaw_radians, -3.0);
}

// A truth file's AP ids are keyed as sessions and maps key them, so an
// upper-case MAC still scores against the map's lower-case one.
TEST(GroundTruthIo, ApBssidsAreKeyedAsSessionsKeyThem) {
  testing::TempDir dir("gt_case");
  GroundTruth t = SmallTruth();
  t.aps[0].bssid = "02-1C-00-00-00-01";
  WriteGroundTruth(dir.File("truth.json"), t);
  EXPECT_EQ(ReadGroundTruth(dir.File("truth.json")).aps.at(0).bssid, "02:1c:00:00:00:01");
}

TEST(GroundTruthIo, RejectsBadFieldsNamingThem) {
  testing::TempDir dir("gtbad");
  const std::string path = dir.File("truth.json");
  WriteGroundTruth(path, SmallTruth());
  std::string text = testing::ReadText(path);
  const std::string good = text;
  text.replace(text.find("\"gamma\": 2.75"), 13, "\"gamma\": \"x\"");
  testing::WriteText(path, text);
  try {
    ReadGroundTruth(path);
    FAIL();
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("aps[0].gamma"), std::string::npos) << e.what();
  }
  testing::WriteText(path, good.substr(0, good.size() / 2));
  EXPECT_THROW(ReadGroundTruth(path), ParseError);
  testing::WriteText(path, "{\"format\":\"iloc.session/1\"}");
  EXPECT_THROW(ReadGroundTruth(path), ParseError);
}

}  // namespace
}  // namespace iloc
