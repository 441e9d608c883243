#include "iloc/io/session_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "iloc/core/errors.h"
#include "test_util.h"

namespace iloc {
namespace {

Session SmallSession() {
  Session s;
  s.id = "walk-1";
  s.device = {"phone-7", "Test Phone 7"};
  s.building = "HQ";
  s.floor = "F2";
  s.source = "unit test";
  for (int i = 0; i < 5; ++i) {
    ImuSample m;
    m.t_ns = 1574142012137LL * kNsPerMillisecond + i * 20 * kNsPerMillisecond;
    m.accel_mps2 = {0.1 * i, 1.0 / 3.0, 9.44};
    m.gyro_radps = {-0.31166077, 0.14326477, 1e-7 * i};
    m.mag_ut = {14.11438, 0.1739502, -18.885803};
    m.fields = kImuAccel | kImuGyro | kImuMag;
    if (i % 2 == 0) {
      m.rotation =
          Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(0.2, 0.3, 1).normalized()));
      m.linear_accel_mps2 = {0.5, -0.25, 0.125};
      m.gyro_raw_radps = {1, 2, 3};
      m.fields |= kImuRotation | kImuLinearAccel | kImuGyroRaw;
    }
    s.imu.push_back(m);
  }
  WifiScan scan;
  scan.t_ns = s.imu[2].t_ns;
  scan.readings.push_back(
      {"04:40:a9:a1:89:00", "JOY CITY", -49, 5300, scan.t_ns - 476 * kNsPerMillisecond});
  scan.readings.push_back({"82:05:88:68:6a:c9", "", -90.5, 0, scan.t_ns});
  scan.readings.push_back(
      {"aa:bb:cc:dd:ee:ff", "caf\xc3\xa9 \"quoted\"\t", -70, 2412, scan.t_ns - 10});
  s.scans.push_back(scan);
  WifiScan empty_scan;  // nothing heard is a valid scan
  empty_scan.t_ns = s.imu[3].t_ns;
  s.scans.push_back(empty_scan);
  s.marks.push_back({s.imu[0].t_ns, 165.0072, 100.43866});
  s.marks.push_back({s.imu[4].t_ns, -1.5, 2.25});
  return s;
}

std::string Serialise(const Session& s) {
  std::ostringstream out;
  WriteSession(out, s);
  return out.str();
}

void ExpectSame(const Session& a, const Session& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.device.id, b.device.id);
  EXPECT_EQ(a.device.model, b.device.model);
  EXPECT_EQ(a.building, b.building);
  EXPECT_EQ(a.floor, b.floor);
  EXPECT_EQ(a.source, b.source);
  ASSERT_EQ(a.imu.size(), b.imu.size());
  for (std::size_t i = 0; i < a.imu.size(); ++i) {
    const ImuSample &x = a.imu[i], &y = b.imu[i];
    EXPECT_EQ(x.t_ns, y.t_ns);
    EXPECT_EQ(x.fields, y.fields);
    // Shortest round-trip printing: exactly the same doubles.
    EXPECT_EQ(x.accel_mps2, y.accel_mps2);
    EXPECT_EQ(x.gyro_radps, y.gyro_radps);
    EXPECT_EQ(x.mag_ut, y.mag_ut);
    if (x.Has(kImuLinearAccel)) {
      EXPECT_EQ(x.linear_accel_mps2, y.linear_accel_mps2);
    }
    if (x.Has(kImuGyroRaw)) {
      EXPECT_EQ(x.gyro_raw_radps, y.gyro_raw_radps);
    }
    if (x.Has(kImuRotation)) {
      EXPECT_NEAR(x.rotation.angularDistance(y.rotation), 0.0, 1e-12);
    }
  }
  ASSERT_EQ(a.scans.size(), b.scans.size());
  for (std::size_t i = 0; i < a.scans.size(); ++i) {
    EXPECT_EQ(a.scans[i].t_ns, b.scans[i].t_ns);
    ASSERT_EQ(a.scans[i].readings.size(), b.scans[i].readings.size());
    for (std::size_t j = 0; j < a.scans[i].readings.size(); ++j) {
      const WifiReading &x = a.scans[i].readings[j], &y = b.scans[i].readings[j];
      EXPECT_EQ(x.bssid, y.bssid);
      EXPECT_EQ(x.ssid, y.ssid);
      EXPECT_EQ(x.rssi_dbm, y.rssi_dbm);
      EXPECT_EQ(x.freq_mhz, y.freq_mhz);
      EXPECT_EQ(x.last_seen_t_ns, y.last_seen_t_ns);
    }
  }
  ASSERT_EQ(a.marks.size(), b.marks.size());
  for (std::size_t i = 0; i < a.marks.size(); ++i) {
    EXPECT_EQ(a.marks[i].t_ns, b.marks[i].t_ns);
    EXPECT_EQ(a.marks[i].x_m, b.marks[i].x_m);
    EXPECT_EQ(a.marks[i].y_m, b.marks[i].y_m);
  }
}

TEST(SessionIo, RoundTripsThroughAFileExactly) {
  testing::TempDir dir("rt");
  const Session s = SmallSession();
  const std::string path = dir.File("walk.session.jsonl");
  WriteSession(path, s);
  ExpectSame(s, ReadSession(path));
  // Writing what was read gives the same bytes.
  EXPECT_EQ(testing::ReadText(path), Serialise(ReadSession(path)));
}

TEST(SessionIo, WriterMergesStreamsInTimeOrder) {
  const std::string text = Serialise(SmallSession());
  // Line 2 is the mark at the first IMU time; the last line is the end record.
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  EXPECT_NE(line.find("\"format\":\"iloc.session/1\""), std::string::npos);
  std::getline(in, line);
  EXPECT_EQ(line.rfind("{\"k\":\"mark\"", 0), 0u) << line;
  EXPECT_NE(text.find("{\"k\":\"end\",\"imu\":5,\"scans\":2,\"marks\":2,\"readings\":3}"),
            std::string::npos);
}

// The text of SmallSession with line `line_no` (1-based) replaced.
std::string WithLine(std::size_t line_no, const std::string& replacement) {
  std::istringstream in(Serialise(SmallSession()));
  std::string out, line;
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    out += (n == line_no ? replacement : line) + "\n";
  }
  return out;
}

// Expects ParseSession to reject `text` at `line` with a message containing
// `needle`.
void ExpectRejected(const std::string& text, std::size_t line, const std::string& needle) {
  try {
    ParseSession(text, "case.session.jsonl");
    ADD_FAILURE() << "accepted; expected an error containing '" << needle << "'";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.path(), "case.session.jsonl");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    const std::string prefix =
        line == 0 ? "case.session.jsonl: " : "case.session.jsonl:" + std::to_string(line) + ": ";
    EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
  }
}

// A valid session whose IMU changes its rate part way is said (a warning,
// not a refusal); a steady one, or one with jittered intervals, is not.
TEST(SessionIo, WarnsOfAnImuRateThatChanges) {
  Session s;
  s.id = "rate";
  TimeNs t = 0;
  for (int i = 0; i < 1500; ++i) {
    ImuSample x;
    // 50 Hz with intervals of 18 to 22 ms.
    t += 20000000 + 1000000 * (i % 5 - 2);
    x.t_ns = t;
    s.imu.push_back(x);
  }
  for (const std::string& w : SessionWarnings(s)) {
    EXPECT_EQ(w.find("rate"), std::string::npos) << w;
  }
  for (int i = 0; i < 300; ++i) {  // then 100 Hz
    ImuSample x;
    t += 10000000;
    x.t_ns = t;
    s.imu.push_back(x);
  }
  const std::vector<std::string> w = SessionWarnings(s);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("imu: the rate is 100 Hz from 30.4 s against 50 Hz"), std::string::npos)
      << w[0];
}

// A mark more than 1 s outside the IMU's time span is said, its time from
// the IMU's first sample (not from the mark, which would move the session's
// start), and LeaveOutMarksOutsideImu takes it out; one within 1 s stays.
TEST(SessionIo, AMarkOutsideTheImuSpanIsSaidAndLeftOut) {
  Session s;
  s.id = "late";
  for (int i = 0; i <= 100; ++i) {
    ImuSample x;
    x.t_ns = 1000000000000LL + 20000000LL * i;  // 1000 s to 1002 s
    s.imu.push_back(x);
  }
  auto mark = [](TimeNs t) {
    MarkedLocation m;
    m.t_ns = t;
    return m;
  };
  s.marks = {mark(1000000000000LL), mark(1002500000000LL), mark(1012000000000LL),
             mark(1000000000LL)};
  const std::vector<std::string> w = SessionWarnings(s);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NE(w[0].find("marks[2] at 12.0 s from the IMU's first sample lies outside its time span "
                      "(0 s to 2.0 s): no dead reckoning reaches it, so the commands that "
                      "dead-reckon the walk (build-map, refine, track, pdr, steps) leave it out"),
            std::string::npos)
      << w[0];
  EXPECT_NE(w[1].find("marks[3] at -999.0 s"), std::string::npos) << w[1];
  EXPECT_EQ(LeaveOutMarksOutsideImu(&s), 2u);
  ASSERT_EQ(s.marks.size(), 2u);
  EXPECT_EQ(s.marks[1].t_ns, 1002500000000LL);  // 0.5 s after the IMU: kept
  EXPECT_EQ(LeaveOutMarksOutsideImu(&s), 0u);
  EXPECT_TRUE(SessionWarnings(s).empty());
  Session none;
  none.marks = {mark(5)};
  EXPECT_EQ(LeaveOutMarksOutsideImu(&none), 0u);  // no IMU: nothing to hold them to
  EXPECT_EQ(none.marks.size(), 1u);
}

TEST(SessionIoRejects, WrongType) {
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":"soon","acc":[1,2,3]})"), 3,
                 "field 't_ns': expected an integer");
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":1,"acc":[1,"x",3]})"), 3,
                 "field 'acc': expected a number");
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":1.5,"acc":[1,2,3]})"), 3,
                 "field 't_ns': expected an integer");
}

// A JSON document over several lines (a map.json given as a session): said,
// with what a session file is and where a map goes.
TEST(SessionIoRejects, AJsonDocumentOverSeveralLines) {
  ExpectRejected("{\n  \"format\": \"iloc.map/1\",\n  \"landmarks\": []\n}\n", 1,
                 "this one opens a JSON document over several lines: a map.json or "
                 "summary.json? a map is given with --map");
}

TEST(SessionIoRejects, NanAndInfinity) {
  // JSON has no NaN: the literal is malformed JSON.
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":1,"acc":[NaN,2,3]})"), 3, "malformed JSON");
  // A number too large for a double is not finite.
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":1,"acc":[1e999,2,3]})"), 3,
                 "number overflow parsing '1e999'");
  ExpectRejected(WithLine(2, R"({"k":"mark","t_ns":1574142012137000000,"x_m":null,"y_m":1})"), 2,
                 "field 'x_m': expected a number");
}

TEST(SessionIoRejects, MissingRequiredField) {
  ExpectRejected(WithLine(2, R"({"k":"mark","t_ns":1574142012137000000,"x_m":1})"), 2,
                 "missing required field 'y_m'");
  ExpectRejected(WithLine(3, R"({"t_ns":1,"acc":[1,2,3]})"), 3, "missing required field 'k'");
  ExpectRejected(WithLine(1, R"({"format":"iloc.session/1"})"), 1, "missing required field 'id'");
}

TEST(SessionIoRejects, UnknownFieldAndKind) {
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":1,"acc":[1,2,3],"baro":[1]})"), 3,
                 "unknown field 'baro' in imu record");
  ExpectRejected(WithLine(3, R"({"k":"ble","t_ns":1})"), 3, "unknown record kind 'ble'");
  ExpectRejected(WithLine(1, R"({"format":"iloc.session/1","id":"a","colour":"red"})"), 1,
                 "unknown field 'colour' in header");
}

TEST(SessionIoRejects, TimesOutOfOrder) {
  // Line 3 is the first IMU sample; move it after the second one.
  const Session s = SmallSession();
  ExpectRejected(WithLine(4, "{\"k\":\"imu\",\"t_ns\":" + std::to_string(s.imu[0].t_ns - 1) +
                                 ",\"acc\":[1,2,3]}"),
                 4, "records must be in time order");
  // A repeated IMU time is rejected too.
  ExpectRejected(
      WithLine(4, "{\"k\":\"imu\",\"t_ns\":" + std::to_string(s.imu[0].t_ns) + ",\"acc\":[1,2,3]}"),
      4, "not after the previous imu sample");
}

TEST(SessionIoRejects, BssidTwiceInOneScan) {
  std::string text = Serialise(SmallSession());
  const std::string b = "82:05:88:68:6a:c9";
  text.replace(text.find(b), b.size(), "04:40:a9:a1:89:00");
  const std::size_t line = 1 + std::count(text.begin(), text.begin() + text.find("\"scan\""), '\n');
  ExpectRejected(text, line, "BSSID 04:40:a9:a1:89:00 occurs twice in one scan");
}

// A MAC written upper case or with '-' is the same AP as its lower-case,
// ':'-joined form (build-map merges APs by BSSID), on both parsing paths;
// other identities are kept as written.
TEST(SessionIo, BssidsAreKeyedLowerCaseWithColons) {
  std::string text = Serialise(SmallSession());
  const std::string b = "82:05:88:68:6a:c9";
  text.replace(text.find(b), b.size(), "82-05-88-68-6A-C9");
  std::string spaced = text;
  spaced.insert(spaced.find("{\"k\":\"scan\"") + 1, " ");
  for (const std::string& t : {text, spaced}) {
    const Session s = ParseSession(t, "x");
    bool found = false;
    for (const WifiScan& scan : s.scans) {
      for (const WifiReading& r : scan.readings) found |= r.bssid == b;
    }
    EXPECT_TRUE(found);
  }
  EXPECT_EQ(NormalizedBssid("AP-Lobby-0000001"), "AP-Lobby-0000001");
  EXPECT_EQ(NormalizedBssid("AA:BB:CC:DD:EE:FG"), "AA:BB:CC:DD:EE:FG");  // not hex: kept
  EXPECT_EQ(NormalizedBssid("AA:BB:CC:DD:EE:0F"), "aa:bb:cc:dd:ee:0f");
  // In one scan, two spellings of one MAC are one BSSID twice.
  std::string twice = Serialise(SmallSession());
  twice.replace(twice.find(b), b.size(), "04:40:A9:A1:89:00");
  const std::size_t line =
      1 + std::count(twice.begin(), twice.begin() + twice.find("\"scan\""), '\n');
  ExpectRejected(twice, line, "BSSID 04:40:a9:a1:89:00 occurs twice in one scan");
}

TEST(SessionIoRejects, RssiOutOfRange) {
  std::string text = Serialise(SmallSession());
  text.replace(text.find("-90.5"), 5, "100");
  const std::size_t line = 1 + std::count(text.begin(), text.begin() + text.find("\"scan\""), '\n');
  ExpectRejected(text, line, "readings[1]: field 'rssi_dbm'");
}

TEST(SessionIoRejects, EmptySessionAndEmptyFile) {
  ExpectRejected("", 0, "empty file");
  ExpectRejected(
      "{\"format\":\"iloc.session/1\",\"id\":\"a\"}\n"
      "{\"k\":\"end\",\"imu\":0,\"scans\":0,\"marks\":0,\"readings\":0}\n",
      0, "empty session");
}

TEST(SessionIoRejects, TrailingGarbageAndTruncation) {
  const std::string text = Serialise(SmallSession());
  const std::size_t lines = std::count(text.begin(), text.end(), '\n');
  ExpectRejected(text + "garbage\n", lines + 1, "trailing data after the end record");
  ExpectRejected(text + "{\"k\":\"mark\"}", lines + 1, "trailing data");
  // Cut in the middle of the last record: the last complete line is JSON
  // but there is no end record.
  const std::string cut = text.substr(0, text.rfind("{\"k\":\"end\""));
  ExpectRejected(cut, lines - 1, "truncated: no end record");
  // Cut inside a line: malformed JSON on that line.
  const std::string half = text.substr(0, text.size() / 2);
  ExpectRejected(half, 1 + std::count(half.begin(), half.end(), '\n'), "malformed JSON");
}

TEST(SessionIoRejects, EndCountsMustMatch) {
  const std::string text = Serialise(SmallSession());
  const std::size_t lines = std::count(text.begin(), text.end(), '\n');
  ExpectRejected(WithLine(lines, R"({"k":"end","imu":4,"scans":2,"marks":2,"readings":3})"), lines,
                 "end record says imu = 4 but the file has 5");
}

TEST(SessionIoRejects, WrongFormatOrNotJson) {
  ExpectRejected(WithLine(1, R"({"format":"iloc.session/2","id":"a"})"), 1,
                 "unsupported format 'iloc.session/2'");
  ExpectRejected(WithLine(1, R"({"id":"a"})"), 1, "not an iloc session file");
  ExpectRejected(WithLine(3, R"({"k":"imu",)"), 3, "malformed JSON at column");
  ExpectRejected(WithLine(3, R"([1,2,3])"), 3, "expected a JSON object");
}

TEST(SessionIoRejects, QuaternionNotUnit) {
  ExpectRejected(WithLine(3, R"({"k":"imu","t_ns":1574142012137000000,"rot":[2,0,0,0]})"), 3,
                 "field 'rot': quaternion norm");
}

TEST(SessionIo, ReadErrorNamesTheFile) {
  testing::TempDir dir("err");
  const std::string path = dir.File("bad.session.jsonl");
  testing::WriteText(path, WithLine(2, R"({"k":"mark","t_ns":5})"));
  try {
    ReadSession(path);
    FAIL() << "accepted";
  } catch (const ParseError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ":2: ", 0), 0u) << e.what();
  }
  EXPECT_THROW(ReadSession(dir.File("missing.session.jsonl")), ParseError);
}

TEST(SessionIo, WriterRefusesWhatTheReaderWouldReject) {
  testing::TempDir dir("refuse");
  const std::string path = dir.File("s.session.jsonl");
  Session s = SmallSession();
  s.imu[1].t_ns = s.imu[0].t_ns;
  EXPECT_THROW(WriteSession(path, s), std::invalid_argument);
  s = SmallSession();
  s.scans[0].readings[1].rssi_dbm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(WriteSession(path, s), std::invalid_argument);
  s = SmallSession();
  s.scans[0].readings[1].bssid = s.scans[0].readings[0].bssid;
  EXPECT_THROW(WriteSession(path, s), std::invalid_argument);
  EXPECT_THROW(WriteSession(path, Session{}), std::invalid_argument);
  // Nothing was left behind: no target and no temporary.
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(SessionIo, BlankLinesBeforeTheEndAreIgnored) {
  std::string text = Serialise(SmallSession());
  text.insert(text.find('\n') + 1, "\n  \r\n");
  EXPECT_EQ(ParseSession(text, "x").imu.size(), 5u);
}

}  // namespace
}  // namespace iloc

namespace iloc {
namespace {

// Every record with a space after '{' misses the fast path and goes through
// nlohmann::json: both paths must give the same session.
TEST(SessionIo, FastAndGeneralParsersAgree) {
  const std::string text = Serialise(SmallSession());
  std::string spaced = text;
  for (std::size_t p = 0; (p = spaced.find("{\"k\":", p)) != std::string::npos; p += 2) {
    spaced.insert(p + 1, " ");
  }
  ASSERT_NE(text, spaced);
  ExpectSame(ParseSession(text, "fast"), ParseSession(spaced, "general"));
  // Keys in another order, also valid.
  const Session reordered = ParseSession(
      WithLine(2, R"({"k":"mark","y_m":100.43866,"x_m":165.0072,"t_ns":1574142012137000000})"),
      "x");
  EXPECT_EQ(reordered.marks[0].x_m, 165.0072);
}

TEST(SessionIoRejects, NumbersJsonDoesNotAllow) {
  for (const char* bad :
       {"[1.,2,3]", "[01,2,3]", "[inf,2,3]", "[0x10,2,3]", "[+1,2,3]", "[1e,2,3]", "[.5,2,3]"}) {
    ExpectRejected(
        WithLine(3, std::string(R"({"k":"imu","t_ns":1574142012137000000,"acc":)") + bad + "}"), 3,
        "malformed JSON");
  }
}

}  // namespace
}  // namespace iloc
