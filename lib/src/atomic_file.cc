#include "iloc/io/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "iloc/core/errors.h"

namespace iloc {

namespace fs = std::filesystem;

void WriteFileAtomically(const std::string& path,
                         const std::function<void(std::ostream&)>& write) {
  const fs::path target(path);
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
