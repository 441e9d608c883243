#pragma once
// Whole-file JSON documents (maps, radio maps, truth): read, parse, and
// report a bad field by name.

#include <string>

#include <nlohmann/json.hpp>

#include "iloc/core/errors.h"
#include "iloc/io/atomic_file.h"

namespace iloc::internal {

/// The file's JSON. @throws ParseError("malformed JSON: ...") naming the file.
inline nlohmann::json ReadJsonFile(const std::string& path) {
  try {
    return nlohmann::json::parse(ReadFileToString(path));
  } catch (const nlohmann::json::exception& e) {
    throw ParseError(path, 0, std::string("malformed JSON: ") + e.what());
  }
}

/// @throws ParseError "field 'FIELD': WHAT" for the file.
[[noreturn]] inline void FieldError(const std::string& path, const std::string& field,
                                    const std::string& what) {
  throw ParseError(path, 0, "field '" + field + "': " + what);
}

/// obj[key] as a string, `fallback` when absent. @throws ParseError naming
/// `field` when it is there but not a string.
inline std::string OptionalString(const nlohmann::json& obj, const char* key,
                                  const std::string& fallback, const std::string& path,
                                  const std::string& field) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  if (!obj[key].is_string()) FieldError(path, field, "expected a string");
  return obj[key].get<std::string>();
}

}  // namespace iloc::internal
