// iloc steps: counts steps in recordings (Oxford walks, ILC traces, sessions).

#include <cmath>
#include <iostream>

#include "commands.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/oxford_reader.h"
#include "iloc/motion/step_detector.h"

namespace iloc::tools {
namespace {

StepDetectorOptions OptionsFromFlags(const Args& args) {
  StepDetectorOptions o;
  o.activity_threshold_mps2 = args.GetDouble("threshold-mps2", 0, 100);
  o.min_step_interval_s = args.GetDouble("min-interval-s", 0.05, 5);
  o.use_cadence = !args.Flag("no-cadence");
  std::string error;
  if (!o.IsValid(&error)) throw UsageError(error);
  return o;
}

std::size_t CountSessionSteps(const Session& s, const StepDetectorOptions& o) {
  std::vector<TimeNs> t;
  std::vector<Eigen::Vector3d> a;
  for (const ImuSample& m : s.imu) {
    if (!m.Has(kImuAccel)) continue;
    t.push_back(m.t_ns);
    a.push_back(m.accel_mps2);
  }
  return DetectSteps(t, a, o).size();
}

// Oxford step-count recordings: a row each, with the truth's count and
// the error where the recording has one.
nlohmann::json OxfordRows(const Args& args, const StepDetectorOptions& options,
                          std::vector<double>* errors) {
  nlohmann::json rows = nlohmann::json::array();
  std::vector<std::string> recordings;
  for (const std::string& in : args.GetAll("input")) {
    for (const std::string& r : FindOxfordRecordings(in)) recordings.push_back(r);
  }
  for (const std::string& path : recordings) {
    const AccelRecording rec = ReadOxfordRecording(path);
    const std::size_t steps = DetectSteps(rec.t_ns, rec.accel_mps2, options).size();
    nlohmann::json row = {{"recording", rec.name}, {"steps", steps}};
    if (rec.truth_steps > 0) {
      const double e = 100.0 * std::abs(static_cast<double>(steps) - rec.truth_steps) /
                       static_cast<double>(rec.truth_steps);
      row["truth_steps"] = rec.truth_steps;
      row["error_pct"] = e;
      errors->push_back(e);
    }
    if (rec.oxford_steps >= 0) row["oxford_algorithm_steps"] = rec.oxford_steps;
    if (rec.android_steps >= 0) row["android_steps"] = rec.android_steps;
    rows.push_back(row);
  }
  return rows;
}

// Sessions: the true steps from a truth file (simulated sessions), if given.
nlohmann::json SessionRows(const Args& args, const std::string& format,
                           const StepDetectorOptions& options, std::vector<double>* errors) {
  nlohmann::json rows = nlohmann::json::array();
  GroundTruth truth;
  const bool have_truth = args.Has("truth");
  if (have_truth) truth = ReadGroundTruth(args.Get("truth"));
  Progress progress(args, "steps", 0);
  ForEachSession(format, args.GetAll("input"), [&](const Session& s) {
    progress.Step(s.id);
    const std::size_t steps = CountSessionSteps(s, options);
    nlohmann::json row = {{"session", s.id}, {"steps", steps}};
    if (have_truth) {
      for (const SessionTruth& st : truth.sessions) {
        if (st.session_id != s.id || st.step_t_ns.empty()) continue;
        const double n = static_cast<double>(st.step_t_ns.size());
        row["truth_steps"] = st.step_t_ns.size();
        row["error_pct"] = 100.0 * std::abs(static_cast<double>(steps) - n) / n;
        errors->push_back(row["error_pct"]);
      }
    }
    rows.push_back(row);
  });
  progress.Done();
  return rows;
}

// The text report: a line per recording, then the totals.
void PrintStepsText(const nlohmann::json& out, const nlohmann::json& rows, std::size_t total) {
  for (const auto& r : rows) {
    std::cout << r.value("recording", r.value("session", std::string())) << ": " << r["steps"]
              << " steps";
    if (r.contains("truth_steps")) {
      std::printf(" (truth %d, error %.2f %%)", r["truth_steps"].get<int>(),
                  r["error_pct"].get<double>());
    }
    std::cout << "\n";
  }
  std::cout << rows.size() << " recording(s), " << total << " steps";
  if (out.contains("median_error_pct")) {
    std::printf("; error median %.2f %%, mean %.2f %%, worst %.2f %%",
                out["median_error_pct"].get<double>(), out["mean_error_pct"].get<double>(),
                out["worst_error_pct"].get<double>());
  }
  std::cout << "\n";
}

int RunSteps(const Args& args) {
  const std::string format = args.GetChoice("format", {"oxford", "ilc", "session"});
  const StepDetectorOptions options = OptionsFromFlags(args);
  const bool json = args.Flag("json");
  std::vector<double> errors;
  const nlohmann::json rows = format == "oxford" ? OxfordRows(args, options, &errors)
                                                 : SessionRows(args, format, options, &errors);
  std::size_t total = 0;
  for (const auto& r : rows) total += r["steps"].get<std::size_t>();
  if (format == "oxford" && rows.size() == 1) {  // one recording: its own object
    if (json) {
      PrintJson(rows[0]);
    } else {
      std::cout << rows[0]["recording"].get<std::string>() << ": " << total << " steps";
      if (rows[0].contains("truth_steps")) {
        std::cout << " (truth " << rows[0]["truth_steps"] << ", error "
                  << rows[0]["error_pct"].get<double>() << " %)";
      }
      std::cout << "\n";
    }
    return 0;
  }
  nlohmann::json out = {{"steps", total}, {"recordings", rows.size()}};
  if (!errors.empty()) {
    const Stats st = Summarise(errors);
    out["median_error_pct"] = st.median;
    out["mean_error_pct"] = st.mean;
    out["worst_error_pct"] = st.max;
  }
  out["per_recording"] = rows;
  if (json) {
    PrintJson(out);
  } else {
    PrintStepsText(out, rows, total);
  }
  return 0;
}

}  // namespace

Command MakeStepsCommand() {
  const StepDetectorOptions d;
  Command c;
  c.name = "steps";
  c.summary = "count steps (Oxford walks with truth, ILC traces, sessions)";
  c.usage =
      "Runs the step detector (docs/motion.md) over each recording. For\n"
      "--format oxford, PATH is a recording folder, a validation CSV, or a\n"
      "folder of them; with ground truth the output has truth_steps and\n"
      "error_pct = 100 |steps - truth| / truth (and the median, mean and worst\n"
      "over several). --truth adds the true steps of simulated sessions.";
  c.flags = {
      {"format", "FORMAT", "oxford|ilc|session", "", true},
      {"input", "PATH", "recordings (files or folders)", "", true, true},
      {"truth", "FILE", "iloc.truth/1 file of simulated sessions"},
      {"threshold-mps2", "A", "activity threshold epsilon (m/s^2)",
       DefaultText(d.activity_threshold_mps2)},
      {"min-interval-s", "S", "refractory time tau (s)", DefaultText(d.min_step_interval_s)},
      {"no-cadence", "", "count every detection (no cadence tracking)"},
  };
  c.run = RunSteps;
  return c;
}

}  // namespace iloc::tools
