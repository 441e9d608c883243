#pragma once
/// Angles and the one conversion between compass bearings and map angles
/// (SPEC §1).
///
/// The map frame is 2-D metres with x east and y north (ILC floor maps use the
/// same axes). A *map angle* (`yaw_radians`) is counter-clockwise from +x, the
/// convention of the EKF motion model `x += d cos(yaw), y += d sin(yaw)`.
/// A *compass bearing* is clockwise from north. This header is the only place
/// that converts between the two.

#include <cmath>

namespace iloc {

constexpr double kPi = 3.14159265358979323846;

/// Wraps an angle to [-pi, pi). Templated so Ceres Jets can use it.
template <typename T>
T NormalizeAngle(const T& angle_radians) {
  using std::floor;
  const T two_pi(2.0 * kPi);
  return angle_radians - two_pi * floor((angle_radians + T(kPi)) / two_pi);
}

/// Compass bearing (clockwise from north, radians) -> map angle (counter-
/// clockwise from east, radians), wrapped to [-pi, pi).
template <typename T>
T BearingToMapAngle(const T& bearing_radians) {
  return NormalizeAngle(T(kPi / 2.0) - bearing_radians);
}

/// Map angle -> compass bearing; the inverse of BearingToMapAngle.
template <typename T>
T MapAngleToBearing(const T& yaw_radians) {
  return NormalizeAngle(T(kPi / 2.0) - yaw_radians);
}

constexpr double DegreesToRadians(double degrees) { return degrees * kPi / 180.0; }
constexpr double RadiansToDegrees(double radians) { return radians * 180.0 / kPi; }

}  // namespace iloc
