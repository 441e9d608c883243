#include "iloc/io/floor_plan.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "iloc/core/errors.h"
#include "test_util.h"

namespace iloc {
namespace {

// A 20 m x 10 m floor (lon 0..2, lat 0..1 in the file) with a 4 m x 4 m shop
// at x 8..12, y 3..7; the features' properties as given.
void WritePlan(const std::string& dir, const std::string& shop_type = "Polygon",
               const std::string& outline_properties = "{}",
               const std::string& shop_properties = "{}") {
  std::filesystem::create_directories(dir);
  testing::WriteText(dir + "/floor_info.json", R"({"map_info": {"width": 20, "height": 10}})");
  const std::string shop = R"([[0.8,0.3],[1.2,0.3],[1.2,0.7],[0.8,0.7],[0.8,0.3]])";
  testing::WriteText(dir + "/geojson_map.json",
                     R"({"type":"FeatureCollection","features":[
    {"type":"Feature","properties":)" +
                         outline_properties +
                         R"(,"geometry":{"type":"MultiPolygon","coordinates":
      [[[[0,0],[2,0],[2,1],[0,1],[0,0]]]]}},
    {"type":"Feature","properties":)" +
                         shop_properties + R"(,"geometry":{"type":")" + shop_type +
                         R"(","coordinates":[)" + shop + R"(]}}]})");
}

TEST(FloorPlan, ReadsTheIlcLayoutOntoTheFloorsMetres) {
  testing::TempDir dir("plan");
  WritePlan(dir.File("F1"));
  const FloorPlan plan = ReadIlcFloorPlan(dir.File("F1"));
  EXPECT_EQ(plan.width_m, 20);
  EXPECT_EQ(plan.height_m, 10);
  ASSERT_EQ(plan.outline.size(), 1u);  // the largest feature
  ASSERT_EQ(plan.obstacles.size(), 1u);
  // lon 1.2 -> 12 m, lat 0.7 -> 7 m.
  EXPECT_NEAR(plan.obstacles[0][0][2].x(), 12.0, 1e-9);
  EXPECT_NEAR(plan.obstacles[0][0][2].y(), 7.0, 1e-9);

  const WalkableGrid grid(plan, 0.1, 5.0);
  EXPECT_TRUE(grid.Walkable({2, 2}));
  EXPECT_TRUE(grid.Walkable({10, 1.5}));
  EXPECT_FALSE(grid.Walkable({10, 5}));
  // Distances to the nearest walkable place, to within a cell.
  EXPECT_NEAR(grid.DistanceAt({10, 5}), 2.0, 0.1);  // the shop's centre
  EXPECT_NEAR(grid.DistanceAt({9, 5}), 1.0, 0.1);
  EXPECT_NEAR(grid.DistanceAt({-3, 5}), 3.0, 0.1);  // outside the outline
  EXPECT_NEAR(grid.DistanceAt({23, 13}), std::hypot(3.0, 3.0), 0.1);
  EXPECT_EQ(grid.DistanceAt({5, 5}), 0.0);
  // 200 m^2 less the shop's 16.
  EXPECT_NEAR(grid.walkable_fraction(), 184.0 / 200.0, 0.01);
  EXPECT_EQ(plan.floor, "");  // no feature names one
}

// The floor a plan names (the tools warn when a session names another): its
// features' "floor" property when they agree, none when two differ.
TEST(FloorPlan, NamesTheFloorItsFeaturesAgreeOn) {
  testing::TempDir dir("plan_floor");
  WritePlan(dir.File("a"), "Polygon", R"({"floor": "F4", "name": "outline"})",
            R"({"floor": "F4"})");
  EXPECT_EQ(ReadIlcFloorPlan(dir.File("a")).floor, "F4");
  WritePlan(dir.File("b"), "Polygon", R"({"floor": "F4"})", R"({"floor": "F5"})");
  EXPECT_EQ(ReadIlcFloorPlan(dir.File("b")).floor, "");
  WritePlan(dir.File("c"), "Polygon", R"({"floor": "F4"})", R"({"floor": 4})");  // not a name
  EXPECT_EQ(ReadIlcFloorPlan(dir.File("c")).floor, "F4");
  WritePlan(dir.File("d"), "Polygon", R"({"floor": "F4"})", R"({"floor": ""})");  // none
  EXPECT_EQ(ReadIlcFloorPlan(dir.File("d")).floor, "F4");
}

TEST(FloorPlan, BadFilesAreRefusedNamingTheField) {
  testing::TempDir dir("bad_plan");
  auto error_of = [&](const std::string& sub) {
    try {
      ReadIlcFloorPlan(dir.File(sub));
    } catch (const ParseError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  WritePlan(dir.File("point"), "Point");
  EXPECT_NE(error_of("point").find("features[1].geometry.type"), std::string::npos)
      << error_of("point");
  WritePlan(dir.File("size"));
  testing::WriteText(dir.File("size/floor_info.json"),
                     R"({"map_info": {"width": -1, "height": 10}})");
  EXPECT_NE(error_of("size").find("map_info.width"), std::string::npos) << error_of("size");
  WritePlan(dir.File("json"));
  testing::WriteText(dir.File("json/geojson_map.json"), "{\"features\": [");
  EXPECT_NE(error_of("json").find("geojson_map.json"), std::string::npos) << error_of("json");
  EXPECT_NE(error_of("missing").find("floor_info.json"), std::string::npos) << error_of("missing");
  // Nothing walkable: the grid says so.
  WritePlan(dir.File("full"));
  FloorPlan plan = ReadIlcFloorPlan(dir.File("full"));
  plan.obstacles.push_back(plan.outline[0]);
  EXPECT_THROW(WalkableGrid(plan, 0.5), std::invalid_argument);
  EXPECT_THROW(WalkableGrid(plan, 0.0), std::invalid_argument);
}

// The shared ILC floors: the bounding-box transform puts every waypoint the
// walkers marked where people walk.
TEST(FloorPlan, IlcWaypointsAreWalkable) {
  const std::string site = testing::SharedData("ilc/site2");
  if (site.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  for (const char* floor : {"F3", "F4"}) {
    const WalkableGrid grid(ReadIlcFloorPlan(site + "/" + floor), 0.25);
    EXPECT_GT(grid.walkable_fraction(), 0.05);
    EXPECT_LT(grid.walkable_fraction(), 0.5);
    std::size_t n = 0, off = 0;
    for (const auto& e :
         std::filesystem::directory_iterator(site + "/" + floor + "/path_data_files")) {
      std::ifstream in(e.path());
      std::string line;
      while (std::getline(in, line)) {
        if (line.find("\tTYPE_WAYPOINT\t") == std::string::npos) continue;
        std::istringstream s(line);
        std::string t, type;
        double x = 0, y = 0;
        s >> t >> type >> x >> y;
        ++n;
        off += grid.DistanceAt({x, y}) > 0.5;
      }
    }
    EXPECT_GT(n, 100u) << floor;
    EXPECT_EQ(off, 0u) << floor << ": waypoints more than 0.5 m from walkable";
  }
}

}  // namespace
}  // namespace iloc
