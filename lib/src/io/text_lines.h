#pragma once
// Line and field splitting shared by the readers.

#include <string_view>
#include <vector>

namespace iloc::internal {

/// Calls fn(line_no, line) for every line of `text` (1-based numbers, the
/// '\n' and a trailing '\r' removed, empty lines included). A final line
/// without '\n' counts; a final '\n' does not start another line.
template <typename Fn>
void ForEachLine(std::string_view text, Fn fn) {
  std::size_t pos = 0, line_no = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    std::string_view line = text.substr(pos, eol - pos);
    pos = eol + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    fn(++line_no, line);
  }
}

/// Splits on `sep`; each field loses leading and trailing characters found
/// in `trim` (e.g. " " or " \"").
inline void SplitFields(std::string_view s, char sep, std::string_view trim,
                        std::vector<std::string_view>* out) {
  out->clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t p = s.find(sep, start);
    std::string_view f =
        s.substr(start, p == std::string_view::npos ? std::string_view::npos : p - start);
    while (!f.empty() && trim.find(f.front()) != std::string_view::npos) f.remove_prefix(1);
    while (!f.empty() && trim.find(f.back()) != std::string_view::npos) f.remove_suffix(1);
    out->push_back(f);
    if (p == std::string_view::npos) return;
    start = p + 1;
  }
}

}  // namespace iloc::internal
