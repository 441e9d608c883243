#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {

namespace fs = std::filesystem;

std::vector<std::string> CollectSessionFiles(
    const std::vector<std::string>& paths) {
  std::vector<std::string> files;
  const std::string suffix = kSessionSuffix;
  for (const std::string& p : paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> found;
      for (const auto& e : fs::recursive_directory_iterator(p, ec)) {
        const std::string name = e.path().filename().string();
        if (e.is_regular_file() && name.size() > suffix.size() &&
            name.compare(name.size() - suffix.size(), suffix.size(), suffix) ==
                0) {
          found.push_back(e.path().string());
        }
      }
      if (found.empty()) {
        throw UsageError(p + ": no session files (*" + suffix + ") in it");
      }
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else if (fs::exists(p, ec)) {
      files.push_back(p);
    } else {
      throw UsageError(p + ": no such file or directory");
    }
  }
  return files;
}

void EnsureDirectory(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir, ec)) {
    throw UsageError(dir + ": cannot create the output directory");
  }
}

Progress::Progress(const Args& args, std::string what, std::size_t total)
    : enabled_(!args.Flag("quiet") && ::isatty(STDERR_FILENO) == 1),
      what_(std::move(what)),
      total_(total) {}

void Progress::Step(const std::string& item) {
  ++done_;
  if (!enabled_) return;
  std::fprintf(stderr, "\r\033[K%s %zu/%zu %s", what_.c_str(), done_, total_,
               item.c_str());
  std::fflush(stderr);
}

void Progress::Done() {
  if (enabled_ && done_ > 0) std::fprintf(stderr, "\r\033[K");
}

void PrintJson(const nlohmann::json& j) { std::cout << j.dump(2) << "\n"; }

}  // namespace iloc::tools
