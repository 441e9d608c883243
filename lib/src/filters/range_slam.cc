#include "iloc/filters/range_slam.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "iloc/core/angles.h"
#include "iloc/filters/ekf.h"

namespace iloc {

// Wilson and Hilferty's cube-root normal approximation; the normal quantile
// by bisection on erfc.
double ChiSquareQuantile(int k, double level) {
  if (k < 1 || !(level > 0 && level < 1)) {
    throw std::invalid_argument("ChiSquareQuantile: needs k >= 1 and a level in (0, 1)");
  }
  double lo = -10, hi = 10;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < level ? lo : hi) = mid;
  }
  const double z = 0.5 * (lo + hi), c = 2.0 / (9.0 * k);
  const double root = 1.0 - c + z * std::sqrt(c);
  return k * root * root * root;
}

bool RangeSlamOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "RangeSlamOptions: " + what;
    return false;
  };
  auto nonneg = [](double v) { return v >= 0 && std::isfinite(v); };
  auto positive = [](double v) { return v > 0 && std::isfinite(v); };
  if (!nonneg(distance_sigma_m) || !nonneg(distance_sigma_fraction) || !nonneg(heading_sigma_rad) ||
      !nonneg(heading_sigma_per_m)) {
    return fail("the odometry sigmas must be finite and >= 0");
  }
  if (!nonneg(heading_error_sigma_rad) || !positive(heading_error_length_m) ||
      !nonneg(heading_bias_sigma_rad)) {
    return fail(
        "heading_error_sigma_rad and heading_bias_sigma_rad must be finite and >= 0, "
        "heading_error_length_m > 0");
  }
  if (!nonneg(gate)) return fail("gate: must be finite and >= 0 (0: no gate)");
  if (rssi_iterations < 1 || rssi_iterations > 100) {
    return fail("rssi_iterations: must be in [1, 100]");
  }
  if (max_buffer < 1) return fail("max_buffer: must be at least 1");
  if (landmark_check_window < 0 || landmark_check_window > 10000) {
    return fail("landmark_check_window: must be in [0, 10000] (0: no check)");
  }
  if (!(landmark_check_level > 0.5 && landmark_check_level < 1)) {
    return fail("landmark_check_level: must be in (0.5, 1)");
  }
  if (max_landmark_resets < 0) return fail("max_landmark_resets: must be >= 0");
  if (!nonneg(buffer_spacing_m)) return fail("buffer_spacing_m: must be finite and >= 0");
  if (odometry_scale_consider && !estimate_odometry_scale) {
    return fail("odometry_scale_consider needs estimate_odometry_scale (a scale in the state)");
  }
  if (!positive(odometry_scale_sigma) || !positive(rssi_offset_sigma_db) ||
      !positive(scale_sigma) || !positive(offset_sigma_m) || !positive(landmark_power_sigma_db) ||
      !positive(map_power_sigma_db)) {
    return fail("the prior sigmas must be positive");
  }
  if (!(loaded_max_sigma_fraction > 0) && !std::isnan(loaded_max_sigma_fraction)) {
    return fail("loaded_max_sigma_fraction: must be > 0 (NaN: init's; infinity: no test)");
  }
  std::string inner;
  if (!init.IsValid(&inner)) return fail("init: " + inner);
  return true;
}

RangeSlamEkf::RangeSlamEkf(const RangeSlamOptions& options) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  // Layout: pose, [odometry scale], [heading bias], [range scale, range
  // offset], [RSSI offset], landmarks.
  int next = 3;
  if (options.estimate_odometry_scale) odo_ = next++;
  if (options.odometry_scale_consider) consider_ = odo_;
  if (options.heading_bias_sigma_rad > 0) hb_ = next++;
  if (options.estimate_range_calibration) {
    cal_ = next;
    next += 2;
  }
  if (options.estimate_rssi_offset) rssi_ = next++;
  base_ = next;
  if (options.landmark_check_window > 0) {
    check_quantile_ =
        ChiSquareQuantile(options.landmark_check_window, options.landmark_check_level);
  }
  x_ = Eigen::VectorXd::Zero(base_);
  P_ = Eigen::MatrixXd::Zero(base_, base_);
  if (odo_ >= 0) {
    x_(odo_) = 1.0;
    P_(odo_, odo_) = options.odometry_scale_sigma * options.odometry_scale_sigma;
  }
  if (hb_ >= 0) P_(hb_, hb_) = options.heading_bias_sigma_rad * options.heading_bias_sigma_rad;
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
  measured_yaw_ = pose(2);
  if (hb_ >= 0) {
    // theta = yaw - c - g: the heading moves with -c, whatever c knows.
    const int n = static_cast<int>(x_.size());
    measured_yaw_ = NormalizeAngle(pose(2) + x_(hb_));
    for (int j = 3; j < n; ++j) P_(2, j) = P_(j, 2) = -P_(hb_, j);
    P_(2, 2) = covariance(2, 2) + P_(hb_, hb_);
  }
}

void RangeSlamEkf::LoadMap(const SlamMap& map) {
  const int n = static_cast<int>(map.landmarks.size());
  if (map.covariance.rows() != 2 * n || map.covariance.cols() != 2 * n) {
    throw std::invalid_argument("SlamMap: covariance must be 2N x 2N for N landmarks");
  }
  for (int i = 0; i < n; ++i) {
    const MapLandmark& l = map.landmarks[i];
    if (index_.count(l.id)) throw std::invalid_argument("SlamMap: landmark '" + l.id + "' twice");
    if (options_.estimate_landmark_power && !std::isfinite(l.a_dbm)) {
      throw std::invalid_argument("SlamMap: landmark '" + l.id +
                                  "' has no RSSI at 1 m (a_dbm), which the filter estimates");
    }
  }
  const int L = Stride();
  const int old = static_cast<int>(x_.size());
  x_.conservativeResize(old + L * n);
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(old + L * n, old + L * n);
  P.topLeftCorner(old, old) = P_;
  for (int i = 0; i < n; ++i) {
    const MapLandmark& l = map.landmarks[i];
    const int j = old + L * i;
    x_.segment<2>(j) = l.xy_m;
    for (int k = 0; k < n; ++k)
      P.block<2, 2>(j, old + L * k) = map.covariance.block<2, 2>(2 * i, 2 * k);
    if (L == 3) {
      x_(j + 2) = l.a_dbm;
      P(j + 2, j + 2) = std::isfinite(l.a_variance_db2) && l.a_variance_db2 > 0
                            ? l.a_variance_db2
                            : options_.map_power_sigma_db * options_.map_power_sigma_db;
    }
  }
  P_ = P;
  for (int i = 0; i < n; ++i) {
    index_[map.landmarks[i].id] = static_cast<int>(ids_.size());
    ids_.push_back(map.landmarks[i].id);
    has_power_.push_back(L == 3);
    tested_.push_back(map.landmarks[i].placed_by_filter);
    by_filter_.push_back(map.landmarks[i].placed_by_filter);
    readings_.push_back(map.landmarks[i].readings);
    nis_.emplace_back();
    pending_.erase(map.landmarks[i].id);
    pending_rssi_.erase(map.landmarks[i].id);
  }
}

void RangeSlamEkf::PredictMotion(double d_measured, double dtheta, bool turn_first, double phi,
                                 double extra_heading_var, bool absolute_heading) {
  const double k = odometry_scale();
  const double d = k * d_measured;
  const double theta0 = x_(2);
  const double heading = turn_first ? theta0 + dtheta : theta0;
  const double c = std::cos(heading), s = std::sin(heading);
  x_(0) += d * c;
  x_(1) += d * s;
  x_(2) = NormalizeAngle(theta0 + dtheta);
  // Jacobians w.r.t. the state (A, eq. 3.3.18, plus the odometry scale) and
  // the controls (d, dtheta). Only the pose rows change. With phi < 1 the
  // turn dtheta holds -(1 - phi) theta0 (PredictStep), so d theta' / d
  // theta0 = phi, and the move's heading with it.
  const int n = static_cast<int>(x_.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(3, n);
  const double move_phi = turn_first ? phi : 1.0;
  A(0, 2) = -d * s * move_phi;
  A(1, 2) = d * c * move_phi;
  A(2, 2) = phi;
  // PredictStep with the bias c: d theta' / d c = -(1 - phi).
  if (hb_ >= 0 && absolute_heading) {
    A(2, hb_) = -(1 - phi);
    A(0, hb_) = d * s * (1 - phi);
    A(1, hb_) = -d * c * (1 - phi);
  }
  if (odo_ >= 0) {
    A(0, odo_) = d_measured * c;
    A(1, odo_) = d_measured * s;
  }
  Eigen::Matrix<double, 3, 2> W;
  W << k * c, turn_first ? -d * s : 0.0, k * s, turn_first ? d * c : 0.0, 0, 1;
  const double sd =
      options_.distance_sigma_m + options_.distance_sigma_fraction * std::abs(d_measured);
  const double st = options_.heading_sigma_rad + options_.heading_sigma_per_m * std::abs(d);
  // With the bias in the state (PredictStep), the increments' random walk
  // is the bias's: it wanders, and the heading with it, undecayed.
  const bool walk_bias = hb_ >= 0 && absolute_heading;
  const Eigen::Matrix2d Q =
      Eigen::Vector2d(sd * sd, (walk_bias ? 0.0 : st * st) + extra_heading_var).asDiagonal();
  // P = F P F^T + W Q W^T, F = I except its pose rows A.
  const Eigen::MatrixXd AP = A * P_;                // 3 x n
  const Eigen::Matrix3d APAt = AP * A.transpose();  // 3 x 3
  P_.topRows(3) = AP;
  P_.leftCols(3) = AP.transpose();
  P_.topLeftCorner<3, 3>() = APAt + W * Q * W.transpose();
  if (walk_bias) {
    // c' = c + w: theta' = ... - c' moves by -w, the position with it.
    const Eigen::Vector3d g(d * s, -d * c, -1.0);
    const double q = st * st;
    P_.topLeftCorner<3, 3>() += q * g * g.transpose();
    P_.block<3, 1>(0, hb_) += q * g;
    P_.block<1, 3>(hb_, 0) += q * g.transpose();
    P_(hb_, hb_) += q;
  }
}

void RangeSlamEkf::Predict(double d, double dtheta) { PredictMotion(d, dtheta, false); }
void RangeSlamEkf::PredictTurnThenMove(double d, double dtheta) { PredictMotion(d, dtheta, true); }

void RangeSlamEkf::PredictStep(double d, double measured_yaw) {
  const double before = measured_yaw_;
  measured_yaw_ = measured_yaw;
  const double sigma = options_.heading_error_sigma_rad;
  if (!(sigma > 0)) {
    PredictMotion(d, NormalizeAngle(measured_yaw - before), true, 1.0, 0.0, true);
    return;
  }
  // theta' = yaw + phi (theta - yaw_before): the error theta - yaw decays.
  const double phi = std::exp(-std::abs(odometry_scale() * d) / options_.heading_error_length_m);
  const double bias = heading_bias_rad();
  const double error = NormalizeAngle(x_(2) - before + bias);
  const double turn = NormalizeAngle(measured_yaw - bias + phi * error - x_(2));
  PredictMotion(d, turn, true, phi, (1 - phi * phi) * sigma * sigma, true);
}

void RangeSlamEkf::Augment(const std::string& id, const Eigen::Vector2d& xy,
                           const Eigen::Matrix2d& cov, std::size_t readings) {
  Eigen::Vector3d mean(xy.x(), xy.y(), 0.0);
  Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
  c.topLeftCorner<2, 2>() = cov;
  c(2, 2) = 1.0;  // a power nobody reads (range corrections)
  AppendLandmark(id, mean.head(Stride()), c.topLeftCorner(Stride(), Stride()), readings);
}

void RangeSlamEkf::AppendLandmark(const std::string& id, const Eigen::VectorXd& mean,
                                  const Eigen::MatrixXd& cov, std::size_t readings) {
  // The landmark was placed relative to poses the filter has correlated
  // with the current one: approximate m = p_now + delta, delta ~ N(., cov)
  // independent, so P_mm = P_pp + cov and P_m* = P_p* (the pose's rows).
  // A power (third element) is a property of the AP: no pose correlation.
  const int n = static_cast<int>(x_.size());
  const int L = Stride();
  x_.conservativeResize(n + L);
  x_.segment(n, L) = mean;
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n + L, n + L);
  P.topLeftCorner(n, n) = P_;
  P.block(n, 0, 2, n) = P_.topRows(2);
  P.block(0, n, n, 2) = P_.leftCols(2);
  P.block(n, n, L, L) = cov;
  P.block<2, 2>(n, n) += P_.topLeftCorner<2, 2>();
  P_ = P;
  index_[id] = static_cast<int>(ids_.size());
  ids_.push_back(id);
  has_power_.push_back(false);
  tested_.push_back(false);
  by_filter_.push_back(true);
  readings_.push_back(readings);
  nis_.emplace_back();
  ++placed_;
  placed_ids_.insert(id);
}

void RangeSlamEkf::RemoveLandmark(int landmark) {
  const int j = Index(landmark), L = Stride();
  const int n = static_cast<int>(x_.size()), tail = n - j - L;
  Eigen::VectorXd x(n - L);
  x << x_.head(j), x_.tail(tail);
  Eigen::MatrixXd P(n - L, n - L);
  P.topLeftCorner(j, j) = P_.topLeftCorner(j, j);
  P.topRightCorner(j, tail) = P_.topRightCorner(j, tail);
  P.bottomLeftCorner(tail, j) = P_.bottomLeftCorner(tail, j);
  P.bottomRightCorner(tail, tail) = P_.bottomRightCorner(tail, tail);
  x_ = std::move(x);
  P_ = std::move(P);
  ids_.erase(ids_.begin() + landmark);
  has_power_.erase(has_power_.begin() + landmark);
  tested_.erase(tested_.begin() + landmark);
  by_filter_.erase(by_filter_.begin() + landmark);
  readings_.erase(readings_.begin() + landmark);
  nis_.erase(nis_.begin() + landmark);
  index_.clear();
  for (std::size_t i = 0; i < ids_.size(); ++i) index_[ids_[i]] = static_cast<int>(i);
}

bool RangeSlamEkf::CheckLandmark(int landmark, double nis) {
  const int window = options_.landmark_check_window;
  if (window <= 0) return false;
  std::vector<double>& recent = nis_[landmark];
  recent.push_back(nis);
  if (static_cast<int>(recent.size()) > window) recent.erase(recent.begin());
  if (static_cast<int>(recent.size()) < window) return false;
  double sum = 0;
  for (double v : recent) sum += v;
  if (!(sum > check_quantile_)) return false;
  const std::string id = ids_[landmark];
  RemoveLandmark(landmark);
  ++resets_;
  if (++resets_of_[id] > options_.max_landmark_resets) dropped_.insert(id);
  return true;
}

bool RangeSlamEkf::Defers(const std::string& id) const {
  const auto it = index_.find(id);
  return it != index_.end() && TooUncertainForItsDistance(it->second);
}

bool RangeSlamEkf::TooUncertainForItsDistance(int landmark) const {
  const double fraction = std::isnan(options_.loaded_max_sigma_fraction)
                              ? options_.init.max_sigma_fraction
                              : options_.loaded_max_sigma_fraction;
  if (!options_.estimate_landmark_power || !tested_[landmark] || !std::isfinite(fraction)) {
    return false;
  }
  const int j = Index(landmark);
  // Cov(m - p) = P_mm + P_pp - P_mp - P_pm.
  const Eigen::Matrix2d relative =
      P_.block<2, 2>(j, j) + P_.topLeftCorner<2, 2>() - P_.block<2, 2>(j, 0) - P_.block<2, 2>(0, j);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(relative);
  const double sigma = std::sqrt(std::max(0.0, eig.eigenvalues()(1)));
  const double distance = (x_.segment<2>(j) - x_.head<2>()).norm();
  return sigma > fraction * std::max(1.0, distance);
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
    Augment(id, init.xy_m, init.covariance_m2, buffer.size());
    pending_.erase(id);
  }
}

void RangeSlamEkf::BufferRssiForInit(const std::string& id, double rssi_dbm, double sigma_db,
                                     double a_dbm, double gamma) {
  auto& buffer = pending_rssi_[id];
  const Eigen::Vector2d p = x_.head<2>();
  if (!buffer.empty() && (buffer.back().from_xy_m - p).norm() < options_.buffer_spacing_m) return;
  // The pose's uncertainty in dB at the distance the prior power suggests.
  const double pose_sigma = std::sqrt(std::max(0.0, P_.topLeftCorner<2, 2>().trace() / 2));
  const double d = std::max(1.0, std::pow(10.0, (a_dbm - rssi_dbm) / (10.0 * gamma)));
  const double pose_db = 10.0 * gamma / std::log(10.0) * pose_sigma / d;
  buffer.push_back({p, rssi_dbm, std::hypot(sigma_db, pose_db)});
  if (buffer.size() > options_.max_buffer) buffer.erase(buffer.begin());
  const RssiInitResult init =
      InitializeLandmarkRssi(buffer, gamma, a_dbm, options_.landmark_power_sigma_db, options_.init);
  if (init.ok) {
    AppendLandmark(id, Eigen::Vector3d(init.xy_m.x(), init.xy_m.y(), init.a_dbm), init.covariance,
                   buffer.size());
    has_power_.back() = true;
    // A was fitted to rssi - offset (the estimate now), yet it gets no
    // covariance with the offset: the offset stays a power shared by every
    // landmark, around which each has its own (A_i = a_i + offset). Giving A
    // the offset's row with the sign flipped (its error is the fit's minus
    // the offset's) is exact for free, unrelated powers, and was tried: it
    // made the corridor's multi-user mark error 5.92 m against 3.32 m and
    // the venue's 8.95 m against 7.91 m (docs/filters.md).
    pending_rssi_.erase(id);
  }
}

double RangeSlamEkf::PredictedVariance(const Eigen::MatrixXd& H) const {
  std::vector<int> nz;
  for (int c = 0; c < H.cols(); ++c) {
    if (H(0, c) != 0) nz.push_back(c);
  }
  double s2 = 0;
  for (int a : nz) {
    for (int b : nz) s2 += H(0, a) * P_(a, b) * H(0, b);
  }
  return s2;
}

bool RangeSlamEkf::CorrectScalar(int landmark, const Eigen::MatrixXd& H, double innovation,
                                 double sigma) {
  if (options_.landmark_check_window > 0 &&
      CheckLandmark(landmark, innovation * innovation / (PredictedVariance(H) + sigma * sigma))) {
    return false;
  }
  Eigen::VectorXd y(1);
  y(0) = innovation;
  Eigen::MatrixXd R(1, 1);
  R(0, 0) = sigma * sigma;
  Eigen::MatrixXd hph;
  const double d2 = EkfCorrect(y, H, R, options_.gate, &x_, &P_, consider_, &hph);
  x_(2) = NormalizeAngle(x_(2));
  if (options_.gate > 0 && d2 > options_.gate) {
    ++gated_;
    return false;
  }
  nis_sum_ += innovation * innovation / (hph(0, 0) + nis_share_ * sigma * sigma);
  ++nis_readings_;
  ++corrections_;
  ++readings_[landmark];
  return true;
}

double RangeSlamEkf::LineariseRssi(int landmark, double a_dbm, double gamma,
                                   const Eigen::VectorXd& x, Eigen::MatrixXd* H) const {
  // h(x) = A + offset - 10 gamma log10 |m - p| and its Jacobian at x.
  const bool power = options_.estimate_landmark_power;
  const int j = Index(landmark);
  const double a = power ? x(j + 2) : a_dbm;
  const Eigen::Vector2d delta = x.segment<2>(j) - x.head<2>();
  const double d = std::max(delta.norm(), 0.5);
  // d h / d m = -10 gamma / (ln 10 d^2) (m - p); the pose takes the opposite.
  const double g = -10.0 * gamma / (std::log(10.0) * d * d);
  H->setZero(1, x.size());
  (*H)(0, 0) = -g * delta.x();
  (*H)(0, 1) = -g * delta.y();
  (*H)(0, j) = g * delta.x();
  (*H)(0, j + 1) = g * delta.y();
  if (power) (*H)(0, j + 2) = 1.0;
  if (rssi_ >= 0) (*H)(0, rssi_) = 1.0;
  return a + (rssi_ >= 0 ? x(rssi_) : 0.0) - 10.0 * gamma * std::log10(d);
}

bool RangeSlamEkf::CorrectRssi(const std::string& id, double rssi_dbm, double sigma_db,
                               double a_dbm, double gamma) {
  if (dropped_.count(id)) return false;
  auto it = index_.find(id);
  const double offset = rssi_offset_db();
  const bool power = options_.estimate_landmark_power;
  if (it == index_.end()) {
    if (power) {
      BufferRssiForInit(id, rssi_dbm - offset, sigma_db, a_dbm, gamma);
      return false;
    }
    const double d = std::pow(10.0, (a_dbm + offset - rssi_dbm) / (10.0 * gamma));
    BufferForInit(id, d, std::max(0.5, d * std::log(10.0) * sigma_db / (10.0 * gamma)));
    return false;
  }
  if (power && !has_power_[it->second]) {
    throw std::logic_error("RangeSlamEkf: landmark '" + id +
                           "' was placed from ranges and has no power for an RSSI correction");
  }
  if (TooUncertainForItsDistance(it->second)) {
    ++deferred_;
    return false;
  }
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(1, x_.size());
  auto linearise = [&](const Eigen::VectorXd& x) {
    return LineariseRssi(it->second, a_dbm, gamma, x, &H);
  };
  const double h0 = linearise(x_);
  if (options_.rssi_iterations <= 1) return CorrectScalar(it->second, H, rssi_dbm - h0, sigma_db);
  // Iterated EKF (Gauss-Newton on the prior and this reading): x_{i+1} =
  // x0 + K_i (z - h(x_i) - H_i (x0 - x_i)), then P from the last H and K.
  {
    const Eigen::VectorXd PHt0 = P_ * H.transpose();
    const double hph = H.row(0).dot(PHt0), y2 = (rssi_dbm - h0) * (rssi_dbm - h0);
    const double d2 = y2 / (hph + sigma_db * sigma_db);
    if (CheckLandmark(it->second, d2)) return false;
    if (options_.gate > 0 && d2 > options_.gate) {
      ++gated_;
      return false;
    }
    nis_sum_ += y2 / (hph + nis_share_ * sigma_db * sigma_db);
    ++nis_readings_;
  }
  const Eigen::VectorXd x0 = x_;
  Eigen::VectorXd xi = x_;
  for (int it = 0; it < options_.rssi_iterations; ++it) {
    const double h = it == 0 ? h0 : linearise(xi);
    Eigen::VectorXd PHt = P_ * H.row(0).transpose();
    const double S = H.row(0).dot(PHt) + sigma_db * sigma_db;
    if (consider_ >= 0) PHt(consider_) = 0;  // the gain's row (EkfCorrect)
    const double y = rssi_dbm - h - H.row(0).dot(x0 - xi);
    const Eigen::VectorXd next = x0 + PHt * (y / S);
    const double step = (next - xi).norm();
    xi = next;
    if (step < 1e-6) break;
  }
  // The covariance update at the last linearisation point, as the EKF's.
  linearise(xi);
  x_ = xi;
  Eigen::VectorXd y(1);
  y(0) = 0.0;  // the mean is already updated: only P changes
  Eigen::MatrixXd R(1, 1);
  R(0, 0) = sigma_db * sigma_db;
  EkfCorrect(y, H, R, 0.0, &x_, &P_, consider_);
  x_(2) = NormalizeAngle(x_(2));
  ++corrections_;
  ++readings_[index_.at(id)];
  return true;
}

bool RangeSlamEkf::CorrectRange(const std::string& id, double range_m, double sigma_m) {
  if (dropped_.count(id)) return false;
  auto it = index_.find(id);
  if (it == index_.end()) {
    const Eigen::Vector2d cal = range_calibration();
    BufferForInit(id, (range_m - cal(1)) / cal(0), sigma_m);
    return false;
  }
  const int j = Index(it->second);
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
  return CorrectScalar(it->second, H, range_m - (cal(0) * h + cal(1)), sigma_m);
}

bool RangeSlamEkf::CorrectWalkable(const WalkableGrid& grid, double sigma_m) {
  const Eigen::Vector2d p = x_.head<2>();
  const double d = grid.DistanceAt(p);
  if (!(d > 0.5 * grid.cell_m()) || !std::isfinite(d)) return false;
  const double h = 0.5 * grid.cell_m();
  const double gx =
      (grid.DistanceAt(p + Eigen::Vector2d(h, 0)) - grid.DistanceAt(p - Eigen::Vector2d(h, 0))) /
      (2 * h);
  const double gy =
      (grid.DistanceAt(p + Eigen::Vector2d(0, h)) - grid.DistanceAt(p - Eigen::Vector2d(0, h))) /
      (2 * h);
  if (!(gx * gx + gy * gy > 1e-6)) return false;  // clamped beyond the grid: no direction
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(1, x_.size());
  H(0, 0) = gx;
  H(0, 1) = gy;
  Eigen::VectorXd y(1);
  y(0) = -d;
  Eigen::MatrixXd R(1, 1);
  R(0, 0) = sigma_m * sigma_m;
  EkfCorrect(y, H, R, 0.0, &x_, &P_, consider_);
  x_(2) = NormalizeAngle(x_(2));
  return true;
}

bool RangeSlamEkf::Landmark(const std::string& id, Eigen::Vector2d* xy,
                            Eigen::Matrix2d* cov) const {
  auto it = index_.find(id);
  if (it == index_.end()) return false;
  const int j = Index(it->second);
  *xy = x_.segment<2>(j);
  if (cov != nullptr) *cov = P_.block<2, 2>(j, j);
  return true;
}

bool RangeSlamEkf::SetPositionMarginal(const Eigen::Vector2d& mean,
                                       const Eigen::Matrix2d& covariance) {
  if (!mean.allFinite() || !covariance.allFinite()) return false;
  if (std::abs(covariance(0, 1) - covariance(1, 0)) >
      1e-9 * (std::abs(covariance(0, 0)) + std::abs(covariance(1, 1)))) {
    return false;
  }
  const Eigen::LLT<Eigen::Matrix2d> new_llt(covariance);
  const Eigen::LLT<Eigen::Matrix2d> old_llt(P_.topLeftCorner<2, 2>());
  if (new_llt.info() != Eigen::Success || old_llt.info() != Eigen::Success) return false;
  // Q = P_{:,p} P_pp^-1, the regression of the whole state on the position.
  const Eigen::MatrixXd Q = old_llt.solve(P_.leftCols<2>().transpose()).transpose();
  // A consider parameter (Schmidt-Kalman): its mean and variance stay as
  // they are, its covariances with the rest are the full update's (the
  // zeroed gain row changes only its own diagonal; EkfCorrect).
  const double consider_mean = consider_ >= 0 ? x_(consider_) : 0.0;
  const double consider_var = consider_ >= 0 ? P_(consider_, consider_) : 0.0;
  const Eigen::Vector2d shift = mean - x_.head<2>();
  // P += Q W Q^T as two symmetric rank-one terms (W = sum s_i v_i v_i^T):
  // O(n^2), and exactly symmetric (u u^T is).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> w(covariance - P_.topLeftCorner<2, 2>());
  x_ += Q * shift;
  for (int i = 0; i < 2; ++i) {
    const double s = w.eigenvalues()(i);
    if (s == 0) continue;
    const Eigen::VectorXd u = Q * (w.eigenvectors().col(i) * std::sqrt(std::abs(s)));
    if (s > 0) {
      P_.noalias() += u * u.transpose();
    } else {
      P_.noalias() -= u * u.transpose();
    }
  }
  x_.head<2>() = mean;  // exactly, whatever the rounding of Q's first rows
  P_.topLeftCorner<2, 2>() = covariance;
  if (consider_ >= 0) {
    x_(consider_) = consider_mean;
    P_(consider_, consider_) = consider_var;
  }
  x_(2) = NormalizeAngle(x_(2));
  ++corrections_;
  return true;
}

bool RangeSlamEkf::LandmarkPower(const std::string& id, double* a_dbm) const {
  auto it = index_.find(id);
  if (it == index_.end() || !options_.estimate_landmark_power || !has_power_[it->second]) {
    return false;
  }
  *a_dbm = x_(Index(it->second) + 2);
  return true;
}

SlamMap RangeSlamEkf::Map() const {
  SlamMap map;
  const int n = static_cast<int>(ids_.size());
  map.covariance = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  for (int i = 0; i < n; ++i) {
    MapLandmark l{ids_[i], x_.segment<2>(Index(i))};
    l.placed_by_filter = by_filter_[i];
    l.readings = readings_[i];
    if (options_.estimate_landmark_power && has_power_[i]) {
      l.a_dbm = x_(Index(i) + 2);
      l.a_variance_db2 = P_(Index(i) + 2, Index(i) + 2);
    }
    map.landmarks.push_back(l);
    for (int k = 0; k < n; ++k) {
      map.covariance.block<2, 2>(2 * i, 2 * k) = P_.block<2, 2>(Index(i), Index(k));
    }
  }
  return map;
}

}  // namespace iloc
