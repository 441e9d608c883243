#include "iloc/io/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <thread>

#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/types.h>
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

// --- writing through what the user named (#18) ------------------------------
// Each of these replaced the link, the FIFO or the device with a regular
// file before.

TEST(WriteFileAtomically, ASymlinkStaysALinkAndItsTargetIsReplaced) {
  testing::TempDir dir("atomiclink");
  WriteStringAtomically(dir.File("real.csv"), "old");
  std::filesystem::create_symlink("real.csv", dir.path() / "link.csv");
  WriteStringAtomically(dir.File("link.csv"), "new");
  EXPECT_TRUE(std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "link.csv")));
  EXPECT_EQ(testing::ReadText(dir.File("real.csv")), "new");
  // A dangling link: its target is created, the link kept.
  std::filesystem::create_symlink("later.csv", dir.path() / "dangling.csv");
  WriteStringAtomically(dir.File("dangling.csv"), "made");
  EXPECT_TRUE(std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "dangling.csv")));
  EXPECT_EQ(testing::ReadText(dir.File("later.csv")), "made");
}

TEST(WriteFileAtomically, AFifoIsWrittenAsAStream) {
  testing::TempDir dir("atomicfifo");
  const std::string fifo = dir.File("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = testing::ReadText(fifo); });
  WriteStringAtomically(fifo, "streamed\n");
  reader.join();
  EXPECT_EQ(got, "streamed\n");
  EXPECT_TRUE(std::filesystem::is_fifo(fifo));
}

TEST(WriteFileAtomically, ADeviceIsWrittenNotReplaced) {
  testing::TempDir dir("atomicdev");
  // A character device of our own (the null device, 1:3), so that a wrong
  // implementation replaces only a node in the temporary folder.
  const std::string null_dev = dir.File("null");
  if (::mknod(null_dev.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) {
    GTEST_SKIP() << "cannot make a device node here (not root)";
  }
  WriteStringAtomically(null_dev, "into the void");
  EXPECT_TRUE(std::filesystem::is_character_file(null_dev));
  // The full device (1:7): the write fails, with the path named.
  const std::string full_dev = dir.File("full");
  ASSERT_EQ(::mknod(full_dev.c_str(), S_IFCHR | 0666, makedev(1, 7)), 0);
  try {
    WriteStringAtomically(full_dev, std::string(1 << 16, 'x'));
    ADD_FAILURE() << "writing to a full device succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(full_dev), std::string::npos) << e.what();
  }
  EXPECT_TRUE(std::filesystem::is_character_file(full_dev));
}

TEST(WriteFileAtomically, ADirectoryIsRefusedAndDashIsStandardOutput) {
  testing::TempDir dir("atomicdir");
  std::filesystem::create_directories(dir.path() / "sub");
  try {
    WriteStringAtomically(dir.File("sub"), "x");
    ADD_FAILURE() << "wrote over a directory";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(std::filesystem::is_directory(dir.path() / "sub"));
  ::testing::internal::CaptureStdout();
  WriteStringAtomically("-", "to stdout");
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), "to stdout");
  EXPECT_FALSE(std::filesystem::exists("-"));
}

}  // namespace
}  // namespace iloc
