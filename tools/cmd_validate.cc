// iloc validate: checks session files against iloc.session/1.

#include <iostream>
#include <map>

#include "commands.h"
#include "iloc/core/errors.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {
namespace {

int RunValidate(const Args& args) {
  const std::string reads_ilc = "iloc import --format ilc";
  const std::vector<std::string> files = CollectSessionFiles(args.GetAll("input"), reads_ilc);
  nlohmann::json report = nlohmann::json::array();
  std::map<std::string, std::string> ids;         // session id -> its first file
  std::map<std::string, std::string> recordings;  // RecordingKey -> its first file
  for (const std::string& file : files) {
    // ReadSession throws ParseError "file:line: what"; main prints it and
    // exits 1, so the first bad file ends the run.
    const Session s = ReadSessionFile(file, reads_ilc);
    // One id, one walk: build-map and refine refuse two files with one id.
    const auto [first, fresh] = ids.emplace(s.id, file);
    if (!fresh) {
      throw ParseError(file, 0,
                       "session id '" + s.id + "' is also " + first->second +
                           "'s (the same file twice, or two files with one id): a map build "
                           "would refuse them");
    }
    const auto [same, new_recording] = recordings.emplace(RecordingKey(s), file);
    if (!new_recording) {
      throw ParseError(file, 0,
                       "the same recording as " + same->second +
                           " (the same device, times and readings under another id): a map build "
                           "would refuse them");
    }
    // Valid, but odd: said, not refused (exit 0).
    const std::vector<std::string> warnings = SessionWarnings(s);
    report.push_back({{"file", file},
                      {"id", s.id},
                      {"imu_samples", s.imu.size()},
                      {"scans", s.scans.size()},
                      {"readings", s.NumReadings()},
                      {"marks", s.marks.size()},
                      {"warnings", warnings}});
    for (const std::string& w : warnings) std::cerr << file << ": warning: " << w << "\n";
    if (!args.Flag("json")) {
      std::cout << file << ": ok (" << kSessionFormat << ", " << s.imu.size() << " imu, "
                << s.scans.size() << " scans, " << s.NumReadings() << " readings, "
                << s.marks.size() << " marks"
                << (warnings.empty() ? "" : ", " + std::to_string(warnings.size()) + " warning(s)")
                << ")\n";
    }
  }
  if (args.Flag("json")) PrintJson({{"valid", true}, {"files", report}});
  return 0;
}

}  // namespace

Command MakeValidateCommand() {
  Command c;
  c.name = "validate";
  c.summary = "check session files; exit 0 if valid, 1 with the error";
  c.usage =
      "Reads each session file with every rule of iloc.session/1\n"
      "(docs/session-format.md). Exit 0 when all are valid; otherwise exit 1\n"
      "with 'file:line: what' on stderr. A valid session that looks wrong (a\n"
      "gap of minutes or days in its IMU or scans, a mark outside the IMU's\n"
      "time span) gets 'file: warning: what' on stderr, and exit 0.";
  c.flags = {{"input", "PATH", "session file(s) or directories", "", true, true}};
  c.run = RunValidate;
  return c;
}

}  // namespace iloc::tools
