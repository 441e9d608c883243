// OutputLock and DeferStopSignals (output_lock.h).
#include "output_lock.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>

#include "args.h"

namespace iloc::tools {

namespace {

// What a run stopped by a signal removes (OutputLock): fixed buffers, as
// only async-signal-safe calls (unlink, rmdir, sigaction, raise) may run in
// the handler. One lock at a time (a run writes one folder): a second
// OutputLock while one is armed is not armed (its file stays behind on a
// signal, as before).
//
// The handler is installed process-wide before the first step it guards
// (DeferStopSignals, OutputLock), not merely blocked in this thread: a
// library's worker thread (OpenBLAS starts its pool when it loads) would
// otherwise take a signal with the default action, and the run would die
// between making its lock file and arming its removal.
constexpr int kCleanupSignals[] = {SIGINT, SIGTERM, SIGHUP};
char g_lock_file[4096];
char g_created_dir[4096];
struct sigaction g_previous[3];
// Touched by the main thread only (outside the handler).
bool g_installed = false;
bool g_restore_when_done = false;  // disarmed while a defer lived
// Read by the handler on whichever thread takes the signal: lock-free
// atomics (sequentially consistent), which a handler may use, not volatile
// flags, which order nothing between threads.
std::atomic<int> g_armed{0};
// While a DeferStopSignals lives (depth > 0), a stop signal waits for it.
std::atomic<int> g_defer_depth{0};
std::atomic<int> g_pending{0};
static_assert(std::atomic<int>::is_always_lock_free, "a handler needs lock-free atomics");

void RestoreHandlers() {
  for (int k = 0; k < 3; ++k) ::sigaction(kCleanupSignals[k], &g_previous[k], nullptr);
  g_installed = false;
  g_restore_when_done = false;
}

// Cleans up what is armed, then dies of `sig` as the run would have
// without the handler.
void Die(int sig) {
  if (g_armed.load() != 0) {
    ::unlink(g_lock_file);
    if (g_created_dir[0] != '\0') ::rmdir(g_created_dir);  // only if empty
  }
  for (int k = 0; k < 3; ++k) {
    if (kCleanupSignals[k] == sig) ::sigaction(sig, &g_previous[k], nullptr);
  }
  ::raise(sig);
}

// The signal is recorded first, then the depth read: a defer that ends on
// another thread meanwhile either sees it (and acts) or ended before the
// read here (and this acts); exchange makes one of them act, never both.
extern "C" void RemoveLockAndDie(int sig) {
  g_pending.store(sig);
  if (g_defer_depth.load() > 0) return;
  const int s = g_pending.exchange(0);
  if (s != 0) Die(s);
}

void InstallStopHandlers() {
  if (g_installed) return;
  struct sigaction sa {};
  sa.sa_handler = RemoveLockAndDie;
  // A write a deferred signal interrupts goes on (DeferStopSignals).
  sa.sa_flags = SA_RESTART;
  sigemptyset(&sa.sa_mask);
  for (int k = 0; k < 3; ++k) {
    ::sigaction(kCleanupSignals[k], nullptr, &g_previous[k]);
    // A signal the run was started to ignore (nohup, a background job of a
    // script) stays ignored.
    if (g_previous[k].sa_handler == SIG_IGN) continue;
    ::sigaction(kCleanupSignals[k], &sa, nullptr);
  }
  g_installed = true;
  g_restore_when_done = false;
}

// True if armed: the caller then disarms (DisarmSignalCleanup).
bool ArmSignalCleanup(const std::string& lock_file, const std::string& created_dir) {
  if (g_armed.load() != 0) return false;
  if (lock_file.size() >= sizeof(g_lock_file) || created_dir.size() >= sizeof(g_created_dir)) {
    return false;  // a path that long: the lock file stays behind, as before
  }
  InstallStopHandlers();
  std::memcpy(g_lock_file, lock_file.c_str(), lock_file.size() + 1);
  std::memcpy(g_created_dir, created_dir.c_str(), created_dir.size() + 1);
  g_armed.store(1);  // seq_cst: the paths are written before any thread sees it
  return true;
}

// The handlers go back to the run's previous ones, once no defer lives (a
// defer keeps them, so that a signal in the rest of it still waits).
void DisarmSignalCleanup() {
  g_armed.store(0);
  if (!g_installed) return;
  if (g_defer_depth.load() > 0) {
    g_restore_when_done = true;
    return;
  }
  RestoreHandlers();
}

}  // namespace

DeferStopSignals::DeferStopSignals() : installed_(!g_installed) {
  InstallStopHandlers();
  g_defer_depth.fetch_add(1);
}

DeferStopSignals::~DeferStopSignals() {
  if (g_defer_depth.fetch_sub(1) != 1) return;  // the outermost one acts
  const int sig = g_pending.exchange(0);
  if (sig != 0) Die(sig);  // what is armed now is cleaned up, then the run dies
  // Handlers that nothing armed needs any more go back: those a lock
  // disarmed meanwhile, or those this defer installed for nothing (a lock
  // refused).
  if ((g_restore_when_done || installed_) && g_installed && g_armed.load() == 0) {
    RestoreHandlers();
  }
}

OutputLock::OutputLock(const std::string& dir, const std::string& created_dir)
    : path_(dir + "/.iloc.lock") {
  // From the file's making to its cleanup's arming a stop signal waits; it
  // acts at the end, on the armed cleanup (or, when the lock was refused,
  // on no file of this run's).
  const DeferStopSignals armed_first;
  // flock(2): the kernel holds the lock for as long as the descriptor is
  // open and drops it when the process dies, so two runs can never both
  // hold it (a pid file could be taken by two runs that found it stale at
  // once). The pid inside is only for the message.
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw UsageError(path_ + ": cannot create the lock file: " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int why = errno;
    std::ifstream in(path_);
    long holder = 0;
    in >> holder;
    ::close(fd_);
    fd_ = -1;
    if (why == EWOULDBLOCK) {
      throw UsageError(dir + ": another iloc run" +
                       (holder > 0 ? " (pid " + std::to_string(holder) + ")" : std::string()) +
                       " is writing this folder (" + path_ + ")");
    }
    throw UsageError(path_ + ": cannot lock: " + std::strerror(why));
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 ||
      ::write(fd_, pid.data(), pid.size()) != static_cast<ssize_t>(pid.size())) {
    ::close(fd_);
    fd_ = -1;
    throw UsageError(path_ + ": cannot write the lock file: " + std::strerror(errno));
  }
  armed_ = ArmSignalCleanup(path_, created_dir);
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  // A stop signal between the disarming and the file's removal waits
  // for the removal (then the run dies of it).
  std::optional<DeferStopSignals> removed_first;
  if (armed_) {
    removed_first.emplace();
    DisarmSignalCleanup();
  }
  std::remove(path_.c_str());  // while still holding it: the next run makes its own
  ::close(fd_);
}

}  // namespace iloc::tools
