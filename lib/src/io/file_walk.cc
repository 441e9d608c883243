#include "iloc/io/file_walk.h"

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <utility>

#include "iloc/core/errors.h"

namespace iloc {

namespace fs = std::filesystem;

namespace {

// Whether `p` is `root` or below it (both canonical).
bool Within(const fs::path& p, const fs::path& root) {
  auto r = root.begin();
  auto q = p.begin();
  for (; r != root.end(); ++r, ++q) {
    if (q == p.end() || *q != *r) return false;
  }
  return true;
}

}  // namespace

std::vector<std::string> RegularFilesUnder(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return files;
  const fs::path root = fs::canonical(dir, ec);
  if (ec) throw ParseError(dir, 0, "cannot resolve the folder: " + ec.message());
  std::set<std::pair<dev_t, ino_t>> seen;  // real folders outside `dir` walked through links
  fs::recursive_directory_iterator it(dir, fs::directory_options::follow_directory_symlink, ec);
  for (const fs::recursive_directory_iterator end; !ec && it != end; it.increment(ec)) {
    std::error_code type_ec;
    if (it->is_directory(type_ec)) {
      if (!it->is_symlink(type_ec)) continue;
      // A link to a folder: walked when it leads out of `dir` (its target
      // once, however many links lead there); a link within `dir` is
      // walked by its own path, so the files keep one name each.
      const fs::path target = fs::canonical(it->path(), type_ec);
      struct stat st;
      if (type_ec || Within(target, root) || ::stat(target.c_str(), &st) != 0 ||
          !seen.insert({st.st_dev, st.st_ino}).second) {
        it.disable_recursion_pending();
      }
    } else if (it->is_regular_file(type_ec)) {
      files.push_back(it->path().string());
    }
  }
  // A folder that cannot be read (no permission, removed while walked)
  // would leave the list short without a word: an error instead.
  if (ec) throw ParseError(dir, 0, "cannot read the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace iloc
