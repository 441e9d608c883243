#include "iloc/io/wifi_datasets.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "iloc/core/errors.h"
#include "test_util.h"

namespace iloc {
namespace {

void ExpectParseError(const std::function<void()>& read, std::size_t line,
                      const std::string& needle) {
  try {
    read();
    ADD_FAILURE() << "accepted";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(UjiReader, ReadsAndRejectsBadRows) {
  testing::TempDir dir("uji");
  const std::string header = "WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID,SPACEID\n";
  testing::WriteText(
      dir.File("t.csv"),
      header + "-60,100,-7600.5,4864900.25,2,1,106\n100,-80,-7601,4864901,2,1,106\n");
  const RadioDataset d = ReadUjiIndoorLoc(dir.File("t.csv"));
  ASSERT_EQ(d.ap_ids.size(), 2u);
  ASSERT_EQ(d.samples.size(), 2u);
  EXPECT_EQ(d.samples[0].rssi_dbm[0], -60);
  EXPECT_FALSE(Heard(d.samples[0].rssi_dbm[1]));  // +100 = not heard
  EXPECT_EQ(d.samples[0].floor, 2);
  EXPECT_EQ(d.samples[0].building, 1);
  EXPECT_DOUBLE_EQ(d.samples[0].y_m, 4864900.25);
  testing::WriteText(dir.File("b.csv"), header + "-60,x,-7600,4864900,2,1,1\n");
  ExpectParseError([&] { ReadUjiIndoorLoc(dir.File("b.csv")); }, 2, "WAP002: 'x'");
  testing::WriteText(dir.File("c.csv"), header + "-60,-70,-7600,4864900,2,1\n");
  ExpectParseError([&] { ReadUjiIndoorLoc(dir.File("c.csv")); }, 2, "expected 7 columns");
  testing::WriteText(dir.File("d.csv"), header + "-60,55,-7600,4864900,2,1,1\n");
  ExpectParseError([&] { ReadUjiIndoorLoc(dir.File("d.csv")); }, 2, "is not a reading");
  testing::WriteText(dir.File("e.csv"), "A,B\n1,2\n");
  ExpectParseError([&] { ReadUjiIndoorLoc(dir.File("e.csv")); }, 1, "no WAP* columns");
}

TEST(SodReader, NotHeardMarkersAndApPositions) {
  testing::TempDir dir("sod");
  std::filesystem::create_directories(dir.path() / "CETC331");
  const std::string csv = (dir.path() / "CETC331" / "Training.csv").string();
  testing::WriteText(
      csv,
      "MAC1,MAC2,MAC3,ECoord,NCoord,FloorID,BuildingID,SceneID,UserID,PhoneID,SampleTimes\n"
      "-44,100,-105,45,17.5,1,1,1,4,3,1\n");
  const std::string aps = dir.File("aps.csv");
  testing::WriteText(aps,
                     "Building,ID,ECoord,NCoord,FloorID,MAC_2.4,Freq_2.4_MHz,MAC_5,Freq_5_MHz\n"
                     "CETC331,1,48.1,18.6,1,MAC1,2412,MAC2,5745\n"
                     "HCXY,1,1.0,2.0,1,MAC3,2412,MAC9,5745\n");
  const RadioDataset d = ReadSodIndoorLoc(csv, aps);
  EXPECT_EQ(d.samples[0].rssi_dbm[0], -44);
  EXPECT_FALSE(Heard(d.samples[0].rssi_dbm[1]));
  EXPECT_FALSE(Heard(d.samples[0].rssi_dbm[2]));  // -105 in the *_Avg files
  ASSERT_TRUE(d.ap_xy[0] && d.ap_xy[1]);
  EXPECT_DOUBLE_EQ(d.ap_xy[1]->x(), 48.1);
  EXPECT_FALSE(d.ap_xy[2]);  // MAC3 belongs to the other building
  EXPECT_THROW(ReadSodIndoorLoc(csv, aps, "NOWHERE"), ParseError);
}

TEST(MannheimReader, ScansAveragedDuplicatesAndApLocations) {
  testing::TempDir dir("mh");
  testing::WriteText(
      dir.File("trace.txt"),
      "# timestamp=2006-02-11\n"
      "t=1;id=00:02;pos=0.0,0.05,0.0;degree=0.0;00:14:BF:b1:97:8a=-43,2437000000,3;"
      "00:14:bf:b1:97:8a=-45,2437000000,3;02:64:fb:68:52:e6=-88,2447000000,1\n"
      "t=2;id=00:02;pos=1.0,2.0,0.0;degree=90.0;00:0f:a3:39:e1:c0=-52,2462000000,3\n");
  testing::WriteText(dir.File("aps.txt"),
                     "Macs x y\n00:14:bf:b1:97:8a 2.5 -0.8\n00:14:bf:b1:97:90 1.0 14.0\n");
  const RadioDataset d = ReadMannheim(dir.File("trace.txt"), dir.File("aps.txt"));
  ASSERT_EQ(d.samples.size(), 2u);
  // Two APs heard (the ad-hoc device is dropped) + one only in the AP file.
  ASSERT_EQ(d.ap_ids.size(), 3u);
  EXPECT_EQ(d.ap_ids[0], "00:14:bf:b1:97:8a");
  EXPECT_DOUBLE_EQ(d.samples[0].rssi_dbm[0], -44);  // -43 and -45 averaged
  EXPECT_TRUE(d.ap_xy[0].has_value());
  EXPECT_FALSE(d.ap_xy[1].has_value());
  EXPECT_DOUBLE_EQ(d.ap_xy[2]->y(), 14.0);
  EXPECT_EQ(d.samples[1].x_m, 1.0);
  testing::WriteText(dir.File("bad.txt"), "t=1;id=0;pos=0.0,0.0,0.0;00:14=-43,2437000000\n");
  ExpectParseError([&] { ReadMannheim(dir.File("bad.txt")); }, 1, "expected rssi,freq,mode");
  testing::WriteText(dir.File("bad2.txt"), "t=1;id=0;00:14=-43,2437000000,3\n");
  ExpectParseError([&] { ReadMannheim(dir.File("bad2.txt")); }, 1, "no pos=");
}

TEST(FengReader, GridUnitsToMetresAndCorridorAps) {
  testing::TempDir dir("feng");
  const std::string header =
      "X,Y,AP1 RTT(mm),AP2 RTT(mm),AP3 RTT(mm),AP4 RTT(mm),AP5 RTT(mm),AP1 RSS(dBm),AP2 RSS(dBm),"
      "AP3 RSS(dBm),AP4 RSS(dBm),AP5 RSS(dBm),LOS APs\n";
  testing::WriteText(dir.File("database_corridor_train.csv"),
                     header + "10.0,5.0,,100,200,300,400,,-61.0,-200,-66.0,-68.0,2 3\n");
  testing::WriteText(dir.File("aps.txt"),
                     "office\nAP X: 1,11,15,20,25\nAP Y: 5,-1,6,-1,5\n\ncorridor\nAP "
                     "X:2,17,38,48\nAP Y:7.5,6.8,9,5");
  const RadioDataset d = ReadFeng(dir.File("database_corridor_train.csv"), dir.File("aps.txt"));
  ASSERT_EQ(d.samples.size(), 1u);
  EXPECT_DOUBLE_EQ(d.samples[0].x_m, 6.0);  // 10 grid units of 0.6 m
  EXPECT_FALSE(Heard(d.samples[0].rssi_dbm[0]));
  EXPECT_FALSE(Heard(d.samples[0].rssi_dbm[2]));  // -200 = not heard
  EXPECT_EQ(d.samples[0].rssi_dbm[1], -61);
  EXPECT_FALSE(d.ap_xy[0]);                // corridor: AP1 absent
  EXPECT_DOUBLE_EQ(d.ap_xy[1]->x(), 1.2);  // AP2 at grid (2, 7.5)
  EXPECT_DOUBLE_EQ(d.ap_xy[4]->y(), 3.0);
  testing::WriteText(dir.File("database_office_x.csv"), "X,Y\n1,2\n");
  ExpectParseError([&] { ReadFeng(dir.File("database_office_x.csv")); }, 1, "not a Feng");
}

}  // namespace
}  // namespace iloc
