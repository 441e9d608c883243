#pragma once
// The iloc subcommands, one file each, and helpers they share.

#include <nlohmann/json.hpp>
#include <functional>
#include <memory>
#include <filesystem>
#include <string>
#include <vector>

#include "iloc/core/errors.h"
#include "iloc/io/csv.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/core/ground_truth.h"
#include "args.h"
#include "output_lock.h"
#include "iloc/core/landmark_map.h"
#include "iloc/core/session.h"
#include "iloc/core/walkable_grid.h"

namespace iloc::tools {

Command MakeImportCommand();
Command MakeValidateCommand();
Command MakeSimulateCommand();
Command MakeInfoCommand();
Command MakeStepsCommand();
Command MakePdrCommand();
Command MakeFitPathLossCommand();
Command MakeLocateCommand();
Command MakeTrackCommand();
Command MakeBuildMapCommand();
Command MakeRefineCommand();
Command MakeReportCommand();
Command MakePlanCommand();

/// Session files named by `paths`: files as given, directories searched
/// (recursively, through linked folders) for *.session.jsonl, sorted. ILC
/// path files found beside them are skipped with a warning on stderr and
/// in the JSON the command prints (skipped_inputs). @throws UsageError if
/// a directory has none.
/// `reads_ilc`: what reads the ILC path files found instead ("--format ilc",
/// or for commands without --format "iloc import --format ilc").
std::vector<std::string> CollectSessionFiles(const std::vector<std::string>& paths,
                                             const std::string& reads_ilc = "--format ilc");
/// What tells one recording from another whatever its id (an ILC trace's id
/// is its file name, so a copy under another name has another id): its
/// device, start and end times, its counts of IMU samples, scans, readings
/// and marks, and a hash of its readings and accelerations. Two sessions
/// with one key are one walk twice.
std::string RecordingKey(const Session& s);

/// ReadSession, whose error for an ILC path file says what reads it.
/// @throws ParseError.
Session ReadSessionFile(const std::string& path, const std::string& reads_ilc = "--format ilc");

/// FindIlcTraces, with the session files found beside the traces said as
/// CollectSessionFiles says ILC files.
std::vector<std::string> FindIlcInputs(const std::string& path);

/// What CollectSessionFiles and FindIlcInputs have skipped so far (a JSON
/// array of {folder, count, format, reads_them, files}); PrintJson adds it
/// to an object as skipped_inputs.
const nlohmann::json& SkippedInputsSoFar();

/// Calls `fn` for each session of `format` ("ilc" or "session") under the
/// input paths, one at a time. @throws ParseError / UsageError.
/// `reads_ilc`: what an ILC file given as a session is pointed to (a
/// command without --format ilc points to `iloc import`). `unreadable`
/// (when given) gets the ParseError of a file that cannot be read (the
/// file and line in its message), and the others are read on; without it
/// the first such error is thrown. Marks outside the IMU's time span are
/// left out (LeaveOutMarksOutsideImu) unless `keep_all_marks` (the radio
/// datasets, which label scans by marks and need no dead reckoning).
void ForEachSession(const std::string& format, const std::vector<std::string>& inputs,
                    const std::function<void(const Session&)>& fn,
                    const std::string& reads_ilc = "--format ilc",
                    const std::function<void(const ParseError&)>& unreadable = nullptr,
                    bool keep_all_marks = false);
/// The same, `fn` also given the file each session was read from.
void ForEachSessionFile(const std::string& format, const std::vector<std::string>& inputs,
                        const std::function<void(const Session&, const std::string&)>& fn,
                        const std::string& reads_ilc = "--format ilc",
                        const std::function<void(const ParseError&)>& unreadable = nullptr,
                        bool keep_all_marks = false);

/// Median, mean and maximum of a list (0s for an empty list).
struct Stats {
  double median = 0, mean = 0, max = 0, p90 = 0;
  std::size_t n = 0;
};
Stats Summarise(std::vector<double> values);

/// Checks, before any work, that `path` can be written: its folder exists
/// and it is not itself a folder. @throws UsageError naming it.
void CheckOutputFile(const std::string& path);
/// Whether DIR holds an ILC floor plan (geojson_map.json and
/// floor_info.json, regular files); false when it cannot be looked at.
bool IsIlcFloorPlanDir(const std::filesystem::path& dir);

/// --floor-plan DIR (an ILC floor folder) rasterised at cell_m; *floor
/// (if given) gets the floor the plan names (FloorPlan::floor).
/// @throws UsageError naming the flag for a plan with nothing walkable;
/// ParseError (file, field) for a bad file.
std::unique_ptr<WalkableGrid> LoadFloorPlan(const std::string& dir, double cell_m,
                                            std::string* floor = nullptr);
/// Says "who: warning: what" on stderr (unless `print` is false: --quiet)
/// and keeps `what` for the JSON the command prints: WithSaidWarnings adds
/// every warning said so far to its "warnings", where a nightly job reads
/// them, as it reads the solver's own.
void Warn(const std::string& who, const std::string& what, bool print = true);
/// `j["warnings"]` (made an array if absent) with the warnings Warn has
/// kept that it lacks, in the order said.
void WithSaidWarnings(nlohmann::json* j);
/// Says on stderr (as `who`) which ILC traces look cut short: no line break
/// at the end, or no endTime header line.
void WarnCutShort(const IlcImportStats& stats, const std::string& who);
/// --floor-plan DIR must name an existing folder (not a file) with the
/// plan's two files.
/// @throws UsageError saying which.
void CheckFloorPlanFolder(const std::string& dir);

/// One number printf-formatted (`format` takes one double, e.g. "%.2f").
std::string Fmt(const char* format, double v);  ///< defined in svg.cc (the report library)
/// A flag's default as the help shows it and the parser reads it back, from
/// the library's option struct (one home for defaults): %.6g, so 4.6 degrees
/// in radians and back is "4.6".

/// Creates `dir` (and parents). @throws UsageError if it is not possible.
void EnsureDirectory(const std::string& dir);

/// --truth FILE must describe at least one of the input's sessions: a truth
/// file of another recording would silently score nothing. @throws UsageError.
void CheckTruthCovers(const GroundTruth& truth, const std::string& path,
                      const std::vector<std::string>& session_ids);

/// --truth FILE's entry for session `s`, when it has one, must overlap its
/// recording in time: a truth of another recording under the same id would
/// silently score nothing. @throws UsageError naming the file and session.
void CheckTruthOverlaps(const GroundTruth& truth, const std::string& path, const Session& s);
/// The name every one of `names` gives (the sessions' floors or buildings:
/// LandmarkMap::floor, building), or "" when one gives none or two differ.
std::string CommonName(const std::vector<std::string>& names);
/// A warning when session `s` names a building and the map another, or a
/// floor and the map another; "" if not.
std::string OtherFloorWarning(const LandmarkMap& map, const Session& s);
/// What is wrong when session `s` names a floor and the floor plan in
/// folder `dir` (--floor-plan) names another, `plan_floor`; "" if not.
/// track and refine refuse such a session, build-map sets it aside.
std::string OtherFloorPlanWarning(const std::string& dir, const std::string& plan_floor,
                                  const Session& s);

/// Where progress goes (--progress, --quiet). tty: one line on stderr
/// rewritten in place; log: whole lines "iloc CMD: 12.3 s: what" (elapsed
/// since the process started) at a stage's start and end and at most every
/// --progress-every-s in between, which a nightly job's log can keep; off.
/// auto = tty when stderr is a terminal, log otherwise; --quiet = off.
class ProgressOutput {
 public:
  explicit ProgressOutput(const Args& args);
  /// Shows `text`: on a tty always (rewriting the line); in a log when
  /// `force` or when --progress-every-s has passed since the last line.
  /// Returns whether a line was written.
  bool Show(const std::string& text, bool force);
  /// Ends a tty line (nothing in a log or when nothing was shown).
  void Clear();
  bool on() const { return mode_ != Mode::kOff; }
  bool log() const { return mode_ == Mode::kLog; }

 private:
  enum class Mode { kOff, kTty, kLog };
  Mode mode_;
  std::string command_;
  double every_s_;
  double last_s_ = -1e300;
  bool shown_ = false;
};

/// Seconds since the process started (steady clock).
double ElapsedSeconds();

/// Progress of one stage over items (ProgressOutput: "reading 3/63 ID").
class Progress {
 public:
  Progress(const Args& args, std::string what, std::size_t total);
  void Step(const std::string& item);
  /// Ends the stage: a tty line is cleared; a log gets "what: N done in T s".
  void Done();
  /// Ends a stage that failed: a tty line is cleared, and no "done" line
  /// counts the item that failed as done.
  void Abandon();

 private:
  ProgressOutput out_;
  std::string what_;
  std::size_t total_, done_ = 0;
  double start_s_;
  bool finished_ = false;
};

/// Prints `j` on stdout (pretty, one object).
void PrintJson(const nlohmann::json& j);
/// What a run was asked for, for its summary: {"options": the flags given
/// (a string, a list for a flag with several values, true for one without
/// a value: `--options` reads it back and reruns the command),
/// "option_defaults": every other flag's default, "version"}.
nlohmann::json RunOptionsJson(const Args& args);

}  // namespace iloc::tools
