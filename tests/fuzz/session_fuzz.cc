// Differential fuzz target of the session reader (issues 18, 20): any input
// is either accepted by both paths (the fast scanner with its fallback, and
// nlohmann::json alone) with the same session, or refused by both with the
// same message. Anything else (a crash, a sanitizer report, another
// exception type, a disagreement) is a bug. `make fuzz` runs it.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>

#include "iloc/core/errors.h"
#include "iloc/io/session_io.h"
#include "session_fast_parse.h"

namespace {

// The outcome of one reading: the session as the writer prints it, or the
// error message.
std::string Outcome(bool fast, const std::string& text) {
  try {
    const iloc::Session s = fast ? iloc::ParseSession(text, "fuzz")
                                 : iloc::internal::ParseSessionWithoutFastPath(text, "fuzz");
    std::ostringstream out;
    try {
      iloc::WriteSession(out, s);
    } catch (const std::invalid_argument& e) {
      // Read but not writable: the reader let through what the writer's
      // rules refuse (they are the same rules).
      std::abort();
    }
    return "ok:" + out.str();
  } catch (const iloc::ParseError& e) {
    return std::string("error:") + e.what();
  } catch (const std::invalid_argument& e) {
    return std::string("invalid:") + e.what();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (Outcome(true, text) != Outcome(false, text)) std::abort();
  return 0;
}
