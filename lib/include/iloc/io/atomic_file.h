#pragma once
/// Atomic file output: write to a temporary file beside the target, then
/// rename it over the target. A failed or interrupted run never leaves a
/// half-written file under the target's name.

#include <functional>
#include <ostream>
#include <string>

namespace iloc {

/// Calls `write(stream)` on a temporary file in the target's directory,
/// flushes it, and renames it to `path`. If `write` throws or the stream
/// fails, the temporary file is removed and the target is left untouched.
/// It writes through what `path` names rather than replace it: `-` and
/// /dev/stdout (/dev/stderr) are the process's own stream; a FIFO, a
/// character device or anything under /dev or /proc is written as a stream
/// (not atomic: there is nothing to replace); a symbolic link stays one and
/// its target is replaced atomically. A directory, a block device or a
/// socket is refused.
/// @throws std::runtime_error naming the path on any I/O failure.
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Convenience: writes `contents` atomically.
void WriteStringAtomically(const std::string& path, const std::string& contents);

/// Reads a whole file. @throws ParseError (line 0) when it cannot be opened
/// (its message WhyCannotOpen's).
std::string ReadFileToString(const std::string& path);

/// Why `path` cannot be opened for reading, in the words every reader uses:
/// "no such file or directory", "is a directory", or "cannot open: " and
/// the system's reason (permission denied, ...).
std::string WhyCannotOpen(const std::string& path);

}  // namespace iloc
