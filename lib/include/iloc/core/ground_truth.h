#pragma once
/// Ground truth, kept apart from sessions: what a simulator knows and a
/// solver must recover (true trajectories, AP positions, path-loss
/// parameters, device offsets, the building).

#include <map>
#include <string>
#include <vector>

#include "iloc/core/time.h"

namespace iloc {

/// A wall segment in the map frame (m) with its attenuation (dB per crossing).
struct Wall {
  double x0_m = 0, y0_m = 0, x1_m = 0, y1_m = 0;
  double attenuation_db = 0;
};

/// A floor plan: its bounding box and walls (map frame, m).
struct Building {
  std::string name;
  double min_x_m = 0, min_y_m = 0, max_x_m = 0, max_y_m = 0;
  std::vector<Wall> walls;
};

/// A true access point. Its log-distance model (SPEC §3) in the reference-
/// power form: rssi(d) = a_dbm - 10 gamma log10(d / 1 m) - walls - shadowing.
struct TrueAp {
  std::string bssid;
  std::string ssid;
  double x_m = 0, y_m = 0;
  double a_dbm = -40;  ///< RSSI at 1 m
  double gamma = 2.5;  ///< path-loss exponent
  int freq_mhz = 2437;
};

/// A true pose at one time, map frame.
struct TruePose {
  TimeNs t_ns = 0;
  double x_m = 0, y_m = 0;
  double yaw_radians = 0;  ///< walking direction, map angle
};

/// What is true for one session.
struct SessionTruth {
  std::string session_id;
  std::string walker_id;
  double step_length_m = 0;          ///< the walker's mean step length
  std::vector<TimeNs> step_t_ns;     ///< time of every true step
  std::vector<TruePose> trajectory;  ///< sampled at a fixed rate
};

struct GroundTruth {
  std::string scenario;
  unsigned long long seed = 0;
  Building building;
  std::vector<TrueAp> aps;
  std::map<std::string, double> device_offsets_db;  ///< device id -> RSSI offset
  double shadowing_sigma_db = 0;
  std::vector<SessionTruth> sessions;
};

}  // namespace iloc
