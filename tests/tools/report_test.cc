// The SVG primitives of the report: ticks, covariance ellipses, the plot's
// coordinate mapping and colours.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "iloc/io/floor_plan.h"
#include "iloc/solvers/map_changes.h"
#include "report.h"
#include "svg.h"
#include "test_util.h"

namespace iloc::tools {
namespace {

TEST(Svg, NiceTicksAreRoundAndCoverTheSpan) {
  EXPECT_EQ(NiceTicks({0, 10}, 5), (std::vector<double>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(NiceTicks({-3.7, 12.2}, 4), (std::vector<double>{0, 5, 10}));
  const std::vector<double> small = NiceTicks({0.013, 0.041}, 3);
  ASSERT_EQ(small.size(), 3u);
  EXPECT_NEAR(small[0], 0.02, 1e-12);
  EXPECT_NEAR(small[2], 0.04, 1e-12);
  EXPECT_TRUE(NiceTicks({1, 1}, 4).empty());
  EXPECT_TRUE(NiceTicks(Span::Empty(), 4).empty());
}

TEST(Svg, DegenerateSpansGiveNoTicksAndNoNanInTheFigure) {
  // Too narrow for its magnitude (the loop would never advance), not finite.
  EXPECT_TRUE(NiceTicks({1e17, 1e17 + 32}, 5).empty());
  EXPECT_TRUE(NiceTicks({0, INFINITY}, 5).empty());
  EXPECT_LE(NiceTicks({0, 1}, 1000).size(), 1001u);
  SvgPlot p({0, INFINITY}, {NAN, 1}, {});
  p.Polyline({{0, 0}, {1e300, -1e300}, {NAN, 1}}, "#000");
  p.Dot({INFINITY, 0}, 2, "#000");
  p.Segment({0, 0}, {NAN, 0}, "#000");
  p.Cell(0, 0, INFINITY, 1, "#000");
  const std::string svg = p.Svg();
  EXPECT_EQ(svg.find("nan"), std::string::npos) << svg;
  EXPECT_EQ(svg.find("inf"), std::string::npos) << svg;
}

TEST(Svg, CovarianceEllipseHasTheChiSquareAxesAndTheMajorDirection) {
  const double k2 = 5.991;  // 95 %, 2 dof
  EllipseAxes e = CovarianceEllipse((Eigen::Matrix2d() << 4, 0, 0, 1).finished(), k2);
  EXPECT_NEAR(e.a, std::sqrt(k2 * 4), 1e-12);
  EXPECT_NEAR(e.b, std::sqrt(k2), 1e-12);
  EXPECT_NEAR(std::sin(e.angle_radians), 0.0, 1e-12);  // along x
  // Rotated by 30 degrees.
  const double t = 30 * M_PI / 180;
  Eigen::Matrix2d R;
  R << std::cos(t), -std::sin(t), std::sin(t), std::cos(t);
  e = CovarianceEllipse(R * Eigen::Vector2d(9, 0.25).asDiagonal() * R.transpose(), k2);
  EXPECT_NEAR(e.a, 3 * std::sqrt(k2), 1e-9);
  EXPECT_NEAR(e.b, 0.5 * std::sqrt(k2), 1e-9);
  EXPECT_NEAR(std::sin(2 * (e.angle_radians - t)), 0.0, 1e-9);  // the axis, either sign
  // A singular covariance: a line, not NaN.
  e = CovarianceEllipse((Eigen::Matrix2d() << 1, 1, 1, 1).finished(), 1);
  EXPECT_NEAR(e.a, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(e.b, 0.0, 1e-6);
}

TEST(Svg, EqualAspectPlotMapsAMetreToTheSameLengthOnBothAxes) {
  SvgPlot::Options o;
  o.width_px = 600;
  o.height_px = 400;
  o.equal_aspect = true;
  SvgPlot p({0, 100}, {0, 20}, o);
  const double sx = p.Px(10) - p.Px(0), sy = p.Py(0) - p.Py(10);  // y points down
  EXPECT_GT(sx, 0);
  EXPECT_NEAR(sx, sy, 1e-9);
  // Without it, each axis fills its side.
  o.equal_aspect = false;
  SvgPlot q({0, 100}, {0, 20}, o);
  EXPECT_GT(q.Py(0) - q.Py(10), 2 * (q.Px(10) - q.Px(0)));
}

TEST(Svg, ViridisEndsAndEscaping) {
  EXPECT_EQ(Viridis(0), "#440154");
  EXPECT_EQ(Viridis(1), "#fde725");
  EXPECT_EQ(Viridis(-3), Viridis(0));
  EXPECT_EQ(Viridis(NAN), Viridis(0));
  EXPECT_EQ(XmlEscape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
  SvgPlot p({0, 1}, {0, 1}, {});
  p.Label({0.5, 0.5}, "<script>");
  EXPECT_EQ(p.Svg().find("<script>"), std::string::npos);
}

}  // namespace
}  // namespace iloc::tools

// --- The report's sections: changes, set aside, the floor plan -----------

namespace iloc::tools {
namespace {

// How often `needle` occurs in `hay` between `from` and `to`.
std::size_t Occurrences(const std::string& hay, const std::string& needle, std::size_t from = 0,
                        std::size_t to = std::string::npos) {
  std::size_t n = 0;
  for (std::size_t at = hay.find(needle, from); at != std::string::npos && at < to;
       at = hay.find(needle, at + 1)) {
    ++n;
  }
  return n;
}

// The HTML of one figure (from its <figure data-figure="id"> to </figure>).
std::string FigureOf(const std::string& html, const std::string& id) {
  const std::size_t b = html.find("<figure data-figure=\"" + id + "\"");
  if (b == std::string::npos) return "";
  return html.substr(b, html.find("</figure>", b) - b);
}

std::string SectionOf(const std::string& html, const std::string& id) {
  const std::size_t b = html.find("<section id=\"" + id + "\"");
  if (b == std::string::npos) return "";
  return html.substr(b, html.find("</section>", b) - b);
}

// A build folder as build-map writes it, small: four APs in map.json, one
// trajectory, and `summary` as summary.json.
void WriteBuildFolder(const std::string& dir, const nlohmann::json& summary) {
  std::filesystem::create_directories(dir + "/trajectories");
  nlohmann::json map = {{"format", "iloc.map/1"}, {"frame", "session"}, {"kind", "rssi"}};
  map["landmarks"] = nlohmann::json::array();
  const std::vector<std::pair<std::string, Eigen::Vector2d>> aps = {
      {"ap:kept", {10, 10}}, {"ap:new", {30, 12}}, {"ap:moved", {42, 30}}, {"ap:kept2", {60, 40}}};
  for (const auto& [id, xy] : aps) {
    map["landmarks"].push_back({{"id", id},
                                {"x_m", xy.x()},
                                {"y_m", xy.y()},
                                {"cov_m2", {0.25, 0.0, 0.36}},
                                {"a_dbm", -40.0},
                                {"gamma", 2.5},
                                {"readings", 120}});
  }
  testing::WriteText(dir + "/map.json", map.dump(1));
  testing::WriteText(dir + "/summary.json", summary.dump(1));
  std::string csv = "t_s,x_m,y_m,dr_x_m,dr_y_m\n";
  for (int i = 0; i <= 40; ++i) {
    csv += std::to_string(i) + "," + std::to_string(5 + 1.5 * i) + ",20," +
           std::to_string(5 + 1.6 * i) + ",21\n";
  }
  testing::WriteText(dir + "/trajectories/walker-1.csv", csv);
}

nlohmann::json Changes() {
  return {{"format", "iloc.changes/1"},
          {"previous_map", "/maps/night1/map.json"},
          {"thresholds", {{"min_move_m", 3.0}, {"min_mahalanobis2", 13.8}}},
          {"added", {{{"id", "ap:new"}, {"x_m", 30.0}, {"y_m", 12.0}}}},
          {"removed",
           {{{"id", "ap:gone"}, {"x_m", 50.0}, {"y_m", 8.0}},
            {{"id", "ap:quiet"}, {"x_m", 20.0}, {"y_m", 45.0}}}},
          {"moved",
           {{{"id", "ap:moved"},
             {"from_m", {34.0, 30.0}},
             {"to_m", {42.0, 30.0}},
             {"distance_m", 8.0},
             {"mahalanobis2", 96.5}}}},
          {"unchanged", 2}};
}

// A nightly run's folder: the section says changes.json's counts in its
// first line, draws each change (moved: an arrow) and has a row per AP with
// its evidence. Before: no such section.
TEST(Report, ChangesSectionHasTheCountsOfChangesJson) {
  testing::TempDir dir("changes");
  const std::string out = dir.File("map");
  nlohmann::json summary = {
      {"sessions", 1},
      {"released", {"ap:moved"}},
      {"dropped",
       {{{"id", "ap:gone"}, {"readings", 3}, {"reason", "read 3 times (fewer than 5)"}}}}};
  WriteBuildFolder(out, summary);
  testing::WriteText(out + "/changes.json", Changes().dump(1));
  std::vector<std::string> figures;
  const std::string html = MakeReport(out, nullptr, {}, &figures);
  const std::string sec = SectionOf(html, "changes");
  ASSERT_FALSE(sec.empty()) << "no changes section";
  EXPECT_NE(
      sec.find("<p class=\"lead\">Since the previous map (/maps/night1/map.json): 1 new, 2 gone, "
               "1 moved, 2 unchanged (changes.json).</p>"),
      std::string::npos)
      << sec.substr(0, 600);
  // A row per AP of changes.json, of its kind.
  EXPECT_EQ(Occurrences(sec, "<tr class=\"new\">"), 1u);
  EXPECT_EQ(Occurrences(sec, "<tr class=\"gone\">"), 2u);
  EXPECT_EQ(Occurrences(sec, "<tr class=\"moved\">"), 1u);
  // The evidence: the distance and Mahalanobis of the move, its release,
  // tonight's readings from map.json; why a gone AP is not in the map.
  EXPECT_NE(sec.find("<td>8.00</td><td>96.5</td><td>120</td>"), std::string::npos);
  EXPECT_NE(sec.find("its prior released"), std::string::npos);
  EXPECT_NE(sec.find("left out tonight: read 3 times (fewer than 5)"), std::string::npos);
  EXPECT_NE(sec.find("no reading of it tonight"), std::string::npos);  // ap:quiet
  // The figure: one arrow (its head a filled orange path) for the one move.
  const std::string fig = FigureOf(html, "changes");
  ASSERT_FALSE(fig.empty());
  EXPECT_EQ(Occurrences(fig, "Z\" fill=\"#ff7f0e\"/>"), 1u);
  EXPECT_NE(fig.find("ap:moved: moved 8.0 m"), std::string::npos);
  EXPECT_NE(std::find(figures.begin(), figures.end(), "changes"), figures.end());
  // Without changes.json there is no section; a damaged one is said in one
  // line, and the rest of the page is made.
  std::filesystem::remove(out + "/changes.json");
  EXPECT_TRUE(SectionOf(MakeReport(out, nullptr), "changes").empty());
  for (const std::string& bad :
       {std::string("{not json"), std::string("{\"format\":\"iloc.changes/1\"}"),
        Changes().dump().replace(Changes().dump().find("96.5"), 4, "\"x\"")}) {
    testing::WriteText(out + "/changes.json", bad);
    std::vector<std::string> f;
    std::string page;
    ASSERT_NO_THROW(page = MakeReport(out, nullptr, {}, &f)) << bad;
    const std::string s = SectionOf(page, "changes");
    EXPECT_NE(s.find("<p class=\"lead\">changes.json could not be read ("), std::string::npos) << s;
    EXPECT_EQ(std::find(f.begin(), f.end(), "changes"), f.end());
    EXPECT_NE(page.find("data-figure=\"floor\""), std::string::npos);
  }
}

// A simulated venue's walls (from its truth) lie under every figure in map
// coordinates, the changes figure among them; without the truth, none.
// Before: the changes figure drew no walls.
TEST(Report, SimulatedWallsAreDrawnUnderTheChangesFigureToo) {
  testing::TempDir dir("walls");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 1}});
  testing::WriteText(out + "/changes.json", Changes().dump(1));
  GroundTruth truth;
  truth.building.max_x_m = 70;
  truth.building.max_y_m = 50;
  truth.building.walls = {{0, 0, 70, 0, 3}, {0, 25, 50, 25, 3}, {70, 0, 70, 50, 3}};
  const std::string wall = "stroke=\"#cccccc\" stroke-width=\"1.5\"";
  const std::string with = MakeReport(out, &truth, {});
  const std::string without = MakeReport(out, nullptr, {});
  for (const std::string id : {"floor", "changes", "trajectories"}) {
    EXPECT_EQ(Occurrences(FigureOf(with, id), wall), 3u) << id;
    EXPECT_EQ(Occurrences(FigureOf(without, id), wall), 0u) << id;
  }
}

// changes.json with tonight's evidence, written by the library and read by
// the report (the round trip): the ellipses of a moved AP (the previous
// map's dashed, tonight's solid), the walking near each AP in the table, and
// the wording that tells a strong case of a gone AP (no reading over much
// walking near it) from no evidence (little walking, or heard tonight).
TEST(Report, ChangesWithEvidenceDrawEllipsesAndTellStrongFromWeak) {
  testing::TempDir dir("changes_evidence");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 1}});
  auto ap = [](const std::string& id, double x, double y) {
    MapAp a;
    a.id = id;
    a.xy_m = {x, y};
    a.covariance_m2 = Eigen::Vector2d(0.25, 0.36).asDiagonal();
    a.readings = 120;
    return a;
  };
  LandmarkMap before, after;
  before.aps = {ap("ap:kept", 10, 10),        ap("ap:moved", 34, 30), ap("ap:kept2", 60, 40),
                ap("ap:walked-past", 30, 22), ap("ap:far", 20, 45),   ap("ap:heard", 50, 20)};
  before.aps[1].covariance_m2 = Eigen::Vector2d(1.0, 4.0).asDiagonal();
  after.aps = {ap("ap:kept", 10, 10), ap("ap:new", 30, 12), ap("ap:moved", 42, 30),
               ap("ap:kept2", 60, 40)};
  // Tonight's walk (as WriteBuildFolder's trajectory) along y = 20 from x = 5 to 65.
  RefinedTrack walk;
  for (int i = 0; i <= 40; ++i) walk.node_xy_m.push_back({5 + 1.5 * i, 20});
  Track t;
  for (int i = 0; i < 14; ++i) t.readings.push_back({i, "ap:heard", -88});
  for (int i = 0; i < 120; ++i) t.readings.push_back({i, "ap:moved", -60});
  MapChangeOptions o;
  MapChanges c = CompareMaps(before, after, o);
  AddChangeEvidence({t}, {walk}, after, o, &c);
  WriteMapChanges(out + "/changes.json", c, "/maps/night1/map.json", o);
  const std::string html = MakeReport(out, nullptr);
  const std::string sec = SectionOf(html, "changes");
  ASSERT_FALSE(sec.empty());
  // The counts are changes.json's.
  EXPECT_NE(sec.find(": 1 new, 3 gone (1 confirmed), 1 moved (0 confirmed), 2 unchanged "
                     "(changes.json).</p>"),
            std::string::npos)
      << sec.substr(0, 600);
  // Walked past (2 m off the walk): 2 sqrt(100 - 4) = 19.6 m within 10 m,
  // no reading: the strong case. 25 m off: nothing walked near, no evidence.
  EXPECT_NE(sec.find("<td>0</td><td>20</td><td>-</td><td>confirmed</td><td>no reading tonight over "
                     "19.6 m walked within 10 m</td>"),
            std::string::npos)
      << sec;
  EXPECT_NE(
      sec.find("<td>0</td><td>0</td><td>-</td><td>unconfirmed</td><td>not heard, but only 0.0 m "
               "walked within 10 m (10 m needed)</td>"),
      std::string::npos);
  // Heard 14 times tonight, none used: not evidence that it is gone.
  EXPECT_NE(
      sec.find("<td>14 (0 used)</td><td>20</td><td>-</td><td>unconfirmed</td><td>heard 14 times "
               "tonight but not mapped</td>"),
      std::string::npos);
  // The moved AP: its readings tonight (120 heard, all used) and the walking
  // near both places (10 m and more off the walk: 0 m); Mahalanobis^2 of 8 m
  // under 1 + 0.25 m^2 along x.
  EXPECT_NE(sec.find("<th>walked near (m)</th>"), std::string::npos);
  EXPECT_NE(sec.find("<td>8.00</td><td>51.2</td><td>120</td><td>0 / 0</td>"), std::string::npos)
      << sec;
  EXPECT_NE(sec.find("weak: only 0 m walked within 10 m of tonight&#39;s position"),
            std::string::npos);
  // With the previous night (it walked y = 12 past the new AP and never
  // heard it): the new AP's verdict and reason, and its count in the lead.
  {
    PreviousNight previous;
    previous.present = true;
    previous.walks = {{{0, 12}, {60, 12}}};
    MapChanges with = CompareMaps(before, after, o);
    AddChangeEvidence({t}, {walk}, after, o, &with, nullptr, &previous);
    WriteMapChanges(out + "/changes.json", with, "/maps/night1/map.json", o);
    const std::string s2 = SectionOf(MakeReport(out, nullptr), "changes");
    EXPECT_NE(s2.find(": 1 new (1 confirmed), 3 gone (1 confirmed)"), std::string::npos)
        << s2.substr(0, 600);
    EXPECT_NE(s2.find("<td>confirmed</td><td>not in the previous map; the previous night walked "
                      "20.0 m within 10 m and never heard it</td>"),
              std::string::npos)
        << s2;
    WriteMapChanges(out + "/changes.json", c, "/maps/night1/map.json", o);
  }
  // The ellipses: the moved AP's previous (dashed, major axis along y:
  // sigma 2 m) and tonight's (solid), the gone APs' previous, the new AP's
  // tonight's; unchanged APs have none in this figure.
  const std::string fig = FigureOf(html, "changes");
  EXPECT_EQ(Occurrences(fig, "<ellipse"), 6u);  // moved x2, 3 gone, 1 new
  EXPECT_EQ(Occurrences(fig, "stroke-dasharray=\"4,3\" stroke=\"#ff7f0e\""), 1u);
  EXPECT_EQ(Occurrences(fig, "fill=\"#ff7f0e\" fill-opacity=\"0.12\""), 1u);
  EXPECT_EQ(Occurrences(fig, "stroke-dasharray=\"4,3\" stroke=\"#d62728\""), 3u);
  EXPECT_EQ(Occurrences(fig, "fill=\"#2ca02c\" fill-opacity=\"0.12\""), 1u);
  EXPECT_NE(fig.find("the previous map&#39;s dashed, tonight&#39;s solid"), std::string::npos);
  // A changes.json with the evidence but written before the verdicts: the
  // report's own wording, the threshold near_radius_m, no confirmed counts.
  {
    nlohmann::json before_verdicts =
        nlohmann::json::parse(testing::ReadText(out + "/changes.json"));
    before_verdicts.erase("confirmed");
    for (const char* key : {"added", "removed", "moved"}) {
      for (auto& e : before_verdicts[key]) {
        e.erase("verdict");
        e.erase("reason");
      }
    }
    before_verdicts["thresholds"].erase("gone_walked_near_m");
    testing::WriteText(out + "/changes.json", before_verdicts.dump(1));
    const std::string s2 = SectionOf(MakeReport(out, nullptr), "changes");
    EXPECT_NE(s2.find(": 1 new, 3 gone, 1 moved, 2 unchanged (changes.json).</p>"),
              std::string::npos);
    EXPECT_NE(s2.find("<td>-</td><td>gone: 0 readings over 20 m walked within 10 m</td>"),
              std::string::npos)
        << s2;
    EXPECT_NE(s2.find("not evidence: heard 14 times tonight, 20 m walked within 10 m"),
              std::string::npos);
    EXPECT_NE(s2.find("not evidence: only 0 m walked within 10 m (0 readings)"), std::string::npos);
  }
  // An older changes.json (Changes(): no covariances, no evidence): the same
  // table without the walking ("-"), tonight's ellipses from map.json only.
  testing::WriteText(out + "/changes.json", Changes().dump(1));
  const std::string old_html = MakeReport(out, nullptr);
  const std::string old_sec = SectionOf(old_html, "changes");
  EXPECT_NE(old_sec.find("<td>8.00</td><td>96.5</td><td>120</td><td>-</td>"), std::string::npos)
      << old_sec;
  EXPECT_NE(old_sec.find("no reading of it tonight"), std::string::npos);
  EXPECT_EQ(old_sec.find("walked within"), std::string::npos);
  const std::string old_fig = FigureOf(old_html, "changes");
  EXPECT_EQ(Occurrences(old_fig, "stroke-dasharray=\"4,3\""), 0u);
  EXPECT_EQ(Occurrences(old_fig, "<ellipse"), 2u);  // the new and moved APs in map.json
  // A damaged evidence field is said, as any other.
  nlohmann::json bad = nlohmann::json::parse(testing::ReadText(dir.File("map/changes.json")));
  bad["moved"][0]["walked_near_m"] = "far";
  bad["moved"][0]["to_cov_m2"] = {1, 2};
  testing::WriteText(out + "/changes.json", bad.dump());
  EXPECT_NE(
      SectionOf(MakeReport(out, nullptr), "changes").find("changes.json could not be read (field"),
      std::string::npos);
}

// Everything build-map set aside, with its reason: sessions (a trajectory
// of one drawn grey, or said to be missing), APs, loosened priors, unplaced
// sessions, dropped landmarks counted by reason, and the models chosen.
TEST(Report, SetAsideSectionListsEachExcludedSessionWithItsReason) {
  testing::TempDir dir("set_aside");
  const std::string out = dir.File("map");
  nlohmann::json summary = {
      {"sessions", 1},
      {"excluded_sessions",
       {{{"session", "elsewhere"},
         {"reason", "its readings do not fit <the map> (median 3.1 sigma)"}},
        {{"session", "ghost"}, {"reason", "heading bias 2.9 rad"}}}},
      {"excluded_aps", {{{"id", "ap:odd"}, {"readings", 465}, {"reason", "path loss gamma 7.9"}}}},
      {"loosened_priors",
       {{{"session", "walker-1"},
         {"prior", "heading_bias"},
         {"estimate", 0.8727},
         {"sigmas", 4.3},
         {"sigma_from", 0.2},
         {"sigma_to", 0.5}}}},
      {"unplaced_sessions", {"lost"}},
      {"dropped",
       {{{"id", "a1"}, {"readings", 3}, {"reason", "read 3 times (fewer than 5)"}},
        {{"id", "a2"}, {"readings", 4}, {"reason", "read 4 times (fewer than 5)"}},
        {{"id", "a3"},
         {"readings", 40},
         {"reason", "not placed by the data: position sigma 12.5 m > 10 m"}}}},
      {"models",
       {{{"model", "heading_drift"},
         {"chosen", "off"},
         {"criterion", "held-out readings"},
         {"evidence", {{"off", 1.25}, {"on", "not usable"}}}}}}};
  WriteBuildFolder(out, summary);
  // A trajectory of one set-aside session is there (left from elsewhere).
  testing::WriteText(out + "/trajectories/ghost.csv",
                     "t_s,x_m,y_m,dr_x_m,dr_y_m\n0,1,1,1,1\n1,5,1,5,2\n2,9,3,9,4\n");
  std::vector<std::string> figures;
  const std::string html = MakeReport(out, nullptr, {}, &figures);
  const std::string sec = SectionOf(html, "set-aside");
  ASSERT_FALSE(sec.empty());
  EXPECT_NE(
      sec.find(
          "<p class=\"lead\">Set aside: 2 sessions and 1 AP that did not fit; 1 prior "
          "loosened; 1 session unplaced; 3 landmarks dropped (2 reasons); 1 model chosen.</p>"),
      std::string::npos)
      << sec.substr(0, 800);
  // Each session with its reason (escaped) and where its trajectory is.
  EXPECT_NE(
      sec.find("<tr><td>elsewhere</td><td>its readings do not fit &lt;the map&gt; (median 3.1 "
               "sigma)</td><td>none (build-map writes no trajectory for it)</td></tr>"),
      std::string::npos);
  EXPECT_NE(sec.find("<tr><td>ghost</td><td>heading bias 2.9 rad</td><td>trajectories/ghost.csv, "
                     "drawn grey in the trajectory figure</td></tr>"),
            std::string::npos);
  EXPECT_EQ(html.find("<the map>"), std::string::npos);
  EXPECT_NE(sec.find("<td>ap:odd</td><td>465</td><td>path loss gamma 7.9</td>"), std::string::npos);
  EXPECT_NE(sec.find("<td>walker-1</td><td>heading_bias</td><td>50.0 deg</td><td>4.3</td>"),
            std::string::npos);
  EXPECT_NE(sec.find("<td>lost</td>"), std::string::npos);
  EXPECT_NE(sec.find("<td>read N times (fewer than N)</td><td>2</td><td>7</td>"),
            std::string::npos);
  EXPECT_NE(
      sec.find("<td>not placed by the data: position sigma N m &gt; N m</td><td>1</td><td>40</td>"),
      std::string::npos);
  EXPECT_NE(sec.find("<tr class=\"total\"><td>all</td><td>3</td><td>47</td>"), std::string::npos);
  EXPECT_NE(sec.find("<b>off: 1.25</b><br>on: not usable"), std::string::npos);
  // The set-aside walk: its own panel, grey, and grey in the floor figure;
  // the map's walk is not.
  const std::string traj = FigureOf(html, "trajectories");
  EXPECT_NE(traj.find("ghost (set aside)"), std::string::npos);
  EXPECT_EQ(Occurrences(traj, "stroke=\"#9a9a9a\""), 1u);
  EXPECT_EQ(Occurrences(FigureOf(html, "floor"), "<polyline fill=\"none\" stroke=\"#9a9a9a\""), 1u);
  // A refinement start kept as it is: the sigma chosen beside it is said
  // not to be used by it; with a solved start it is shown as it is.
  auto refine_models = [&](const std::string& start) {
    nlohmann::json s = summary;
    s["models"] = {{{"model", "refine_rssi_sigma_db"}, {"chosen", "1000"}, {"evidence", {}}},
                   {{"model", "refine_start"}, {"chosen", start}, {"evidence", {}}}};
    WriteBuildFolder(out, s);
    return SectionOf(MakeReport(out, nullptr), "set-aside");
  };
  EXPECT_NE(refine_models("dead-reckoning as is")
                .find("<td>1000 (not used while the start &#39;dead-reckoning as is&#39; is kept"),
            std::string::npos);
  EXPECT_NE(refine_models("lowest-cost").find("<td>refine_rssi_sigma_db</td><td>1000</td>"),
            std::string::npos);
  // Nothing set aside: the section says so; no summary: one line.
  WriteBuildFolder(out, {{"sessions", 1}, {"excluded_sessions", nlohmann::json::array()}});
  const std::string nothing = SectionOf(MakeReport(out, nullptr), "set-aside");
  EXPECT_NE(nothing.find("Set aside: 0 sessions and 0 APs that did not fit; 0 priors loosened"),
            std::string::npos);
  EXPECT_NE(nothing.find("<p>No sessions set aside, APs set aside, priors loosened, sessions "
                         "unplaced, landmarks dropped or models chosen.</p>"),
            std::string::npos)
      << nothing;
  EXPECT_EQ(nothing.find("<table"), std::string::npos);
  testing::WriteText(out + "/summary.json", "{\"sessions\": ");
  std::string page;
  ASSERT_NO_THROW(page = MakeReport(out, nullptr));
  EXPECT_NE(page.find("<p class=\"note\">summary.json could not be read ("), std::string::npos);
  EXPECT_NE(SectionOf(page, "set-aside").find("No readable summary.json"), std::string::npos);
  // Entries of the wrong form are counted, not fatal.
  WriteBuildFolder(out, {{"excluded_sessions", {42, {{"session", "x"}}}}, {"models", "none"}});
  ASSERT_NO_THROW(page = MakeReport(out, nullptr));
  EXPECT_NE(SectionOf(page, "set-aside").find("2 entries of summary.json could not be read"),
            std::string::npos);
}

// An ILC floor folder of a square floor (100 x 80 m) with two shops; its
// outline names `floor` when one is given (ILC's features do).
void WritePlan(const std::string& dir, const std::string& floor = "") {
  std::filesystem::create_directories(dir);
  // lon/lat spanning [0, 100] x [0, 80] m of the waypoints' frame.
  auto ll = [](double x, double y) { return nlohmann::json{120.0 + x * 1e-5, 30.0 + y * 1e-5}; };
  auto square = [&](double x0, double y0, double x1, double y1) {
    return nlohmann::json{{ll(x0, y0), ll(x1, y0), ll(x1, y1), ll(x0, y1), ll(x0, y0)}};
  };
  nlohmann::json g = {{"type", "FeatureCollection"}};
  g["features"] = {{{"type", "Feature"},
                    {"geometry", {{"type", "Polygon"}, {"coordinates", square(0, 0, 100, 80)}}}},
                   {{"type", "Feature"},
                    {"geometry", {{"type", "Polygon"}, {"coordinates", square(5, 25, 25, 40)}}}},
                   {{"type", "Feature"},
                    {"geometry", {{"type", "Polygon"}, {"coordinates", square(50, 10, 90, 18)}}}}};
  if (!floor.empty()) g["features"][0]["properties"] = {{"floor", floor}};
  testing::WriteText(dir + "/geojson_map.json", g.dump());
  testing::WriteText(dir + "/floor_info.json", "{\"map_info\": {\"width\": 100, \"height\": 80}}");
}

// A summary naming a floor plan: its walkable area and shops are drawn in
// every figure in map coordinates, before (under) the APs and walks; a
// plan that cannot be read is one line, and the figures are drawn without.
TEST(Report, FloorPlanNamedInTheSummaryIsDrawnUnderTheMapFigures) {
  testing::TempDir dir("plan");
  const std::string out = dir.File("map");
  WritePlan(dir.File("F1"));
  WriteBuildFolder(out, {{"sessions", 1}, {"floor_plan", dir.File("F1")}});
  testing::WriteText(out + "/changes.json", Changes().dump());
  const std::string html = MakeReport(out, nullptr);
  for (const std::string id : {"floor", "trajectories", "changes", "radio-map"}) {
    const std::string fig = FigureOf(html, id);
    ASSERT_FALSE(fig.empty()) << id;
    const std::size_t panels = id == "radio-map" ? 4 : 1;  // a heat map per AP
    EXPECT_EQ(Occurrences(fig, "<path class=\"plan-area\""), panels) << id;
    EXPECT_EQ(Occurrences(fig, "<path class=\"plan-shop\""), 2 * panels) << id;
    // Under the data: the plan comes before the first marker and walk
    // (the radio map has neither here: its outlines go over the heat cells).
    const std::size_t plan = fig.find("class=\"plan-");
    if (id == "floor" || id == "changes") {  // APs as circles
      const std::size_t marker = fig.find("<circle", fig.find("clip-path"));
      ASSERT_NE(marker, std::string::npos) << id;
      EXPECT_LT(plan, marker) << id;
    }
    if (id == "floor" || id == "trajectories") {
      const std::size_t walk = fig.find("<polyline");
      ASSERT_NE(walk, std::string::npos) << id;
      EXPECT_LT(plan, walk) << id;
    }
  }
  EXPECT_NE(html.find("<th>floor plan</th><td>" + dir.File("F1") + " (2 shops; 100 x 80 m)</td>"),
            std::string::npos);
  EXPECT_EQ(html.find("a plan of another floor"), std::string::npos);
  {
    // A plan that names another floor than the map's: drawn, and said.
    nlohmann::json map = nlohmann::json::parse(testing::ReadText(out + "/map.json"));
    map["floor"] = "F1";
    testing::WriteText(out + "/map.json", map.dump());
    WritePlan(dir.File("F2"), "F2");
    ReportOptions other;
    other.floor_plan = dir.File("F2");
    const std::string page = MakeReport(out, nullptr, other);
    EXPECT_NE(page.find("class=\"plan-"), std::string::npos);
    EXPECT_NE(page.find("The floor plan " + dir.File("F2") +
                        " (--floor-plan) is of floor &#39;F2&#39;, the map of floor &#39;F1&#39;: "
                        "a plan of another floor?"),
              std::string::npos);
    WritePlan(dir.File("F1b"), "F1");  // the map's floor: nothing said
    other.floor_plan = dir.File("F1b");
    EXPECT_EQ(MakeReport(out, nullptr, other).find("a plan of another floor"), std::string::npos);
  }
  // --floor-plan overrides; one that cannot be read is one line, no plan.
  ReportOptions o;
  o.floor_plan = dir.File("nowhere");
  std::string page;
  ASSERT_NO_THROW(page = MakeReport(out, nullptr, o));
  EXPECT_EQ(page.find("class=\"plan-"), std::string::npos);
  EXPECT_EQ(Occurrences(page, "<p class=\"note\">The floor plan " + dir.File("nowhere") +
                                  " (--floor-plan) could not be read ("),
            1u);
  EXPECT_NE(page.find("data-figure=\"floor\""), std::string::npos);
  testing::WriteText(dir.File("F1/geojson_map.json"), "{\"type\": \"FeatureCollection\"");
  ASSERT_NO_THROW(page = MakeReport(out, nullptr));
  EXPECT_EQ(page.find("class=\"plan-"), std::string::npos);
  EXPECT_NE(page.find("(summary.json floor_plan) could not be read ("), std::string::npos);
  WriteBuildFolder(out, {{"floor_plan", 7}});
  ASSERT_NO_THROW(page = MakeReport(out, nullptr));
  EXPECT_NE(page.find("floor_plan is not a folder name"), std::string::npos);
}

// The ILC F3 floor (real data): every shop of the plan drawn in the floor
// figure.
TEST(Report, TheIlcF3PlanIsDrawnWithEveryShop) {
  const std::string floor = testing::SharedData("ilc/site2/F3");
  if (floor.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  const FloorPlan plan = ReadIlcFloorPlan(floor);
  testing::TempDir dir("f3");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 1}, {"floor_plan", floor}});
  const std::string html = MakeReport(out, nullptr);
  const std::string fig = FigureOf(html, "floor");
  EXPECT_EQ(Occurrences(fig, "<path class=\"plan-shop\""), plan.obstacles.size());
  EXPECT_EQ(Occurrences(fig, "<path class=\"plan-area\""), plan.outline.size());
  EXPECT_GT(plan.obstacles.size(), 200u);
}

// build-map --floor-plan records the plan's folder (absolute) in
// summary.json, so that its report and `iloc report` draw it; --floor-plan
// given to iloc report overrides it, and one that cannot be read is a line
// of the page, not a failure.
TEST(Report, BuildMapRecordsItsFloorPlanForIlocReport) {
  const std::string floor = testing::SharedData("ilc/site2/F3");
  if (floor.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("plan_cli");
  const std::string p = floor + "/path_data_files/";
  // Given relative to the working folder, with a trailing slash.
  const std::string relative = std::filesystem::relative(floor, dir.path()).string() + "/";
  const std::string iloc = testing::ShellQuote(ILOC_BINARY);
  int code = 0;
  testing::Run("cd " + testing::ShellQuote(dir.path().string()) + " && " + iloc +
                   " build-map --format ilc --input " + p + "5dd38ffd27889b0006b76aca.txt " + p +
                   "5dd38fff44333f00067aa387.txt " + p + "5dd3901227889b0006b76ad4.txt --out " +
                   dir.File("m") + " --floor-plan " + testing::ShellQuote(relative) +
                   " --quiet > /dev/null",
               &code);
  ASSERT_EQ(code, 0);
  const nlohmann::json summary =
      nlohmann::json::parse(testing::ReadText(dir.File("m/summary.json")));
  ASSERT_TRUE(summary.contains("floor_plan")) << "summary.json does not name the floor plan";
  const std::string recorded = summary["floor_plan"].get<std::string>();
  EXPECT_TRUE(std::filesystem::path(recorded).is_absolute()) << recorded;
  EXPECT_EQ(std::filesystem::path(recorded).filename(), "F3") << recorded;
  EXPECT_TRUE(std::filesystem::equivalent(recorded, floor)) << recorded;
  const std::string page = testing::ReadText(dir.File("m/report.html"));
  const std::size_t shops = ReadIlcFloorPlan(floor).obstacles.size();
  EXPECT_EQ(Occurrences(FigureOf(page, "floor"), "<path class=\"plan-shop\""), shops);
  // iloc report finds it the same way: the same page.
  testing::Run(iloc + " report --map " + dir.File("m") + " --out " + dir.File("again.html"), &code);
  ASSERT_EQ(code, 0);
  EXPECT_TRUE(testing::ReadText(dir.File("again.html")) == page);  // (no diff of 1 MB pages)
  // Overridden by a plan that is not there: refused as every command
  // refuses it, and no page written.
  const std::string said =
      testing::Run(iloc + " report --map " + dir.File("m") + " --out " + dir.File("none.html") +
                       " --floor-plan " + dir.File("nowhere") + " 2>&1",
                   &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(said.find("--floor-plan " + dir.File("nowhere") + ": no such folder"),
            std::string::npos)
      << said;
  EXPECT_FALSE(std::filesystem::exists(dir.File("none.html")));
  // One the summary names that has gone since: said on the page, which is
  // drawn without it.
  nlohmann::json moved = summary;
  moved["floor_plan"] = dir.File("nowhere");
  testing::WriteText(dir.File("m/summary.json"), moved.dump());
  testing::Run(iloc + " report --map " + dir.File("m") + " --out " + dir.File("none.html"), &code);
  EXPECT_EQ(code, 0);
  const std::string without = testing::ReadText(dir.File("none.html"));
  EXPECT_EQ(without.find("class=\"plan-"), std::string::npos);
  EXPECT_NE(without.find("<p class=\"note\">The floor plan " + dir.File("nowhere") +
                         " (summary.json floor_plan) could not be read ("),
            std::string::npos);
}

}  // namespace
}  // namespace iloc::tools

// --- Figures that degrade gracefully ------------------------------------

namespace iloc::tools {
namespace {

// The error-along figure names every session in full (a table under the
// plot and each line's hover text), not cut with "~" to fit the legend.
TEST(Report, ErrorAlongNamesEachSessionInFull) {
  testing::TempDir dir("full_ids");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 1}});
  const std::string id = "5dd38ffd27889b0006b76aca-long-session";  // 37 characters
  std::filesystem::rename(out + "/trajectories/walker-1.csv", out + "/trajectories/" + id + ".csv");
  testing::WriteText(out + "/marks.csv",
                     "session,t_s,mark_x_m,mark_y_m,x_m,y_m,dr_x_m,dr_y_m,anchor\n" + id +
                         ",0,5,20,5,20,5,21,1\n" + id + ",20,35,20,35,21,37,22,0\n" + id +
                         ",40,65,20,64,20,69,21,0\n");
  const std::string fig = FigureOf(MakeReport(out, nullptr), "error-along");
  ASSERT_FALSE(fig.empty());
  EXPECT_EQ(fig.find('~'), std::string::npos) << "an id cut with ~";
  EXPECT_NE(fig.find("<td>" + id + "</td><td>1.00</td>"), std::string::npos) << fig;
  EXPECT_NE(fig.find("<title>" + id + ": refined</title>"), std::string::npos);
  EXPECT_NE(fig.find("<title>" + id + ": dead reckoning</title>"), std::string::npos);
}

// Every mark an anchor (build-map's default --anchors all): no error is
// scored, and the page says why its two error figures are missing; one
// mark left to score draws them and says nothing.
TEST(Report, NoScoredMarkSaysWhyTheErrorFiguresAreMissing) {
  testing::TempDir dir("no_scores");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 1}});
  const std::string header = "session,t_s,mark_x_m,mark_y_m,x_m,y_m,dr_x_m,dr_y_m,anchor\n";
  testing::WriteText(out + "/marks.csv",
                     header + "walker-1,0,5,20,5,20,5,21,1\nwalker-1,20,35,20,35,21,37,22,1\n");
  std::string page = MakeReport(out, nullptr);
  EXPECT_TRUE(FigureOf(page, "error-along").empty());
  EXPECT_NE(page.find("No position was scored: every mark anchored its walk (--anchors all, "
                      "build-map&#39;s default)"),
            std::string::npos);
  testing::WriteText(out + "/marks.csv",
                     header + "walker-1,0,5,20,5,20,5,21,1\nwalker-1,20,35,20,35,21,37,22,0\n");
  page = MakeReport(out, nullptr);
  EXPECT_FALSE(FigureOf(page, "error-along").empty());
  EXPECT_EQ(page.find("No position was scored"), std::string::npos);
}

// A walk with too little data (three seconds standing still: one pose)
// says so in its panel instead of drawing an empty one.
TEST(Report, AWalkWithTooLittleDataSaysSoInItsPanel) {
  testing::TempDir dir("short");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 2}});
  testing::WriteText(out + "/trajectories/standing-3s.csv",
                     "t_s,x_m,y_m,dr_x_m,dr_y_m\n2000,12,30,12,30\n");
  const std::string fig = FigureOf(MakeReport(out, nullptr), "trajectories");
  ASSERT_FALSE(fig.empty());
  EXPECT_EQ(Occurrences(fig, "<text class=\"message\""), 1u);  // walker-1 walks 60 m: no message
  EXPECT_NE(fig.find(">Too little data to draw a walk: 1 pose over 0.0 s, 0.0 m walked</text>"),
            std::string::npos);
  EXPECT_NE(fig.find("1 session has too little data for a walk"), std::string::npos);
}

// Ticks of a figure's y axis (the labels right-aligned at the axis).
std::vector<double> YTicks(const std::string& fig) {
  std::vector<double> ticks;
  const std::string key = "text-anchor=\"end\">";
  for (std::size_t at = fig.find(key); at != std::string::npos; at = fig.find(key, at + 1)) {
    ticks.push_back(std::stod(fig.substr(at + key.size())));
  }
  return ticks;
}

// A landmark that wanders 600 m off a 60 m floor for two iterations does
// not set the convergence axis: the axis comes from the positions within
// the final solution's extent, and the two points beyond it are marked at
// the top edge with their id and distance.
TEST(Report, ConvergenceMarksLandmarksOffTheFloorAtTheEdge) {
  testing::TempDir dir("convergence");
  const std::string out = dir.File("map");
  WriteBuildFolder(out, {{"sessions", 1}});
  const std::vector<std::pair<std::string, Eigen::Vector2d>> final_xy = {
      {"ap:kept", {10, 10}}, {"ap:new", {30, 12}}, {"ap:moved", {42, 30}}, {"ap:kept2", {60, 40}}};
  std::string csv = "iteration,cost,landmark,x_m,y_m\n";
  for (int k = 0; k <= 5; ++k) {
    for (const auto& [id, xy] : final_xy) {
      Eigen::Vector2d p = xy + Eigen::Vector2d(8.0 * (5 - k) / 5, 0);  // 8 m out, converging
      if (id == "ap:moved" && (k == 1 || k == 2)) p = xy + Eigen::Vector2d(600, 0);
      csv += std::to_string(k) + "," + std::to_string(100 - k) + "," + id + "," +
             std::to_string(p.x()) + "," + std::to_string(p.y()) + "\n";
    }
  }
  testing::WriteText(out + "/convergence.csv", csv);
  const std::string fig = FigureOf(MakeReport(out, nullptr), "convergence");
  ASSERT_FALSE(fig.empty());
  const std::vector<double> ticks = YTicks(fig);
  ASSERT_FALSE(ticks.empty());
  EXPECT_LE(*std::max_element(ticks.begin(), ticks.end()), 10.0) << "the axis follows the wanderer";
  EXPECT_GE(*std::max_element(ticks.begin(), ticks.end()), 6.0);
  EXPECT_NE(
      fig.find("<title>ap:moved: 600 m at iteration 1 (off the floor; beyond the axis)</title>"),
      std::string::npos)
      << fig;
  EXPECT_NE(
      fig.find("<title>ap:moved: 600 m at iteration 2 (off the floor; beyond the axis)</title>"),
      std::string::npos);
  EXPECT_EQ(Occurrences(fig, "beyond the axis)</title>"), 2u);
  EXPECT_NE(
      fig.find("1 landmark wanders off the floor during the solve, farther than the axis (up to "
               "600 m): 2 points marked red at the top edge"),
      std::string::npos);
  // The marks sit at the top edge of the plot: the y of the axis' top.
  const std::size_t mark = fig.find("fill=\"#d62728\" stroke=\"white\"");
  ASSERT_NE(mark, std::string::npos);
  const std::size_t cy = fig.rfind("cy=\"", mark);
  EXPECT_LT(std::stod(fig.substr(cy + 4)), 20.0);  // the plot's top is at 12 px
}

}  // namespace
}  // namespace iloc::tools

// --- The index of a night across floors ----------------------------------

namespace iloc::tools {
namespace {

// A night: ROOT/plan.txt of four jobs (the form iloc plan writes, one --out
// with a space, quoted), two floors built, two that wrote nothing, and the
// Slurm logs of the tasks that failed.
struct Night {
  std::string root, plan, logs;
};

Night WriteNight(const testing::TempDir& dir) {
  Night n{dir.File("maps"), dir.File("plan.txt"), dir.File("logs")};
  std::filesystem::create_directories(n.logs);
  WriteBuildFolder(n.root + "/mall_F1", {{"sessions", 3},
                                         {"aps", 4},
                                         {"mark_error_mean_m", 2.41},
                                         {"dr_mark_error_mean_m", 4.05},
                                         {"marks_scored", 18},
                                         {"usable", true}});
  testing::WriteText(n.root + "/mall_F1/report.html", "<html></html>");
  testing::WriteText(n.root + "/mall_F1/changes.json", Changes().dump());
  WriteBuildFolder(n.root + "/mall F2", {{"sessions", 2}, {"aps", 4}, {"usable", true}});
  testing::WriteText(n.root + "/mall F2/report.html", "<html></html>");
  const std::string iloc = "/usr/bin/iloc build-map --format session --out ";
  testing::WriteText(n.plan, iloc + n.root + "/attic_F1 --input /d/attic.session.jsonl --quiet\n" +
                                 iloc + n.root +
                                 "/mall_F1 --input /d/a /d/b /d/c /d/d --prior-map " +
                                 "/prior/mall_F1/map.json --quiet\n" + iloc + "'" + n.root +
                                 "/mall F2' --input /d/e /d/f --quiet\n" + iloc + n.root +
                                 "/mall_F3 --input /d/g --quiet\n");
  // Task 0 failed (exit 1): its error line, then its JSON.
  testing::WriteText(
      n.logs + "/4242_0.out",
      "iloc build-map: session 'attic-survey': no IMU samples, no dead reckoning\n{\n"
      "  \"command\": \"build-map\",\n  \"error\": \"session 'attic-survey': no IMU "
      "samples, no dead reckoning\",\n  \"exit\": 1\n}\n");
  // Task 1 built: its JSON with the solve time.
  testing::WriteText(
      n.logs + "/4242_1.out",
      "{\n  \"solve_seconds\": 31.5,\n  \"covariance_seconds\": 2.5,\n  \"usable\": true\n}\n");
  // Task 3 was not usable (exit 2).
  testing::WriteText(
      n.logs + "/4242_3.out",
      "iloc build-map: solution not usable, nothing written: did not converge\n{\n"
      "  \"usable\": false,\n  \"message\": \"did not converge\",\n  \"written\": false\n}\n");
  return n;
}

// The row of floor `name` (from its <tr> to the next row that is not its notes).
std::string RowOf(const std::string& html, const std::string& name) {
  const std::size_t b = html.find("data-floor=\"" + name + "\"");
  if (b == std::string::npos) return "";
  std::size_t e = html.find("<tr class=\"", html.find("</tr>", b));
  if (e != std::string::npos && html.compare(e, 22, "<tr class=\"notes\"><td>") == 0) {
    e = html.find("</tr>", e);
  }
  return html.substr(b, e == std::string::npos ? std::string::npos : e - b);
}

// Each job of the plan is a row: the floors that built with their counts,
// thumbnail and link; a floor that wrote nothing as failed, with its log's
// reason (or not usable, with its message), or that it wrote nothing.
TEST(Index, EveryJobIsARowAndAFailedFloorHasItsReason) {
  testing::TempDir dir("index");
  const Night n = WriteNight(dir);
  IndexOptions o;
  o.plan_file = n.plan;
  o.logs_dir = n.logs;
  const Index index = MakeIndex(n.root, o);
  ASSERT_EQ(index.floors.size(), 4u);
  const std::string& h = index.html;
  EXPECT_NE(h.find("4 floors: 2 built, 1 not usable, 1 failed.</p>"), std::string::npos)
      << h.substr(0, 2000);
  // attic_F1: failed, the error from its log.
  const std::string attic = RowOf(h, "attic_F1");
  ASSERT_FALSE(attic.empty());
  EXPECT_NE(
      attic.find("<td class=\"status\">failed<div class=\"why\">session &#39;attic-survey&#39;: "
                 "no IMU samples, no dead reckoning</div></td>"),
      std::string::npos)
      << attic;
  EXPECT_NE(attic.find("1 planned"), std::string::npos);
  EXPECT_EQ(attic.find("data-thumb"), std::string::npos);
  // mall_F3: not usable, the message.
  EXPECT_NE(RowOf(h, "mall_F3").find("not usable<div class=\"why\">did not converge</div>"),
            std::string::npos);
  EXPECT_EQ(index.floors[3].status, "not usable");
  // mall_F1: built, its counts, the solve time from its log, a thumbnail
  // linked to its report (relative to the page, here the root).
  const std::string f1 = RowOf(h, "mall_F1");
  EXPECT_NE(f1.find("<td class=\"status\">built</td>"), std::string::npos) << f1;
  EXPECT_NE(f1.find("<td class=\"aps\">4</td><td class=\"sessions\">3 of 4 planned</td>"
                    "<td class=\"mark-error\">2.41 m (dead reckoning 4.05 m), 18 marks</td>"),
            std::string::npos)
      << f1;
  EXPECT_NE(f1.find("<td class=\"run-time\">34.0 s</td>"), std::string::npos);
  EXPECT_NE(
      f1.find("<a href=\"mall_F1/report.html\"><figure class=\"thumb\" data-thumb=\"mall_F1\">"
              "<svg"),
      std::string::npos);
  // The same figure as the floor report's, with ids of its own.
  EXPECT_NE(f1.find("clipPath id=\"f1-plot1\""), std::string::npos);
  EXPECT_NE(RowOf(h, "mall F2").find("clipPath id=\"f2-plot1\""), std::string::npos);
  EXPECT_NE(RowOf(h, "mall F2").find("href=\"mall%20F2/report.html\""), std::string::npos);
  EXPECT_EQ(Occurrences(h, "<figure class=\"thumb\""), 2u);
  // Without the logs the failed floors are still rows: nothing written.
  o.logs_dir.clear();
  const Index bare = MakeIndex(n.root, o);
  EXPECT_NE(bare.html.find("4 floors: 2 built, 0 not usable, 2 failed."), std::string::npos);
  EXPECT_NE(
      RowOf(bare.html, "attic_F1")
          .find("nothing written: build-map removes its --out folder when it fails (exit 1) or its "
                "solution is not usable (exit 2), if that run created it"),
      std::string::npos);
  // Without the plan: the floors that wrote a folder.
  o.plan_file.clear();
  const Index listed = MakeIndex(n.root, o);
  ASSERT_EQ(listed.floors.size(), 2u);
  EXPECT_EQ(listed.floors[0].name, "mall F2");
  EXPECT_EQ(listed.floors[1].name, "mall_F1");
}

// A floor with changes.json shows its counts; the previous night's row
// comes from --prior-root.
TEST(Index, AFloorWithChangesShowsTheCountsOfItsChangesJson) {
  testing::TempDir dir("index_changes");
  const Night n = WriteNight(dir);
  WriteBuildFolder(dir.File("prior/mall_F1"), {{"aps", 3}, {"mark_error_mean_m", 2.9}});
  IndexOptions o;
  o.plan_file = n.plan;
  o.prior_root = dir.File("prior");
  const Index index = MakeIndex(n.root, o);
  EXPECT_NE(
      RowOf(index.html, "mall_F1")
          .find("<td class=\"changes\">1 new, 2 gone, 1 moved, 2 unchanged; last night: 3 APs, "
                "mark error 2.90 m</td>"),
      std::string::npos)
      << RowOf(index.html, "mall_F1");
  EXPECT_TRUE(index.floors[1].has_changes);
  EXPECT_EQ(index.floors[1].changes.removed, 2u);
  EXPECT_NE(RowOf(index.html, "mall F2").find("no previous map; no map last night"),
            std::string::npos);
  // A damaged changes.json is a note on its row.
  testing::WriteText(n.root + "/mall_F1/changes.json", "{\"format\": \"iloc.changes/1\"}");
  const std::string row = RowOf(MakeIndex(n.root, o).html, "mall_F1");
  EXPECT_NE(row.find("<li>changes.json could not be read (field &#39;added&#39;"),
            std::string::npos)
      << row;
  EXPECT_NE(row.find("<td class=\"changes\">not known (changes.json, see below)"),
            std::string::npos);
}

// A floor's missing or malformed files are notes on its row: the index is
// made, and the other floors are as before.
TEST(Index, AMissingOrDamagedFileOfOneFloorIsANoteOnItsRow) {
  testing::TempDir dir("index_damaged");
  const Night n = WriteNight(dir);
  std::filesystem::remove(n.root + "/mall_F1/summary.json");
  testing::WriteText(n.root + "/mall F2/map.json", "{\"format\": \"iloc.map/1\", \"landmarks\": [");
  IndexOptions o;
  o.plan_file = n.plan;
  Index index;
  ASSERT_NO_THROW(index = MakeIndex(n.root, o));
  const std::string f1 = RowOf(index.html, "mall_F1");
  EXPECT_NE(f1.find("<li>no summary.json: sessions, mark error and usability not known</li>"),
            std::string::npos)
      << f1;
  EXPECT_NE(f1.find("<td class=\"aps\">4</td>"), std::string::npos);  // from map.json
  EXPECT_NE(f1.find("data-thumb=\"mall_F1\""), std::string::npos);
  const std::string f2 = RowOf(index.html, "mall F2");
  EXPECT_NE(f2.find("<td class=\"status\">failed<div class=\"why\">map.json could not be read: "),
            std::string::npos)
      << f2;
  EXPECT_EQ(f2.find("data-thumb"), std::string::npos);
  // A trajectory that cannot be read: built, no thumbnail, a note.
  testing::WriteText(n.root + "/mall_F1/trajectories/walker-2.csv", "t_s,x_m\n1\n");
  const std::string f1_bad = RowOf(MakeIndex(n.root, o).html, "mall_F1");
  EXPECT_NE(f1_bad.find("<td class=\"status\">built</td>"), std::string::npos);
  EXPECT_NE(f1_bad.find("<li>the floor figure could not be drawn: "), std::string::npos) << f1_bad;
  EXPECT_EQ(f1_bad.find("data-thumb"), std::string::npos);
  testing::WriteText(n.root + "/mall F2/summary.json", "[1, 2");
  const std::string again = RowOf(MakeIndex(n.root, o).html, "mall F2");
  EXPECT_NE(again.find("<li>summary.json could not be read (not JSON: "), std::string::npos)
      << again;
  // A folder with build-map's lock and no map yet: still running, or killed.
  std::filesystem::create_directories(n.root + "/attic_F1");
  testing::WriteText(n.root + "/attic_F1/.iloc.lock", "");
  const Index running = MakeIndex(n.root, o);
  EXPECT_EQ(running.floors[0].status, "unknown");
  EXPECT_NE(running.floors[0].reason.find(".iloc.lock is there: still running, or killed"),
            std::string::npos)
      << running.floors[0].reason;
  // A plan line without --out is a row that says so.
  testing::WriteText(n.plan, "iloc build-map --input /d/a\n");
  const Index odd = MakeIndex(n.root, o);
  ASSERT_EQ(odd.floors.size(), 1u);
  EXPECT_NE(odd.html.find("line 1 of the plan has no --out"), std::string::npos);
  // Nothing to list: no floors (the command then fails).
  testing::TempDir empty("index_empty");
  EXPECT_TRUE(MakeIndex(empty.path().string(), {}).floors.empty());
}

// iloc report --plan-root: the page written where --out says (links
// relative to it), a JSON summary; --map and --plan-root exclude each
// other; a root that is not a folder or lists nothing fails with a message.
TEST(Index, TheCommandWritesThePageAndRefusesWhatItCannotList) {
  testing::TempDir dir("index_cli");
  const Night n = WriteNight(dir);
  const std::string iloc = testing::ShellQuote(ILOC_BINARY);
  int code = 0;
  const std::string json =
      testing::Run(iloc + " report --plan-root " + n.root + " --plan " + n.plan + " --logs " +
                       n.logs + " --out " + dir.File("index.html") + " --json",
                   &code);
  ASSERT_EQ(code, 0) << json;
  const nlohmann::json j = nlohmann::json::parse(json);
  EXPECT_EQ(j["built"], 2);
  EXPECT_EQ(j["failed"], 1);
  EXPECT_EQ(j["not_usable"], 1);
  EXPECT_EQ(j["floors"][0]["reason"], "session 'attic-survey': no IMU samples, no dead reckoning");
  EXPECT_EQ(j["floors"][1]["report"], "maps/mall_F1/report.html");
  EXPECT_EQ(j["floors"][1]["changes"]["moved"], 1);
  EXPECT_NE(testing::ReadText(dir.File("index.html")).find("href=\"maps/mall_F1/report.html\""),
            std::string::npos);
  std::string err = testing::Run(iloc + " report --plan-root " + n.root + " --map " + n.root +
                                     "/mall_F1 --out " + dir.File("x.html") + " 2>&1",
                                 &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("--map and --plan-root exclude each other"), std::string::npos) << err;
  err = testing::Run(iloc + " report --out " + dir.File("x.html") + " 2>&1", &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("give --map DIR"), std::string::npos) << err;
  err = testing::Run(iloc + " report --plan-root " + dir.File("nowhere") + " --out " +
                         dir.File("x.html") + " 2>&1",
                     &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("--plan-root: '" + dir.File("nowhere") + "' is not a folder"),
            std::string::npos);
  err = testing::Run(
      iloc + " report --plan-root " + n.logs + " --out " + dir.File("x.html") + " 2>&1", &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("no floor under"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.html")));
  err = testing::Run(iloc + " report --plan-root " + n.root + " --truth /t.json --out " +
                         dir.File("x.html") + " 2>&1",
                     &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("--truth applies to --map"), std::string::npos) << err;
}

}  // namespace
}  // namespace iloc::tools

// --- Which plan line a task's log is of ------------------------------------

namespace iloc::tools {
namespace {

// build-map's JSON names its --out also when it fails (exit 1) and when its
// solution is not usable: the index matches a log to its plan line by it.
TEST(Index, BuildMapNamesItsOutInItsJsonAlsoWhenItFails) {
  testing::TempDir dir("log_out");
  int code = 0;
  const std::string json =
      testing::Run(testing::ShellQuote(ILOC_BINARY) + " build-map --format session --input " +
                       dir.File("missing.jsonl") + " --out " + dir.File("maps/x") + " 2>/dev/null",
                   &code);
  EXPECT_EQ(code, 1);
  const nlohmann::json j = nlohmann::json::parse(json);
  EXPECT_FALSE(j["error"].get<std::string>().empty());
  EXPECT_EQ(j.value("out", ""), dir.File("maps/x")) << json;
}

// --- The index: old maps, logs of other floors, odd names -----------------

// A failed, not usable or still running job over a reused out root: the
// folder still holds the previous run's map.json (build-map only removes a
// folder it created). Its row says what the log says, not "built" with the
// old counts. Before: "built" with last night's data.
TEST(Index, AFailedRunOverAnEarlierMapIsNotBuilt) {
  testing::TempDir dir("index_stale");
  const Night n = WriteNight(dir);
  // Last night's maps where tonight's jobs 0 and 3 failed / were not usable.
  WriteBuildFolder(n.root + "/attic_F1", {{"sessions", 1}, {"aps", 4}, {"usable", true}});
  WriteBuildFolder(n.root + "/mall_F3", {{"sessions", 1}, {"aps", 4}, {"usable", true}});
  IndexOptions o;
  o.plan_file = n.plan;
  o.logs_dir = n.logs;
  Index index = MakeIndex(n.root, o);
  EXPECT_EQ(index.floors[0].status, "failed");
  EXPECT_EQ(index.floors[0].reason, "session 'attic-survey': no IMU samples, no dead reckoning");
  EXPECT_EQ(index.floors[0].aps, -1) << "the earlier map's count";
  EXPECT_TRUE(index.floors[0].thumbnail.empty());
  const std::string attic = RowOf(index.html, "attic_F1");
  EXPECT_NE(attic.find("is an earlier run&#39;s (build-map only removes a folder it created"),
            std::string::npos)
      << attic;
  EXPECT_EQ(attic.find("data-thumb"), std::string::npos);
  EXPECT_EQ(index.floors[3].status, "not usable");
  EXPECT_EQ(index.floors[3].reason, "did not converge");
  // A job still running (its lock) over an earlier map: unknown.
  testing::WriteText(n.root + "/mall_F1/.iloc.lock", "");
  index = MakeIndex(n.root, o);
  EXPECT_EQ(index.floors[1].status, "unknown");
  EXPECT_NE(index.floors[1].reason.find(".iloc.lock is there: still running, or killed"),
            std::string::npos);
  EXPECT_TRUE(index.floors[1].thumbnail.empty());
  std::filesystem::remove(n.root + "/mall_F1/.iloc.lock");
  // A log newer than the map without its JSON report: the run did not finish.
  const auto map_time = std::filesystem::last_write_time(n.root + "/mall_F1/map.json");
  testing::WriteText(n.logs + "/4242_1.out", "I0101 reading sessions\n");
  std::filesystem::last_write_time(n.logs + "/4242_1.out", map_time + std::chrono::seconds(60));
  index = MakeIndex(n.root, o);
  EXPECT_EQ(index.floors[1].status, "unknown");
  EXPECT_NE(index.floors[1].reason.find("its log has no JSON report and is newer than map.json"),
            std::string::npos)
      << index.floors[1].reason;
  // built, not usable, failed, unknown
  EXPECT_NE(index.html.find("data-counts=\"1 1 1 1\""), std::string::npos);
  // --prior-root beside a failed floor: last night's map is named.
  WriteBuildFolder(dir.File("prior/attic_F1"), {{"aps", 5}, {"mark_error_mean_m", 3.1}});
  o.prior_root = dir.File("prior");
  EXPECT_NE(RowOf(MakeIndex(n.root, o).html, "attic_F1")
                .find("<td class=\"changes\">-; last night: 5 APs, mark error 3.10 m</td>"),
            std::string::npos);
}

// A run killed during its solve (--progress log): its log ends with progress
// lines, which say where it was, not an error (#20). Before, the last line
// starting "iloc " was taken for the error.
TEST(Index, ProgressLinesInALogAreWhereTheRunWasNotItsError) {
  testing::TempDir dir("index_progress");
  const Night n = WriteNight(dir);
  IndexOptions o;
  o.plan_file = n.plan;
  o.logs_dir = n.logs;
  testing::WriteText(
      n.logs + "/4242_3.out",
      "iloc build-map: 0.1 s: reading 1 g\niloc build-map: 0.2 s: reading: 1 done in 0.1 s\n"
      "iloc build-map: 312.0 s: solve 1: iteration 40, cost 12.5, 311.8 s\n");
  const Index index = MakeIndex(n.root, o);
  ASSERT_EQ(index.floors.size(), 4u);
  EXPECT_EQ(index.floors[3].status, "failed");
  EXPECT_EQ(index.floors[3].reason,
            "no error in its log, which ends: iloc build-map: 312.0 s: solve 1: iteration 40, cost "
            "12.5, 311.8 s");
  // An error after the progress is still the error.
  testing::WriteText(
      n.logs + "/4242_3.out",
      "iloc build-map: 0.1 s: reading 1 g\niloc build-map: session 'g': no IMU samples\n");
  EXPECT_EQ(MakeIndex(n.root, o).floors[3].reason, "iloc build-map: session 'g': no IMU samples");
}

// A task's log is this floor's only when its JSON names this --out (or,
// naming none, when it is not older than the plan); _1.out is not _11.out;
// a folder named like a log is none. Before: the newest *_K.out, whatever
// floor it was of.
TEST(Index, ALogOfAnotherFloorIsNotThisFloors) {
  testing::TempDir dir("index_logs");
  const Night n = WriteNight(dir);
  IndexOptions o;
  o.plan_file = n.plan;
  o.logs_dir = n.logs;
  // Task 2 (mall F2, built): a newer log of another job id and plan whose task 2 was attic.
  testing::WriteText(n.logs + "/5000_2.out", "{\n  \"error\": \"attic: no IMU\",\n  \"out\": \"" +
                                                 n.root + "/attic_F1\"\n}\n");
  // Task 11 failed: not task 1's.
  testing::WriteText(n.logs + "/4242_11.out", "{\n  \"error\": \"task eleven\"\n}\n");
  // A folder named as a log of task 1.
  std::filesystem::create_directories(n.logs + "/9_1.out");
  // This plan's log of task 2, its --out with a trailing slash.
  testing::WriteText(n.logs + "/4242_2.out",
                     "{\n  \"solve_seconds\": 10,\n  \"usable\": true,\n  \"out\": \"" + n.root +
                         "/mall F2/\"\n}\n");
  const Index index = MakeIndex(n.root, o);
  ASSERT_EQ(index.floors.size(), 4u);
  EXPECT_EQ(index.floors[2].status, "built");
  EXPECT_DOUBLE_EQ(index.floors[2].run_seconds, 10.0);
  const std::string f2 = RowOf(index.html, "mall F2");
  EXPECT_NE(f2.find("not this floor&#39;s, ignored: 5000_2.out (of --out " + n.root + "/attic_F1)"),
            std::string::npos)
      << f2;
  EXPECT_EQ(index.floors[1].status, "built");
  EXPECT_DOUBLE_EQ(index.floors[1].run_seconds, 34.0);
  EXPECT_EQ(RowOf(index.html, "mall_F1").find("logs of task 1"), std::string::npos)
      << "11.out or a folder counted";
  // A log that names no --out and is older than the plan is another plan's.
  const auto plan_time = std::filesystem::last_write_time(n.plan);
  std::filesystem::last_write_time(n.logs + "/4242_0.out", plan_time - std::chrono::hours(24));
  const Index again = MakeIndex(n.root, o);
  EXPECT_EQ(again.floors[0].reason.find("no IMU samples"), std::string::npos)
      << again.floors[0].reason;
  EXPECT_NE(
      RowOf(again.html, "attic_F1").find("4242_0.out (older than the plan, and names no --out)"),
      std::string::npos);
}

// Links to `iloc plan`'s own folder names (its %XX escapes) and to names
// with a space, '#' or '?': each byte percent-encoded. Before: the href
// "mall_F%202/report.html", which a browser opens as "mall_F 2".
TEST(Index, LinksArePercentEncoded) {
  testing::TempDir dir("index_links");
  const std::string root = dir.File("maps");
  for (const std::string name : {"mall_F%202", "a#b?c", "caf\xc3\xa9"}) {
    WriteBuildFolder(root + "/" + name, {{"sessions", 1}, {"usable", true}});
    testing::WriteText(root + "/" + name + "/report.html", "<html></html>");
  }
  const Index index = MakeIndex(root + "/", {});
  ASSERT_EQ(index.floors.size(), 3u);
  EXPECT_NE(index.html.find("href=\"mall_F%25202/report.html\""), std::string::npos);
  EXPECT_NE(index.html.find("href=\"a%23b%3Fc/report.html\""), std::string::npos);
  EXPECT_NE(index.html.find("href=\"caf%C3%A9/report.html\""), std::string::npos);
  EXPECT_NE(index.html.find("<title>iloc night: maps</title>"), std::string::npos)
      << "trailing slash";
}

// A link loop under the root, or a plan line whose --out is one, is one
// row (or none), not a failed index. Before: filesystem_error, exit 1.
TEST(Index, ALinkLoopIsNotAFailedIndex) {
  testing::TempDir dir("index_loop");
  const Night n = WriteNight(dir);
  std::filesystem::create_symlink(n.root + "/loop", n.root + "/loop");
  Index listed;
  ASSERT_NO_THROW(listed = MakeIndex(n.root, {}));
  EXPECT_EQ(listed.floors.size(), 2u);
  testing::WriteText(n.plan, testing::ReadText(n.plan) + "iloc build-map --out " + n.root +
                                 "/loop/x --input /d/h\n");
  IndexOptions o;
  o.plan_file = n.plan;
  Index planned;
  ASSERT_NO_THROW(planned = MakeIndex(n.root, o));
  ASSERT_EQ(planned.floors.size(), 5u);
  EXPECT_EQ(planned.floors[4].status, "failed");
  EXPECT_EQ(planned.floors[1].status, "built");
}

// Two plan lines with one --out (also spelt ".../x/" and ".../x"): one row,
// with a note. Before: two rows of the same floor.
TEST(Index, PlanLinesWithTheSameOutAreOneRow) {
  testing::TempDir dir("index_dup");
  const Night n = WriteNight(dir);
  testing::WriteText(n.plan, testing::ReadText(n.plan) + "iloc build-map --out=" + n.root +
                                 "/mall_F1/ --input /d/a\n");
  IndexOptions o;
  o.plan_file = n.plan;
  const Index index = MakeIndex(n.root, o);
  ASSERT_EQ(index.floors.size(), 4u);
  EXPECT_NE(RowOf(index.html, "mall_F1").find("line 5 of the plan (job 4) has the same --out"),
            std::string::npos);
}

// A log whose only content is JSON with an error that is not text says so
// (before: "(empty)"); counts that are not whole numbers from 0 to 1e15 are
// left out with a note (before: a cast of 1e300, a negative count unnoted).
TEST(Index, OddLogsAndCountsAreSaid) {
  testing::TempDir dir("index_odd");
  const Night n = WriteNight(dir);
  testing::WriteText(n.logs + "/4242_0.out", "{\n  \"error\": 42\n}\n");
  testing::WriteText(n.root + "/mall F2/summary.json",
                     nlohmann::json({{"sessions", 1e300}, {"aps", -3}}).dump());
  IndexOptions o;
  o.plan_file = n.plan;
  o.logs_dir = n.logs;
  const Index index = MakeIndex(n.root, o);
  EXPECT_EQ(index.floors[0].reason, "its log's JSON has an error that is not text: 42");
  EXPECT_EQ(index.floors[2].sessions, -1);
  EXPECT_EQ(index.floors[2].aps, 4);  // map.json's
  const std::string f2 = RowOf(index.html, "mall F2");
  EXPECT_NE(f2.find("summary.json sessions is 1e+300: not a count"), std::string::npos) << f2;
  EXPECT_NE(f2.find("summary.json aps is -3: not a count"), std::string::npos) << f2;
  // A malformed summary.json is one note, not two.
  testing::WriteText(n.root + "/mall F2/summary.json", "[1, 2");
  EXPECT_EQ(
      Occurrences(RowOf(MakeIndex(n.root, o).html, "mall F2"), "summary.json could not be read"),
      1u);
}

}  // namespace
}  // namespace iloc::tools
