#include "iloc/core/time.h"

#include <gtest/gtest.h>

namespace iloc {
namespace {

TEST(Time, SecondsRoundTripAtUnixEpochMagnitude) {
  // An ILC timestamp in ns: a double in seconds would lose the last digits.
  const TimeNs t = 1574142012137LL * kNsPerMillisecond;
  EXPECT_EQ(SecondsToNs(NsToSeconds(t - 1574142000000LL * kNsPerMillisecond)),
            12137LL * kNsPerMillisecond);
  EXPECT_DOUBLE_EQ(NsToSeconds(1500000000), 1.5);
  EXPECT_EQ(SecondsToNs(-0.25), -250000000);
}

}  // namespace
}  // namespace iloc
