#pragma once
/// The two numbers of the log-distance path-loss model in its reference
/// form (radio/path_loss.h has the model itself): a map's landmark carries
/// them, so they are a core type and the map does not depend on the radio
/// module.

namespace iloc {

/// Reference-form parameters: P_r = a_dbm - 10 gamma log10(d / 1 m).
struct PathLossParams {
  double a_dbm = -40.0;  ///< RSSI at 1 m (dBm)
  double gamma = 3.0;    ///< path-loss exponent (2-6 indoors)
};

}  // namespace iloc
