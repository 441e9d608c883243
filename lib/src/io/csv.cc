#include "iloc/io/csv.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"

namespace iloc {

std::string CsvQuoted(const std::string& s) {
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string CsvField(const std::string& s) {
  return s.find_first_of(",\"\r\n") == std::string::npos ? s : CsvQuoted(s);
}

bool SplitCsvLine(const std::string& line, std::vector<std::string>* out) {
  out->clear();
  std::string field;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out->push_back(field);
      field.clear();
    } else {
      field += c;
    }
  }
  out->push_back(field);
  return !quoted;
}

int CsvTable::Column(const std::string& name, bool required) const {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return static_cast<int>(i);
  }
  if (required) throw ParseError(path, 1, "no column '" + name + "'");
  return -1;
}

double CsvTable::Number(std::size_t row, int col) const {
  if (row >= rows.size() || col < 0 || static_cast<std::size_t>(col) >= rows[row].size()) {
    throw std::out_of_range(path + ": no row " + std::to_string(row) + ", column " +
                            std::to_string(col));
  }
  const std::string& s = rows[row][static_cast<std::size_t>(col)];
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v) || std::abs(v) > 1e12) {
    throw ParseError(path, lines[row],
                     "column '" + header[static_cast<std::size_t>(col)] +
                         "': not a finite number within 1e12: '" + s + "'");
  }
  return v;
}

CsvTable ReadCsvTable(const std::string& path) {
  std::error_code ec;
  std::ifstream in(path);
  if (!in || std::filesystem::is_directory(path, ec))
    throw ParseError(path, 0, WhyCannotOpen(path));
  CsvTable t;
  t.path = path;
  std::string line;
  if (!std::getline(in, line)) throw ParseError(path, 1, "empty file (no header row)");
  if (!SplitCsvLine(line, &t.header)) throw ParseError(path, 1, "a quote is not closed");
  std::size_t n = 1;
  std::vector<std::string> f;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    if (!SplitCsvLine(line, &f)) throw ParseError(path, n, "a quote is not closed");
    if (f.size() != t.header.size()) {
      throw ParseError(
          path, n,
          std::to_string(f.size()) + " fields, the header has " + std::to_string(t.header.size()));
    }
    t.rows.push_back(f);
    t.lines.push_back(n);
  }
  return t;
}

}  // namespace iloc
