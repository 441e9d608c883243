#include "iloc/core/version.h"

#ifndef ILOC_VERSION_STRING
#error "ILOC_VERSION_STRING must be defined by the build"
#endif

namespace iloc {
std::string Version() { return ILOC_VERSION_STRING; }
}  // namespace iloc
