#pragma once
// Helpers shared by the tests.

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

namespace iloc::testing {

/// A fresh empty directory under the test's working directory, removed
/// when the object goes out of scope.
class TempDir {
 public:
  explicit TempDir(const std::string& name) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::current_path() /
            ("tmp_" + std::string(info ? info->test_suite_name() : "x") + "_" +
             (info ? info->name() : "y") + "_" + name);
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The shared real-data folder, or "" (and a skip message) when absent.
inline std::string SharedData(const std::string& relative) {
  const std::string path = std::string(ILOC_SHARED_DATA_DIR) + "/" + relative;
  return std::filesystem::exists(path) ? path : "";
}

/// Runs a shell command; returns its stdout and sets *exit_code.
inline std::string Run(const std::string& command, int* exit_code) {
  std::string out;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) {
    *exit_code = -1;
    return out;
  }
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  const int status = ::pclose(pipe);
  *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

/// Single-quotes `s` for the shell.
inline std::string ShellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// Extracts `zip` into folder `dest` unless `dest` already holds a complete
/// extraction (its `.extracted` stamp). The archive is unpacked into a
/// temporary sibling that is renamed into place, so a test running beside
/// this one never sees half a folder. Returns "" on success, or why not.
inline std::string ExtractZipOnce(const std::string& zip, const std::filesystem::path& dest) {
  namespace fs = std::filesystem;
  if (fs::exists(dest / ".extracted")) return "";
  std::error_code ec;
  fs::create_directories(dest.parent_path(), ec);
  const fs::path tmp = dest.string() + ".tmp-" + std::to_string(::getpid());
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) return "cannot create " + tmp.string() + ": " + ec.message();
  int code = 0;
  const std::string out =
      Run("cd " + ShellQuote(tmp.string()) + " && " + ShellQuote(ILOC_CMAKE_COMMAND) +
              " -E tar xf " + ShellQuote(zip) + " 2>&1",
          &code);
  if (code != 0) {
    fs::remove_all(tmp, ec);
    return "extracting " + zip + " failed: " + out;
  }
  std::ofstream(tmp / ".extracted") << zip << "\n";
  if (fs::exists(dest) && !fs::exists(dest / ".extracted")) fs::remove_all(dest, ec);
  fs::rename(tmp, dest, ec);
  if (ec) fs::remove_all(tmp, ec);  // another test got there first
  return fs::exists(dest / ".extracted") ? "" : "could not place " + dest.string();
}

/// The folder into which the shared zip `relative` (e.g.
/// "wifi/mannheim/offline.final.trace.zip") is extracted, under the build
/// tree, extracting it on first use, so that a ../shared that appears after
/// configuring is picked up; "" when the zip is missing. A zip that is there
/// but cannot be extracted fails the test (never a silent skip).
inline std::string SharedZip(const std::string& relative) {
  const std::string zip = SharedData(relative);
  if (zip.empty()) return "";
  const std::filesystem::path dest =
      std::filesystem::path(ILOC_EXTRACTED_DIR) / std::filesystem::path(relative).parent_path();
  const std::string error = ExtractZipOnce(zip, dest);
  EXPECT_TRUE(error.empty()) << error;
  return error.empty() ? dest.string() : "";
}

/// For EXPECT_TRUE: `options` are refused by their IsValid, with an error
/// that names the struct and the field (issue 17).
template <typename Options>
::testing::AssertionResult Refuses(const Options& options, const std::string& struct_name,
                                   const std::string& field) {
  std::string error;
  if (options.IsValid(&error)) return ::testing::AssertionFailure() << "accepted; " << field;
  if (error.find(struct_name) == std::string::npos || error.find(field) == std::string::npos) {
    return ::testing::AssertionFailure()
           << "refused, but '" << error << "' does not name " << struct_name << " and " << field;
  }
  return ::testing::AssertionSuccess() << error;
}

}  // namespace iloc::testing
