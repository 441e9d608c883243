// iloc pdr: pedestrian dead reckoning over recordings, scored between marks.

#include <cmath>
#include <cstdio>
#include <map>
#include <iostream>

#include "commands.h"
#include "iloc/core/angles.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/motion/pdr.h"

namespace iloc::tools {
namespace {

PdrOptions OptionsFromFlags(const Args& args) {
  PdrOptions o;
  const std::string heading =
      args.GetChoice("heading", {"auto", "two-stage-ekf", "accel-mag", "gyro", "rotation-vector"});
  if (heading != "auto") o.heading.source = ParseHeadingSource(heading);
  o.heading.declination_radians = DegreesToRadians(args.GetDouble("declination-deg", -180, 180));
  o.step_length.model =
      ParseStepLengthModel(args.GetChoice("step-model", {"constant", "weinberg"}));
  o.step_length.constant_m = args.GetDouble("step-length-m", 0.2, 1.5);
  o.step_length.weinberg_k = args.GetDouble("weinberg-k", 0.05, 2);
  o.timing = args.GetChoice("timing", {"mean", "previous"}) == "mean" ? StepTiming::kMeanOverStep
                                                                      : StepTiming::kPreviousStep;
  return o;
}

// RMS of the walking-yaw error against the simulator's true yaw (degrees).
double HeadingRmsDeg(const Session& s, const SessionTruth& truth, const PdrOptions& o) {
  const std::vector<double> yaw = ComputeWalkingYaw(s.imu, o.heading);
  double sum = 0;
  std::size_t n = 0, k = 0;
  for (const TruePose& p : truth.trajectory) {
    while (k + 1 < s.imu.size() && s.imu[k].t_ns < p.t_ns) ++k;
    if (std::isnan(yaw[k])) continue;
    const double e = NormalizeAngle(yaw[k] - p.yaw_radians);
    sum += e * e;
    ++n;
  }
  return n == 0 ? std::nan("") : RadiansToDegrees(std::sqrt(sum / n));
}

// PDR from the first mark when there is one (nothing else is taken from
// the marks: no rotation or scale is fitted), else from the first sample.
PdrTrajectory PdrFromFirstMark(const Session& s, const PdrOptions& options) {
  TimeNs t0 = s.imu.empty() ? s.StartTime() : s.imu.front().t_ns;
  double x0 = 0, y0 = 0;
  if (!s.marks.empty()) {
    t0 = s.marks.front().t_ns;
    x0 = s.marks.front().x_m;
    y0 = s.marks.front().y_m;
  }
  return RunPdr(s, options, t0, x0, y0);
}

// One trajectory of --out's iloc.pdr/1 file.
nlohmann::json TrajectoryJson(const Session& s, const PdrTrajectory& pdr,
                              const PdrOptions& options) {
  nlohmann::json steps = nlohmann::json::array();
  for (const PdrStep& p : pdr.steps) {
    steps.push_back({p.t_ns, p.x_m, p.y_m, p.yaw_radians, p.length_m, p.covariance_m2(0, 0),
                     p.covariance_m2(0, 1), p.covariance_m2(1, 1)});
  }
  return {{"session", s.id},
          {"heading", HeadingSourceName(options.heading.source)},
          {"start", {pdr.start_t_ns, pdr.start_x_m, pdr.start_y_m}},
          {"steps", steps}};
}

void WritePdrFile(const std::string& path, const nlohmann::json& trajectories) {
  const nlohmann::json doc = {
      {"format", "iloc.pdr/1"},
      {"columns",
       {"t_ns", "x_m", "y_m", "yaw_radians", "length_m", "cov_xx_m2", "cov_xy_m2", "cov_yy_m2"}},
      {"trajectories", trajectories}};
  WriteStringAtomically(path, doc.dump(1) + "\n");
}

// The text report: a line per trace (with --per-trace), then the totals.
void PrintPdrText(const nlohmann::json& out, const nlohmann::json& rows, std::size_t traces,
                  const std::string& used, const Stats& st) {
  for (const auto& r : rows) {
    std::printf("%-28s steps %5zu  segments %3zu  mean %6.2f m  median %6.2f m\n",
                r["trace"].get<std::string>().c_str(), r["steps"].get<std::size_t>(),
                r["segments"].get<std::size_t>(), r["segment_error_mean_m"].get<double>(),
                r["segment_error_median_m"].get<double>());
  }
  std::printf(
      "%zu trace(s), %zu segments, heading %s: segment error mean %.2f m, median %.2f m, "
      "p90 %.2f m\n",
      traces, st.n, used.c_str(), st.mean, st.median, st.p90);
  if (out.contains("heading_rms_deg_mean")) {
    std::printf("heading rms against the simulator's truth: %.2f deg\n",
                out["heading_rms_deg_mean"].get<double>());
  }
}

int RunPdrCommand(const Args& args) {
  const std::string format = args.GetChoice("format", {"ilc", "session"});
  if (args.Has("out")) CheckOutputFile(args.Get("out"));
  const PdrOptions base_options = OptionsFromFlags(args);
  const bool auto_heading = args.Get("heading") == "auto";
  std::map<std::string, std::size_t> sources_used;
  GroundTruth truth;
  const bool have_truth = args.Has("truth");
  if (have_truth) truth = ReadGroundTruth(args.Get("truth"));

  std::vector<double> all_errors, heading_rms;
  nlohmann::json rows = nlohmann::json::array();
  nlohmann::json trajectories = nlohmann::json::array();
  std::size_t traces = 0;
  Progress progress(args, "pdr", 0);
  ForEachSession(format, args.GetAll("input"), [&](const Session& s) {
    progress.Step(s.id);
    ++traces;
    PdrOptions options = base_options;
    if (auto_heading) options.heading.source = DefaultHeadingSource(s.imu);
    ++sources_used[HeadingSourceName(options.heading.source)];
    const PdrTrajectory pdr = PdrFromFirstMark(s, options);
    const std::vector<double> errors = SegmentErrors(pdr, s.marks);
    all_errors.insert(all_errors.end(), errors.begin(), errors.end());
    const Stats st = Summarise(errors);
    nlohmann::json row = {{"trace", s.id},
                          {"heading", HeadingSourceName(options.heading.source)},
                          {"steps", pdr.steps.size()},
                          {"segments", errors.size()},
                          {"segment_error_mean_m", st.mean},
                          {"segment_error_median_m", st.median}};
    if (have_truth) {
      for (const SessionTruth& t : truth.sessions) {
        if (t.session_id == s.id && !t.trajectory.empty()) {
          row["heading_rms_deg"] = HeadingRmsDeg(s, t, options);
          heading_rms.push_back(row["heading_rms_deg"]);
        }
      }
    }
    rows.push_back(row);
    if (args.Has("out")) trajectories.push_back(TrajectoryJson(s, pdr, options));
  });
  progress.Done();

  if (args.Has("out")) WritePdrFile(args.Get("out"), trajectories);
  const Stats st = Summarise(all_errors);
  std::string used;
  for (const auto& [name, n] : sources_used) used += (used.empty() ? "" : ",") + name;
  nlohmann::json out = {{"traces", traces},
                        {"heading", used},
                        {"segments", st.n},
                        {"segment_error_mean_m", st.mean},
                        {"segment_error_median_m", st.median},
                        {"segment_error_p90_m", st.p90}};
  if (!heading_rms.empty()) out["heading_rms_deg_mean"] = Summarise(heading_rms).mean;
  if (args.Flag("per-trace")) out["per_trace"] = rows;
  if (args.Flag("json")) {
    PrintJson(out);
    return 0;
  }
  PrintPdrText(out, args.Flag("per-trace") ? rows : nlohmann::json::array(), traces, used, st);
  return 0;
}

}  // namespace

Command MakePdrCommand() {
  Command c;
  c.name = "pdr";
  c.summary = "pedestrian dead reckoning, scored between marked locations";
  c.usage =
      "Steps x step length along the walking heading (docs/motion.md). Each\n"
      "trace starts at its first mark; for each pair of consecutive marks the\n"
      "PDR displacement between their times is compared with the true one\n"
      "(nothing is fitted to the marks). --truth scores the heading of\n"
      "simulated sessions against the true heading.";
  c.flags = {
      {"format", "FORMAT", "ilc|session", "", true},
      {"input", "PATH", "traces or session files (files or folders)", "", true, true},
      {"heading", "SOURCE",
       "auto|two-stage-ekf|accel-mag|gyro|rotation-vector; auto = the phone's rotation vector "
       "where recorded, else the two-stage EKF",
       "auto"},
      {"step-model", "MODEL", "constant|weinberg", "weinberg"},
      {"step-length-m", "M", "constant step length (m)",
       DefaultText(StepLengthOptions{}.constant_m)},
      {"weinberg-k", "K", "Weinberg constant (m per (m/s^2)^0.25)",
       DefaultText(StepLengthOptions{}.weinberg_k)},
      {"timing", "RULE",
       "heading of a step: mean (over the step) | previous (thesis: "
       "the previous step's)",
       "mean"},
      {"declination-deg", "DEG", "bearing of magnetic north from map +y, east positive (deg)", "0"},
      {"truth", "FILE", "iloc.truth/1 file: score the heading of simulated sessions"},
      {"per-trace", "", "one row per trace"},
      {"out", "FILE", "write the trajectories (iloc.pdr/1 JSON)"},
  };
  c.run = RunPdrCommand;
  return c;
}

}  // namespace iloc::tools
