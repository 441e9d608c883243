#include "iloc/solvers/session_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <unordered_map>

#include "iloc/core/angles.h"
#include "iloc/core/wifi.h"
#include "iloc/motion/orientation.h"
#include "iloc/motion/pdr.h"
#include "iloc/radio/path_loss.h"

namespace iloc {

const char* ToString(TrackMethod method) {
  switch (method) {
    case TrackMethod::kDeadReckoning:
      return "dr";
    case TrackMethod::kEkfSlam:
      return "ekf-slam";
    case TrackMethod::kMultiUserEkf:
      return "multi-user-ekf";
    case TrackMethod::kParticle:
      return "particle";
  }
  return "?";
}

RangeSlamOptions SessionTrackerOptions::SessionFilterDefaults() {
  RangeSlamOptions o;
  o.init.min_observations = 6;
  o.init.min_spread_m = 2.0;
  // Chosen on simulator seeds 1-3 (thesis-sim and venue) among 0.1, 0.2,
  // 0.3, 0.5, 1 and none: without it landmarks were placed with sigmas of
  // 6-11 m and the EKF was worse than dead reckoning on 15 of 18 walks of
  // seeds 1-9 (docs/filters.md).
  o.init.max_sigma_fraction = 0.3;
  // A landmark is placed only where its fit's Gaussian is the readings'
  // likelihood: 0.9 of it near the fit. Chosen on the fresh venue seeds
  // 11-39 odd and thesis-sim seeds 1-3 among 0.3, 0.5, 0.7 and 0.9 (no walk
  // worse than its dead reckoning from 0.7 on, then the lowest mean ratio
  // of the EKF's mark error to the dead reckoning's; docs/filters.md).
  o.init.min_likelihood_share = 0.9;
  // The measured heading's constant bias in the state (PredictStep): 12 deg
  // was chosen on simulator seeds 1-3 among 0, 3, 6, 8, 10, 12, 15 and 20
  // (the lowest mean ratio of the EKF's mark error to the dead reckoning's
  // where they differ; every mean NEES within [0.2, 1.7] there); ILC's
  // offline heading biases spread by 7 deg on site2/F3 (docs/filters.md).
  o.heading_bias_sigma_rad = 12.0 * kPi / 180.0;
  // An earlier walk's landmark is read only where its sigma relative to
  // the pose meets init.max_sigma_fraction (NaN: init's, so that
  // --init-max-sigma-fraction none lifts both; chosen on simulator seeds
  // 1-3 and fresh venue seeds 11, 13, 15, 17 and 19 among 0.2, 0.3, 0.5, 1
  // and none; docs/filters.md).
  o.loaded_max_sigma_fraction = std::numeric_limits<double>::quiet_NaN();
  return o;
}

bool SessionTrackerOptions::UsesGrid(bool with_map) const {
  return method == TrackMethod::kMultiUserEkf && measurement == RssiMeasurement::kRssi &&
         with_map && scan_update != ScanUpdate::kReadings;
}

RangeSlamOptions SessionTrackerOptions::FilterFor(const LandmarkMap* map,
                                                  const std::string& device) const {
  RangeSlamOptions o = filter;
  const bool rssi = measurement == RssiMeasurement::kRssi;
  o.estimate_landmark_power =
      landmark_power == StateSwitch::kOn || (landmark_power == StateSwitch::kAuto && rssi);
  o.estimate_rssi_offset =
      rssi && (rssi_offset == StateSwitch::kOn ||
               (rssi_offset == StateSwitch::kAuto && o.estimate_landmark_power));
  if (o.estimate_rssi_offset && rssi_offset == StateSwitch::kAuto && map != nullptr &&
      map->device_offsets_db.count(device) > 0) {
    o.estimate_rssi_offset = false;
  }
  // The grid profiles each scan's offset: a session's one in the state would
  // never be corrected.
  if (rssi_offset == StateSwitch::kAuto && UsesGrid(map != nullptr)) o.estimate_rssi_offset = false;
  // What measures the scale: a map's landmarks (multi-user loads them;
  // ekf-slam takes only a map's path loss) or landmarks' powers not in the
  // state (their ranges are then metres). Dead reckoning has neither.
  const bool scale_measured =
      method != TrackMethod::kDeadReckoning &&
      ((method == TrackMethod::kMultiUserEkf && map != nullptr) || !o.estimate_landmark_power);
  o.estimate_odometry_scale = odometry_scale != StateSwitch::kOff;
  o.odometry_scale_consider = odometry_scale == StateSwitch::kAuto && !scale_measured;
  if (o.odometry_scale_consider) o.odometry_scale_sigma = odometry_scale_consider_sigma;
  // Held, its increments' random walk is the heading's (PredictMotion):
  // estimated as the bias's it let the early landmarks bend the walk
  // (docs/filters.md).
  if (HeldTurnSigma(map) > 0 || heading_bias == StateSwitch::kOff) o.heading_bias_sigma_rad = 0;
  return o;
}

double SessionTrackerOptions::HeldTurnSigma(const LandmarkMap* map) const {
  // What measures the turn about the first mark: a map's landmarks. An
  // earlier walk's (multi-user without a map) would measure it against
  // that walk's frame: estimated there it was worse (docs/filters.md).
  const bool turn_measured = method == TrackMethod::kMultiUserEkf && map != nullptr;
  return heading_bias == StateSwitch::kAuto && !turn_measured && method != TrackMethod::kParticle
             ? filter.heading_bias_sigma_rad
             : 0.0;
}

bool SessionTrackerOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "SessionTrackerOptions: " + what;
    return false;
  };
  auto within = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
  // The filter's noise and priors within what describes a walk (the
  // command's former flag ranges): beyond, the filter runs but its answer
  // is nonsense (infinite sigmas, no landmark ever placed).
  const struct {
    const char* name;
    double value, lo, hi;
    bool nan_is_a_choice = false;  // NaN names another field's value
  } bounded[] = {
      {"filter.distance_sigma_fraction", filter.distance_sigma_fraction, 0, 1},
      {"filter.heading_sigma_per_m", filter.heading_sigma_per_m, 0, 1},
      {"filter.heading_error_sigma_rad", filter.heading_error_sigma_rad, 0, kPi / 2},
      {"filter.heading_error_length_m", filter.heading_error_length_m, 0.1, 1000},
      {"filter.heading_bias_sigma_rad", filter.heading_bias_sigma_rad, 0, kPi / 2},
      {"filter.gate", filter.gate, 0, 1e6},
      {"filter.odometry_scale_sigma", filter.odometry_scale_sigma, 0.001, 10},
      {"odometry_scale_consider_sigma", odometry_scale_consider_sigma, 0.001, 10},
      {"filter.map_power_sigma_db", filter.map_power_sigma_db, 0.01, 100},
      {"filter.landmark_power_sigma_db", filter.landmark_power_sigma_db, 0.1, 30},
      {"filter.init.min_spread_m", filter.init.min_spread_m, 0, 1000},
      {"filter.init.ambiguity_chi2", filter.init.ambiguity_chi2, 0, 1e6},
      {"filter.init.min_likelihood_share", filter.init.min_likelihood_share, 0, 1},
      {"filter.init.max_sigma_m", filter.init.max_sigma_m, 0.01,
       std::numeric_limits<double>::infinity()},  // infinity: no limit
      {"filter.init.max_sigma_fraction", filter.init.max_sigma_fraction, 0.01,
       std::numeric_limits<double>::infinity()},
      {"filter.loaded_max_sigma_fraction", filter.loaded_max_sigma_fraction, 0.01,
       std::numeric_limits<double>::infinity(), true},  // NaN: init's
  };
  for (const auto& b : bounded) {
    if (!within(b.value, b.lo, b.hi) && !(b.nan_is_a_choice && std::isnan(b.value))) {
      // Without an upper bound, no "inf" a user might type and be refused.
      char range[96];
      if (std::isinf(b.hi)) {
        std::snprintf(range, sizeof(range), " must be at least %g", b.lo);
      } else {
        std::snprintf(range, sizeof(range), " must be within [%g, %g]", b.lo, b.hi);
      }
      return fail(std::string(b.name) + range);
    }
  }
  std::string inner;
  if (!filter.IsValid(&inner)) {
    const std::string prefix = "RangeSlamOptions: ";
    if (inner.compare(0, prefix.size(), prefix) == 0) inner = inner.substr(prefix.size());
    return fail("filter." + inner);
  }
  if (!particles.IsValid(&inner)) return fail("particles." + inner);
  if (!heading_error.IsValid(&inner)) {
    const std::string prefix = "HeadingErrorOptions: ";
    if (inner.compare(0, prefix.size(), prefix) == 0) inner = inner.substr(prefix.size());
    return fail("heading_error." + inner);
  }
  if (!within(path_loss.a_dbm, -120, 20)) return fail("path_loss.a_dbm must be within [-120, 20]");
  if (!within(path_loss.gamma, 1, 8)) return fail("path_loss.gamma must be within [1, 8]");
  if (!within(rssi_sigma_db, 0.1, 30)) return fail("rssi_sigma_db must be within [0.1, 30]");
  if (!within(min_rssi_dbm, -150, 0)) return fail("min_rssi_dbm must be within [-150, 0]");
  if (!within(init_min_rssi_dbm, -150, 0)) {
    return fail("init_min_rssi_dbm must be within [-150, 0]");
  }
  if (!(scan_weight == 0 || within(scan_weight, 1, 1000))) {
    return fail("scan_weight must be 0 (each reading alone) or within [1, 1000]");
  }
  if (!within(walkable_sigma_m, 0.01, 100)) {
    return fail("walkable_sigma_m must be within [0.01, 100]");
  }
  if (!within(ekf_walkable_sigma_m, 0.01, 100)) {
    return fail("ekf_walkable_sigma_m must be within [0.01, 100]");
  }
  if (landmark_power == StateSwitch::kOn && measurement != RssiMeasurement::kRssi) {
    return fail("landmark_power on needs the rssi measurement");
  }
  if (scan_update == ScanUpdate::kGrid && measurement != RssiMeasurement::kRssi) {
    return fail("scan_update grid needs the rssi measurement");
  }
  if (scan_update == ScanUpdate::kGrid && method == TrackMethod::kEkfSlam) {
    return fail("scan_update grid needs the multi-user-ekf method (the grid reads a map)");
  }
  if (rssi_offset == StateSwitch::kOn && measurement != RssiMeasurement::kRssi) {
    return fail("rssi_offset on needs the rssi measurement");
  }
  return true;
}

Eigen::Vector2d SessionTrack::PositionAt(TimeNs t, Eigen::Matrix2d* cov) const {
  if (cov != nullptr) *cov = Eigen::Matrix2d::Identity();
  if (t_ns.empty()) return start_xy_m;
  const auto it = std::lower_bound(t_ns.begin(), t_ns.end(), t);
  const std::size_t i = std::min<std::size_t>(it - t_ns.begin(), t_ns.size() - 1);
  if (cov != nullptr && has_covariance) *cov = covariance[i];
  if (it == t_ns.end() || *it == t) return xy_m[i];
  const bool first = it == t_ns.begin();
  const TimeNs ta = first ? start_t_ns : *std::prev(it);
  const Eigen::Vector2d a = first ? start_xy_m : xy_m[i - 1];
  if (t <= ta) return a;
  const double f = static_cast<double>(t - ta) / static_cast<double>(*it - ta);
  return a + f * (xy_m[i] - a);
}

std::vector<double> MarkErrorsM(const SessionTrack& track, const Session& s) {
  std::vector<double> errors;
  for (std::size_t i = 1; i < s.marks.size(); ++i) {
    errors.push_back((track.PositionAt(s.marks[i].t_ns, nullptr) -
                      Eigen::Vector2d(s.marks[i].x_m, s.marks[i].y_m))
                         .norm());
  }
  return errors;
}

SessionTrackTruthScore ScoreAgainstTruth(const SessionTrack& track, const SessionTruth& truth,
                                         const std::vector<TrueAp>& aps) {
  SessionTrackTruthScore out;
  double nees = 0;
  std::size_t inside = 0;
  for (const TruePose& p : truth.trajectory) {
    if (p.t_ns < track.start_t_ns) continue;
    Eigen::Matrix2d cov;
    const Eigen::Vector2d e = track.PositionAt(p.t_ns, &cov);
    out.input.est.push_back(e);
    out.input.truth.push_back({p.x_m, p.y_m});
    const Eigen::Vector2d err = e - Eigen::Vector2d(p.x_m, p.y_m);
    const double q = err.dot(cov.inverse() * err);
    nees += q;
    inside += q <= 4.0;
    ++out.poses;
  }
  if (out.poses > 0) {
    out.nees_mean = nees / out.poses;
    out.inside_2sigma_pct = 100.0 * inside / out.poses;
  }
  for (const TrueAp& ap : aps) {
    const auto it = track.landmarks.find(ap.bssid);
    if (it == track.landmarks.end()) continue;
    out.input.landmarks.push_back({it->second, {ap.x_m, ap.y_m}});
    out.landmark_errors_m.push_back((it->second - Eigen::Vector2d(ap.x_m, ap.y_m)).norm());
  }
  return out;
}

SessionTracker::SessionTracker(SessionTrackerOptions options, const LandmarkMap* map,
                               const WalkableGrid* walkable)
    : options_(std::move(options)), model_(map), walkable_(walkable) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
  if (options_.method == TrackMethod::kParticle && walkable == nullptr && map == nullptr) {
    throw std::invalid_argument("particle tracking needs a floor plan, a map or both");
  }
  if (options_.scan_update == ScanUpdate::kGrid && options_.method == TrackMethod::kMultiUserEkf &&
      map == nullptr) {
    throw std::invalid_argument("SessionTrackerOptions: scan_update grid needs a map");
  }
  if (options_.rssi_offset == StateSwitch::kOn && options_.UsesGrid(map != nullptr)) {
    throw std::invalid_argument(
        "SessionTrackerOptions: rssi_offset on needs scan_update readings (the grid update "
        "profiles each scan's offset instead)");
  }
  if (map != nullptr) {
    slam_map_ = ToSlamMap(*map);
    has_slam_map_ = true;
  }
}

namespace {

// One scan's readings of the map's landmarks (the tracker's map, not the one
// the previous session left) by their likelihood on a grid: they update the
// position at once, as the particles weigh them. The map's landmarks are
// held (read with their spread); readings of the others, placed by the
// filter in this session or an earlier one, are left to the per-reading
// corrections.
void GridScanUpdate(const WifiScan& w, const SessionTrackerOptions& o,
                    const std::unordered_map<std::string, const MapAp*>& model_aps,
                    double device_offset, RangeSlamEkf* ekf, SessionTrack* out) {
  WifiEvidence wifi;
  wifi.device_offset_db = device_offset + ekf->rssi_offset_db();
  MatcherScan ms{w.t_ns, {}};
  for (const WifiReading& r : w.readings) {
    if (!IsFreshReading(w, r) || r.rssi_dbm < o.min_rssi_dbm) continue;
    const auto ap = model_aps.find(r.bssid);
    Eigen::Vector2d xy;
    Eigen::Matrix2d cov;
    if (ap == model_aps.end() || !ekf->Landmark(r.bssid, &xy, &cov)) continue;
    const PathLossParams p = ap->second->path_loss;
    double a = p.a_dbm;
    ekf->LandmarkPower(r.bssid, &a);  // the state's, when it holds one
    ms.readings.push_back({static_cast<std::uint32_t>(wifi.aps.size()), r.rssi_dbm});
    wifi.aps.push_back({xy, std::sqrt(std::max(0.0, 0.5 * cov.trace())), a, p.gamma});
  }
  Eigen::Vector2d mean = ekf->pose().head<2>();
  Eigen::Matrix2d cov = ekf->pose_covariance().topLeftCorner<2, 2>();
  if (PositionPosteriorOnGrid(&ms, {nullptr, &wifi}, o.particles, &mean, &cov) &&
      ekf->SetPositionMarginal(mean, cov)) {
    out->readings_used +=
        std::min(ms.readings.size(), static_cast<std::size_t>(o.particles.max_scan_readings));
  }
}

// The EKF over the steps, corrected by the scans between them.
void FilterSession(const Session& s, const PdrTrajectory& pdr, const SessionTrackerOptions& o,
                   const LandmarkMap* model, const WalkableGrid* walkable, RangeSlamEkf* ekf,
                   SessionTrack* out) {
  const bool dr = o.method == TrackMethod::kDeadReckoning;
  const bool rssi_form = o.measurement == RssiMeasurement::kRssi;
  double device_offset = 0;
  std::unordered_map<std::string, const MapAp*> model_aps;  // per reading: no linear Find
  if (model != nullptr) {
    for (const MapAp& ap : model->aps) model_aps[ap.id] = &ap;
    const auto dev = model->device_offsets_db.find(s.DeviceKey());
    if (dev != model->device_offsets_db.end()) device_offset = dev->second;
  }
  const bool grid = !dr && o.UsesGrid(model != nullptr);
  std::size_t scan = 0;
  auto correct_until = [&](TimeNs t) {
    for (; scan < s.scans.size() && s.scans[scan].t_ns <= t; ++scan) {
      if (dr) continue;
      const WifiScan& w = s.scans[scan];
      // With the grid, the map's landmarks first, all at once; the rest
      // below, one by one.
      if (grid) GridScanUpdate(w, o, model_aps, device_offset, ekf, out);
      auto by_grid = [&](const WifiReading& r) {
        Eigen::Vector2d xy;
        return grid && model_aps.count(r.bssid) > 0 && ekf->Landmark(r.bssid, &xy);
      };
      // A scan's readings share errors (the phone's orientation, the body,
      // walls near the walker): together they weigh as scan_weight readings.
      double inflate = 1;
      if (o.scan_weight > 0) {
        int n = 0;
        Eigen::Vector2d known;
        for (const WifiReading& r : w.readings) {
          n += IsFreshReading(w, r) && r.rssi_dbm >= o.min_rssi_dbm &&
               ekf->Landmark(r.bssid, &known) && !by_grid(r) && !ekf->Defers(r.bssid);
        }
        inflate = std::sqrt(std::max(1.0, n / o.scan_weight));
      }
      for (const WifiReading& r : w.readings) {
        // Fresh, strong enough readings only: stale ones repeat an old spot.
        if (!IsFreshReading(w, r) || r.rssi_dbm < o.min_rssi_dbm || by_grid(r)) continue;
        // New landmarks start only from strong readings (short, sharp ranges).
        Eigen::Vector2d known;
        const bool in_state = ekf->Landmark(r.bssid, &known);
        if (r.rssi_dbm < o.init_min_rssi_dbm && !in_state) continue;
        // Only the corrections share the scan's weight: a reading buffered to
        // place a new landmark keeps its own sigma.
        const double k = in_state ? inflate : 1.0;
        ekf->set_nis_noise_share(1.0 / (k * k));  // the NIS reads the reading's own sigma
        if (rssi_form) {
          // A map from build-map carries per-AP path loss and device offsets.
          const auto ap = model_aps.find(r.bssid);
          const PathLossParams p = ap != model_aps.end() ? ap->second->path_loss : o.path_loss;
          out->readings_used += ekf->CorrectRssi(r.bssid, r.rssi_dbm - device_offset,
                                                 o.rssi_sigma_db * k, p.a_dbm, p.gamma);
          continue;
        }
        const double d = DistanceFromRssiM(r.rssi_dbm, o.path_loss);
        const double sd =
            std::max(0.5, DistanceSigmaM(r.rssi_dbm, o.path_loss, o.rssi_sigma_db)) * k;
        out->readings_used += ekf->CorrectRange(r.bssid, d, sd);
      }
    }
  };
  for (const PdrStep& step : pdr.steps) {
    correct_until(step.t_ns);
    ekf->PredictStep(step.length_m, step.yaw_radians);
    if (walkable != nullptr && !dr && grid) {
      // The plan as the particles weigh a pose, on the grid: a wall
      // truncates the Gaussian instead of pulling it by a slope.
      ParticleMapMatcherOptions po = o.particles;
      po.walkable_sigma_m = o.ekf_walkable_sigma_m;
      Eigen::Vector2d mean = ekf->pose().head<2>();
      Eigen::Matrix2d cov = ekf->pose_covariance().topLeftCorner<2, 2>();
      out->walkable_corrections +=
          PositionPosteriorOnGrid(nullptr, {walkable, nullptr}, po, &mean, &cov) &&
          ekf->SetPositionMarginal(mean, cov);
    } else if (walkable != nullptr && !dr) {
      out->walkable_corrections += ekf->CorrectWalkable(*walkable, o.ekf_walkable_sigma_m);
    }
    out->t_ns.push_back(step.t_ns);
    out->xy_m.push_back(ekf->pose().head<2>());
    out->covariance.push_back(ekf->pose_covariance().topLeftCorner<2, 2>());
  }
  correct_until(s.EndTime());
  out->has_covariance = true;
}

// Particles over the floor plan and/or the WiFi against the map: a smoother.
void MatchSession(const Session& s, const PdrTrajectory& pdr, const SessionTrackerOptions& o,
                  const LandmarkMap* model, const WalkableGrid* walkable, SessionTrack* out) {
  // The session as the refinement's particle starts read it too.
  const ParticleInput in = ParticleInputFromSession(s, pdr, o.min_rssi_dbm);
  ParticleMapMatcherOptions po = o.particles;
  if (walkable != nullptr) po.walkable_sigma_m = o.walkable_sigma_m;
  // With a map, fresh readings of the map's APs weigh the particles too.
  WifiEvidence wifi;
  if (model != nullptr) wifi = WifiEvidenceFromMap(in.scans, *model, s.DeviceKey());
  const MapMatchedPath path = MatchParticles(in.steps, in.start_t_ns, in.start_xy_m,
                                             {walkable, model != nullptr ? &wifi : nullptr}, po);
  out->particle_scans_used = path.scans_used;
  out->particle_resamples = path.resamples;
  for (std::size_t k = 1; k < path.t_ns.size(); ++k) {
    out->t_ns.push_back(path.t_ns[k]);
    out->xy_m.push_back(path.xy_m[k]);
  }
}

}  // namespace

SessionTrack SessionTracker::Track(const Session& s) {
  if (s.marks.empty()) {
    throw std::invalid_argument("session '" + s.id + "' has no marks: the start is unknown");
  }
  PdrOptions pdr_options;
  pdr_options.heading.source = DefaultHeadingSource(s.imu);
  const PdrTrajectory pdr =
      RunPdr(s, pdr_options, s.marks.front().t_ns, s.marks.front().x_m, s.marks.front().y_m);
  RangeSlamOptions filter_options = options_.FilterFor(model_, s.DeviceKey());
  SessionTrack out;
  out.heading_error_from = filter_options.heading_error_sigma_rad > 0 ? "given" : "off";
  // The particles have their own heading model: nothing to measure for them.
  if (options_.measure_heading_error && options_.method != TrackMethod::kParticle &&
      pdr_options.heading.source != HeadingSource::kGyro) {
    const HeadingErrorEstimate e = EstimateHeadingError(s.imu, pdr, options_.heading_error);
    out.heading_error_from = "not measured";
    if (e.valid) {
      // Within the bounds IsValid holds the options to.
      filter_options.heading_error_sigma_rad = std::min(e.sigma_rad, kPi / 2);
      filter_options.heading_error_length_m = e.length_m;
      out.heading_error_from = "measured";
    }
  }
  out.heading_error_sigma_rad = filter_options.heading_error_sigma_rad;
  out.heading_error_length_m = filter_options.heading_error_length_m;
  RangeSlamEkf ekf(filter_options);
  // Multi-user: each session continues from the map the last one left.
  std::map<std::string, std::size_t> readings_before;  // per loaded landmark
  if (options_.method == TrackMethod::kMultiUserEkf && has_slam_map_) {
    ekf.LoadMap(slam_map_);
    for (const MapLandmark& l : slam_map_.landmarks) readings_before[l.id] = l.readings;
  }
  out.session_id = s.id;
  out.method = options_.method;
  out.start_t_ns = s.marks.front().t_ns;
  out.start_xy_m = {s.marks.front().x_m, s.marks.front().y_m};
  out.steps = pdr.steps.size();
  out.scan_update_grid = options_.UsesGrid(model_ != nullptr);
  const double start_yaw = pdr.steps.empty() ? 0.0 : pdr.steps.front().yaw_radians;
  // Variances. The first heading is the source's: at least its measured
  // error's and (0.05 rad)^2; a bias in the state adds its own
  // (RangeSlamEkf::SetPose), a held one is the reported turn's (below),
  // else 0.05 rad^2 (13 deg, the former start) stands for it.
  const double held_turn = options_.HeldTurnSigma(model_);
  const double heading_var =
      std::max(filter_options.heading_bias_sigma_rad > 0 || held_turn > 0 ? 0.0025 : 0.05,
               filter_options.heading_error_sigma_rad * filter_options.heading_error_sigma_rad);
  ekf.SetPose({s.marks.front().x_m, s.marks.front().y_m, start_yaw},
              Eigen::Vector3d(0.01, 0.01, heading_var).asDiagonal());
  const auto t0 = std::chrono::steady_clock::now();
  if (options_.method == TrackMethod::kParticle) {
    MatchSession(s, pdr, options_, model_, walkable_, &out);
  } else {
    FilterSession(s, pdr, options_, model_, walkable_, &ekf, &out);
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // A held bias: the reported covariances carry the turn about the first
  // mark, its gauge (x - x0 turned by b ~ N(0, held_turn^2): J = perp(x - x0)).
  auto turn_of = [&](const Eigen::Vector2d& xy) {  // d xy / d turn
    return Eigen::Vector2d(-(xy.y() - out.start_xy_m.y()), xy.x() - out.start_xy_m.x());
  };
  auto with_turn = [&](const Eigen::Vector2d& xy, Eigen::Matrix2d* cov) {
    const Eigen::Vector2d j = turn_of(xy);
    *cov += held_turn * held_turn * j * j.transpose();
  };
  if (held_turn > 0) {
    for (std::size_t i = 0; i < out.covariance.size(); ++i)
      with_turn(out.xy_m[i], &out.covariance[i]);
  }
  out.readings_gated = ekf.gated();
  out.nis_readings = ekf.nis_readings();
  if (out.nis_readings > 0) out.nis_mean = ekf.nis_sum() / static_cast<double>(out.nis_readings);
  out.readings_deferred = ekf.deferred();
  out.landmarks_initialised = ekf.num_landmarks();
  out.landmarks_placed = ekf.landmarks_placed();
  out.landmarks_reset = ekf.landmarks_reset();
  out.landmarks_dropped = ekf.landmarks_dropped();
  out.odometry_scale = ekf.odometry_scale();
  out.rssi_offset_db = ekf.rssi_offset_db();
  out.final_covariance = ekf.pose_covariance().topLeftCorner<2, 2>();
  if (held_turn > 0) with_turn(ekf.pose().head<2>(), &out.final_covariance);
  SlamMap made = ekf.Map();
  if (held_turn > 0) {
    // The landmarks this walk placed turn with it about its first mark: the
    // map it leaves (the next walk's, --save-map's) carries that turn,
    // jointly (sigma^2 g g^T, g their J's).
    Eigen::VectorXd g = Eigen::VectorXd::Zero(made.covariance.rows());
    for (std::size_t i = 0; i < made.landmarks.size(); ++i) {
      if (ekf.placed_ids().count(made.landmarks[i].id) == 0) continue;
      g.segment<2>(2 * static_cast<Eigen::Index>(i)) = turn_of(made.landmarks[i].xy_m);
    }
    made.covariance += held_turn * held_turn * g * g.transpose();
  }
  for (const MapLandmark& l : made.landmarks) out.landmarks[l.id] = l.xy_m;
  if (options_.method == TrackMethod::kEkfSlam || options_.method == TrackMethod::kMultiUserEkf) {
    // The sessions behind each landmark of the made map: a landmark placed
    // here (also one taken out and placed afresh) is this session's alone;
    // one it loaded gains this session when its readings corrected it.
    std::map<std::string, std::vector<std::string>> sessions;
    for (const MapLandmark& l : made.landmarks) {
      std::vector<std::string>& by = sessions[l.id];
      if (ekf.placed_ids().count(l.id) > 0) {
        by = {s.id};
        continue;
      }
      const auto earlier = landmark_sessions_.find(l.id);
      if (earlier != landmark_sessions_.end()) by = earlier->second;
      const auto before = readings_before.find(l.id);
      if (l.readings > (before == readings_before.end() ? 0 : before->second) &&
          std::find(by.begin(), by.end(), s.id) == by.end()) {
        by.push_back(s.id);
      }
    }
    landmark_sessions_ = std::move(sessions);
    slam_map_ = made;
    has_slam_map_ = true;
    // The map's powers are read by this phone through its estimated offset.
    // A session that neither corrected nor placed anything learned nothing
    // of its phone: it keeps the estimate an earlier one made.
    if (filter_options.estimate_rssi_offset &&
        (out.readings_used > 0 || !ekf.placed_ids().empty())) {
      estimated_offsets_[s.DeviceKey()] = out.rssi_offset_db;
    }
  }
  return out;
}

LandmarkMap SessionTracker::MadeMap() const {
  LandmarkMap out = FromSlamMap(slam_map_, "session", MeasurementKind::kRssi);
  const bool power = options_.FilterFor(nullptr, "").estimate_landmark_power;
  // The model the filter used: the loaded map's where it had one.
  for (std::size_t i = 0; i < out.aps.size(); ++i) {
    MapAp& ap = out.aps[i];
    const MapAp* known = model_ != nullptr ? model_->Find(ap.id) : nullptr;
    const double a_estimated = slam_map_.landmarks[i].a_dbm;  // per-landmark power, when estimated
    ap.path_loss = known != nullptr ? known->path_loss : options_.path_loss;
    if (power && std::isfinite(a_estimated)) ap.path_loss.a_dbm = a_estimated;
    if (known != nullptr && !slam_map_.landmarks[i].placed_by_filter) {
      // What built it (the filter's own readings are not counted).
      ap.readings = known->readings;
      ap.sessions = known->sessions;
    } else {  // what placed and corrected it in the filters
      ap.readings = slam_map_.landmarks[i].readings;
      const auto by = landmark_sessions_.find(ap.id);
      if (by != landmark_sessions_.end()) ap.sessions = by->second;
    }
  }
  if (model_ != nullptr) {
    // The map's frame, how to refine against it and how much the seeded
    // EKF weighs its WiFi come with it.
    out.frame = model_->frame;
    out.floor = model_->floor;
    out.building = model_->building;
    out.device_offsets_db = model_->device_offsets_db;
    out.refine_rssi_sigma_db = model_->refine_rssi_sigma_db;
    out.refine_start = model_->refine_start;
    out.refine_heading_drift_rad_per_sqrt_m = model_->refine_heading_drift_rad_per_sqrt_m;
    out.ekf_grid_rssi_sigma_db = model_->ekf_grid_rssi_sigma_db;
    out.ekf_grid_with_plan = model_->ekf_grid_with_plan;
  }
  for (const auto& [device, offset] : estimated_offsets_) {
    if (!out.device_offsets_db.count(device)) out.device_offsets_db[device] = offset;
  }
  return out;
}

}  // namespace iloc
