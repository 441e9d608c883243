#pragma once
/// The log-distance path-loss model (SPEC §3, thesis eq. 2.3.1), one
/// templated implementation shared by the EKF (double) and the Ceres
/// factors (Jet).
///
/// Thesis form:   P_r = P_t + K - 10 gamma log10(d / d0) + psi,
///                K = -20 log10(4 pi d0 / lambda) (dB), lambda = c / f.
/// Reference form: P_r = A - 10 gamma log10(d / 1 m) + psi, with
///                A = P_t + K + 10 gamma log10(d0 / 1 m),
/// so the model has two free numbers per AP: A (dBm at 1 m) and gamma.
/// psi ~ N(0, sigma_db^2). Distances are floored at `kMinDistanceM` so that
/// log10(0) (and sqrt(0) in a factor) never happens.

#include <cmath>

#include "iloc/core/path_loss_params.h"

namespace iloc {

constexpr double kMinDistanceM = 0.1;
constexpr double kSpeedOfLightMps = 299792458.0;

/// Thesis-form parameters.
struct ThesisPathLoss {
  double pt_dbm = -46.0;  ///< P_t
  double d0_m = 30.0;     ///< reference distance
  double gamma = 5.2;
  double freq_mhz = 2437;  ///< for lambda in K
};

/// K (dB) of the thesis form.
inline double ThesisK(double d0_m, double freq_mhz) {
  const double lambda_m = kSpeedOfLightMps / (freq_mhz * 1e6);
  return -20.0 * std::log10(4.0 * 3.14159265358979323846 * d0_m / lambda_m);
}

inline PathLossParams ToReference(const ThesisPathLoss& t) {
  return {t.pt_dbm + ThesisK(t.d0_m, t.freq_mhz) + 10.0 * t.gamma * std::log10(t.d0_m), t.gamma};
}

/// The thesis form with a chosen d0 and frequency that equals `p`.
inline ThesisPathLoss ToThesis(const PathLossParams& p, double d0_m, double freq_mhz) {
  ThesisPathLoss t;
  t.d0_m = d0_m;
  t.freq_mhz = freq_mhz;
  t.gamma = p.gamma;
  t.pt_dbm = p.a_dbm - ThesisK(d0_m, freq_mhz) - 10.0 * p.gamma * std::log10(d0_m);
  return t;
}

/// Forward model: distance (m) -> RSSI (dBm). Templated for Ceres Jets.
template <typename T>
T PredictRssiDbm(const T& distance_m, const T& a_dbm, const T& gamma) {
  using std::log10;
  const T d = distance_m < T(kMinDistanceM) ? T(kMinDistanceM) : distance_m;
  return a_dbm - T(10.0) * gamma * log10(d);
}

/// Inverse model: RSSI (dBm) -> distance (m).
inline double DistanceFromRssiM(double rssi_dbm, const PathLossParams& p) {
  return std::pow(10.0, (p.a_dbm - rssi_dbm) / (10.0 * p.gamma));
}

/// 1-sigma of that distance for RSSI noise sigma_db (first order:
/// d ln(10) sigma / (10 gamma)).
inline double DistanceSigmaM(double rssi_dbm, const PathLossParams& p, double sigma_db) {
  return DistanceFromRssiM(rssi_dbm, p) * std::log(10.0) * sigma_db / (10.0 * p.gamma);
}

}  // namespace iloc
