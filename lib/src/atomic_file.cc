#include "iloc/io/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "iloc/core/errors.h"

namespace iloc {

namespace fs = std::filesystem;

namespace {

// Writes to a stream that is not a file to replace: standard output, a
// FIFO, a character device. What was written cannot be taken back, so
// there is nothing atomic to do; a failure is still an error naming it.
void WriteThrough(const std::string& path, std::ostream& out,
                  const std::function<void(std::ostream&)>& write) {
  write(out);
  out.flush();
  if (!out) throw std::runtime_error(path + ": write failed");
}

void ReplaceAtomically(const fs::path& target, const std::string& path,
                       const std::function<void(std::ostream&)>& write);

}  // namespace

// Standard output or error under one of its names: written through the
// process's own stream, so that it keeps its place among what else the
// command prints (opening the name again would start at offset 0).
static std::ostream* StandardStream(const std::string& path) {
  if (path == "-" || path == "/dev/stdout" || path == "/dev/fd/1" || path == "/proc/self/fd/1") {
    return &std::cout;
  }
  if (path == "/dev/stderr" || path == "/dev/fd/2" || path == "/proc/self/fd/2") return &std::cerr;
  return nullptr;
}

void WriteFileAtomically(const std::string& path,
                         const std::function<void(std::ostream&)>& write) {
  if (std::ostream* standard = StandardStream(path)) {
    WriteThrough(path == "-" ? std::string("standard output") : path, *standard, write);
    return;
  }
  // Write through what the user named (never replace it with a file):
  // - a FIFO or a character device (/dev/stdout into a pipe, /dev/null) is
  //   written as a stream, as is anything under /dev or /proc (/dev/stdout
  //   redirected to a file: replacing that file would lose the output);
  // - a symbolic link keeps being one: its target is replaced;
  // - a directory, a block device or a socket is refused.
  std::error_code ec;
  const fs::file_status link_status = fs::symlink_status(path, ec);
  const fs::file_status status = fs::status(path, ec);
  const bool exists = fs::exists(status);
  const std::string lexical = fs::absolute(path, ec).lexically_normal().string();
  const bool special_tree = lexical.rfind("/dev/", 0) == 0 || lexical.rfind("/proc/", 0) == 0;
  if (exists && fs::is_directory(status)) {
    throw std::runtime_error(path + ": is a directory, not a file to write");
  }
  if (fs::is_fifo(status) || fs::is_character_file(status) ||
      (special_tree && exists && !fs::is_block_file(status))) {
    std::ofstream out(path, std::ios::binary);
    if (!out) throw std::runtime_error(path + ": cannot open for writing");
    WriteThrough(path, out, write);
    return;
  }
  if (exists && !fs::is_regular_file(status)) {
    throw std::runtime_error(path + ": is not a regular file (a block device or a socket): not written");
  }
  if (special_tree) {
    throw std::runtime_error(path + ": will not create a file under /dev or /proc");
  }
  if (fs::is_symlink(link_status)) {
    // Follow the chain (a dangling link: to where it points).
    fs::path target = fs::path(path);
    for (int hops = 0; hops < 40 && fs::is_symlink(fs::symlink_status(target, ec)); ++hops) {
      const fs::path next = fs::read_symlink(target, ec);
      if (ec) throw std::runtime_error(path + ": cannot read the link: " + ec.message());
      target = next.is_absolute() ? next : target.parent_path() / next;
      const std::string hop = target.lexically_normal().string();
      if (std::ostream* standard = StandardStream(hop)) {
        WriteThrough(path, *standard, write);
        return;
      }
      if (hop.rfind("/dev/", 0) == 0 || hop.rfind("/proc/", 0) == 0) {
        // A link to /dev/stdout, /proc/self/fd/N...: whatever that is now
        // (a file the shell opened), write to it, do not replace it.
        std::ofstream out(path, std::ios::binary);
        if (!out) throw std::runtime_error(path + ": cannot open for writing");
        WriteThrough(path, out, write);
        return;
      }
    }
    ReplaceAtomically(target, path, write);
    return;
  }
  ReplaceAtomically(fs::path(path), path, write);
}

namespace {

void ReplaceAtomically(const fs::path& target, const std::string& path,
                       const std::function<void(std::ostream&)>& write) {
  const fs::path dir =
      target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw std::runtime_error(path + ": directory " + dir.string() +
                             " does not exist");
  }
  // A unique temporary name in the same directory, so rename() is atomic.
  std::string tmp_template =
      (dir / ("." + target.filename().string() + ".tmp.XXXXXX")).string();
  const int fd = ::mkstemp(tmp_template.data());
  if (fd < 0) {
    throw std::runtime_error(path + ": cannot create a temporary file: " +
                             std::strerror(errno));
  }
  ::close(fd);
  const std::string tmp = tmp_template;
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw std::runtime_error(path + ": cannot open for writing");
      write(out);
      out.flush();
      if (!out) throw std::runtime_error(path + ": write failed");
    }
    // mkstemp creates 0600; give the file ordinary permissions.
    fs::permissions(tmp,
                    fs::perms::owner_read | fs::perms::owner_write |
                        fs::perms::group_read | fs::perms::others_read,
                    ec);
    fs::rename(tmp, target);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

}  // namespace

void WriteStringAtomically(const std::string& path,
                           const std::string& contents) {
  WriteFileAtomically(path, [&](std::ostream& out) { out << contents; });
}

std::string ReadFileToString(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ParseError(path, 0, "cannot open file");
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw ParseError(path, 0, "is a directory");
  std::string text;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size > 0) {
    text.resize(static_cast<std::size_t>(size));
    in.seekg(0, std::ios::beg);
    in.read(text.data(), size);
    if (!in) throw ParseError(path, 0, "read failed");
  }
  return text;
}

}  // namespace iloc
