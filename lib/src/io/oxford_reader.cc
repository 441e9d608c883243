#include "iloc/io/oxford_reader.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <string_view>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"
#include "text_lines.h"

namespace iloc {
namespace {

namespace fs = std::filesystem;

// Calls row(line_no, fields) for each non-empty line of a CSV file.
template <typename Row>
void ForEachRow(const std::string& path, Row row) {
  const std::string text = ReadFileToString(path);
  std::vector<std::string_view> fields;
  internal::ForEachLine(text, [&](std::size_t line_no, std::string_view line) {
    if (line.empty()) return;
    internal::SplitFields(line, ',', " ", &fields);
    row(line_no, fields);
  });
}

template <typename T>
T Field(const std::string& path, std::size_t line, std::string_view s, int column) {
  T v{};
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  bool ok = r.ec == std::errc() && r.ptr == s.data() + s.size();
  if constexpr (std::is_floating_point_v<T>) ok = ok && std::isfinite(v);
  if (!ok) {
    throw ParseError(path, line,
                     "column " + std::to_string(column) + " '" + std::string(s) + "' is not a " +
                         (std::is_floating_point_v<T> ? "finite number" : "integer"));
  }
  return v;
}

void ExpectColumns(const std::string& path, std::size_t line, std::size_t got, std::size_t want) {
  if (got != want) {
    throw ParseError(path, line,
                     "expected " + std::to_string(want) + " comma-separated columns, got " +
                         std::to_string(got));
  }
}

// Sorts the samples by time (stable) and counts rows that were out of order.
void SortByTime(AccelRecording* rec) {
  std::vector<std::size_t> order(rec->t_ns.size());
  std::iota(order.begin(), order.end(), 0);
  for (std::size_t i = 1; i < rec->t_ns.size(); ++i) {
    if (rec->t_ns[i] < rec->t_ns[i - 1]) ++rec->unsorted_rows;
  }
  if (rec->unsorted_rows == 0) return;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return rec->t_ns[a] < rec->t_ns[b]; });
  std::vector<TimeNs> t;
  std::vector<Eigen::Vector3d> a;
  for (std::size_t i : order) {
    t.push_back(rec->t_ns[i]);
    a.push_back(rec->accel_mps2[i]);
  }
  rec->t_ns.swap(t);
  rec->accel_mps2.swap(a);
}

AccelRecording ReadFolder(const std::string& dir) {
  AccelRecording rec;
  rec.name = fs::path(dir).filename().string();
  if (rec.name.empty()) rec.name = fs::path(dir).parent_path().filename().string();
  const std::string accel = (fs::path(dir) / "accelerometer.csv").string();
  ForEachRow(accel, [&](std::size_t line, const std::vector<std::string_view>& f) {
    ExpectColumns(accel, line, f.size(), 5);
    rec.t_ns.push_back(Field<std::int64_t>(accel, line, f[0], 1));
    rec.accel_mps2.emplace_back(Field<double>(accel, line, f[2], 3),
                                Field<double>(accel, line, f[3], 4),
                                Field<double>(accel, line, f[4], 5));
  });
  const std::string steps = (fs::path(dir) / "stepcounter.csv").string();
  if (fs::exists(steps)) {
    long count = 0;
    int prev1 = -1, prev2 = -1;
    ForEachRow(steps, [&](std::size_t line, const std::vector<std::string_view>& f) {
      ExpectColumns(steps, line, f.size(), 3);
      Field<std::int64_t>(steps, line, f[0], 1);
      const int f1 = Field<int>(steps, line, f[1], 2);
      const int f2 = Field<int>(steps, line, f[2], 3);
      if ((f1 != 0 && f1 != 1) || (f2 != 0 && f2 != 1)) {
        throw ParseError(steps, line, "foot columns must be 0 or 1");
      }
      if (prev1 == 0 && f1 == 1) ++count;
      if (prev2 == 0 && f2 == 1) ++count;
      prev1 = f1;
      prev2 = f2;
    });
    rec.truth_steps = count;
  }
  return rec;
}

AccelRecording ReadValidationCsv(const std::string& path) {
  AccelRecording rec;
  rec.name = fs::path(path).stem().string();
  bool first = true;
  ForEachRow(path, [&](std::size_t line, const std::vector<std::string_view>& f) {
    ExpectColumns(path, line, f.size(), 7);
    const auto t = Field<std::int64_t>(path, line, f[0], 1);
    const Eigen::Vector3d a(Field<double>(path, line, f[1], 2), Field<double>(path, line, f[2], 3),
                            Field<double>(path, line, f[3], 4));
    rec.oxford_steps = Field<long>(path, line, f[4], 5);
    rec.truth_steps = Field<long>(path, line, f[5], 6);
    rec.android_steps = Field<long>(path, line, f[6], 7);
    if (first && t == 0 && a.isZero()) {  // the all-zero first row
      first = false;
      return;
    }
    first = false;
    rec.t_ns.push_back(t);
    rec.accel_mps2.push_back(a);
  });
  return rec;
}

}  // namespace

AccelRecording ReadOxfordRecording(const std::string& path) {
  std::error_code ec;
  AccelRecording rec;
  if (fs::is_directory(path, ec)) {
    rec = ReadFolder(path);
  } else if (fs::exists(path, ec)) {
    rec = ReadValidationCsv(path);
  } else {
    throw ParseError(path, 0, "no such file or directory");
  }
  if (rec.t_ns.size() < 2) throw ParseError(path, 0, "fewer than two accelerometer samples");
  SortByTime(&rec);
  return rec;
}

std::vector<std::string> FindOxfordRecordings(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw ParseError(path, 0, "no such file or directory");
  if (!fs::is_directory(path, ec) || fs::exists(fs::path(path) / "accelerometer.csv", ec)) {
    return {path};
  }
  std::vector<std::string> found;
  for (const auto& e : fs::recursive_directory_iterator(path, ec)) {
    if (e.is_directory() && fs::exists(e.path() / "accelerometer.csv")) {
      found.push_back(e.path().string());
    } else if (e.is_regular_file() && e.path().extension() == ".csv" &&
               e.path().parent_path().filename() == "validation") {
      found.push_back(e.path().string());
    }
  }
  std::sort(found.begin(), found.end());
  if (found.empty()) throw ParseError(path, 0, "no Oxford recordings found");
  return found;
}

}  // namespace iloc
