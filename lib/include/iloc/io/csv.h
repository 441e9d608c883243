#pragma once
/// CSV as iloc writes and reads it (RFC 4180 quoting): one home for the
/// quoting that build-map's and track's writers use and the reading that
/// `iloc report` does of build-map's files (docs/map-format.md).

#include <cstddef>
#include <string>
#include <vector>

namespace iloc {

/// `s` as one CSV field: as it is, or quoted ("a,b", "" inside quotes)
/// when it holds a comma, a quote or a line break.
std::string CsvField(const std::string& s);

/// `s` as one CSV field, always quoted (a label that may look like a
/// number stays text), quotes inside doubled.
std::string CsvQuoted(const std::string& s);

/// One CSV line into its fields, quotes undone; false when a quote is not
/// closed.
bool SplitCsvLine(const std::string& line, std::vector<std::string>* fields);

/// A CSV file with a header row; empty lines are skipped. Rows are read
/// line by line: a quoted field may hold commas and quotes but not a line
/// break (iloc's writers write none; such a row is "a quote is not closed").
struct CsvTable {
  std::string path;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<std::size_t> lines;  ///< each row's line number in the file

  /// The column named `name`; -1 when there is none and it is not required.
  /// @throws ParseError (line 1) for a required column that is not there.
  int Column(const std::string& name, bool required = true) const;
  /// The number in row `row`, column `col` (std::out_of_range outside the
  /// table, e.g. the -1 of a missing column): finite and within 1e12 (a real
  /// run's positions, times and costs stay far inside; beyond, distances
  /// between them would overflow). @throws ParseError naming the line and
  /// the column.
  double Number(std::size_t row, int col) const;
};

/// @throws ParseError naming the file and line: no file, no header, an
/// unclosed quote, a row whose field count is not the header's.
CsvTable ReadCsvTable(const std::string& path);

}  // namespace iloc
