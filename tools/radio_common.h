#pragma once
// Loading the WiFi datasets for fit-pathloss and locate.

#include <string>

#include "args.h"
#include "iloc/radio/radio_dataset.h"

namespace iloc::tools {

/// Reads `path` as `format` (uji|sod|mannheim|feng|session); `aps` is the AP
/// position file (for session: an iloc.truth/1 file). @throws ParseError.
RadioDataset LoadRadioDataset(const std::string& format, const std::string& path,
                              const std::string& aps);

}  // namespace iloc::tools
