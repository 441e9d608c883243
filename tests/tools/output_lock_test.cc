// OutputLock and DeferStopSignals in a child process (gtest death tests):
// what a stop signal leaves behind, including one that another thread
// takes (a library's worker pool, e.g. OpenBLAS's, is running before the
// lock is made).
#include "output_lock.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "args.h"
#include "test_util.h"

namespace iloc::tools {
namespace {

namespace fs = std::filesystem;

// SIGTERM taken by a thread other than the caller's.
void StopSignalOnAnotherThread() {
  std::thread worker([] { ::raise(SIGTERM); });
  worker.join();
}

TEST(OutputLock, ASignalAnotherThreadTakesWhileTheFolderAndLockAreMadeWaitsThenCleansUp) {
  testing::TempDir tmp("made");
  const std::string dir = tmp.File("out"), alive = tmp.File("alive");
  EXPECT_EXIT(
      {
        std::unique_ptr<OutputLock> lock;
        {
          const DeferStopSignals armed_first;
          fs::create_directory(dir);
          StopSignalOnAnotherThread();
          testing::WriteText(alive, "1");  // the signal waited
          lock = std::make_unique<OutputLock>(dir, dir);
        }  // it acts here, on the armed cleanup
        std::exit(0);
      },
      ::testing::KilledBySignal(SIGTERM), "");
  EXPECT_TRUE(fs::exists(alive));
  EXPECT_FALSE(fs::exists(dir + "/.iloc.lock"));
  EXPECT_FALSE(fs::exists(dir));  // made by the run, left empty
}

TEST(OutputLock, ASignalWhileALockIsRefusedLeavesTheHoldersFile) {
  testing::TempDir tmp("refused");
  const std::string lock_file = tmp.File(".iloc.lock"), refused = tmp.File("refused");
  const int held = ::open(lock_file.c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(held, 0);
  ASSERT_EQ(::flock(held, LOCK_EX | LOCK_NB), 0);
  ASSERT_EQ(::write(held, "4242\n", 5), 5);
  EXPECT_EXIT(
      {
        const DeferStopSignals armed_first;
        StopSignalOnAnotherThread();
        try {
          OutputLock lock(tmp.path().string());
        } catch (const UsageError&) {
          testing::WriteText(refused, "1");
        }
      },
      ::testing::KilledBySignal(SIGTERM), "");
  ::close(held);
  EXPECT_TRUE(fs::exists(refused));
  EXPECT_EQ(testing::ReadText(lock_file), "4242\n");  // the holder's, untouched
}

TEST(OutputLock, NestedDefersActAtTheOutermost) {
  testing::TempDir tmp("nested");
  const std::string inner_done = tmp.File("inner_done");
  EXPECT_EXIT(
      {
        const DeferStopSignals outer;
        {
          const DeferStopSignals inner;
          StopSignalOnAnotherThread();
        }
        testing::WriteText(inner_done, "1");
      },
      ::testing::KilledBySignal(SIGTERM), "");
  EXPECT_TRUE(fs::exists(inner_done));
}

TEST(OutputLock, ADeferThatOutlivesTheLockStillHoldsTheSignal) {
  testing::TempDir tmp("outlives");
  const std::string dir = tmp.File("out"), after = tmp.File("after");
  EXPECT_EXIT(
      {
        fs::create_directory(dir);
        auto lock = std::make_unique<OutputLock>(dir, dir);
        {
          const DeferStopSignals folder_too;
          lock.reset();  // disarmed and removed while the defer lives
          StopSignalOnAnotherThread();
          fs::remove(dir);
          testing::WriteText(after, "1");  // the signal waited
        }
        std::exit(0);
      },
      ::testing::KilledBySignal(SIGTERM), "");
  EXPECT_TRUE(fs::exists(after));
  EXPECT_FALSE(fs::exists(dir));
}

TEST(OutputLock, HandlersGoBackOnceNothingIsArmed) {
  testing::TempDir tmp("back");
  const std::string lock_file = tmp.File(".iloc.lock");
  const int held = ::open(lock_file.c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(held, 0);
  ASSERT_EQ(::flock(held, LOCK_EX | LOCK_NB), 0);
  auto default_action = [] {
    struct sigaction now {};
    ::sigaction(SIGTERM, nullptr, &now);
    return now.sa_handler == SIG_DFL;
  };
  EXPECT_EXIT(
      {
        bool ok = default_action();
        {
          // A refused lock: the handlers its defer installed go back.
          const DeferStopSignals armed_first;
          ok = ok && !default_action();
          try {
            OutputLock lock(tmp.path().string());
          } catch (const UsageError&) {
          }
        }
        ok = ok && default_action();
        {
          // A lock taken and released: back too.
          fs::create_directory(tmp.File("free"));
          OutputLock lock(tmp.File("free"));
          ok = ok && !default_action();
        }
        std::exit(ok && default_action() ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
  ::close(held);
}

TEST(OutputLock, ASignalOutsideADeferCleansUpAtOnce) {
  testing::TempDir tmp("at_once");
  const std::string dir = tmp.File("out"), after = tmp.File("after");
  EXPECT_EXIT(
      {
        fs::create_directory(dir);
        OutputLock lock(dir, dir);
        StopSignalOnAnotherThread();
        testing::WriteText(after, "1");
        std::exit(0);
      },
      ::testing::KilledBySignal(SIGTERM), "");
  EXPECT_FALSE(fs::exists(after));
  EXPECT_FALSE(fs::exists(dir));
}

}  // namespace
}  // namespace iloc::tools
