#include "iloc/io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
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

// Writes to what is not a file to replace: standard output, a FIFO, a
// character device. What was written cannot be taken back, so there is
// nothing atomic to do; a failure is still an error naming it.
void WriteThroughStream(const std::string& name, std::ostream& out,
                        const std::function<void(std::ostream&)>& write) {
  if (!out.good()) throw std::runtime_error(name + ": the stream was already failing");
  write(out);
  out.flush();
  if (!out) {
    out.clear();  // later output is not silently dropped
    throw std::runtime_error(name + ": write failed");
  }
}

// Renders the output, then writes it to an open descriptor (a FIFO or a
// device: opened without blocking, so a FIFO with no reader is an error,
// not a hang).
void WriteThroughDescriptor(const std::string& path,
                            const std::function<void(std::ostream&)>& write) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    throw std::runtime_error(
        path + ": cannot open for writing: " +
        (errno == ENXIO ? std::string("a FIFO with no reader") : std::strerror(errno)));
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  std::ostringstream buffer;
  try {
    write(buffer);
  } catch (...) {
    ::close(fd);
    throw;
  }
  const std::string data = buffer.str();
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::strerror(errno) : "nothing written";
      ::close(fd);
      throw std::runtime_error(path + ": write failed: " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) throw std::runtime_error(path + ": write failed: " + std::strerror(errno));
}

// The process's standard output (1) or error (2) when `st` is the same file
// (whatever its name: /dev/stdout, /proc/self/fd/1, a link to it, the file
// it was redirected to), else nullptr. Writing through the process's own
// stream keeps the output in its place among the rest.
std::ostream* StandardStreamFor(const struct stat& st) {
  struct stat fd_st;
  if (::fstat(1, &fd_st) == 0 && fd_st.st_dev == st.st_dev && fd_st.st_ino == st.st_ino) {
    return &std::cout;
  }
  if (::fstat(2, &fd_st) == 0 && fd_st.st_dev == st.st_dev && fd_st.st_ino == st.st_ino) {
    return &std::cerr;
  }
  return nullptr;
}

// Whether a link may be followed: not one in a sticky, world-writable
// directory (/tmp) that someone else planted (the rule of the kernel's
// protected_symlinks, which following links ourselves would bypass: a root
// job writing /tmp/x -> /etc/shadow).
bool MayFollow(const fs::path& link, std::string* why) {
  struct stat link_st, dir_st;
  const fs::path dir = link.has_parent_path() ? link.parent_path() : fs::path(".");
  if (::lstat(link.c_str(), &link_st) != 0 || ::stat(dir.c_str(), &dir_st) != 0) return true;
  const bool sticky_world = (dir_st.st_mode & S_ISVTX) && (dir_st.st_mode & S_IWOTH);
  if (!sticky_world || link_st.st_uid == ::geteuid() || link_st.st_uid == dir_st.st_uid)
    return true;
  *why = link.string() + " is a link owned by another user in a shared directory: not followed";
  return false;
}

void ReplaceAtomically(const fs::path& target, const std::string& path,
                       const std::function<void(std::ostream&)>& write) {
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw std::runtime_error(path + ": directory " + dir.string() + " does not exist");
  }
  // A replaced file keeps its mode and owner (a new one: rw-r--r--).
  struct stat old_st;
  const bool had = ::stat(target.c_str(), &old_st) == 0 && S_ISREG(old_st.st_mode);
  // A unique temporary name in the same directory, so rename() is atomic.
  std::string tmp_template = (dir / ("." + target.filename().string() + ".tmp.XXXXXX")).string();
  const int fd = ::mkstemp(tmp_template.data());
  if (fd < 0) {
    throw std::runtime_error(path + ": cannot create a temporary file: " + std::strerror(errno));
  }
  ::close(fd);
  const std::string tmp = tmp_template;
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw std::runtime_error(path + ": cannot open for writing");
      // The stream keeps no reason; errno does, as the failing call left it
      // (the first write that failed, or the close: a quota, NFS). A stream
      // that failed without a system call (the writer's own) gives none.
      const auto fail = [&path](int why) {
        throw std::runtime_error(path + ": write failed" +
                                 (why != 0 ? std::string(": ") + std::strerror(why) : ""));
      };
      errno = 0;
      write(out);
      if (!out) fail(errno);
      out.flush();
      if (!out) fail(errno);
      errno = 0;
      out.close();
      if (!out) fail(errno);
    }
    const mode_t mode = had ? (old_st.st_mode & 07777) : 0644;
    if (::chmod(tmp.c_str(), mode) != 0) {
      throw std::runtime_error(path + ": cannot set the mode: " + std::strerror(errno));
    }
    if (had && (old_st.st_uid != ::geteuid() || old_st.st_gid != ::getegid())) {
      // Best effort: only root can give a file away; a user keeps their own.
      if (::chown(tmp.c_str(), old_st.st_uid, old_st.st_gid) != 0 && errno != EPERM) {
        throw std::runtime_error(path + ": cannot keep the owner: " + std::strerror(errno));
      }
    }
    fs::rename(tmp, target);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

}  // namespace

void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  if (path == "-") {
    WriteThroughStream("standard output", std::cout, write);
    return;
  }
  // Write through what the user named, never replace it with a file:
  // - standard output or error (under any name) is the process's stream;
  // - a FIFO or a character device is written as a stream;
  // - a symbolic link stays one: the end of its chain is replaced;
  // - a directory, a block device or a socket is refused, and nothing new
  //   is created under /dev or /proc (except /dev/shm).
  fs::path target = fs::absolute(fs::path(path));
  for (int hops = 0;; ++hops) {
    struct stat lst;
    if (::lstat(target.c_str(), &lst) != 0 || !S_ISLNK(lst.st_mode)) break;
    if (hops >= 40) throw std::runtime_error(path + ": too many levels of symbolic links");
    std::string why;
    if (!MayFollow(target, &why)) throw std::runtime_error(path + ": " + why);
    std::error_code ec;
    const fs::path next = fs::read_symlink(target, ec);
    if (ec) throw std::runtime_error(path + ": cannot read the link: " + ec.message());
    target = next.is_absolute() ? next : target.parent_path() / next;
    if (target.lexically_normal().string().rfind("/proc/", 0) == 0) {
      break;  // /proc's fd links (/dev/stdout) name open files: stat them, do not read them
    }
  }
  struct stat st;
  const bool exists = ::stat(target.c_str(), &st) == 0;
  if (!exists && errno != ENOENT) {
    throw std::runtime_error(path + ": " + std::strerror(errno));
  }
  if (exists) {
    if (std::ostream* standard = StandardStreamFor(st)) {
      WriteThroughStream(path, *standard, write);
      return;
    }
    if (S_ISDIR(st.st_mode))
      throw std::runtime_error(path + ": is a directory, not a file to write");
    if (S_ISFIFO(st.st_mode) || S_ISCHR(st.st_mode)) {
      WriteThroughDescriptor(target.string(), write);
      return;
    }
    if (!S_ISREG(st.st_mode)) {
      throw std::runtime_error(path +
                               ": is not a regular file (a block device or a socket): not written");
    }
  }
  // Where the file would be: the directory resolved (a link to /dev in the
  // path counts as /dev).
  std::error_code ec;
  const std::string where = fs::weakly_canonical(target.parent_path(), ec).string() + "/";
  const bool special = (where.rfind("/dev/", 0) == 0 || where.rfind("/proc/", 0) == 0) &&
                       where.rfind("/dev/shm/", 0) != 0;
  if (special) {
    if (exists) {  // a file of the kernel's (/proc/...): write it, never replace it
      WriteThroughDescriptor(target.string(), write);
      return;
    }
    throw std::runtime_error(path + ": will not create a file under /dev or /proc");
  }
  ReplaceAtomically(target, path, write);
}

void WriteStringAtomically(const std::string& path, const std::string& contents) {
  WriteFileAtomically(path, [&](std::ostream& out) { out << contents; });
}

std::string WhyCannotOpen(const std::string& path) {
  const int why = errno;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_directory(st)) return "is a directory";
  if (fs::exists(st)) {
    return std::string("cannot open: ") + std::strerror(why != 0 && why != ENOENT ? why : EACCES);
  }
  // Not there, or a folder on the way that cannot be searched.
  if (ec && ec != std::errc::no_such_file_or_directory && ec != std::errc::not_a_directory) {
    return "cannot open: " + ec.message();
  }
  return "no such file or directory";
}

std::string ReadFileToString(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw ParseError(path, 0, "is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ParseError(path, 0, WhyCannotOpen(path));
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
