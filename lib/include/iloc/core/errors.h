#pragma once
/// Errors raised on bad input (STYLE §3.6).
///
/// Malformed files throw `ParseError`, whose message always starts with the
/// place: "path:line: what" (or "path: what" when no line applies). Bad
/// arguments throw `std::invalid_argument`.

#include <cstddef>
#include <stdexcept>
#include <string>

namespace iloc {

class ParseError : public std::runtime_error {
 public:
  /// @param path the file (or "<memory>").
  /// @param line 1-based line number; 0 when the error concerns the whole file.
  /// @param what what is wrong, naming the field where one applies.
  ParseError(const std::string& path, std::size_t line, const std::string& what)
      : std::runtime_error(Format(path, line, what)), path_(path), line_(line), reason_(what) {}

  const std::string& path() const { return path_; }
  std::size_t line() const { return line_; }
  /// The message without the "path:line: " prefix.
  const std::string& reason() const { return reason_; }

 private:
  static std::string Format(const std::string& path, std::size_t line, const std::string& what) {
    return line == 0 ? path + ": " + what : path + ":" + std::to_string(line) + ": " + what;
  }
  std::string path_;
  std::size_t line_;
  std::string reason_;
};

}  // namespace iloc
