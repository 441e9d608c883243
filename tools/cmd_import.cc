// iloc import: converts recordings of other formats into session files.

#include <filesystem>
#include <iostream>
#include <map>

#include "commands.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {
namespace {

namespace fs = std::filesystem;

// Every trace read and checked before any is written: a bad one (or a
// duplicate id) leaves the output folder as it was (not even created).
void CheckTraces(const Args& args, const std::vector<std::string>& traces,
                 const IlcImportOptions& options, IlcImportStats* stats) {
  std::map<std::string, std::string> ids;  // session id -> the trace that gave it
  Progress check(args, "check", traces.size());
  for (const std::string& trace : traces) {
    check.Step(fs::path(trace).filename().string());
    const Session session = ReadIlcTrace(trace, options, stats);
    const auto [it, fresh] = ids.emplace(session.id, trace);
    if (!fresh) {
      throw UsageError(trace + ": its session id '" + session.id + "' is also that of " +
                       it->second + ": both would be written to " + session.id + kSessionSuffix);
    }
  }
  check.Done();
}

// Each trace read again and written atomically (one in memory at a time);
// only a write error (a full disk) can stop it, after complete files.
void WriteSessions(const Args& args, const std::vector<std::string>& traces,
                   const IlcImportOptions& options, const std::string& out_dir,
                   nlohmann::json* files, nlohmann::json* warnings) {
  EnsureDirectory(out_dir);
  Progress progress(args, "import", traces.size());
  for (const std::string& trace : traces) {
    progress.Step(fs::path(trace).filename().string());
    IlcImportStats again;  // counted in the check
    Session session = ReadIlcTrace(trace, options, &again);
    const std::string out = (fs::path(out_dir) / (session.id + kSessionSuffix)).string();
    WriteSession(out, session);
    files->push_back(out);
    for (const std::string& w : SessionWarnings(session)) {
      std::cerr << "iloc import: warning: " << trace << ": " << w << "\n";
      warnings->push_back(trace + ": " + w);
    }
  }
  progress.Done();
}

void PrintImportText(const IlcImportStats& stats, const std::string& out_dir, bool skip_malformed) {
  std::cout << "imported " << stats.traces << " trace(s) into " << out_dir << "\n"
            << "  imu samples         " << stats.imu_samples << "\n"
            << "  wifi scans          " << stats.scans << "\n"
            << "  wifi readings       " << stats.readings << "  (" << stats.stale_readings
            << " stale > 2 s, " << stats.duplicate_readings << " duplicate rows merged)\n"
            << "  marked locations    " << stats.marks << "\n"
            << "  lines               " << stats.lines << "  (" << stats.out_of_order_lines
            << " out of time order, sorted)\n"
            << "  skipped lines       " << stats.skipped_lines << "\n";
  for (const auto& [type, n] : stats.skipped_by_type) {
    std::cout << "    " << type << " " << n << "\n";
  }
  if (skip_malformed) std::cout << "  malformed (skipped) " << stats.malformed_lines << "\n";
}

int RunImport(const Args& args) {
  args.GetChoice("format", {"ilc"});
  const std::string out_dir = args.Get("out");
  IlcImportOptions options;
  options.skip_malformed = args.Flag("skip-malformed");
  std::vector<std::string> traces;
  for (const std::string& input : args.GetAll("input")) {
    const std::vector<std::string> found = FindIlcInputs(input);
    traces.insert(traces.end(), found.begin(), found.end());
  }
  IlcImportStats stats;
  CheckTraces(args, traces, options, &stats);
  nlohmann::json files = nlohmann::json::array();
  nlohmann::json warnings = nlohmann::json::array();  // valid, but odd (SessionWarnings)
  WriteSessions(args, traces, options, out_dir, &files, &warnings);
  WarnCutShort(stats, "iloc import");
  nlohmann::json skipped = nlohmann::json::object();
  for (const auto& [type, n] : stats.skipped_by_type) skipped[type] = n;
  if (!args.Flag("json")) {
    PrintImportText(stats, out_dir, options.skip_malformed);
    return 0;
  }
  PrintJson({{"sessions", stats.traces},
             {"imu_samples", stats.imu_samples},
             {"scans", stats.scans},
             {"readings", stats.readings},
             {"marks", stats.marks},
             {"lines", stats.lines},
             {"skipped_lines", stats.skipped_lines},
             {"skipped_by_type", skipped},
             {"malformed_lines", stats.malformed_lines},
             {"duplicate_readings", stats.duplicate_readings},
             {"stale_readings", stats.stale_readings},
             {"out_of_order_lines", stats.out_of_order_lines},
             {"unterminated_files", stats.unterminated_files},
             {"cut_files", stats.cut_files},
             {"unended_files", stats.unended_files},
             {"out", out_dir},
             {"files", files},
             {"warnings", warnings}});
  return 0;
}

}  // namespace

Command MakeImportCommand() {
  Command c;
  c.name = "import";
  c.summary = "convert recordings (ILC path files) into iloc session files";
  c.usage =
      "Reads ILC path files (one trace per .txt; a directory is searched\n"
      "recursively) and writes one iloc.session/1 file per trace,\n"
      "OUT/<trace id>.session.jsonl. Lines are sorted by time; line types\n"
      "that are not imported are counted and skipped; a malformed line is an\n"
      "error naming the file and line (or skipped with --skip-malformed).\n"
      "All or nothing: every trace is checked before any is written, so one bad\n"
      "trace (or two with one id) writes nothing.";
  c.flags = {
      {"format", "FORMAT", "input format: ilc", "ilc"},
      {"input", "PATH", "ILC path file(s) or directories", "", true, true},
      {"out", "DIR", "output directory (created if missing)", "", true},
      {"skip-malformed", "",
       "skip malformed lines with a warning instead of "
       "failing"},
  };
  c.run = RunImport;
  return c;
}

}  // namespace iloc::tools
