#include "iloc/motion/step_detector.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include <Eigen/Geometry>

#include "iloc/core/angles.h"

namespace iloc {
namespace {

struct Signal {
  std::vector<TimeNs> t;
  std::vector<Eigen::Vector3d> a;
  std::vector<TimeNs> steps;  // true step times (the bounce peaks)
};

// A phone tilted arbitrarily (gravity `gravity_mps2` along `up`), still for
// `still_s`, then walking at `cadence_hz` for `walk_s`, then still again.
// Each step is a bounce of `amp`; `weak` scales every other step (a phone
// on one side of the body); `double_peak` adds a toe-off peak 0.15 s later.
Signal Walk(double rate_hz, double cadence_hz, double walk_s, double still_s, double amp,
            double weak = 1.0, bool double_peak = false, unsigned seed = 1,
            double gravity_mps2 = 9.5) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.05);
  const Eigen::Vector3d up = Eigen::Vector3d(0.3, 0.8, 0.5).normalized();
  Signal s;
  const double total = walk_s + 2 * still_s;
  const double period = 1.0 / cadence_hz;
  // Step peaks at still_s + (k + 0.5) period.
  for (double tk = still_s + 0.5 * period; tk < still_s + walk_s; tk += period) {
    s.steps.push_back(SecondsToNs(tk));
  }
  for (double t = 0; t < total; t += 1.0 / rate_hz) {
    double bounce = 0;
    for (std::size_t k = 0; k < s.steps.size(); ++k) {
      const double dt = t - NsToSeconds(s.steps[k]);
      const double a = (k % 2 == 1 ? weak : 1.0) * amp;
      bounce += a * std::exp(-dt * dt / (2 * 0.06 * 0.06));
      if (double_peak) bounce += 0.6 * a * std::exp(-(dt - 0.15) * (dt - 0.15) / (2 * 0.04 * 0.04));
    }
    s.t.push_back(SecondsToNs(t));
    s.a.push_back(up * (gravity_mps2 + bounce) +
                  Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  return s;
}

TEST(StepDetector, CountsKnownStepsAtTheirTimes) {
  for (double rate : {50.0, 100.0, 220.0}) {
    const Signal s = Walk(rate, 1.8, 30, 3, 3.0);
    const std::vector<TimeNs> steps = DetectSteps(s.t, s.a);
    ASSERT_NEAR(static_cast<double>(steps.size()), static_cast<double>(s.steps.size()), 1.0)
        << rate << " Hz";
    // Each detection is within 0.1 s of a true step.
    for (TimeNs d : steps) {
      double nearest = 1e9;
      for (TimeNs t : s.steps) nearest = std::min(nearest, std::abs(NsToSeconds(d - t)));
      EXPECT_LT(nearest, 0.1) << rate << " Hz";
    }
  }
}

TEST(StepDetector, NoStepsStandingStill) {
  const Signal s = Walk(50, 1.8, 0, 20, 3.0);
  EXPECT_TRUE(DetectSteps(s.t, s.a).empty());
}

TEST(StepDetector, AShortBurstIsNotAWalk) {
  // Three bumps (picking the phone up) then stillness: dropped.
  const Signal s = Walk(50, 1.8, 1.6, 5, 4.0);
  ASSERT_EQ(s.steps.size(), 3u);
  EXPECT_TRUE(DetectSteps(s.t, s.a).empty());
  StepDetectorOptions every;
  every.min_steps_to_start = 1;
  EXPECT_EQ(DetectSteps(s.t, s.a, every).size(), 3u);
}

TEST(StepDetector, CadenceRestoresTheWeakFootAndMergesDoublePeaks) {
  // Every other step at 25 % strength: under the running mean.
  const Signal weak = Walk(100, 1.9, 40, 3, 3.0, 0.25);
  StepDetectorOptions no_cadence;
  no_cadence.use_cadence = false;
  const double truth = static_cast<double>(weak.steps.size());
  EXPECT_LT(static_cast<double>(DetectSteps(weak.t, weak.a, no_cadence).size()), 0.8 * truth);
  EXPECT_NEAR(static_cast<double>(DetectSteps(weak.t, weak.a).size()), truth, 0.03 * truth);
  // Heel strike and toe off: one step, not two.
  const Signal twin = Walk(100, 1.6, 40, 3, 3.0, 1.0, true);
  EXPECT_NEAR(static_cast<double>(DetectSteps(twin.t, twin.a).size()),
              static_cast<double>(twin.steps.size()), 0.03 * twin.steps.size());
}

TEST(StepDetector, WithoutTheCadenceEveryPeakOfAWalkCounts) {
  // use_cadence = false: Algorithm 1's peaks, a walk held until 8 of them.
  const Signal s = Walk(100, 1.8, 40, 3, 3.0);
  StepDetectorOptions plain;
  plain.use_cadence = false;
  const double truth = static_cast<double>(s.steps.size());
  EXPECT_NEAR(static_cast<double>(DetectSteps(s.t, s.a, plain).size()), truth, 0.03 * truth);
}

TEST(StepDetector, ALongWalkKeepsItsCount) {
  // 200 s: the cadence's lagged sums are recomputed exactly every 60 s of
  // bins; a drift or a wrong recompute would change the count after that.
  // Every other step weak, so that the count rests on the cadence.
  const Signal s = Walk(50, 1.9, 200, 3, 3.0, 0.25);
  const double truth = static_cast<double>(s.steps.size());
  const std::vector<TimeNs> steps = DetectSteps(s.t, s.a);
  EXPECT_NEAR(static_cast<double>(steps.size()), truth, 0.01 * truth);
  // ... and the last minute alone as well as the first.
  auto in = [](const std::vector<TimeNs>& v, double a, double b) {
    return std::count_if(v.begin(), v.end(),
                         [&](TimeNs t) { return NsToSeconds(t) >= a && NsToSeconds(t) < b; });
  };
  EXPECT_NEAR(static_cast<double>(in(steps, 140, 200)), static_cast<double>(in(s.steps, 140, 200)),
              1.0);
}

TEST(StepDetector, TracksTheCadence) {
  const Signal s = Walk(50, 2.0, 20, 1, 3.0);
  StepDetector d;
  for (std::size_t i = 0; i < s.t.size() && NsToSeconds(s.t[i]) < 15; ++i)
    d.AddAccel(s.t[i], s.a[i]);
  EXPECT_NEAR(d.step_period_s(), 0.5, 0.02);
}

TEST(StepDetector, GravityIsEstimatedNotAssumed) {
  // Phones read gravity as 9.44 (ILC) to 10.2 m/s^2. A detector that took
  // it as 9.81 would see 0.37-0.39 m/s^2 of activity in a phone lying still
  // (mutation run: `accel - 9.81 * gravity_.normalized()` fails the
  // stillness bound at both values); the walk, with bounces of 1.8 m/s^2
  // near the 1.0 m/s^2 threshold, is counted at either.
  for (const double g : {9.44, 10.2}) {
    const Signal still = Walk(50, 1.8, 0, 10, 0.0, 1.0, false, 1, g);
    StepDetector d;
    double worst = 0;
    for (std::size_t i = 0; i < still.t.size(); ++i) {
      d.AddAccel(still.t[i], still.a[i]);
      if (NsToSeconds(still.t[i]) > 2.0) worst = std::max(worst, d.activity());
    }
    // Only the 0.05 m/s^2 per-axis noise is left, smoothed.
    EXPECT_LT(worst, 0.2) << g;
    const Signal walk = Walk(50, 1.8, 30, 3, 1.8, 1.0, false, 1, g);
    const double truth = static_cast<double>(walk.steps.size());
    EXPECT_NEAR(static_cast<double>(DetectSteps(walk.t, walk.a).size()), truth, 0.03 * truth) << g;
  }
}

// --- what pockets, bags and hands do (issue #16) ---------------------------
// The counter of 5f3ceb6 (peaks, with the cadence only to round each
// interval) is named where it miscounts a signal.

// A walk of `n` steps at `period_s` from `start_s`, sampled at 100 Hz for
// `total_s`: the phone's linear acceleration is `shape(t, k)` during step k
// (t from the step's start), plus per-axis noise, plus gravity 9.6 along a
// tilted axis. `extra(t)` adds what is not a step (handling, a pause).
Signal Synthesize(double total_s, double start_s, double period_s, int n,
                  const std::function<Eigen::Vector3d(double, int)>& shape,
                  const std::function<Eigen::Vector3d(double)>& extra = nullptr,
                  const std::vector<std::pair<double, double>>& pauses = {}) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.05);
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, 0.9, 0.4).normalized();
  Signal s;
  std::vector<double> starts;
  double t = start_s;
  for (int k = 0; k < n; ++k) {
    for (const auto& [at, length] : pauses) {
      if (t >= at && t < at + length) t = at + length;
    }
    starts.push_back(t);
    s.steps.push_back(SecondsToNs(t));
    t += period_s;
  }
  for (double x = 0; x < total_s; x += 0.01) {
    Eigen::Vector3d a = up * 9.6;
    for (std::size_t k = 0; k < starts.size(); ++k) {
      const double dt = x - starts[k];
      if (dt > -0.3 && dt < 1.0) a += shape(dt, static_cast<int>(k));
    }
    if (extra) a += extra(x);
    s.t.push_back(SecondsToNs(x));
    s.a.push_back(a + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  return s;
}

double Gauss(double t, double mu, double sigma) {
  return std::exp(-(t - mu) * (t - mu) / (2 * sigma * sigma));
}

TEST(StepDetectorPlacements, TwoPeaksPerStepOfDifferentHeights) {
  // Heel strike, then toe off half a step later (0.31 s, beyond the 0.3 s
  // refractory time) at 95 % of its height: the second peak is not a step.
  // The counter of 5f3ceb6 took the peaks' half-step rhythm for the cadence
  // and counted 177 of these 100 steps.
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, 0.9, 0.4).normalized();
  const Signal s = Synthesize(64, 2, 0.62, 100, [&](double t, int) {
    return up * (3.0 * Gauss(t, 0.0, 0.05) + 2.85 * Gauss(t, 0.31, 0.05));
  });
  EXPECT_NEAR(static_cast<double>(DetectSteps(s.t, s.a).size()), 100.0, 2.0);
}

TEST(StepDetectorPlacements, ThighSwingAtStrideFrequency) {
  // A trouser pocket: the thigh swings forward and back once per stride
  // (1.1 s), 4 m/s^2 across the body's axis, much more than the 1.5 m/s^2
  // bounce of each step. The step repeats only in anti-phase across the
  // body, the stride in phase: a cadence comb that weighs every multiple
  // alike lost the rhythm here and counted 96. (5f3ceb6's counter counts
  // this one right too: what it got wrong in real pockets is not in this
  // model.)
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, 0.9, 0.4).normalized();
  const Eigen::Vector3d across = up.cross(Eigen::Vector3d::UnitX()).normalized();
  const double kPi = 3.14159265358979323846;
  const Signal s = Synthesize(
      64, 2, 0.55, 100, [&](double t, int) { return up * (1.5 * Gauss(t, 0.0, 0.06)); },
      [&](double t) {
        return t > 2 && t < 57 ? Eigen::Vector3d(across * 4.0 * std::sin(2 * kPi * t / 1.1))
                               : Eigen::Vector3d::Zero();
      });
  EXPECT_NEAR(static_cast<double>(DetectSteps(s.t, s.a).size()), 100.0, 3.0);
}

TEST(StepDetectorPlacements, ThighSwingBurstOncePerStride) {
  // A back pocket in a slow walk (0.7 s steps): the pocket leg strikes
  // hard (2 m/s^2), the other softly (1.2), and once per stride the pocket
  // thigh's forward swing is a burst across the body (2 m/s^2) half a step
  // after the soft strike. 5f3ceb6's counter took the burst for a step and
  // counted 109, 109 and 106 of these 100 at the three burst heights
  // (measured with that commit's detector; with the burst 0.05 s earlier or
  // later it counted 100-101: its failure needs the burst near half a
  // step). The stride's rhythm is the count here.
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, 0.9, 0.4).normalized();
  const Eigen::Vector3d across = up.cross(Eigen::Vector3d::UnitX()).normalized();
  for (const double amp : {2.0, 2.5, 3.0}) {
    const Signal s = Synthesize(78, 2, 0.7, 100, [&](double t, int k) {
      return k % 2 == 0 ? Eigen::Vector3d(up * 2.0 * Gauss(t, 0.0, 0.05))
                        : Eigen::Vector3d(up * 1.2 * Gauss(t, 0.0, 0.05) +
                                          across * amp * Gauss(t, 0.35, 0.06));
    });
    EXPECT_NEAR(static_cast<double>(DetectSteps(s.t, s.a).size()), 100.0, 3.0) << amp;
  }
}

TEST(StepDetectorPlacements, DampedBag) {
  // A bag on the shoulder: each step a broad, low bump (sigma 0.12 s,
  // 1.6 m/s^2) with the bag's own sway at half the step rate, and every
  // step's height varying by +-30 %. The counter of 5f3ceb6 counted 71.
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, 0.9, 0.4).normalized();
  const Eigen::Vector3d side = up.cross(Eigen::Vector3d::UnitZ()).normalized();
  const double kPi = 3.14159265358979323846;
  const Signal s = Synthesize(
      64, 2, 0.55, 100,
      [&](double t, int k) {
        return up * (1.6 * (1.0 + 0.3 * std::sin(1.7 * k)) * Gauss(t, 0.0, 0.12));
      },
      [&](double t) {
        return t > 2 && t < 57 ? Eigen::Vector3d(side * 0.8 * std::sin(2 * kPi * t / 1.1))
                               : Eigen::Vector3d::Zero();
      });
  EXPECT_NEAR(static_cast<double>(DetectSteps(s.t, s.a).size()), 100.0, 3.0);
}

TEST(StepDetectorOptions, RejectsBadValues) {
  std::string error;
  StepDetectorOptions o;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.min_step_interval_s = 0.01;
  EXPECT_FALSE(o.IsValid(&error));
  o = StepDetectorOptions();
  o.mean_window_s = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = StepDetectorOptions();
  o.min_periodicity = 1.5;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(StepDetector{o}, std::invalid_argument);
}

}  // namespace
}  // namespace iloc
