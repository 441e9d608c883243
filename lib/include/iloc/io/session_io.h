#pragma once
/// The on-disk session format `iloc.session/1` (docs/session-format.md).
///
/// JSON Lines: a header object on line 1, one record per line in time order,
/// and an `end` record with the counts on the last line. Line-oriented so
/// that every error names its line, large files stream without a DOM of the
/// whole file, and a truncated file is detected by its missing `end` line.

#include <iosfwd>
#include <string>

#include "iloc/core/session.h"

namespace iloc {

/// The format tag written on line 1.
inline constexpr const char* kSessionFormat = "iloc.session/1";
/// The file-name suffix the tools use for session files.
inline constexpr const char* kSessionSuffix = ".session.jsonl";

/// Whether the file name of `path` is a session file's: something, then
/// kSessionSuffix.
bool IsSessionFileName(const std::string& path);

/// Reads and validates a session file.
/// Rejects (never sorts) records out of time order; see the format document
/// for every rule.
/// @throws ParseError "path:line: what" on any violation.
Session ReadSession(const std::string& path);

/// Parses a session from text; `name` is used in error messages.
/// @throws ParseError.
Session ParseSession(const std::string& text, const std::string& name);

/// Writes `session` to `path` atomically.
/// @throws std::invalid_argument if the session breaks a rule that the reader
/// enforces (so the writer never produces a file the reader rejects), and
/// std::runtime_error on I/O failure.
void WriteSession(const std::string& path, const Session& session);

/// Serialises `session` to a stream (no validation beyond the writer's).
void WriteSession(std::ostream& out, const Session& session);

/// Checks the rules ReadSession enforces on an in-memory session.
/// @throws std::invalid_argument naming the record and field.
void ValidateSession(const Session& session);

/// What a valid session may still get wrong, as sentences naming the stream
/// and the time (empty when nothing is odd): a gap in the IMU stream of more
/// than 60 s and more than 1000 of its median intervals, a gap between scans
/// of more than 600 s (two recordings joined, or a clock that jumped: a ten-
/// day jump passes every format rule), a mark outside the IMU's time span.
/// The IMU rate from the median interval (ImuRateHz) is not fooled by them.
std::vector<std::string> SessionWarnings(const Session& session);

/// Takes out the marks that lie more than 1 s outside the IMU's time span
/// (SessionWarnings says each): no dead reckoning reaches them, so as an
/// anchor one would pull the walk to a place at a time it was not walked,
/// and as a score one would be read at the walk's clamped end. Returns how
/// many were taken out (none without IMU samples).
std::size_t LeaveOutMarksOutsideImu(Session* session);

/// The IMU's sampling rate from its median interval (0 below two samples).
double ImuRateHz(const Session& session);

}  // namespace iloc
