// How the step detector's defaults were chosen: a grid over its options on
// every Oxford recording (../shared/data/steps/oxford), one parameter set
// for all of them, ranked by the worst walk and then the median error.
// Usage: step_counter_tune [OXFORD_ROOT]

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "iloc/io/oxford_reader.h"
#include "iloc/motion/step_detector.h"

int main(int argc, char** argv) {
  const std::string root =
      argc > 1 ? argv[1] : std::string(ILOC_SHARED_DATA_DIR) + "/steps/oxford";
  std::vector<iloc::AccelRecording> recs;
  for (const std::string& p : iloc::FindOxfordRecordings(root)) {
    recs.push_back(iloc::ReadOxfordRecording(p));
  }
  std::printf("%zu recordings\n", recs.size());
  struct Row {
    iloc::StepDetectorOptions o;
    double median, mean, worst;
  };
  std::vector<Row> rows;
  for (double eps : {0.6, 1.0, 1.4}) {
    for (double tau : {0.25, 0.3, 0.35}) {
      for (double smooth : {0.03, 0.045, 0.06}) {
        for (double periodicity : {0.3, 0.45, 0.6}) {
          for (int start : {1, 8, 12}) {
          for (double hold : {0.0}) {  // 1 and 2 s overcounted
          for (bool vertical : {false}) {  // the vertical component was worse
            iloc::StepDetectorOptions o;
            o.activity_threshold_mps2 = eps;
            o.min_step_interval_s = tau;
            o.smoothing_time_constant_s = smooth;
            o.min_periodicity = periodicity;
            o.min_steps_to_start = start;
            o.period_hold_s = hold;
            o.vertical_activity = vertical;
            std::vector<double> errors;
            for (const auto& r : recs) {
              const auto steps = iloc::DetectSteps(r.t_ns, r.accel_mps2, o);
              errors.push_back(100.0 * std::abs(static_cast<double>(steps.size()) -
                                                static_cast<double>(r.truth_steps)) /
                               static_cast<double>(r.truth_steps));
            }
            std::sort(errors.begin(), errors.end());
            const std::size_t n = errors.size();
            const double median =
                n % 2 ? errors[n / 2] : 0.5 * (errors[n / 2 - 1] + errors[n / 2]);
            double mean = 0;
            for (double e : errors) mean += e / n;
            rows.push_back({o, median, mean, errors.back()});
          }
          }
          }
        }
      }
    }
  }
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) {
    return a.worst + a.median < b.worst + b.median;
  });
  std::printf("%6s %6s %6s %6s %4s | %7s %7s %7s\n", "eps", "tau", "smooth", "period",
              "start", "median%", "mean%", "worst%");
  for (std::size_t i = 0; i < std::min<std::size_t>(15, rows.size()); ++i) {
    const Row& r = rows[i];
    std::printf("%6.2f %6.2f %6.2f %6.2f %4d | %7.2f %7.2f %7.2f\n",
                r.o.activity_threshold_mps2, r.o.min_step_interval_s,
                r.o.smoothing_time_constant_s, r.o.min_periodicity, r.o.min_steps_to_start,
                r.median, r.mean, r.worst);
  }
  // Per recording, for the best set.
  const Row& best = rows.front();
  for (const auto& r : recs) {
    const auto steps = iloc::DetectSteps(r.t_ns, r.accel_mps2, best.o);
    std::printf("  %-40s truth %4ld  counted %4zu  error %+6.2f%%\n", r.name.c_str(),
                r.truth_steps, steps.size(),
                100.0 * (static_cast<double>(steps.size()) - r.truth_steps) / r.truth_steps);
  }
  return 0;
}
