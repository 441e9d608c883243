#pragma once
/// Reader of the Plaza range-only SLAM recordings
/// (../shared/data/plaza/SOURCE.txt): PREFIX_DR.txt (time s, distance m,
/// heading change rad), PREFIX_TD.txt (time s, sender, beacon id, range m;
/// not sorted by time: sorted here and counted), and, when present,
/// PREFIX_GT.txt (time, x, y, heading: one row per odometry pose) and
/// PREFIX_TL.txt (beacon id, x, y). Malformed rows throw ParseError.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "iloc/core/ground_truth.h"

namespace iloc {

struct PlazaRange {
  double t_s = 0;
  int beacon = 0;
  double range_m = 0;
};

struct PlazaData {
  std::vector<double> odo_t_s, odo_distance_m, odo_dtheta_rad;
  std::vector<PlazaRange> ranges;          ///< sorted by time
  std::size_t unsorted_ranges = 0;         ///< rows that were out of time order
  std::vector<TruePose> truth;             ///< empty without GT (t_ns from seconds)
  std::map<int, Eigen::Vector2d> beacons;  ///< empty without TL
};

PlazaData ReadPlaza(const std::string& prefix);

}  // namespace iloc
