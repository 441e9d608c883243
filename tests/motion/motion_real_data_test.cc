// The motion figures on the shared recordings (docs/motion.md), with the
// bounds measured when the defaults were chosen plus a margin. Each test
// skips when ../shared/data is missing.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "iloc/io/ilc_reader.h"
#include "iloc/io/oxford_reader.h"
#include "iloc/motion/pdr.h"
#include "iloc/motion/step_detector.h"
#include "test_util.h"

namespace iloc {
namespace {

TEST(MotionRealData, OxfordStepCountsWithOneParameterSet) {
  const std::string root = testing::SharedData("steps/oxford");
  if (root.empty()) GTEST_SKIP() << "../shared/data/steps/oxford is missing";
  std::vector<double> errors;
  for (const std::string& p : FindOxfordRecordings(root)) {
    const AccelRecording rec = ReadOxfordRecording(p);
    ASSERT_GT(rec.truth_steps, 0) << p;
    const double steps = static_cast<double>(DetectSteps(rec.t_ns, rec.accel_mps2).size());
    errors.push_back(100.0 * std::abs(steps - rec.truth_steps) / rec.truth_steps);
  }
  ASSERT_EQ(errors.size(), 25u);  // 24 optimisation walks + the validation walk
  std::sort(errors.begin(), errors.end());
  // The defaults on all 25 (chosen with ILC PDR, not on these walks alone;
  // bench/step_counter_cv gives the cross-validated figures). Measured:
  // median 0.72 %, worst 4.01 % (5f3ceb6's counter: 1.44 %, 5.23 %).
  EXPECT_LT(errors[12], 1.0);
  EXPECT_LT(errors.back(), 4.5);
}

double IlcSegmentErrorMean(HeadingSource source) {
  std::vector<double> errors;
  PdrOptions o;
  o.heading.source = source;
  for (const std::string& t : FindIlcTraces(testing::SharedData("ilc"))) {
    const Session s = ReadIlcTrace(t);
    const PdrTrajectory pdr =
        RunPdr(s, o, s.marks.front().t_ns, s.marks.front().x_m, s.marks.front().y_m);
    const std::vector<double> e = SegmentErrors(pdr, s.marks);
    errors.insert(errors.end(), e.begin(), e.end());
  }
  double mean = 0;
  for (double e : errors) mean += e / errors.size();
  return mean;
}

TEST(MotionRealData, IlcPdrBeatsTheOrganisersBaseline) {
  if (testing::SharedData("ilc").empty()) GTEST_SKIP() << "../shared/data/ilc is missing";
  // The organisers' PDR: 2.7-2.8 m per segment. Measured here over the
  // four floors (747 segments): rotation vector 1.92 m, two-stage EKF
  // 2.01 m, accel+mag 2.07 m (Weinberg steps).
  EXPECT_LT(IlcSegmentErrorMean(HeadingSource::kRotationVector), 1.97);
  EXPECT_LT(IlcSegmentErrorMean(HeadingSource::kTwoStageEkf), 2.05);
  EXPECT_LT(IlcSegmentErrorMean(HeadingSource::kAccelMag), 2.12);
}

}  // namespace
}  // namespace iloc
