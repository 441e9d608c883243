#include "iloc/io/oxford_reader.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "iloc/core/errors.h"
#include "test_util.h"

namespace iloc {
namespace {

TEST(OxfordReader, FolderWithFootSwitchTruth) {
  testing::TempDir dir("ox");
  testing::WriteText(dir.File("accelerometer.csv"),
                     "100,3,0.1,5.2,8.2\n300,3,0.2,5.1,8.3\n200,3,0.3,5.0,8.4\n");
  // foot1 0->1 twice, foot2 0->1 once: 3 steps.
  testing::WriteText(dir.File("stepcounter.csv"), "1,0,0\n2,1,0\n3,1,1\n4,0,1\n5,1,0\n");
  const AccelRecording r = ReadOxfordRecording(dir.path().string());
  EXPECT_EQ(r.truth_steps, 3);
  ASSERT_EQ(r.t_ns.size(), 3u);
  EXPECT_EQ(r.unsorted_rows, 1u);  // sorted by time
  EXPECT_EQ(r.t_ns[1], 200);
  EXPECT_DOUBLE_EQ(r.accel_mps2[1].z(), 8.4);
}

TEST(OxfordReader, ValidationCsvSkipsTheZeroRowAndTakesTotals) {
  testing::TempDir dir("oxv");
  const std::string path = dir.File("user_hand.csv");
  testing::WriteText(path, "0,0,0,0,0,0,0\n10,1,2,9,0,0,0\n20,1,2,9.5,5,6,7\n");
  const AccelRecording r = ReadOxfordRecording(path);
  EXPECT_EQ(r.t_ns.size(), 2u);
  EXPECT_EQ(r.oxford_steps, 5);
  EXPECT_EQ(r.truth_steps, 6);
  EXPECT_EQ(r.android_steps, 7);
}

TEST(OxfordReader, MalformedRowsNameFileAndLine) {
  testing::TempDir dir("oxbad");
  testing::WriteText(dir.File("accelerometer.csv"), "100,3,0.1,5.2,8.2\n200,3,0.1,abc,8.2\n");
  try {
    ReadOxfordRecording(dir.path().string());
    FAIL();
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), 2u);
    EXPECT_NE(std::string(e.what()).find("column 4 'abc'"), std::string::npos) << e.what();
  }
  testing::WriteText(dir.File("accelerometer.csv"), "100,3,0.1,5.2\n");
  EXPECT_THROW(ReadOxfordRecording(dir.path().string()), ParseError);
  testing::WriteText(dir.File("accelerometer.csv"), "100,3,0.1,5.2,nan\n200,3,1,1,1\n");
  EXPECT_THROW(ReadOxfordRecording(dir.path().string()), ParseError);
  testing::WriteText(dir.File("accelerometer.csv"), "100,3,0.1,5.2,1\n200,3,1,1,1\n");
  testing::WriteText(dir.File("stepcounter.csv"), "1,0,2\n");
  EXPECT_THROW(ReadOxfordRecording(dir.path().string()), ParseError);
  EXPECT_THROW(ReadOxfordRecording(dir.File("nothing")), ParseError);
}

}  // namespace
}  // namespace iloc
