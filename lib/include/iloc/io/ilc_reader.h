#pragma once
/// Importer for the Indoor Location Competition 2.0 path files
/// (../shared/data/ilc/SOURCE.txt describes the format).
///
/// A path file is tab-separated `<unix_ms>\t<TYPE>\t<values...>` lines after
/// a '#' header. The importer
/// - sorts the lines by time (waypoints arrive about 0.5 s late);
/// - merges the accelerometer, gyroscope, magnetometer, rotation vector and
///   their uncalibrated variants that share a tick into one ImuSample;
/// - groups TYPE_WIFI rows sharing a timestamp into one scan, keeping each
///   reading's last-seen time; a BSSID listed twice in one scan keeps its
///   freshest row (then the strongest) and the duplicate is counted;
/// - turns TYPE_WAYPOINT rows into marked locations;
/// - takes the floor (FloorName), site (SiteID) and phone (Brand, Model)
///   from the header;
/// - skips and counts every other line type (BLE beacons, TYPE_BLUE, ...),
///   never failing on them;
/// - reports a malformed line (wrong field count, a field that is not a
///   number, a non-finite value) as "path:line: what", either by throwing
///   or, with `skip_malformed`, by logging and counting it.

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "iloc/core/session.h"

namespace iloc {

struct IlcImportOptions {
  /// false (default): the first malformed line throws ParseError.
  /// true: malformed lines are logged with file and line, counted, skipped.
  bool skip_malformed = false;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// What an import saw; the counts add up over several traces with `+=`.
struct IlcImportStats {
  std::size_t traces = 0;
  std::size_t lines = 0;        ///< all lines, header included
  std::size_t imu_samples = 0;  ///< merged ticks
  std::size_t scans = 0;
  std::size_t readings = 0;
  std::size_t marks = 0;
  std::size_t skipped_lines = 0;  ///< lines of types not imported
  std::map<std::string, std::size_t> skipped_by_type;
  std::size_t malformed_lines = 0;     ///< only with skip_malformed
  std::size_t duplicate_readings = 0;  ///< same BSSID twice in one scan
  std::size_t stale_readings = 0;      ///< last seen > 2 s before the scan
  std::size_t out_of_order_lines = 0;  ///< earlier than a previous line
  /// Files whose last line has no line break: probably cut off (the last
  /// value may be a prefix of what was written). Their names.
  std::vector<std::string> unterminated_files;
  /// Of those, the ones whose last line was a data line: it was left out
  /// (a fragment, or a value perhaps cut short), not an error. Their names.
  std::vector<std::string> cut_files;
  /// Files with a startTime header line but no endTime one (the recorder
  /// writes it last): probably cut short at a line break. Their names.
  std::vector<std::string> unended_files;

  IlcImportStats& operator+=(const IlcImportStats& other);
};

/// Reads one ILC path file. @throws ParseError naming the file and line;
/// std::invalid_argument for invalid options.
Session ReadIlcTrace(const std::string& path, const IlcImportOptions& options = {},
                     IlcImportStats* stats = nullptr);

/// Whether `path` is an ILC path file by its name and first line: a .txt
/// whose first line is a '#' header or a "<digits>\t" data line (SOURCE.txt,
/// README.txt are not).
bool IsIlcPathFile(const std::string& path);

/// The traces under `path`: the file itself, or every ILC path file below a
/// directory (recursively, through linked folders: RegularFilesUnder),
/// sorted. The session files (*.session.jsonl) found beside them, of the
/// other format, are appended to `session_files` when given (a command says
/// how many it skipped); the *.txt files that are not ILC path files (empty,
/// or no header or data line first: a README.txt, a file cut to nothing) to
/// `other_txt`. @throws ParseError if there are none.
std::vector<std::string> FindIlcTraces(const std::string& path,
                                       std::vector<std::string>* session_files = nullptr,
                                       std::vector<std::string>* other_txt = nullptr);

}  // namespace iloc
