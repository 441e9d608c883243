#pragma once
// A fast path for the records of iloc.session/1.
//
// nlohmann::json builds a DOM (a std::map per object) for every line, which
// caps the reader at about 35 MB/s. Almost every line of a session file is
// one of three flat shapes written by WriteSession, so these functions parse
// exactly those shapes straight into the structs. Each returns false, having
// changed nothing the caller relies on, at the first thing it does not
// expect: a key out of place or unknown, a duplicate key, an escape in a
// string, a number JSON would not accept or a double cannot hold, trailing
// text. The caller then parses the line with nlohmann::json, which either
// accepts it (valid JSON in an unusual layout) or reports the precise error.
// So the fast path changes speed only, never what is accepted or the
// message. The record rules (finite values, unit quaternion, time order,
// unique BSSIDs) are checked by the caller for both paths.

#include <string>
#include <string_view>

#include "iloc/core/imu.h"
#include "iloc/core/session.h"
#include "iloc/core/wifi.h"

namespace iloc::internal {

/// The record kind named by a line that starts with {"k":"<kind>" (no
/// spaces), or "" when the line does not start that way.
std::string_view FastRecordKind(std::string_view line);

bool FastParseImu(std::string_view line, ImuSample* sample);
bool FastParseScan(std::string_view line, WifiScan* scan);
bool FastParseMark(std::string_view line, MarkedLocation* mark);

/// ParseSession with every line through nlohmann::json (the fast path off):
/// what the fast path must equal, session and message alike (the
/// differential fuzz target, tests/fuzz/session_fuzz.cc).
Session ParseSessionWithoutFastPath(const std::string& text, const std::string& name);

}  // namespace iloc::internal
