#pragma once
/// The fingerprint table file `iloc.radiomap/1` (docs/map-format.md): one
/// RSSI per AP at each reference point (null = not heard), the AP positions
/// when known. Written by `iloc build-map` (cells predicted from the refined
/// map plus the empirical cells along the refined walks), read by `iloc
/// locate --format radiomap` as training data.

#include <string>

#include "iloc/radio/radio_dataset.h"

namespace iloc {

inline constexpr const char* kRadioMapFormat = "iloc.radiomap/1";

/// Writes atomically. Each sample's `location` is kept as the point's name.
void WriteRadioMapFile(const std::string& path, const RadioDataset& table);

/// @throws ParseError naming the file and the field.
RadioDataset ReadRadioMapFile(const std::string& path);

}  // namespace iloc
