#include "iloc/io/file_walk.h"

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <utility>

namespace iloc {

namespace fs = std::filesystem;

std::vector<std::string> RegularFilesUnder(const std::string& dir) {
  std::vector<std::string> files;
  std::set<std::pair<dev_t, ino_t>> seen;  // real folders walked (a link may lead back)
  const auto first_visit = [&](const fs::path& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode) &&
           seen.insert({st.st_dev, st.st_ino}).second;
  };
  if (!first_visit(dir)) return files;
  std::error_code ec;
  fs::recursive_directory_iterator it(dir,
                                      fs::directory_options::follow_directory_symlink |
                                          fs::directory_options::skip_permission_denied,
                                      ec);
  for (const fs::recursive_directory_iterator end; !ec && it != end; it.increment(ec)) {
    std::error_code type_ec;
    if (it->is_directory(type_ec)) {
      if (!first_visit(it->path())) it.disable_recursion_pending();
    } else if (it->is_regular_file(type_ec)) {
      files.push_back(it->path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace iloc
