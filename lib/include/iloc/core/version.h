#pragma once
#include <string>

namespace iloc {
/// The library's version, "MAJOR.MINOR.PATCH".
std::string Version();
}  // namespace iloc
