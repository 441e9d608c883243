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

}  // namespace iloc::internal
