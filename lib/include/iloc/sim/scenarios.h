#pragma once
/// The named scenarios of `iloc simulate` (docs/simulator.md).
///
/// - `thesis-sim`: thesis Fig. 4.13; about 50 m x 40 m, 10 APs spread
///   evenly, one rectangular route walked 10 times (about 900 steps), one
///   scan per step as in the thesis's idealised simulation.
/// - `attic`: 35 m x 7 m, 9 APs mostly on the edges, gypsum walls closing two
///   end rooms, 212 reference points of 1 m^2 with 4 scans each.
/// - `corridor`: the thesis's real experiment, a long L-shaped corridor from
///   (0, 0) via (-41, 19) to (-55, 23) and back, 3 walkers with different
///   phones, 23 marked locations each, magnetic disturbances.
/// - `venue`: a large floor of corridors in a grid; size it with the options.

#include <cstdint>
#include <string>
#include <vector>

#include "iloc/sim/simulator.h"

namespace iloc {

/// Sizes for the `venue` scenario.
struct VenueOptions {
  int sessions = 6;         ///< walkers (one session each)
  int aps = 40;             ///< access points
  double duration_s = 180;  ///< length of each session (s)
  double width_m = 120;     ///< floor size
  double height_m = 80;
  double corridor_spacing_m = 20;
  double imu_rate_hz = 50;
  double scan_interval_s = 3;  ///< mean; scans every U(0.67, 1.33) x this
  /// Changes since an earlier night with the same seed: the first
  /// `moved_aps` APs moved by `move_m`, the last `removed_aps` removed.
  int moved_aps = 0;
  double move_m = 8;
  int removed_aps = 0;
  /// New since that night: `added_aps` APs (the next indices, so BSSIDs no
  /// earlier night had) at places of their own.
  int added_aps = 0;
  /// Which night of the same venue: 0 is the seed's own walkers; night N > 0
  /// has walkers, routes and reading noise of its own (sessions
  /// "venue-nN-<k>", N days later) over the same building, APs and static
  /// shadowing. Two nights with no change then differ only as two real
  /// nights would. The phones (device offsets) are the same when the
  /// nights have as many APs (removed_aps == added_aps): they are drawn
  /// after one shadowing field per AP.
  int night = 0;

  /// False (with *error naming the field) for invalid settings.
  bool IsValid(std::string* error) const;
};

/// The scenario names `MakeScenario` accepts.
std::vector<std::string> ScenarioNames();

/// Builds a scenario. The seed draws the random parts of the layout (venue
/// AP placement and routes, per-AP parameters, walker parameters).
/// @throws std::invalid_argument for an unknown name or bad venue options.
Scenario MakeScenario(const std::string& name, std::uint64_t seed, const VenueOptions& venue = {});

}  // namespace iloc
