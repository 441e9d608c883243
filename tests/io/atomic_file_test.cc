#include "iloc/io/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/types.h>
#include <unistd.h>
#include <stdexcept>

#include "iloc/io/csv.h"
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
  EXPECT_THROW(WriteStringAtomically(dir.File("no/such/dir/x"), "x"), std::runtime_error);
}

// --- writing through what the user named (#18) ------------------------------
// Each of these replaced the link, the FIFO or the device with a regular
// file before.

TEST(WriteFileAtomically, ASymlinkStaysALinkAndItsTargetIsReplaced) {
  testing::TempDir dir("atomiclink");
  WriteStringAtomically(dir.File("real.csv"), "old");
  std::filesystem::create_symlink("real.csv", dir.path() / "link.csv");
  WriteStringAtomically(dir.File("link.csv"), "new");
  EXPECT_TRUE(
      std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "link.csv")));
  EXPECT_EQ(testing::ReadText(dir.File("real.csv")), "new");
  // A dangling link: its target is created, the link kept.
  std::filesystem::create_symlink("later.csv", dir.path() / "dangling.csv");
  WriteStringAtomically(dir.File("dangling.csv"), "made");
  EXPECT_TRUE(
      std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "dangling.csv")));
  EXPECT_EQ(testing::ReadText(dir.File("later.csv")), "made");
}

TEST(WriteFileAtomically, AFifoIsWrittenAsAStream) {
  testing::TempDir dir("atomicfifo");
  const std::string fifo = dir.File("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // No reader: an error naming the FIFO, at once (not a hang).
  try {
    WriteStringAtomically(fifo, "nobody listens");
    ADD_FAILURE() << "wrote to a FIFO with no reader";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no reader"), std::string::npos) << e.what();
  }
  // A reader (opened first, without blocking): it gets the bytes.
  const int rfd = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(rfd, 0);
  WriteStringAtomically(fifo, "streamed\n");
  char buf[64] = {0};
  const ssize_t n = ::read(rfd, buf, sizeof(buf) - 1);
  ::close(rfd);
  EXPECT_EQ(std::string(buf, n > 0 ? static_cast<std::size_t>(n) : 0), "streamed\n");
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
  const int probe = ::open(null_dev.c_str(), O_WRONLY);
  if (probe < 0) GTEST_SKIP() << "device nodes cannot be opened here (a nodev mount)";
  ::close(probe);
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

TEST(WriteFileAtomically, ALinkLoopOrALinkToADirectoryIsRefused) {
  testing::TempDir dir("atomicloop");
  std::filesystem::create_symlink("b", dir.path() / "a");
  std::filesystem::create_symlink("a", dir.path() / "b");
  EXPECT_THROW(WriteStringAtomically(dir.File("a"), "x"), std::runtime_error);
  EXPECT_TRUE(std::filesystem::is_symlink(std::filesystem::symlink_status(dir.path() / "a")));
  std::filesystem::create_directories(dir.path() / "sub");
  std::filesystem::create_symlink("sub", dir.path() / "to_dir");
  EXPECT_THROW(WriteStringAtomically(dir.File("to_dir"), "x"), std::runtime_error);
  EXPECT_TRUE(std::filesystem::is_directory(dir.path() / "sub"));
}

TEST(WriteFileAtomically, ALinkPlantedByAnotherUserInASharedFolderIsNotFollowed) {
  // /tmp/x -> /etc/shadow, planted by someone else, must not make a root job
  // replace /etc/shadow (the kernel's protected_symlinks rule, which
  // following links ourselves would bypass).
  testing::TempDir dir("atomicplanted");
  const std::filesystem::path shared = dir.path() / "shared";
  std::filesystem::create_directories(shared);
  ASSERT_EQ(::chmod(shared.c_str(), 01777), 0);
  WriteStringAtomically(dir.File("precious"), "keep me");
  const std::filesystem::path link = shared / "out.csv";
  std::filesystem::create_symlink(dir.path() / "precious", link);
  if (::geteuid() != 0 || ::lchown(link.c_str(), 65534, 65534) != 0) {
    GTEST_SKIP() << "needs root to give the link to another user";
  }
  try {
    WriteStringAtomically(link.string(), "overwritten");
    ADD_FAILURE() << "followed a link planted by another user";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not followed"), std::string::npos) << e.what();
  }
  EXPECT_EQ(testing::ReadText(dir.File("precious")), "keep me");
}

TEST(WriteFileAtomically, AReplacedFileKeepsItsMode) {
  testing::TempDir dir("atomicmode");
  const std::string path = dir.File("map.json");
  WriteStringAtomically(path, "old");
  EXPECT_EQ(std::filesystem::status(path).permissions() & std::filesystem::perms::all,
            std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
                std::filesystem::perms::group_read | std::filesystem::perms::others_read);
  std::filesystem::permissions(
      path, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
                std::filesystem::perms::group_read | std::filesystem::perms::group_write);
  WriteStringAtomically(path, "new");
  EXPECT_EQ(testing::ReadText(path), "new");
  EXPECT_EQ(std::filesystem::status(path).permissions() & std::filesystem::perms::all,
            std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
                std::filesystem::perms::group_read | std::filesystem::perms::group_write);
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

// Every reader says why a file cannot be opened in the same words: gone,
// a folder, or the system's reason.
TEST(ReadFileToString, SaysWhyAFileCannotBeOpened) {
  testing::TempDir dir("reads");
  std::filesystem::create_directories(dir.path() / "sub");
  auto why = [](const std::function<void()>& read) {
    try {
      read();
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("read");
  };
  EXPECT_NE(why([&] {
              ReadFileToString(dir.File("gone.json"));
            }).find(dir.File("gone.json") + ": no such file or directory"),
            std::string::npos);
  EXPECT_NE(why([&] {
              ReadCsvTable(dir.File("gone.csv"));
            }).find(dir.File("gone.csv") + ": no such file or directory"),
            std::string::npos);
  EXPECT_NE(why([&] { ReadFileToString(dir.File("sub")); }).find("sub: is a directory"),
            std::string::npos);
  EXPECT_NE(why([&] { ReadCsvTable(dir.File("sub")); }).find("is a directory"), std::string::npos);
  EXPECT_EQ(WhyCannotOpen(dir.File("gone")), "no such file or directory");
  EXPECT_EQ(WhyCannotOpen(dir.File("sub")), "is a directory");
  testing::WriteText(dir.File("there.txt"), "x\n");
  EXPECT_EQ(ReadFileToString(dir.File("there.txt")), "x\n");
  // Unreadable (not for root, who reads anything).
  ::chmod(dir.File("there.txt").c_str(), 0);
  if (::access(dir.File("there.txt").c_str(), R_OK) != 0) {
    EXPECT_NE(why([&] { ReadFileToString(dir.File("there.txt")); }).find("cannot open: "),
              std::string::npos);
  }
}

}  // namespace
}  // namespace iloc
