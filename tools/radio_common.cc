#include "radio_common.h"

#include "commands.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/io/wifi_datasets.h"

namespace iloc::tools {

RadioDataset LoadRadioDataset(const std::string& format, const std::string& path,
                              const std::string& aps) {
  if (format == "uji") return ReadUjiIndoorLoc(path);
  if (format == "radiomap") return ReadRadioMapFile(path);
  if (format == "sod") return ReadSodIndoorLoc(path, aps);
  if (format == "mannheim") return ReadMannheim(path, aps);
  if (format == "feng") return ReadFeng(path, aps);
  if (format == "session") {
    std::vector<Session> sessions;
    // Every mark: a scan is labelled by the mark before it, no dead
    // reckoning needed (a survey may scan on after the IMU stops).
    ForEachSession(
        "session", {path}, [&](const Session& s) { sessions.push_back(s); }, "--format ilc",
        nullptr, true);
    if (aps.empty()) return RadioDatasetFromSessions(sessions);
    const GroundTruth truth = ReadGroundTruth(aps);
    return RadioDatasetFromSessions(sessions, &truth);
  }
  throw UsageError("--format: '" + format + "' is not one of uji|sod|mannheim|feng|session");
}

}  // namespace iloc::tools
