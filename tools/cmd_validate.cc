// iloc validate: checks session files against iloc.session/1.

#include <iostream>

#include "commands.h"
#include "iloc/io/session_io.h"

namespace iloc::tools {
namespace {

int RunValidate(const Args& args) {
  const std::vector<std::string> files = CollectSessionFiles(args.GetAll("input"));
  nlohmann::json report = nlohmann::json::array();
  for (const std::string& file : files) {
    // ReadSession throws ParseError "file:line: what"; main prints it and
    // exits 1, so the first bad file ends the run.
    const Session s = ReadSession(file);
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
