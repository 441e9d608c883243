#pragma once
/// Reader of the Oxford Step Counter recordings
/// (../shared/data/steps/oxford/SOURCE.txt describes both layouts).
///
/// - A recording folder: accelerometer.csv (t_ns, accuracy, x, y, z; m/s^2
///   with gravity) and stepcounter.csv (t_ns, foot1, foot2 from a foot
///   switch); a true step is a 0 -> 1 transition of either foot column.
/// - A validation CSV: t_ns, x, y, z, then the cumulative step counts of the
///   Oxford algorithm, the ground truth and Android's hardware counter; the
///   first row is all zeros (skipped), the last row holds the totals.
/// Rows out of time order are sorted (and counted); malformed rows throw
/// ParseError "file:line: what".

#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/time.h"

namespace iloc {

struct AccelRecording {
  std::string name;
  std::vector<TimeNs> t_ns;
  std::vector<Eigen::Vector3d> accel_mps2;
  long truth_steps = -1;    ///< ground truth; -1 when unknown
  long oxford_steps = -1;   ///< validation CSV only: the Oxford algorithm
  long android_steps = -1;  ///< validation CSV only: Android's counter
  std::size_t unsorted_rows = 0;
};

/// Reads a recording folder or a validation CSV. @throws ParseError.
AccelRecording ReadOxfordRecording(const std::string& path);

/// The recordings under the Oxford root (or the path itself if it is one):
/// every folder with an accelerometer.csv, and every validation *.csv.
std::vector<std::string> FindOxfordRecordings(const std::string& path);

}  // namespace iloc
