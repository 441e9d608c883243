#include "iloc/io/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>

#include "test_util.h"

namespace iloc {
namespace {

TEST(WriteFileAtomically, ReplacesTargetWholeOnSuccess) {
  testing::TempDir dir("atomic");
  const std::string path = dir.File("map.json");
  WriteStringAtomically(path, "old");
  WriteStringAtomically(path, "new contents");
  EXPECT_EQ(testing::ReadText(path), "new contents");
  // Only the target is left in the directory.
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 1u);
}

TEST(WriteFileAtomically, FailedWriteLeavesOldFileAndNoTemporary) {
  testing::TempDir dir("atomicfail");
  const std::string path = dir.File("map.json");
  WriteStringAtomically(path, "previous map");
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](std::ostream& out) {
                                     out << "half a ma";
                                     throw std::runtime_error("solver died");
                                   }),
               std::runtime_error);
  EXPECT_EQ(testing::ReadText(path), "previous map");
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 1u);
}

TEST(WriteFileAtomically, MissingDirectoryIsAnError) {
  testing::TempDir dir("atomicdir");
  EXPECT_THROW(WriteStringAtomically(dir.File("no/such/dir/x"), "x"),
               std::runtime_error);
}

}  // namespace
}  // namespace iloc
