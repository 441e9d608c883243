#include "iloc/filters/range_slam.h"

#include <cmath>
#include <stdexcept>

#include "iloc/core/angles.h"
#include "iloc/filters/ekf.h"

namespace iloc {

RangeSlamEkf::RangeSlamEkf(const RangeSlamOptions& options) : options_(options) {
  // Layout: pose, [odometry scale], [range scale, range offset], landmarks.
  int next = 3;
  if (options.estimate_odometry_scale) odo_ = next++;
  if (options.estimate_range_calibration) {
    cal_ = next;
    next += 2;
  }
  if (options.estimate_rssi_offset) rssi_ = next++;
  base_ = next;
  x_ = Eigen::VectorXd::Zero(base_);
  P_ = Eigen::MatrixXd::Zero(base_, base_);
  if (odo_ >= 0) {
    x_(odo_) = 1.0;
    P_(odo_, odo_) = options.odometry_scale_sigma * options.odometry_scale_sigma;
  }
  if (rssi_ >= 0) P_(rssi_, rssi_) = options.rssi_offset_sigma_db * options.rssi_offset_sigma_db;
  if (cal_ >= 0) {
    x_(cal_) = 1.0;
    P_(cal_, cal_) = options.scale_sigma * options.scale_sigma;
    P_(cal_ + 1, cal_ + 1) = options.offset_sigma_m * options.offset_sigma_m;
  }
}

double RangeSlamEkf::odometry_scale() const { return odo_ >= 0 ? x_(odo_) : 1.0; }

Eigen::Vector2d RangeSlamEkf::range_calibration() const {
  return cal_ >= 0 ? Eigen::Vector2d(x_(cal_), x_(cal_ + 1)) : Eigen::Vector2d(1.0, 0.0);
}

void RangeSlamEkf::SetPose(const Eigen::Vector3d& pose, const Eigen::Matrix3d& covariance) {
  x_.head<3>() = pose;
  P_.topLeftCorner<3, 3>() = covariance;
  P_.topRightCorner(3, P_.cols() - 3).setZero();
  P_.bottomLeftCorner(P_.rows() - 3, 3).setZero();
}

void RangeSlamEkf::LoadMap(const SlamMap& map) {
  const int n = static_cast<int>(map.landmarks.size());
  if (map.covariance.rows() != 2 * n || map.covariance.cols() != 2 * n) {
    throw std::invalid_argument("SlamMap: covariance must be 2N x 2N for N landmarks");
  }
  for (int i = 0; i < n; ++i) {
    const MapLandmark& l = map.landmarks[i];
    if (index_.count(l.id)) throw std::invalid_argument("SlamMap: landmark '" + l.id + "' twice");
  }
  const int old = static_cast<int>(x_.size());
  x_.conservativeResize(old + 2 * n);
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(old + 2 * n, old + 2 * n);
  P.topLeftCorner(old, old) = P_;
  P.bottomRightCorner(2 * n, 2 * n) = map.covariance;
  P_ = P;
  for (int i = 0; i < n; ++i) {
    x_.segment<2>(old + 2 * i) = map.landmarks[i].xy_m;
    index_[map.landmarks[i].id] = static_cast<int>(ids_.size());
    ids_.push_back(map.landmarks[i].id);
    pending_.erase(map.landmarks[i].id);
  }
}

void RangeSlamEkf::PredictMotion(double d_measured, double dtheta, bool turn_first) {
  const double k = odometry_scale();
  const double d = k * d_measured;
  const double theta0 = x_(2);
  const double heading = turn_first ? theta0 + dtheta : theta0;
  const double c = std::cos(heading), s = std::sin(heading);
  x_(0) += d * c;
  x_(1) += d * s;
  x_(2) = NormalizeAngle(theta0 + dtheta);
  // Jacobians w.r.t. the state (A, eq. 3.3.18, plus the odometry scale) and
  // the controls (d, dtheta). Only the pose rows change.
  const int n = static_cast<int>(x_.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(3, n);
  A(0, 2) = -d * s;
  A(1, 2) = d * c;
  if (odo_ >= 0) {
    A(0, odo_) = d_measured * c;
    A(1, odo_) = d_measured * s;
  }
  Eigen::Matrix<double, 3, 2> W;
  W << k * c, turn_first ? -d * s : 0.0, k * s, turn_first ? d * c : 0.0, 0, 1;
  const double sd = options_.distance_sigma_m + options_.distance_sigma_fraction * std::abs(d_measured);
  const double st = options_.heading_sigma_rad + options_.heading_sigma_per_m * std::abs(d);
  const Eigen::Matrix2d Q = Eigen::Vector2d(sd * sd, st * st).asDiagonal();
  // P = F P F^T + W Q W^T, F = I except its pose rows A.
  const Eigen::MatrixXd AP = A * P_;                 // 3 x n
  const Eigen::Matrix3d APAt = AP * A.transpose();   // 3 x 3
  P_.topRows(3) = AP;
  P_.leftCols(3) = AP.transpose();
  P_.topLeftCorner<3, 3>() = APAt + W * Q * W.transpose();
}

void RangeSlamEkf::Predict(double d, double dtheta) { PredictMotion(d, dtheta, false); }
void RangeSlamEkf::PredictTurnThenMove(double d, double dtheta) { PredictMotion(d, dtheta, true); }

void RangeSlamEkf::Augment(const std::string& id, const Eigen::Vector2d& xy,
                           const Eigen::Matrix2d& cov) {
  // The landmark was placed relative to poses the filter has correlated
  // with the current one: approximate m = p_now + delta, delta ~ N(., cov)
  // independent, so P_mm = P_pp + cov and P_m* = P_p* (the pose's rows).
  const int n = static_cast<int>(x_.size());
  x_.conservativeResize(n + 2);
  x_.segment<2>(n) = xy;
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n + 2, n + 2);
  P.topLeftCorner(n, n) = P_;
  P.block(n, 0, 2, n) = P_.topRows(2);
  P.block(0, n, n, 2) = P_.leftCols(2);
  P.block<2, 2>(n, n) = P_.topLeftCorner<2, 2>() + cov;
  P_ = P;
  index_[id] = static_cast<int>(ids_.size());
  ids_.push_back(id);
}

void RangeSlamEkf::BufferForInit(const std::string& id, double range_m, double sigma_m) {
  auto& buffer = pending_[id];
  const Eigen::Vector2d p = x_.head<2>();
  const double pose_sigma = std::sqrt(std::max(0.0, P_.topLeftCorner<2, 2>().trace() / 2));
  if (!buffer.empty() && (buffer.back().from_xy_m - p).norm() < options_.buffer_spacing_m) return;
  buffer.push_back({p, range_m, std::hypot(sigma_m, pose_sigma)});
  if (buffer.size() > options_.max_buffer) buffer.erase(buffer.begin());
  const LandmarkInitResult init = InitializeLandmark(buffer, options_.init);
  if (init.ok) {
    Augment(id, init.xy_m, init.covariance_m2);
    pending_.erase(id);
  }
}

bool RangeSlamEkf::CorrectScalar(const Eigen::MatrixXd& H, double innovation, double sigma) {
  Eigen::VectorXd y(1);
  y(0) = innovation;
  Eigen::MatrixXd R(1, 1);
  R(0, 0) = sigma * sigma;
  const double d2 = EkfCorrect(y, H, R, options_.gate, &x_, &P_);
  x_(2) = NormalizeAngle(x_(2));
  if (options_.gate > 0 && d2 > options_.gate) {
    ++gated_;
    return false;
  }
  ++corrections_;
  return true;
}

bool RangeSlamEkf::CorrectRssi(const std::string& id, double rssi_dbm, double sigma_db,
                               double a_dbm, double gamma) {
  auto it = index_.find(id);
  const double offset = rssi_offset_db();
  if (it == index_.end()) {
    const double d = std::pow(10.0, (a_dbm + offset - rssi_dbm) / (10.0 * gamma));
    BufferForInit(id, d, std::max(0.5, d * std::log(10.0) * sigma_db / (10.0 * gamma)));
    return false;
  }
  const int j = base_ + 2 * it->second;
  const Eigen::Vector2d delta = x_.segment<2>(j) - x_.head<2>();
  const double d = std::max(delta.norm(), 0.5);
  // d h / d m = -10 gamma / (ln 10 d^2) (m - p); the pose takes the opposite.
  const double g = -10.0 * gamma / (std::log(10.0) * d * d);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(1, x_.size());
  H(0, 0) = -g * delta.x();
  H(0, 1) = -g * delta.y();
  H(0, j) = g * delta.x();
  H(0, j + 1) = g * delta.y();
  if (rssi_ >= 0) H(0, rssi_) = 1.0;
  return CorrectScalar(H, rssi_dbm - (a_dbm + offset - 10.0 * gamma * std::log10(d)), sigma_db);
}

bool RangeSlamEkf::CorrectRange(const std::string& id, double range_m, double sigma_m) {
  auto it = index_.find(id);
  if (it == index_.end()) {
    const Eigen::Vector2d cal = range_calibration();
    BufferForInit(id, (range_m - cal(1)) / cal(0), sigma_m);
    return false;
  }
  const int j = base_ + 2 * it->second;
  const Eigen::Vector2d delta = x_.segment<2>(j) - x_.head<2>();
  const double h = std::max(delta.norm(), 1e-3);
  const Eigen::Vector2d cal = range_calibration();
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(1, x_.size());
  H(0, 0) = -cal(0) * delta.x() / h;  // eq. 3.3.19, times the scale
  H(0, 1) = -cal(0) * delta.y() / h;
  H(0, j) = cal(0) * delta.x() / h;
  H(0, j + 1) = cal(0) * delta.y() / h;
  if (cal_ >= 0) {
    H(0, cal_) = h;
    H(0, cal_ + 1) = 1.0;
  }
  return CorrectScalar(H, range_m - (cal(0) * h + cal(1)), sigma_m);
}

bool RangeSlamEkf::Landmark(const std::string& id, Eigen::Vector2d* xy, Eigen::Matrix2d* cov) const {
  auto it = index_.find(id);
  if (it == index_.end()) return false;
  const int j = base_ + 2 * it->second;
  *xy = x_.segment<2>(j);
  if (cov != nullptr) *cov = P_.block<2, 2>(j, j);
  return true;
}

SlamMap RangeSlamEkf::Map() const {
  SlamMap map;
  const int n = static_cast<int>(ids_.size());
  for (int i = 0; i < n; ++i) map.landmarks.push_back({ids_[i], x_.segment<2>(base_ + 2 * i)});
  map.covariance = P_.bottomRightCorner(2 * n, 2 * n);
  return map;
}

}  // namespace iloc
