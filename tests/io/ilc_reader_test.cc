#include "iloc/io/ilc_reader.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "iloc/core/errors.h"
#include "iloc/io/session_io.h"
#include "test_util.h"

namespace iloc {
namespace {

// A small path file in the ILC layout: unsorted waypoint, two sensor ticks,
// two scans (one with a duplicated BSSID), undocumented line types.
const char* kTrace =
    "#\tstartTime:1574142011992\n"
    "#\tSiteID:5dbc1d84c1eb61796cf7c010\tSiteName:Mall\tFloorId:x\tFloorName:F3\n"
    "#\tBrand:OPPO\tModel:PBCM10\tAndroidName:8.1.0\n"
    "1574142012001\tTYPE_DIST1\t11.6\t-6.5\t6.3\n"
    "1574142012137\tTYPE_ACCELEROMETER\t0.18914795\t1.3054962\t8.399231\t2\n"
    "1574142012137\tTYPE_MAGNETIC_FIELD\t14.11438\t0.1739502\t-18.885803\t3\n"
    "1574142012137\tTYPE_GYROSCOPE\t-0.31166077\t0.14326477\t-0.03286743\t3\n"
    "1574142012137\tTYPE_ROTATION_VECTOR\t0.096376486\t0.037702933\t0.6967289\t3\n"
    "1574142012137\tTYPE_GYROSCOPE_UNCALIBRATED\t-0.49\t-0.03\t-0.08\t-0.001\t-0.001\t5.0354004E-"
    "4\t3\n"
    "1574142012157\tTYPE_ACCELEROMETER\t0.0377\t1.1181\t8.6434\t2\n"
    "1574142012157\tTYPE_GYROSCOPE\t-0.05\t0.30\t0.008\t3\n"
    "1574142014177\tTYPE_WIFI\tJOY CITY\t04:40:A9:A1:89:00\t-49\t5300\t1574142013701\n"
    "1574142014177\tTYPE_WIFI\t\t82:05:88:68:6a:c9\t-50\t2412\t1574142012053\n"
    "1574142014177\tTYPE_WIFI\tJOY CITY\t04:40:a9:a1:89:00\t-47\t5300\t1574142013900\n"
    "1574142012005\tTYPE_WAYPOINT\t165.0072\t100.43866\n"
    "1574142016177\tTYPE_WIFI\tJOY CITY\t04:40:a9:a1:89:00\t-55\t5300\t1574142015701\n"
    "1574142016200\tTYPE_BEACON\tuuid\t0\t0\t-54\t-93\t59.5\t78:A5:04:90:BA:10\t1574142016200\n"
    "1574142016300\tTYPE_BLUE\ta\tb\tc\n"
    "1574142016828\tTYPE_WAYPOINT\t160.12474\t97.64365\n"
    "#\tendTime:1574142039898\n";

TEST(IlcReader, ImportsEveryStream) {
  testing::TempDir dir("ilc");
  const std::string path = dir.File("5dd38ffd.txt");
  testing::WriteText(path, kTrace);
  IlcImportStats stats;
  const Session s = ReadIlcTrace(path, {}, &stats);
  EXPECT_EQ(s.id, "5dd38ffd");
  EXPECT_EQ(s.floor, "F3");
  EXPECT_EQ(s.building, "5dbc1d84c1eb61796cf7c010");
  EXPECT_EQ(s.device.id, "OPPO PBCM10");

  // Two ticks; the first merges five sensors.
  ASSERT_EQ(s.imu.size(), 2u);
  const ImuSample& m = s.imu[0];
  EXPECT_EQ(m.t_ns, 1574142012137LL * kNsPerMillisecond);
  EXPECT_TRUE(m.Has(kImuAccel) && m.Has(kImuGyro) && m.Has(kImuMag) && m.Has(kImuRotation) &&
              m.Has(kImuGyroRaw));
  EXPECT_FALSE(m.Has(kImuLinearAccel));
  EXPECT_DOUBLE_EQ(m.accel_mps2.z(), 8.399231);
  EXPECT_DOUBLE_EQ(m.mag_ut.x(), 14.11438);
  EXPECT_DOUBLE_EQ(m.gyro_raw_radps.x(), -0.49);
  // Rotation vector: w implied by unit norm.
  EXPECT_NEAR(m.rotation.norm(), 1.0, 1e-12);
  EXPECT_NEAR(m.rotation.x(), 0.096376486, 1e-9);
  EXPECT_NEAR(
      m.rotation.w(),
      std::sqrt(1 - 0.096376486 * 0.096376486 - 0.037702933 * 0.037702933 - 0.6967289 * 0.6967289),
      1e-9);
  EXPECT_FALSE(s.imu[1].Has(kImuMag));

  // Scans grouped by timestamp; the duplicate BSSID keeps the fresher row;
  // BSSIDs are lower-cased; the last-seen time is kept.
  ASSERT_EQ(s.scans.size(), 2u);
  ASSERT_EQ(s.scans[0].readings.size(), 2u);
  EXPECT_EQ(s.scans[0].readings[0].bssid, "04:40:a9:a1:89:00");
  EXPECT_EQ(s.scans[0].readings[0].rssi_dbm, -47);
  EXPECT_EQ(s.scans[0].readings[0].last_seen_t_ns, 1574142013900LL * kNsPerMillisecond);
  EXPECT_EQ(s.scans[0].readings[1].ssid, "");
  EXPECT_EQ(s.scans[0].readings[1].freq_mhz, 2412);
  EXPECT_EQ(stats.duplicate_readings, 1u);
  EXPECT_EQ(stats.stale_readings, 1u);  // 82:05:.. last seen 2.1 s before

  // The late waypoint line is sorted into place.
  ASSERT_EQ(s.marks.size(), 2u);
  EXPECT_EQ(s.marks[0].t_ns, 1574142012005LL * kNsPerMillisecond);
  EXPECT_DOUBLE_EQ(s.marks[0].x_m, 165.0072);
  EXPECT_DOUBLE_EQ(s.marks[1].y_m, 97.64365);
  EXPECT_EQ(stats.out_of_order_lines, 1u);

  EXPECT_EQ(stats.skipped_lines, 3u);
  EXPECT_EQ(stats.skipped_by_type.at("TYPE_DIST1"), 1u);
  EXPECT_EQ(stats.skipped_by_type.at("TYPE_BEACON"), 1u);
  EXPECT_EQ(stats.skipped_by_type.at("TYPE_BLUE"), 1u);
  EXPECT_EQ(stats.readings, 3u);

  // The result is a valid session.
  const std::string out = dir.File("s.session.jsonl");
  WriteSession(out, s);
  EXPECT_EQ(ReadSession(out).NumReadings(), 3u);
}

void ExpectMalformed(const std::string& bad_line, const std::string& needle) {
  testing::TempDir dir("bad");
  const std::string path = dir.File("t.txt");
  testing::WriteText(path, std::string(kTrace) + bad_line + "\n");
  const std::size_t line = 21;  // kTrace has 20 lines
  try {
    ReadIlcTrace(path);
    ADD_FAILURE() << "accepted " << bad_line;
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind(path + ":21: ", 0), 0u) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
  // With skip_malformed the same file imports, and the line is counted.
  IlcImportOptions lenient;
  lenient.skip_malformed = true;
  IlcImportStats stats;
  EXPECT_EQ(ReadIlcTrace(path, lenient, &stats).imu.size(), 2u);
  EXPECT_EQ(stats.malformed_lines, 1u);
}

TEST(IlcReader, AFileWithoutItsLastLineBreakIsReportedAsPossiblyCutOff) {
  testing::TempDir dir("ilc_cut");
  const std::string whole = dir.File("whole.txt"), cut = dir.File("cut.txt");
  testing::WriteText(whole, kTrace);
  std::string text = kTrace;
  ASSERT_EQ(text.back(), '\n');
  text.pop_back();  // cut off after the last value
  testing::WriteText(cut, text);
  IlcImportStats stats;
  ReadIlcTrace(whole, {}, &stats);
  EXPECT_TRUE(stats.unterminated_files.empty());
  ReadIlcTrace(cut, {}, &stats);
  EXPECT_EQ(stats.unterminated_files, std::vector<std::string>{cut});
  EXPECT_TRUE(stats.unended_files.empty());  // its endTime line is there
  // Cut at a line break: every line whole, but no endTime line.
  const std::string shorter = dir.File("shorter.txt");
  std::string lines = kTrace;
  const std::size_t end = lines.find("#\tendTime:");
  ASSERT_NE(end, std::string::npos);
  testing::WriteText(shorter, lines.substr(0, end));
  IlcImportStats more;
  ReadIlcTrace(shorter, {}, &more);
  EXPECT_TRUE(more.unterminated_files.empty());
  EXPECT_EQ(more.unended_files, std::vector<std::string>{shorter});
  stats += more;
  EXPECT_EQ(stats.unended_files, std::vector<std::string>{shorter});
}

// Cut off mid-line (a recorder killed while writing): the fragment that is
// its last line is left out and said, not an error that loses the trace; a
// malformed line before it is still one.
TEST(IlcReader, AFileCutOffMidLineLosesOnlyTheFragment) {
  testing::TempDir dir("ilc_cut_mid");
  const std::string whole = dir.File("whole.txt"), cut = dir.File("cut.txt");
  const std::string text = kTrace;
  const std::size_t at = text.find("1574142016828\tTYPE_WAYPOINT");
  ASSERT_NE(at, std::string::npos);
  // "1574142016828\tTYPE_WAYPOINT": too few fields to be a waypoint.
  testing::WriteText(whole, text.substr(0, at) + "1574142016300\tTYPE_BLUE\ta\tb\tc\n");
  testing::WriteText(cut, text.substr(0, at + 27));
  IlcImportStats a, b;
  const Session full = ReadIlcTrace(whole, {}, &a);
  const Session s = ReadIlcTrace(cut, {}, &b);
  EXPECT_EQ(b.unterminated_files, std::vector<std::string>{cut});
  EXPECT_EQ(b.cut_files, std::vector<std::string>{cut});
  EXPECT_EQ(b.malformed_lines, 0u);
  // Everything before the fragment, as read without it: one mark short of
  // kTrace's two, the same readings and samples.
  EXPECT_EQ(s.marks.size(), 1u);
  EXPECT_EQ(s.marks.size(), full.marks.size());
  EXPECT_EQ(s.imu.size(), full.imu.size());
  EXPECT_EQ(s.NumReadings(), full.NumReadings());
  // Cut inside a line's last number it would parse, its y short (97.64 of
  // 97.64365, or 9 of it): left out too, not a mark in the wrong place.
  const std::string short_value = dir.File("short_value.txt");
  testing::WriteText(short_value, text.substr(0, at + 43));  // "...\t97.64"
  IlcImportStats c;
  EXPECT_EQ(ReadIlcTrace(short_value, {}, &c).marks.size(), 1u);
  EXPECT_EQ(c.cut_files, std::vector<std::string>{short_value});
  // A header line last, unterminated, is read (kTrace without its final
  // line break): nothing left out, and its endTime seen.
  const std::string header_last = dir.File("header_last.txt");
  testing::WriteText(header_last, text.substr(0, text.size() - 1));
  IlcImportStats e;
  EXPECT_EQ(ReadIlcTrace(header_last, {}, &e).marks.size(), 2u);
  EXPECT_TRUE(e.cut_files.empty());
  EXPECT_TRUE(e.unended_files.empty());
  EXPECT_EQ(e.unterminated_files, std::vector<std::string>{header_last});
  // CRLF line ends, cut mid-line: the same.
  std::string crlf;
  for (char ch : text.substr(0, at + 27)) {
    if (ch == '\n') crlf += '\r';
    crlf += ch;
  }
  const std::string cut_crlf = dir.File("cut_crlf.txt");
  testing::WriteText(cut_crlf, crlf);
  IlcImportStats g;
  EXPECT_EQ(ReadIlcTrace(cut_crlf, {}, &g).marks.size(), 1u);
  EXPECT_EQ(g.cut_files, std::vector<std::string>{cut_crlf});
  // A malformed line that is not the last is an error, cut off or not.
  const std::string bad = dir.File("bad.txt");
  testing::WriteText(bad, "1574142012001\tTYPE_ACCELEROMETER\t0.1\n" + text.substr(0, at + 27));
  try {
    ReadIlcTrace(bad);
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), 1u) << e.what();
  }
}

TEST(IlcReader, MalformedLinesNameFileAndLine) {
  ExpectMalformed("1574142017000\tTYPE_ACCELEROMETER\t0.1\tabc\t9.8\t2",
                  "field 4 'abc' is not a finite number");
  ExpectMalformed("1574142017000\tTYPE_ACCELEROMETER\t0.1\t0.2", "expected at least 5");
  ExpectMalformed("1574142017000\tTYPE_GYROSCOPE\tnan\t0.2\t0.3\t3", "not a finite number");
  ExpectMalformed("15741x2017000\tTYPE_WAYPOINT\t1\t2", "expected '<unix_ms>");
  ExpectMalformed("1574142017000\tTYPE_WIFI\tssid\taa:bb\t-40\tfast\t1574142017000",
                  "frequency 'fast'");
  ExpectMalformed("1574142017000\tTYPE_WIFI\tssid\t\t-40\t2412\t1574142017000", "empty BSSID");
  ExpectMalformed("1574142017000\tTYPE_WAYPOINT\t1", "expected at least 4");
  // Times whose nanoseconds overflow an int64 (the fuzzer's first find,
  // undefined behaviour before): refused, not wrapped around.
  ExpectMalformed("51074142013701\tTYPE_WAYPOINT\t1\t2", "ms is out of range");
  ExpectMalformed("-9223372036854775808\tTYPE_WAYPOINT\t1\t2", "ms is out of range");
  ExpectMalformed("1574142017000\tTYPE_WIFI\tssid\taa:bb\t-40\t2412\t51074142013701",
                  "last-seen time");
  ExpectMalformed("1574142017000\tTYPE_WIFI\tssid\taa:bb\t-40\t99999999999\t1574142017000",
                  "frequency");
}

TEST(IlcReader, EmptyOrHeaderOnlyTraceIsAnError) {
  testing::TempDir dir("empty");
  testing::WriteText(dir.File("a.txt"), "#\tstartTime:1\n#\tendTime:2\n");
  EXPECT_THROW(ReadIlcTrace(dir.File("a.txt")), ParseError);
  testing::WriteText(dir.File("b.txt"), "");
  EXPECT_THROW(ReadIlcTrace(dir.File("b.txt")), ParseError);
  EXPECT_THROW(FindIlcTraces(dir.File("nothing-here")), ParseError);
}

// IlcImportOptions has IsValid like every *Options (issue 17); its one
// setting is a bool, so every value of it is valid and imports.
TEST(IlcReader, EveryImportOptionIsValid) {
  testing::TempDir dir("options");
  testing::WriteText(dir.File("a.txt"), kTrace);
  for (bool skip : {false, true}) {
    IlcImportOptions o;
    o.skip_malformed = skip;
    std::string error = "untouched";
    EXPECT_TRUE(o.IsValid(&error)) << error;
    EXPECT_TRUE(o.IsValid(nullptr));
    EXPECT_EQ(ReadIlcTrace(dir.File("a.txt"), o).marks.size(), 2u);
  }
}

TEST(IlcReader, FindsTracesRecursivelySorted) {
  testing::TempDir dir("find");
  std::filesystem::create_directories(dir.path() / "F4" / "path_data_files");
  std::filesystem::create_directories(dir.path() / "F3" / "path_data_files");
  testing::WriteText((dir.path() / "F4/path_data_files/b.txt").string(), kTrace);
  testing::WriteText((dir.path() / "F3/path_data_files/z.txt").string(), kTrace);
  testing::WriteText((dir.path() / "F3/path_data_files/a.txt").string(), kTrace);
  testing::WriteText((dir.path() / "F4/path_data_files/a.txt").string(), kTrace);
  testing::WriteText((dir.path() / "F3/floor_info.json").string(), "{}");
  const auto files = FindIlcTraces(dir.path().string());
  // Created in the order F4/b, F3/z, F3/a, F4/a; found sorted by path,
  // every one in its place (mutation run: without the sort this fails).
  const std::vector<std::string> expected = {"F3/path_data_files/a.txt", "F3/path_data_files/z.txt",
                                             "F4/path_data_files/a.txt",
                                             "F4/path_data_files/b.txt"};
  ASSERT_EQ(files.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(files[i], (dir.path() / expected[i]).string()) << i;
  }
}

// A floor's traces linked in from elsewhere are found; a link back up the
// tree is walked once, not forever; session files beside the traces are
// returned apart (the command says it skipped them), other files ignored.
TEST(IlcReader, FollowsLinkedFoldersOnceAndSetsSessionFilesApart) {
  testing::TempDir dir("find_links");
  namespace fs = std::filesystem;
  fs::create_directories(dir.path() / "elsewhere");
  fs::create_directories(dir.path() / "floor");
  testing::WriteText((dir.path() / "elsewhere/t1.txt").string(), kTrace);
  testing::WriteText((dir.path() / "floor/t0.txt").string(), kTrace);
  testing::WriteText((dir.path() / "floor/README.txt").string(), "About these traces\n");
  testing::WriteText((dir.path() / "floor/w.session.jsonl").string(), "{}\n");
  fs::create_directory_symlink(dir.path() / "elsewhere", dir.path() / "floor/linked");
  fs::create_directory_symlink(dir.path() / "floor", dir.path() / "floor/loop");
  // A link to a folder inside: that folder's files keep their own names.
  fs::create_directories(dir.path() / "floor/sub");
  testing::WriteText((dir.path() / "floor/sub/t2.txt").string(), kTrace);
  fs::create_directory_symlink(dir.path() / "floor/sub", dir.path() / "floor/alias");
  std::vector<std::string> sessions;
  const auto files = FindIlcTraces((dir.path() / "floor").string(), &sessions);
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0], (dir.path() / "floor/linked/t1.txt").string());
  EXPECT_EQ(files[1], (dir.path() / "floor/sub/t2.txt").string());
  EXPECT_EQ(files[2], (dir.path() / "floor/t0.txt").string());
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0], (dir.path() / "floor/w.session.jsonl").string());
  EXPECT_TRUE(IsIlcPathFile((dir.path() / "floor/t0.txt").string()));
  EXPECT_FALSE(IsIlcPathFile((dir.path() / "floor/README.txt").string()));
  // Only session files: the error says which format they are.
  fs::create_directories(dir.path() / "sessions");
  testing::WriteText((dir.path() / "sessions/w.session.jsonl").string(), "{}\n");
  try {
    FindIlcTraces((dir.path() / "sessions").string());
    ADD_FAILURE() << "no traces, no error";
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("1 session file(s)"), std::string::npos) << e.what();
  }
}

// --- the shared ILC recordings ----------------------------------------------

// Counts made by grep/awk/sort, independently of the importer.
std::size_t ShellCount(const std::string& command) {
  int code = 0;
  const std::string out = testing::Run(command, &code);
  EXPECT_EQ(code, 0) << command;
  return std::stoul(out.empty() ? "0" : out);
}

TEST(IlcReaderRealData, OneTraceMatchesIndependentCounts) {
  const std::string trace =
      testing::SharedData("ilc/site2/F3/path_data_files/5dd38ffd27889b0006b76aca.txt");
  if (trace.empty()) GTEST_SKIP() << "../shared/data/ilc/site2/F3 is missing";
  const std::string awk = "awk -F'\\t' ";
  const std::size_t imu_ticks = ShellCount(awk +
                                           "'$2==\"TYPE_ACCELEROMETER\"||$2==\"TYPE_GYROSCOPE\"||$"
                                           "2==\"TYPE_MAGNETIC_FIELD\"{print $1}' " +
                                           trace + " | sort -u | wc -l");
  const std::size_t scans =
      ShellCount(awk + "'$2==\"TYPE_WIFI\"{print $1}' " + trace + " | sort -u | wc -l");
  const std::size_t readings = ShellCount(awk + "'$2==\"TYPE_WIFI\"{print $1, tolower($4)}' " +
                                          trace + " | sort -u | wc -l");
  const std::size_t waypoints =
      ShellCount("grep -c \"$(printf '\\t')TYPE_WAYPOINT$(printf '\\t')\" " + trace);
  const std::size_t beacons =
      ShellCount("grep -c \"$(printf '\\t')TYPE_BEACON$(printf '\\t')\" " + trace);
  ASSERT_GT(imu_ticks, 1000u);

  IlcImportStats stats;
  const Session s = ReadIlcTrace(trace, {}, &stats);
  EXPECT_EQ(s.imu.size(), imu_ticks);
  EXPECT_EQ(s.scans.size(), scans);
  EXPECT_EQ(s.NumReadings(), readings);
  EXPECT_EQ(s.marks.size(), waypoints);
  EXPECT_EQ(stats.skipped_by_type["TYPE_BEACON"], beacons);
  EXPECT_EQ(s.floor, "F3");
  EXPECT_EQ(s.marks.front().x_m, 165.0072);  // the trace starts at a waypoint
}

TEST(IlcReaderRealData, AllSharedTracesImportAndValidate) {
  const std::string root = testing::SharedData("ilc");
  if (root.empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  testing::TempDir dir("all");
  const std::vector<std::string> traces = FindIlcTraces(root);
  // The four floors of site 2 (F3, F4, F7, F8): ls path_data_files | wc -l gives 37 + 26 + 32 + 24.
  EXPECT_EQ(traces.size(), 119u);
  IlcImportStats stats;
  for (const std::string& t : traces) {
    const Session s = ReadIlcTrace(t, {}, &stats);
    const std::string out = dir.File(s.id + kSessionSuffix);
    WriteSession(out, s);
    const Session back = ReadSession(out);
    ASSERT_EQ(back.NumReadings(), s.NumReadings()) << t;
    ASSERT_FALSE(s.marks.empty()) << t;
    ASSERT_TRUE(s.floor == "F3" || s.floor == "F4" || s.floor == "F7" || s.floor == "F8") << t;
    // The floor read from the trace's header is the folder it lies in.
    ASSERT_NE(t.find("/" + s.floor + "/"), std::string::npos) << t;
  }
  EXPECT_EQ(stats.traces, 119u);
  EXPECT_EQ(stats.marks,
            866u);  // grep -c TYPE_WAYPOINT over the four floors (224 + 193 + 256 + 193)
  EXPECT_EQ(stats.malformed_lines, 0u);
}

}  // namespace
}  // namespace iloc
