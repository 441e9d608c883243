// Reader and writer of iloc.session/1 (docs/session-format.md).
//
// The reader parses one line at a time with nlohmann::json and converts it
// straight into the Session structs, so memory is the Session plus one line.
// Every rule is checked by the same functions the writer uses
// (internal::Check*), so the writer never emits a file the reader rejects.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <ostream>
#include <set>
#include <sstream>
#include <string_view>
#include <unordered_set>

#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/session_io.h"
#include "session_fast_parse.h"
#include "session_rules.h"
#include "text_lines.h"

namespace iloc {
namespace {

using nlohmann::json;

// Where a record came from, for messages.
struct Where {
  const std::string& path;
  std::size_t line;
  [[noreturn]] void Fail(const std::string& what) const { throw ParseError(path, line, what); }
};

void CheckKeys(const json& obj, std::initializer_list<const char*> allowed, const char* record,
               const Where& where) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (const char* key : allowed) {
      if (it.key() == key) {
        known = true;
        break;
      }
    }
    if (!known) {
      where.Fail(std::string("unknown field '") + it.key() + "' in " + record + " record");
    }
  }
}

const json* Find(const json& obj, const char* key) {
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

const json& Require(const json& obj, const char* key, const Where& where) {
  const json* value = Find(obj, key);
  if (value == nullptr) {
    where.Fail(std::string("missing required field '") + key + "'");
  }
  return *value;
}

TimeNs ToTime(const json& value, const char* key, const Where& where) {
  if (value.is_number_unsigned()) {
    const auto u = value.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(std::numeric_limits<TimeNs>::max())) {
      where.Fail(std::string("field '") + key + "': time out of range");
    }
    return static_cast<TimeNs>(u);
  }
  if (value.is_number_integer()) return value.get<std::int64_t>();
  where.Fail(std::string("field '") + key + "': expected an integer (nanoseconds), got " +
             value.type_name());
}

double ToFinite(const json& value, const char* key, const Where& where) {
  if (!value.is_number()) {
    where.Fail(std::string("field '") + key + "': expected a number, got " + value.type_name());
  }
  const double v = value.get<double>();
  if (!std::isfinite(v)) {
    where.Fail(std::string("field '") + key + "': not a finite number");
  }
  return v;
}

int ToInt(const json& value, const char* key, const Where& where) {
  if (!value.is_number_integer()) {
    where.Fail(std::string("field '") + key + "': expected an integer, got " + value.type_name());
  }
  const auto v = value.get<std::int64_t>();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    where.Fail(std::string("field '") + key + "': integer out of range");
  }
  return static_cast<int>(v);
}

std::string ToString(const json& value, const char* key, const Where& where) {
  if (!value.is_string()) {
    where.Fail(std::string("field '") + key + "': expected a string, got " + value.type_name());
  }
  return value.get<std::string>();
}

template <int N>
Eigen::Matrix<double, N, 1> ToVector(const json& value, const char* key, const Where& where) {
  if (!value.is_array() || value.size() != N) {
    where.Fail(std::string("field '") + key + "': expected an array of " + std::to_string(N) +
               " numbers");
  }
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = ToFinite(value[i], key, where);
  return v;
}

// The rules both parsing paths apply to a record once it is read.
void FinishImu(ImuSample* s, const Where& where) {
  const std::string error = internal::CheckImuSample(*s);
  if (!error.empty()) where.Fail(error);
  if (s->Has(kImuRotation)) s->rotation.normalize();
}

void FinishScan(WifiScan* scan, const Where& where) {
  for (WifiReading& r : scan->readings) r.bssid = NormalizedBssid(std::move(r.bssid));
  const std::string error = internal::CheckScan(*scan);
  if (!error.empty()) where.Fail(error);
}

void CheckImuOrder(const Session& session, const ImuSample& sample, const Where& where) {
  if (!session.imu.empty() && sample.t_ns <= session.imu.back().t_ns) {
    where.Fail("imu t_ns " + std::to_string(sample.t_ns) +
               " is not after the previous imu sample's " +
               std::to_string(session.imu.back().t_ns) + " (records must be in time order)");
  }
}

// Records of all kinds are in non-decreasing time order.
void CheckTimeOrder(std::string_view kind, TimeNs t, const Where& where, TimeNs* last_t,
                    std::string* last_kind) {
  if (t < *last_t) {
    where.Fail(std::string(kind) + " t_ns " + std::to_string(t) + " is before the previous " +
               *last_kind + " record's " + std::to_string(*last_t) +
               " (records must be in time order)");
  }
  *last_t = t;
  last_kind->assign(kind);
}

void ParseHeader(const json& obj, const Where& where, Session* session) {
  CheckKeys(obj, {"format", "id", "device_id", "device_model", "building", "floor", "source"},
            "header", where);
  const json* format = Find(obj, "format");
  if (format == nullptr || !format->is_string()) {
    where.Fail("not an iloc session file: line 1 has no \"format\" string");
  }
  if (format->get<std::string>() != kSessionFormat) {
    where.Fail("unsupported format '" + format->get<std::string>() + "' (this build reads " +
               kSessionFormat + ")");
  }
  session->id = ToString(Require(obj, "id", where), "id", where);
  if (const std::string e = internal::CheckSessionId(session->id); !e.empty()) where.Fail(e);
  auto optional_string = [&](const char* key, std::string* out) {
    if (const json* v = Find(obj, key)) *out = ToString(*v, key, where);
  };
  optional_string("device_id", &session->device.id);
  optional_string("device_model", &session->device.model);
  optional_string("building", &session->building);
  optional_string("floor", &session->floor);
  optional_string("source", &session->source);
}

void ParseImu(const json& obj, const Where& where, ImuSample* s) {
  CheckKeys(obj, {"k", "t_ns", "acc", "gyr", "mag", "lin", "rot", "acc_raw", "gyr_raw", "mag_raw"},
            "imu", where);
  s->t_ns = ToTime(Require(obj, "t_ns", where), "t_ns", where);
  struct Field {
    const char* key;
    ImuField flag;
    Eigen::Vector3d* out;
  };
  const Field fields[] = {{"acc", kImuAccel, &s->accel_mps2},
                          {"gyr", kImuGyro, &s->gyro_radps},
                          {"mag", kImuMag, &s->mag_ut},
                          {"lin", kImuLinearAccel, &s->linear_accel_mps2},
                          {"acc_raw", kImuAccelRaw, &s->accel_raw_mps2},
                          {"gyr_raw", kImuGyroRaw, &s->gyro_raw_radps},
                          {"mag_raw", kImuMagRaw, &s->mag_raw_ut}};
  for (const Field& f : fields) {
    if (const json* v = Find(obj, f.key)) {
      *f.out = ToVector<3>(*v, f.key, where);
      s->fields |= f.flag;
    }
  }
  if (const json* v = Find(obj, "rot")) {
    const Eigen::Vector4d q = ToVector<4>(*v, "rot", where);  // w, x, y, z
    s->rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    s->fields |= kImuRotation;
  }
  FinishImu(s, where);
}

void ParseScan(const json& obj, const Where& where, WifiScan* scan) {
  CheckKeys(obj, {"k", "t_ns", "readings"}, "scan", where);
  scan->t_ns = ToTime(Require(obj, "t_ns", where), "t_ns", where);
  const json& readings = Require(obj, "readings", where);
  if (!readings.is_array()) where.Fail("field 'readings': expected an array");
  scan->readings.reserve(readings.size());
  for (std::size_t i = 0; i < readings.size(); ++i) {
    const json& r = readings[i];
    const std::string ctx = "readings[" + std::to_string(i) + "]";
    if (!r.is_object()) where.Fail("field '" + ctx + "': expected an object");
    const Where inner{where.path, where.line};
    try {
      CheckKeys(r, {"bssid", "ssid", "rssi_dbm", "freq_mhz", "last_seen_t_ns"}, "reading", inner);
      WifiReading reading;
      reading.bssid = ToString(Require(r, "bssid", inner), "bssid", inner);
      if (const json* v = Find(r, "ssid")) {
        reading.ssid = ToString(*v, "ssid", inner);
      }
      reading.rssi_dbm = ToFinite(Require(r, "rssi_dbm", inner), "rssi_dbm", inner);
      if (const json* v = Find(r, "freq_mhz")) {
        reading.freq_mhz = ToInt(*v, "freq_mhz", inner);
      }
      reading.last_seen_t_ns = scan->t_ns;
      if (const json* v = Find(r, "last_seen_t_ns")) {
        reading.last_seen_t_ns = ToTime(*v, "last_seen_t_ns", inner);
      }
      scan->readings.push_back(std::move(reading));
    } catch (const ParseError& e) {
      where.Fail(ctx + ": " + e.reason());
    }
  }
  FinishScan(scan, where);
}

void ParseMark(const json& obj, const Where& where, MarkedLocation* mark) {
  CheckKeys(obj, {"k", "t_ns", "x_m", "y_m"}, "mark", where);
  mark->t_ns = ToTime(Require(obj, "t_ns", where), "t_ns", where);
  mark->x_m = ToFinite(Require(obj, "x_m", where), "x_m", where);
  mark->y_m = ToFinite(Require(obj, "y_m", where), "y_m", where);
  if (const std::string e = internal::CheckMark(*mark); !e.empty()) where.Fail(e);
}

void ParseEnd(const json& obj, const Where& where, const Session& session) {
  CheckKeys(obj, {"k", "imu", "scans", "marks", "readings"}, "end", where);
  auto check = [&](const char* key, std::size_t actual) {
    const json& v = Require(obj, key, where);
    if (!v.is_number_unsigned() && !v.is_number_integer()) {
      where.Fail(std::string("field '") + key + "': expected a count");
    }
    if (v.get<std::int64_t>() != static_cast<std::int64_t>(actual)) {
      where.Fail(std::string("end record says ") + key + " = " + v.dump() + " but the file has " +
                 std::to_string(actual));
    }
  };
  check("imu", session.imu.size());
  check("scans", session.scans.size());
  check("marks", session.marks.size());
  check("readings", session.NumReadings());
}

bool IsBlank(std::string_view line) {
  return std::all_of(line.begin(), line.end(),
                     [](char c) { return c == ' ' || c == '\t' || c == '\r'; });
}

// --- writer helpers: compact, shortest round-trip numbers -----------------

void AppendNumber(std::string* out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

void AppendInt(std::string* out, std::int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

void AppendString(std::string* out, const std::string& s) {
  out->append(json(s).dump(-1, ' ', false, json::error_handler_t::replace));
}

void AppendVector(std::string* out, const char* key, const double* v, int n) {
  out->append(",\"").append(key).append("\":[");
  for (int i = 0; i < n; ++i) {
    if (i > 0) out->push_back(',');
    AppendNumber(out, v[i]);
  }
  out->push_back(']');
}

void AppendImu(std::string* out, const ImuSample& s) {
  out->append("{\"k\":\"imu\",\"t_ns\":");
  AppendInt(out, s.t_ns);
  if (s.Has(kImuAccel)) AppendVector(out, "acc", s.accel_mps2.data(), 3);
  if (s.Has(kImuGyro)) AppendVector(out, "gyr", s.gyro_radps.data(), 3);
  if (s.Has(kImuMag)) AppendVector(out, "mag", s.mag_ut.data(), 3);
  if (s.Has(kImuLinearAccel)) {
    AppendVector(out, "lin", s.linear_accel_mps2.data(), 3);
  }
  if (s.Has(kImuRotation)) {
    const double q[4] = {s.rotation.w(), s.rotation.x(), s.rotation.y(), s.rotation.z()};
    AppendVector(out, "rot", q, 4);
  }
  if (s.Has(kImuAccelRaw)) {
    AppendVector(out, "acc_raw", s.accel_raw_mps2.data(), 3);
  }
  if (s.Has(kImuGyroRaw)) {
    AppendVector(out, "gyr_raw", s.gyro_raw_radps.data(), 3);
  }
  if (s.Has(kImuMagRaw)) AppendVector(out, "mag_raw", s.mag_raw_ut.data(), 3);
  out->append("}\n");
}

void AppendScan(std::string* out, const WifiScan& scan) {
  out->append("{\"k\":\"scan\",\"t_ns\":");
  AppendInt(out, scan.t_ns);
  out->append(",\"readings\":[");
  for (std::size_t i = 0; i < scan.readings.size(); ++i) {
    const WifiReading& r = scan.readings[i];
    if (i > 0) out->push_back(',');
    out->append("{\"bssid\":");
    AppendString(out, r.bssid);
    if (!r.ssid.empty()) {
      out->append(",\"ssid\":");
      AppendString(out, r.ssid);
    }
    out->append(",\"rssi_dbm\":");
    AppendNumber(out, r.rssi_dbm);
    if (r.freq_mhz != 0) {
      out->append(",\"freq_mhz\":");
      AppendInt(out, r.freq_mhz);
    }
    if (r.last_seen_t_ns != scan.t_ns) {
      out->append(",\"last_seen_t_ns\":");
      AppendInt(out, r.last_seen_t_ns);
    }
    out->push_back('}');
  }
  out->append("]}\n");
}

void AppendMark(std::string* out, const MarkedLocation& m) {
  out->append("{\"k\":\"mark\",\"t_ns\":");
  AppendInt(out, m.t_ns);
  out->append(",\"x_m\":");
  AppendNumber(out, m.x_m);
  out->append(",\"y_m\":");
  AppendNumber(out, m.y_m);
  out->append("}\n");
}

}  // namespace

namespace {

// How many times `pattern` occurs in `text`.
std::size_t CountOf(std::string_view text, std::string_view pattern) {
  std::size_t n = 0;
  for (std::size_t at = text.find(pattern); at != std::string_view::npos;
       at = text.find(pattern, at + pattern.size())) {
    ++n;
  }
  return n;
}

Session ParseSessionImpl(const std::string& text, const std::string& name, bool fast) {
  Session session;
  // Room for the records as WriteSession starts them (a hint: other layouts
  // grow as they come). Growing by doubling (copies, and fresh pages each
  // time) had the reader at 147 MB/s; reserved, 547 MB/s
  // (bench/session_io_bench, a 22.5 MB session).
  // At most one record per 32 bytes (the shortest the writer writes is
  // longer), so a file of the bare pattern cannot reserve ten times its size.
  const std::size_t most = text.size() / 32 + 1;
  session.imu.reserve(std::min(most, CountOf(text, "{\"k\":\"imu\"")));
  session.scans.reserve(std::min(most, CountOf(text, "{\"k\":\"scan\"")));
  std::size_t line_no = 0;
  bool have_header = false;
  bool have_end = false;
  TimeNs last_t = std::numeric_limits<TimeNs>::min();
  std::string last_kind;
  internal::ForEachLine(text, [&](std::size_t number, std::string_view line) {
    line_no = number;
    const Where where{name, line_no};
    if (IsBlank(line)) return;
    if (have_end) where.Fail("trailing data after the end record");
    // Fast path for the common record shapes; anything else (or anything
    // wrong) goes through nlohmann::json below.
    if (have_header && fast) {
      const std::string_view kind = internal::FastRecordKind(line);
      TimeNs t = 0;
      bool parsed = false;
      if (kind == "imu") {
        ImuSample sample;
        if ((parsed = internal::FastParseImu(line, &sample))) {
          FinishImu(&sample, where);
          CheckImuOrder(session, sample, where);
          t = sample.t_ns;
          session.imu.push_back(sample);
        }
      } else if (kind == "scan") {
        WifiScan scan;
        if ((parsed = internal::FastParseScan(line, &scan))) {
          FinishScan(&scan, where);
          t = scan.t_ns;
          session.scans.push_back(std::move(scan));
        }
      } else if (kind == "mark") {
        MarkedLocation mark;
        if ((parsed = internal::FastParseMark(line, &mark))) {
          if (const std::string e = internal::CheckMark(mark); !e.empty()) where.Fail(e);
          t = mark.t_ns;
          session.marks.push_back(mark);
        }
      }
      if (parsed) {
        CheckTimeOrder(kind, t, where, &last_t, &last_kind);
        return;
      }
    }
    json obj;
    try {
      obj = json::parse(line.begin(), line.end());
    } catch (const json::parse_error& e) {
      // e.byte is 1-based within the line; keep nlohmann's reason only.
      const std::string what = e.what();
      const std::size_t column = what.find("column ");
      const std::size_t colon = column == std::string::npos ? column : what.find(": ", column);
      // A first line that opens a multi-line JSON document: another file
      // (a map.json, a summary.json) given where a session goes.
      const std::size_t first = line.find_first_not_of(" \t\r");
      const bool document = !have_header && first != std::string::npos &&
                            (line[first] == '{' || line[first] == '[') &&
                            line.find_first_not_of(" \t\r", first + 1) == std::string::npos;
      where.Fail("malformed JSON at column " + std::to_string(e.byte) + ": " +
                 (colon == std::string::npos ? what : what.substr(colon + 2)) +
                 (document ? " (a session file is one JSON object per line, its header first "
                             "(iloc.session/1); this one opens a JSON document over several "
                             "lines: a map.json or summary.json? a map is given with --map)"
                           : ""));
    } catch (const json::exception& e) {
      // e.g. out_of_range 406: a number too large for a double.
      const std::string what = e.what();
      const std::size_t bracket = what.find("] ");
      where.Fail("malformed JSON: " +
                 (bracket == std::string::npos ? what : what.substr(bracket + 2)));
    }
    if (!obj.is_object()) where.Fail("expected a JSON object on each line");
    if (!have_header) {
      ParseHeader(obj, where, &session);
      have_header = true;
      return;
    }
    const json* kind = Find(obj, "k");
    if (kind == nullptr || !kind->is_string()) {
      where.Fail("missing required field 'k' (the record kind)");
    }
    const std::string& k = kind->get_ref<const std::string&>();
    TimeNs t = 0;
    if (k == "imu") {
      ImuSample sample;
      ParseImu(obj, where, &sample);
      CheckImuOrder(session, sample, where);
      t = sample.t_ns;
      session.imu.push_back(std::move(sample));
    } else if (k == "scan") {
      WifiScan scan;
      ParseScan(obj, where, &scan);
      t = scan.t_ns;
      session.scans.push_back(std::move(scan));
    } else if (k == "mark") {
      MarkedLocation mark;
      ParseMark(obj, where, &mark);
      t = mark.t_ns;
      session.marks.push_back(mark);
    } else if (k == "end") {
      ParseEnd(obj, where, session);
      have_end = true;
      return;
    } else {
      where.Fail("unknown record kind '" + k + "'");
    }
    CheckTimeOrder(k, t, where, &last_t, &last_kind);
  });
  if (!have_header) throw ParseError(name, 0, "empty file (no header line)");
  if (!have_end) {
    throw ParseError(
        name, line_no,
        "truncated: no end record (the file ends after line " + std::to_string(line_no) + ")");
  }
  if (session.empty()) {
    throw ParseError(name, 0, "empty session: no imu, scan or mark records");
  }
  return session;
}

}  // namespace

Session ParseSession(const std::string& text, const std::string& name) {
  return ParseSessionImpl(text, name, true);
}

namespace internal {
Session ParseSessionWithoutFastPath(const std::string& text, const std::string& name) {
  return ParseSessionImpl(text, name, false);
}
}  // namespace internal

Session ReadSession(const std::string& path) { return ParseSession(ReadFileToString(path), path); }

void ValidateSession(const Session& session) {
  if (const std::string e = internal::CheckSessionId(session.id); !e.empty()) {
    throw std::invalid_argument("session '" + session.id + "': " + e);
  }
  if (session.empty()) {
    throw std::invalid_argument("session '" + session.id + "' is empty: no imu, scans or marks");
  }
  for (std::size_t i = 0; i < session.imu.size(); ++i) {
    std::string error = internal::CheckImuSample(session.imu[i]);
    if (error.empty() && i > 0 && session.imu[i].t_ns <= session.imu[i - 1].t_ns) {
      error = "t_ns is not after the previous sample's";
    }
    if (!error.empty()) {
      throw std::invalid_argument("session '" + session.id + "' imu[" + std::to_string(i) +
                                  "]: " + error);
    }
  }
  for (std::size_t i = 0; i < session.scans.size(); ++i) {
    std::string error = internal::CheckScan(session.scans[i]);
    if (error.empty() && i > 0 && session.scans[i].t_ns < session.scans[i - 1].t_ns) {
      error = "t_ns is before the previous scan's";
    }
    if (!error.empty()) {
      throw std::invalid_argument("session '" + session.id + "' scans[" + std::to_string(i) +
                                  "]: " + error);
    }
  }
  for (std::size_t i = 0; i < session.marks.size(); ++i) {
    const MarkedLocation& m = session.marks[i];
    if (!internal::CheckMark(m).empty() || (i > 0 && m.t_ns < session.marks[i - 1].t_ns)) {
      throw std::invalid_argument("session '" + session.id + "' marks[" + std::to_string(i) +
                                  "]: not finite, more than 1000 km out, or out of time order");
    }
  }
}

void WriteSession(std::ostream& out, const Session& session) {
  std::string buf;
  buf.reserve(1 << 20);
  {
    json header = {{"format", kSessionFormat}, {"id", session.id}};
    if (!session.device.id.empty()) header["device_id"] = session.device.id;
    if (!session.device.model.empty()) {
      header["device_model"] = session.device.model;
    }
    if (!session.building.empty()) header["building"] = session.building;
    if (!session.floor.empty()) header["floor"] = session.floor;
    if (!session.source.empty()) header["source"] = session.source;
    buf.append(header.dump(-1, ' ', false, json::error_handler_t::replace));
    buf.push_back('\n');
  }
  // Merge the three time-sorted streams; on equal times marks first, then
  // scans, then imu (any order would satisfy the reader).
  std::size_t i = 0, j = 0, m = 0;
  const auto& imu = session.imu;
  const auto& scans = session.scans;
  const auto& marks = session.marks;
  constexpr TimeNs kEnd = std::numeric_limits<TimeNs>::max();
  while (i < imu.size() || j < scans.size() || m < marks.size()) {
    const TimeNs ti = i < imu.size() ? imu[i].t_ns : kEnd;
    const TimeNs tj = j < scans.size() ? scans[j].t_ns : kEnd;
    const TimeNs tm = m < marks.size() ? marks[m].t_ns : kEnd;
    if (m < marks.size() && tm <= tj && tm <= ti) {
      AppendMark(&buf, marks[m++]);
    } else if (j < scans.size() && tj <= ti) {
      AppendScan(&buf, scans[j++]);
    } else {
      AppendImu(&buf, imu[i++]);
    }
    if (buf.size() > (1u << 20)) {
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
    }
  }
  buf.append("{\"k\":\"end\",\"imu\":");
  AppendInt(&buf, static_cast<std::int64_t>(imu.size()));
  buf.append(",\"scans\":");
  AppendInt(&buf, static_cast<std::int64_t>(scans.size()));
  buf.append(",\"marks\":");
  AppendInt(&buf, static_cast<std::int64_t>(marks.size()));
  buf.append(",\"readings\":");
  AppendInt(&buf, static_cast<std::int64_t>(session.NumReadings()));
  buf.append("}\n");
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}

void WriteSession(const std::string& path, const Session& session) {
  ValidateSession(session);
  WriteFileAtomically(path, [&](std::ostream& out) { WriteSession(out, session); });
}

namespace {

// The median of the positive intervals between consecutive times (ns).
double MedianIntervalNs(const std::vector<TimeNs>& t) {
  std::vector<TimeNs> d;
  d.reserve(t.size());
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (t[i] > t[i - 1]) d.push_back(t[i] - t[i - 1]);
  }
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return static_cast<double>(d[d.size() / 2]);
}

std::string Seconds(double s, const char* format = "%.1f s") {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, s);
  return buf;
}

}  // namespace

bool IsSessionFileName(const std::string& path) {
  const std::string name = std::filesystem::path(path).filename().string();
  const std::string suffix = kSessionSuffix;
  return name.size() > suffix.size() &&
         name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

namespace {
// More than 1 s outside the IMU's span [first, last] (its timestamps sorted).
bool OutsideImu(TimeNs t, TimeNs first, TimeNs last) {
  return t < first - 1000000000LL || t > last + 1000000000LL;
}
}  // namespace

double ImuRateHz(const Session& session) {
  std::vector<TimeNs> t;
  t.reserve(session.imu.size());
  for (const ImuSample& s : session.imu) t.push_back(s.t_ns);
  const double median = MedianIntervalNs(t);
  return median > 0 ? 1e9 / median : 0.0;
}

std::vector<std::string> SessionWarnings(const Session& session) {
  std::vector<std::string> w;
  const TimeNs t0 = session.StartTime();
  auto at = [&](TimeNs t) { return Seconds(NsToSeconds(t - t0)); };
  // The largest gap of a stream, when it is out of all proportion.
  auto gap = [&](const std::vector<TimeNs>& t, const char* what, double min_s, double ratio) {
    if (t.size() < 2) return;
    const double median = MedianIntervalNs(t);
    std::size_t worst = 1;
    for (std::size_t i = 2; i < t.size(); ++i) {
      if (t[i] - t[i - 1] > t[worst] - t[worst - 1]) worst = i;
    }
    const double g = NsToSeconds(t[worst] - t[worst - 1]);
    if (g > min_s && g * 1e9 > ratio * median) {
      w.push_back(std::string(what) + ": a gap of " + Seconds(g) + " after " + at(t[worst - 1]) +
                  " (the median interval is " + Seconds(median * 1e-9, "%.3g s") +
                  "): two recordings joined, or a clock that jumped?");
    }
  };
  std::vector<TimeNs> imu, scans;
  for (const ImuSample& s : session.imu) imu.push_back(s.t_ns);
  for (const WifiScan& s : session.scans) scans.push_back(s.t_ns);
  gap(imu, "imu", 60.0, 1000.0);
  gap(scans, "scans", 600.0, 0.0);
  // The IMU's rate changing within the session (a phone that switched its
  // sensor delay, two phones' recordings joined): the median interval of
  // each block of 256 (and of the last 256) is held against the session's;
  // the first block 1.5x off it is said. (In each of the 119 ILC traces of
  // ../shared every block's median is the trace's own, 20 ms.)
  constexpr std::size_t kBlock = 256;
  const double imu_median = MedianIntervalNs(imu);
  std::vector<std::size_t> starts;
  for (std::size_t b = 0; b + kBlock < imu.size(); b += kBlock) starts.push_back(b);
  if (!starts.empty() && starts.back() + kBlock + 1 < imu.size()) {
    starts.push_back(imu.size() - kBlock - 1);
  }
  for (const std::size_t b : starts) {
    if (!(imu_median > 0)) break;
    const std::vector<TimeNs> block(imu.begin() + static_cast<std::ptrdiff_t>(b),
                                    imu.begin() + static_cast<std::ptrdiff_t>(b + kBlock + 1));
    const double m = MedianIntervalNs(block);
    if (m > 0 && (m > 1.5 * imu_median || 1.5 * m < imu_median)) {
      w.push_back("imu: the rate is " + Seconds(1e9 / m, "%.3g Hz") + " from " + at(imu[b]) +
                  " against " + Seconds(1e9 / imu_median, "%.3g Hz") +
                  " over the session: a changed sensor rate, or recordings joined?");
      break;
    }
  }
  if (!imu.empty()) {
    // Times from the IMU's first sample: a mark far off would move t0.
    auto from_imu = [&](TimeNs t) { return Seconds(NsToSeconds(t - imu.front())); };
    for (std::size_t i = 0; i < session.marks.size(); ++i) {
      const TimeNs t = session.marks[i].t_ns;
      if (OutsideImu(t, imu.front(), imu.back())) {
        w.push_back("marks[" + std::to_string(i) + "] at " + from_imu(t) +
                    " from the IMU's first sample lies outside its time span (0 s to " +
                    from_imu(imu.back()) +
                    "): no dead reckoning reaches it, so the commands that dead-reckon the "
                    "walk (build-map, refine, track, pdr, steps) leave it out");
      }
    }
  }
  return w;
}

std::size_t LeaveOutMarksOutsideImu(Session* session) {
  if (session->imu.empty()) return 0;
  const TimeNs first = session->imu.front().t_ns, last = session->imu.back().t_ns;
  const std::size_t before = session->marks.size();
  session->marks.erase(
      std::remove_if(session->marks.begin(), session->marks.end(),
                     [&](const MarkedLocation& m) { return OutsideImu(m.t_ns, first, last); }),
      session->marks.end());
  return before - session->marks.size();
}

}  // namespace iloc
