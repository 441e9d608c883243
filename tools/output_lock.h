#pragma once
// One run at a time on an output folder, and what a stop signal (SIGINT,
// SIGTERM, SIGHUP) leaves behind: the lock file and an empty folder the run
// made go with it; outputs being written are finished first.

#include <string>

namespace iloc::tools {

/// Holds DIR/.iloc.lock (flock) while a run writes DIR: a second run on the
/// same folder fails at once (UsageError naming the holder's pid); the
/// kernel drops the lock of a process that dies, so a file left behind is
/// simply taken. A run stopped by SIGINT, SIGTERM or SIGHUP (Ctrl-C, a
/// scheduler's kill) removes the lock file, and `created_dir` (the folder
/// the run made for its outputs; may be empty) when nothing else is in it,
/// before it dies of the signal; a signal the run ignores (nohup) stays
/// ignored. One lock per process is cleaned up so (a second one is not).
class OutputLock {
 public:
  explicit OutputLock(const std::string& dir, const std::string& created_dir = "");
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

 private:
  std::string path_;
  int fd_ = -1;
  bool armed_ = false;  // this lock's signal cleanup is armed
};

/// While it lives, a SIGINT / SIGTERM / SIGHUP that an armed OutputLock
/// would act on waits: the run writes its outputs whole (the staging folder
/// renamed into place), then dies of the signal as OutputLock says (the
/// folder, no longer empty, stays). Also around the steps from making a
/// run's folder and lock file to arming their cleanup, which a signal must
/// not cut in two. It installs the stop handler process-wide, so a signal
/// that another thread receives waits too. They nest (the outermost acts).
/// On the main thread only, outside a signal handler (the signal itself may
/// come on any thread).
class DeferStopSignals {
 public:
  DeferStopSignals();
  ~DeferStopSignals();
  DeferStopSignals(const DeferStopSignals&) = delete;
  DeferStopSignals& operator=(const DeferStopSignals&) = delete;

 private:
  bool installed_;  // this one installed the handlers
};

}  // namespace iloc::tools
