#include <cmath>

#include "iloc/core/landmark_map.h"
#include "iloc/filters/range_slam.h"

namespace iloc {

SlamMap ToSlamMap(const LandmarkMap& map) {
  SlamMap slam;
  const Eigen::Index n = static_cast<Eigen::Index>(map.aps.size());
  for (const MapAp& ap : map.aps) {
    MapLandmark l{ap.id, ap.xy_m};
    l.readings = ap.readings;
    if (map.kind == MeasurementKind::kRssi) {
      l.a_dbm = ap.path_loss.a_dbm;
      if (std::isfinite(ap.a_sigma_db)) l.a_variance_db2 = ap.a_sigma_db * ap.a_sigma_db;
    }
    slam.landmarks.push_back(l);
  }
  if (map.joint_covariance_m2.rows() == 2 * n) {
    slam.covariance = map.joint_covariance_m2;
  } else {
    slam.covariance = Eigen::MatrixXd::Zero(2 * n, 2 * n);
    for (Eigen::Index i = 0; i < n; ++i) {
      slam.covariance.block<2, 2>(2 * i, 2 * i) = map.aps[i].covariance_m2;
    }
  }
  return slam;
}

LandmarkMap FromSlamMap(const SlamMap& slam, const std::string& frame, MeasurementKind kind) {
  LandmarkMap map;
  map.frame = frame;
  map.kind = kind;
  for (std::size_t i = 0; i < slam.landmarks.size(); ++i) {
    MapAp ap;
    ap.id = slam.landmarks[i].id;
    ap.xy_m = slam.landmarks[i].xy_m;
    ap.covariance_m2 = slam.covariance.block<2, 2>(2 * i, 2 * i);
    ap.readings = slam.landmarks[i].readings;
    if (std::isfinite(slam.landmarks[i].a_dbm)) ap.path_loss.a_dbm = slam.landmarks[i].a_dbm;
    if (std::isfinite(slam.landmarks[i].a_variance_db2) && slam.landmarks[i].a_variance_db2 > 0) {
      ap.a_sigma_db = std::sqrt(slam.landmarks[i].a_variance_db2);
    }
    map.aps.push_back(ap);
  }
  map.joint_covariance_m2 = slam.covariance;
  return map;
}

}  // namespace iloc
