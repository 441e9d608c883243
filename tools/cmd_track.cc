// iloc track: dead reckoning and (multi-user) EKF SLAM over recordings.

#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <cstdio>
#include <cstdlib>
#include <unordered_map>

#include "commands.h"
#include "scoring.h"
#include "iloc/core/alignment.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/filters/particle_map_matcher.h"
#include "iloc/io/atomic_file.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/filters/range_slam.h"
#include "iloc/io/map_io.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/motion/pdr.h"
#include "iloc/core/angles.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/track_builder.h"

namespace iloc::tools {
namespace {

RangeSlamOptions OptionsFromFlags(const Args& args) {
  RangeSlamOptions o;
  o.distance_sigma_fraction = args.GetDouble("odometry-sigma-fraction", 0, 1);
  o.heading_sigma_per_m = args.GetDouble("heading-sigma-per-m", 0, 1);
  o.gate = args.GetDouble("gate", 0, 1e6);
  o.rssi_iterations = static_cast<int>(args.GetInt("rssi-iterations", 1, 100));
  o.estimate_range_calibration = args.Flag("range-calibration");
  // Sessions (noisy RSSI ranges) wait for more and wider-spread readings
  // before placing a landmark than Plaza's radio ranges need.
  const bool session = args.Get("format") == "session";
  o.init.min_observations = args.Has("init-min-observations")
                                ? static_cast<int>(args.GetInt("init-min-observations", 3, 1000))
                                : (session ? 6 : o.init.min_observations);
  o.init.min_spread_m = args.Has("init-min-spread-m") ? args.GetDouble("init-min-spread-m", 0, 1000)
                                                      : (session ? 2.0 : o.init.min_spread_m);
  // auto: a step-length scale for PDR sessions (Weinberg's k is not the
  // walker's), none for wheel odometry.
  const std::string scale = args.GetChoice("odometry-scale", {"auto", "on", "off"});
  o.estimate_odometry_scale = scale == "on" || (scale == "auto" && args.Get("format") == "session");
  o.odometry_scale_sigma = args.GetDouble("odometry-scale-sigma", 0.001, 10);
  // auto: per-landmark RSSI at 1 m for sessions corrected in the RSSI form.
  const std::string power =
      session ? args.GetChoice("landmark-power", {"auto", "on", "off"}) : std::string("off");
  const bool rssi_form = session && args.GetChoice("measurement", {"range", "rssi"}) == "rssi";
  if (power == "on" && !rssi_form) {
    throw UsageError("--landmark-power on needs --format session --measurement rssi");
  }
  o.estimate_landmark_power = power == "on" || (power == "auto" && rssi_form);
  o.map_power_sigma_db = args.GetDouble("map-power-sigma-db", 0.01, 100);
  // auto: the device offset in the state whenever the landmarks carry their
  // power (a map placed by another phone is then read by this one).
  if (rssi_form) {
    const std::string offset = args.GetChoice("rssi-offset", {"auto", "on", "off"});
    o.estimate_rssi_offset = offset == "on" || (offset == "auto" && o.estimate_landmark_power);
  }
  if (o.estimate_landmark_power) {
    o.landmark_power_sigma_db = args.GetDouble("landmark-power-sigma-db", 0.1, 30);
  }
  if (o.estimate_landmark_power) {
    o.init.ambiguity_chi2 = args.GetDouble("init-ambiguity-chi2", 0, 1e6);
    if (args.Has("init-max-sigma-m"))
      o.init.max_sigma_m = args.GetDouble("init-max-sigma-m", 0.01, 1e6);
  }
  return o;
}

int TrackPlaza(const Args& args, const std::string& method) {
  const PlazaData d = ReadPlaza(args.Get("input"));
  RangeSlamEkf ekf(OptionsFromFlags(args));
  if (args.Has("map")) ekf.LoadMap(ToSlamMap(ReadLandmarkMap(args.Get("map"))));
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  if (!d.truth.empty()) start << d.truth[0].x_m, d.truth[0].y_m, d.truth[0].yaw_radians;
  ekf.SetPose(start, Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
  const double sigma = args.GetDouble("range-sigma-m", 0.01, 100);
  const auto t0 = std::chrono::steady_clock::now();
  Scores sc;
  std::size_t j = 0, used = 0;
  for (std::size_t k = 0; k < d.odo_t_s.size(); ++k) {
    while (j < d.ranges.size() && d.ranges[j].t_s <= d.odo_t_s[k]) {
      if (method != "dr") {
        used += ekf.CorrectRange(std::to_string(d.ranges[j].beacon), d.ranges[j].range_m, sigma);
      }
      ++j;
    }
    ekf.Predict(d.odo_distance_m[k], d.odo_dtheta_rad[k]);
    if (k + 1 < d.truth.size()) {
      sc.est.push_back(ekf.pose().head<2>());
      sc.truth.push_back({d.truth[k + 1].x_m, d.truth[k + 1].y_m});
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& [id, xy] : d.beacons) {
    Eigen::Vector2d e;
    if (ekf.Landmark(std::to_string(id), &e)) sc.landmarks.push_back({e, xy});
  }
  nlohmann::json out = {{"method", method},
                        {"poses", d.odo_t_s.size()},
                        {"ranges", d.ranges.size()},
                        {"ranges_used", used},
                        {"ranges_gated", ekf.gated()},
                        {"unsorted_ranges_sorted", d.unsorted_ranges},
                        {"landmarks_initialised", ekf.num_landmarks()},
                        {"range_scale", ekf.range_calibration()(0)},
                        {"range_offset_m", ekf.range_calibration()(1)},
                        {"seconds", seconds}};
  AddScores(sc, &out);
  if (args.Has("save-map"))
    WriteLandmarkMap(args.Get("save-map"),
                     FromSlamMap(ekf.Map(), "plaza", MeasurementKind::kRange));
  PrintJson(out);  // the report is JSON with or without --json
  return 0;
}

// One session: PDR predicts, RSSI-derived ranges correct. Returns the JSON
// row and leaves the filter's map in *ekf.
nlohmann::json TrackSession(const Args& args, const std::string& method, const Session& s,
                            const GroundTruth* truth, const LandmarkMap* model,
                            const WalkableGrid* walkable, RangeSlamEkf* ekf, std::string* csv) {
  PdrOptions pdr_options;
  pdr_options.heading.source = DefaultHeadingSource(s.imu);
  if (s.marks.empty())
    throw UsageError("session '" + s.id + "' has no marks: the start is unknown");
  const PdrTrajectory pdr =
      RunPdr(s, pdr_options, s.marks.front().t_ns, s.marks.front().x_m, s.marks.front().y_m);
  const PathLossParams pl{args.GetDouble("a-dbm", -120, 20), args.GetDouble("gamma", 1, 8)};
  const double sigma_db = args.GetDouble("rssi-sigma-db", 0.1, 30);
  const double min_rssi = args.GetDouble("min-rssi-dbm", -150, 0);
  const bool rssi_form = args.GetChoice("measurement", {"range", "rssi"}) == "rssi";
  const double init_min_rssi = args.GetDouble("init-min-rssi-dbm", -150, 0);
  const double start_yaw = pdr.steps.empty() ? 0.0 : pdr.steps.front().yaw_radians;
  double device_offset = 0;
  std::unordered_map<std::string, const MapAp*> model_aps;  // per reading: no linear Find
  if (model != nullptr) {
    for (const MapAp& ap : model->aps) model_aps[ap.id] = &ap;
    const auto dev = model->device_offsets_db.find(s.DeviceKey());
    if (dev != model->device_offsets_db.end()) device_offset = dev->second;
  }
  ekf->SetPose({s.marks.front().x_m, s.marks.front().y_m, start_yaw},
               Eigen::Vector3d(0.01, 0.01, 0.05).asDiagonal());
  const auto t0 = std::chrono::steady_clock::now();
  const SessionTruth* st = nullptr;
  if (truth != nullptr) {
    for (const SessionTruth& t : truth->sessions) {
      if (t.session_id == s.id) st = &t;
    }
  }
  // Walk steps and scans in time order; record the pose at every step.
  std::size_t walkable_corrections = 0, particle_resamples = 0, scans_used = 0;
  const double walkable_sigma =
      walkable != nullptr ? args.GetDouble("walkable-sigma-m", 0.01, 100) : 0.0;
  std::vector<std::pair<TimeNs, Eigen::Vector3d>> poses;
  std::vector<Eigen::Matrix2d> covs;
  std::size_t scan = 0, used = 0;
  double last_yaw = start_yaw;
  auto correct_until = [&](TimeNs t) {
    for (; scan < s.scans.size() && s.scans[scan].t_ns <= t; ++scan) {
      if (method == "dr") continue;
      const WifiScan& w = s.scans[scan];
      for (const WifiReading& r : w.readings) {
        // Fresh, strong enough readings only: stale ones repeat an old spot.
        if (!IsFreshReading(w, r) || r.rssi_dbm < min_rssi) continue;
        // New landmarks start only from strong readings (short, sharp ranges).
        Eigen::Vector2d known;
        if (r.rssi_dbm < init_min_rssi && !ekf->Landmark(r.bssid, &known)) continue;
        if (rssi_form) {
          // A map from build-map carries per-AP path loss and device offsets.
          const auto ap = model_aps.find(r.bssid);
          const PathLossParams p = ap != model_aps.end() ? ap->second->path_loss : pl;
          used += ekf->CorrectRssi(r.bssid, r.rssi_dbm - device_offset, sigma_db, p.a_dbm, p.gamma);
          continue;
        }
        const double d = DistanceFromRssiM(r.rssi_dbm, pl);
        const double sd = std::max(0.5, DistanceSigmaM(r.rssi_dbm, pl, sigma_db));
        used += ekf->CorrectRange(r.bssid, d, sd);
      }
    }
  };
  if (method == "particle") {
    // Particles over the floor plan and/or the WiFi against --map: a smoother.
    if (walkable == nullptr && model == nullptr) {
      throw UsageError("--method particle needs --floor-plan DIR, --map FILE or both");
    }
    if (walkable == nullptr && args.Has("walkable-sigma-m")) {
      throw UsageError("--walkable-sigma-m needs --floor-plan DIR");
    }
    // The session as the refinement's particle starts read it too.
    const ParticleInput in = ParticleInputFromSession(s, pdr, min_rssi);
    ParticleMapMatcherOptions po;
    po.particles = static_cast<int>(args.GetInt("particles", 10, 1000000));
    if (walkable != nullptr) po.walkable_sigma_m = walkable_sigma;
    po.resample_jitter_m = args.GetDouble("resample-jitter-m", 0, 100);
    po.seed = static_cast<std::uint64_t>(args.GetInt("seed", 0, 1000000000));
    if (args.Has("step-scale-prior")) po.step_scale = args.GetDouble("step-scale-prior", 0.2, 5);
    po.step_scale_sigma = args.GetDouble("step-scale-sigma", 0, 1);
    if (args.Has("heading-bias-sigma-deg")) {
      po.heading_bias_sigma_rad = args.GetDouble("heading-bias-sigma-deg", 0, 180) * kPi / 180.0;
    }
    // With --map, fresh readings of the map's APs weigh the particles too.
    WifiEvidence wifi;
    if (model != nullptr) {
      po.rssi_sigma_db = args.Has("rssi-sigma-db") ? sigma_db : po.rssi_sigma_db;
      po.wifi_weight = args.GetDouble("wifi-weight", 0, 100);
      wifi = WifiEvidenceFromMap(in.scans, *model, s.DeviceKey());
    }
    const MapMatchedPath path = MatchParticles(in.steps, in.start_t_ns, in.start_xy_m,
                                               {walkable, model != nullptr ? &wifi : nullptr}, po);
    scans_used = path.scans_used;
    for (std::size_t k = 1; k < path.t_ns.size(); ++k) {
      poses.push_back({path.t_ns[k], {path.xy_m[k].x(), path.xy_m[k].y(), 0.0}});
      covs.push_back(Eigen::Matrix2d::Identity());  // not a filter covariance: no NEES
    }
    particle_resamples = path.resamples;
  }
  for (const PdrStep& step : pdr.steps) {
    if (method == "particle") break;
    correct_until(step.t_ns);
    ekf->PredictTurnThenMove(step.length_m, NormalizeAngle(step.yaw_radians - last_yaw));
    last_yaw = step.yaw_radians;
    if (walkable != nullptr && method != "dr") {
      walkable_corrections += ekf->CorrectWalkable(*walkable, walkable_sigma);
    }
    poses.push_back({step.t_ns, ekf->pose()});
    covs.push_back(ekf->pose_covariance().topLeftCorner<2, 2>());
  }
  if (method != "particle") correct_until(s.EndTime());
  // --out: the pose after every step (and its 1-sigma from the filter; none
  // for the particles, which are not one Gaussian).
  char buf[256];
  // An id with a comma, quote or line break is quoted (RFC 4180).
  const std::string csv_id = CsvField(s.id);
  for (std::size_t k = 0; k < poses.size() && csv != nullptr; ++k) {
    if (method == "particle") {
      std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,,\n", NsToSeconds(poses[k].first),
                    poses[k].second.x(), poses[k].second.y());
    } else {
      std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,%.3f,%.3f\n", NsToSeconds(poses[k].first),
                    poses[k].second.x(), poses[k].second.y(), std::sqrt(covs[k](0, 0)),
                    std::sqrt(covs[k](1, 1)));
    }
    *csv += csv_id + buf;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // The position at time t: linear between the poses around it (the walker
  // is between two steps' ends; refine scores its path the same way), the
  // first mark before the first step, the last pose after the last. The
  // covariance is the next pose's.
  const Eigen::Vector2d start_xy(s.marks.front().x_m, s.marks.front().y_m);
  auto pose_at = [&](TimeNs t, Eigen::Matrix2d* cov) -> Eigen::Vector2d {
    if (poses.empty()) return start_xy;
    auto it = std::lower_bound(poses.begin(), poses.end(), t,
                               [](const auto& p, TimeNs v) { return p.first < v; });
    const std::size_t i = std::min<std::size_t>(it - poses.begin(), poses.size() - 1);
    if (cov) *cov = covs[i];
    if (it == poses.end() || it->first == t) return poses[i].second.head<2>();
    const bool first = it == poses.begin();
    const TimeNs ta = first ? s.marks.front().t_ns : std::prev(it)->first;
    const Eigen::Vector2d a = first ? start_xy : Eigen::Vector2d(std::prev(it)->second.head<2>());
    if (t <= ta) return a;
    const double f = static_cast<double>(t - ta) / static_cast<double>(it->first - ta);
    return a + f * (it->second.head<2>() - a);
  };
  nlohmann::json row = {{"session", s.id},
                        {"method", method},
                        {"steps", pdr.steps.size()},
                        {"readings_used", used},
                        {"readings_gated", ekf->gated()},
                        {"landmarks_initialised", ekf->num_landmarks()},
                        {"odometry_scale", ekf->odometry_scale()},
                        {"rssi_offset_db", ekf->rssi_offset_db()},
                        {"walkable_corrections", walkable_corrections},
                        {"particle_resamples", particle_resamples},
                        {"particle_scans_used", scans_used},
                        {"seconds", seconds}};
  // Marks after the first: not used by the filter.
  std::vector<double> mark_errors;
  for (std::size_t i = 1; i < s.marks.size(); ++i) {
    mark_errors.push_back(
        (pose_at(s.marks[i].t_ns, nullptr) - Eigen::Vector2d(s.marks[i].x_m, s.marks[i].y_m))
            .norm());
  }
  if (!mark_errors.empty()) {
    row["mark_error_mean_m"] = Summarise(mark_errors).mean;
    row["mark_errors_m"] = mark_errors;
  }
  if (st != nullptr) {
    Scores sc;
    double nees = 0;
    std::size_t inside = 0, n = 0;
    for (const TruePose& p : st->trajectory) {
      if (p.t_ns < s.marks.front().t_ns) continue;
      Eigen::Matrix2d cov = Eigen::Matrix2d::Identity();
      const Eigen::Vector2d e = pose_at(p.t_ns, &cov);
      sc.est.push_back(e);
      sc.truth.push_back({p.x_m, p.y_m});
      const Eigen::Vector2d err = e - Eigen::Vector2d(p.x_m, p.y_m);
      const double q = err.dot(cov.inverse() * err);
      nees += q;
      inside += q <= 4.0;
      ++n;
    }
    for (const TrueAp& ap : truth->aps) {
      Eigen::Vector2d xy;
      if (ekf->Landmark(ap.bssid, &xy)) sc.landmarks.push_back({xy, {ap.x_m, ap.y_m}});
    }
    AddScores(sc, &row);
    if (n > 0 && method != "particle") {
      row["nees_mean"] = nees / n;                    // 2 for a consistent filter
      row["inside_2sigma_pct"] = 100.0 * inside / n;  // 86.5 % expected
      const Eigen::Matrix2d c = ekf->pose_covariance().topLeftCorner<2, 2>();
      row["final_sigma_x_m"] = std::sqrt(c(0, 0));
      row["final_sigma_y_m"] = std::sqrt(c(1, 1));
    }
    if (!sc.landmarks.empty()) {
      std::vector<double> le;
      for (const auto& [a, b] : sc.landmarks) le.push_back((a - b).norm());
      const Stats ls = Summarise(le);
      row["landmark_error_mean_m"] = ls.mean;
      double var = 0;
      for (double v : le) var += (v - ls.mean) * (v - ls.mean) / le.size();
      row["landmark_error_sd_m"] = std::sqrt(var);
    }
  }
  return row;
}

int TrackSessions(const Args& args, const std::string& method) {
  GroundTruth truth;
  const bool have_truth = args.Has("truth");
  if (have_truth) truth = ReadGroundTruth(args.Get("truth"));
  const RangeSlamOptions options = OptionsFromFlags(args);
  SlamMap map;
  LandmarkMap model;
  bool have_map = false;
  if (args.Has("map")) {
    model = ReadLandmarkMap(args.Get("map"));
    map = ToSlamMap(model);
    have_map = true;
  }
  // A floor plan: each step is kept where people walk (map matching).
  std::unique_ptr<WalkableGrid> walkable;
  if (args.Has("floor-plan")) walkable = LoadFloorPlan(args.Get("floor-plan"), 0.25);
  nlohmann::json rows = nlohmann::json::array();
  std::set<std::string> seen;
  std::map<std::string, double> estimated_offsets;                // device -> the filter's offset
  std::string csv = "session,t_s,x_m,y_m,sigma_x_m,sigma_y_m\n";  // --out
  Progress progress(args, "tracking", 0);
  ForEachSession("session", args.GetAll("input"), [&](const Session& s) {
    progress.Step(s.id);
    if (!seen.insert(s.id).second) {
      throw UsageError("session '" + s.id + "' is given twice: the map would learn from it twice");
    }
    // auto: a phone whose offset the loaded map already knows (build-map
    // estimated it) is read through that offset, not a state.
    RangeSlamOptions o = options;
    if (o.estimate_rssi_offset && args.Has("map") && model.device_offsets_db.count(s.DeviceKey()) &&
        args.Get("rssi-offset") == "auto") {
      o.estimate_rssi_offset = false;
    }
    RangeSlamEkf ekf(o);
    // Multi-user: each session continues from the map the last one left.
    if (method == "multi-user-ekf" && have_map) ekf.LoadMap(map);
    rows.push_back(TrackSession(args, method, s, have_truth ? &truth : nullptr,
                                args.Has("map") ? &model : nullptr, walkable.get(), &ekf,
                                args.Has("out") ? &csv : nullptr));
    if (method != "dr" && method != "particle") {
      map = ekf.Map();
      have_map = true;
      // The map's powers are read by this phone through its estimated offset.
      if (o.estimate_rssi_offset) estimated_offsets[s.DeviceKey()] = ekf.rssi_offset_db();
    }
  });
  progress.Done();
  if (have_truth) CheckTruthCovers(truth, args.Get("truth"), {seen.begin(), seen.end()});
  if (args.Has("save-map") && have_map) {
    LandmarkMap out = FromSlamMap(map, "session", MeasurementKind::kRssi);
    // The model the filter used: the loaded map's where it had one.
    for (std::size_t i = 0; i < out.aps.size(); ++i) {
      MapAp& ap = out.aps[i];
      const MapAp* known = args.Has("map") ? model.Find(ap.id) : nullptr;
      const double a_estimated = map.landmarks[i].a_dbm;  // per-landmark power, when estimated
      ap.path_loss = known != nullptr ? known->path_loss
                                      : PathLossParams{args.GetDouble("a-dbm", -120, 20),
                                                       args.GetDouble("gamma", 1, 8)};
      if (options.estimate_landmark_power && std::isfinite(a_estimated))
        ap.path_loss.a_dbm = a_estimated;
    }
    out.device_offsets_db = model.device_offsets_db;
    for (const auto& [device, offset] : estimated_offsets) {
      if (!out.device_offsets_db.count(device)) out.device_offsets_db[device] = offset;
    }
    WriteLandmarkMap(args.Get("save-map"), out);
  }
  // Written only once every session has been tracked: a failed run leaves
  // no partial trajectory file.
  if (args.Has("out")) WriteStringAtomically(args.Get("out"), csv);
  nlohmann::json out = {{"method", method}, {"sessions", rows.size()}, {"per_session", rows}};
  if (rows.size() == 1) out = rows[0];
  PrintJson(out);  // the report is JSON with or without --json
  return 0;
}

}  // namespace

Command MakeTrackCommand() {
  Command c;
  c.always_json = true;
  c.name = "track";
  c.summary =
      "dead reckoning, (multi-user) EKF SLAM and particle map matching, scored against truth";
  c.usage =
      "--format plaza: PATH is a prefix (PATH_DR.txt odometry, PATH_TD.txt ranges, and for\n"
      "scoring PATH_GT.txt and PATH_TL.txt). The start pose is the first GT row. Scores\n"
      "raw and after a rigid 2-D alignment of the trajectory to the truth (docs/filters.md).\n"
      "--map starts from a saved map (multi-user); --save-map writes the map part.\n"
      "--format session: PATH... are session files or folders; each starts at its first\n"
      "mark; PDR predicts, fresh RSSI readings become ranges through the path-loss model;\n"
      "with multi-user-ekf each session continues from the map the previous one left.\n"
      "The report on stdout is always one JSON object (with or without --json).";
  c.flags = {
      {"method", "METHOD",
       "dr|ekf-slam|multi-user-ekf|particle (session: map matching over --floor-plan, and "
       "with --map WiFi against the map)",
       "", true},
      {"particles", "N", "--method particle: particles", "2000"},
      {"wifi-weight", "W",
       "--method particle with --map: exponent on each scan's WiFi "
       "likelihood over its number of readings (a scan weighs as one "
       "reading; 0 = the floor plan alone)",
       "1"},
      {"seed", "N", "--method particle: random seed", "1"},
      {"step-scale-prior", "S", "--method particle: prior mean of the step-length scale", "1"},
      {"step-scale-sigma", "S", "--method particle: prior sigma of the step-length scale", "0.08"},
      {"resample-jitter-m", "M",
       "--method particle: position noise added to the particles "
       "after each resampling (m; 0 with a tight --walkable-sigma-m "
       "starves them)",
       "0.5"},
      {"heading-bias-sigma-deg", "DEG", "--method particle: prior sigma of the heading bias (deg)",
       "11.5"},
      {"format", "FORMAT", "plaza|session", "plaza"},
      {"input", "PATH", "recording (plaza: the file prefix); session: files or folders", "", true,
       true},
      {"map", "FILE",
       "iloc.map/1 map to start from (multi-user-ekf); particle: the APs its "
       "readings are weighed against"},
      {"save-map", "FILE", "write the landmarks and their covariance (iloc.map/1)"},
      {"out", "FILE",
       "session: write the tracked poses, one row per step (CSV: session,t_s,x_m,"
       "y_m,sigma_x_m,sigma_y_m; no sigmas for particles)"},
      {"range-sigma-m", "M", "plaza: range noise (m)", "0.5"},
      {"odometry-sigma-fraction", "F", "odometry distance noise, fraction of the distance", "0.05"},
      {"heading-sigma-per-m", "R", "heading noise per metre travelled (rad/m)", "0.01"},
      {"gate", "D2", "innovation gate, squared Mahalanobis (0 = off)", "9"},
      {"rssi-iterations", "N",
       "session --measurement rssi: Gauss-Newton iterations of each RSSI update (an iterated "
       "EKF, relinearised at each estimate); 1 = the EKF",
       "1"},
      {"range-calibration", "", "estimate a range scale and offset in the state"},
      {"init-min-observations", "N",
       "delayed initialisation: buffered ranges needed "
       "(default: session 6, plaza 3)"},
      {"init-min-spread-m", "M",
       "delayed initialisation: smaller principal spread of their "
       "positions, m (default: session 2, plaza 1.5)"},
      {"odometry-scale", "WHEN",
       "estimate a scale on the odometry distances in the state: "
       "auto (sessions: on, plaza: off) | on | off",
       "auto"},
      {"odometry-scale-sigma", "S", "prior sigma of the odometry scale (around 1)", "0.15"},
      {"truth", "FILE", "session: iloc.truth/1 for scoring"},
      {"a-dbm", "DBM", "session: path-loss A (dBm at 1 m) for RSSI -> range", "-40"},
      {"gamma", "G", "session: path-loss exponent for RSSI -> range", "3"},
      {"rssi-sigma-db", "DB",
       "session: RSSI noise about the model (dB): shadowing plus walls and model error "
       "(--method particle: 6)",
       "5"},
      {"min-rssi-dbm", "DBM",
       "session: weaker readings are not used (dBm; refine's particles read the default)",
       DefaultText(TrackFromSessionOptions{}.particle_min_rssi_dbm)},
      {"rssi-offset", "auto|on|off",
       "session: the device's RSSI offset in the state (auto: on with --landmark-power unless "
       "--map knows this device's offset)",
       "auto"},
      {"landmark-power", "auto|on|off",
       "session, rssi form: each landmark's RSSI at 1 m in the state, placed from the readings' "
       "shape (auto: on)",
       "auto"},
      {"landmark-power-sigma-db", "DB",
       "prior sigma of a new landmark's RSSI at 1 m around --a-dbm", "8"},
      {"map-power-sigma-db", "DB",
       "multi-user-ekf with --map and --landmark-power: sigma of a map "
       "landmark's RSSI at 1 m where the map gives none (build-map's "
       "maps)",
       "4"},
      {"floor-plan", "DIR",
       "session: a floor plan (an ILC floor folder); every step of the "
       "filters is kept where people walk"},
      {"walkable-sigma-m", "M",
       "with --floor-plan: how far outside the walkable area a pose may "
       "be (m)",
       "0.5"},
      {"init-ambiguity-chi2", "X",
       "with --landmark-power: refuse a landmark while another place fits within X (chi-square)",
       "2"},
      {"init-max-sigma-m", "M", "place a landmark only if its position sigma is below this (m)",
       "none"},
      {"init-min-rssi-dbm", "DBM",
       "session: new landmarks start only from readings this strong (dBm)", "-78"},
      {"measurement", "FORM",
       "session: rssi (h = path loss of |p - m|, in dB) | range (RSSI -> "
       "metres, the thesis's)",
       "rssi"},
  };
  c.run = [](const Args& args) {
    const std::string method =
        args.GetChoice("method", {"dr", "ekf-slam", "multi-user-ekf", "particle"});
    const std::string format = args.GetChoice("format", {"plaza", "session"});
    if (method == "particle" && format != "session") {
      throw UsageError("--method particle needs --format session");
    }
    if (method == "particle" && args.Has("save-map")) {
      throw UsageError("--save-map: map matching (--method particle) makes no map");
    }
    if (args.Has("save-map")) {
      if (method == "dr") throw UsageError("--save-map: dead reckoning (--method dr) makes no map");
      CheckOutputFile(args.Get("save-map"));
    }
    if (args.Has("out")) {
      if (format != "session")
        throw UsageError("--out: the tracked poses are written for --format session");
      CheckOutputFile(args.Get("out"));
    }
    if (args.Has("map")) {
      // A map of the other kind would be used silently otherwise.
      const LandmarkMap m = ReadLandmarkMap(args.Get("map"));
      const MeasurementKind want =
          format == "plaza" ? MeasurementKind::kRange : MeasurementKind::kRssi;
      if (m.kind != want) {
        throw UsageError("--map " + args.Get("map") + ": a " +
                         (m.kind == MeasurementKind::kRange ? "range-beacon" : "WiFi RSSI") +
                         " map, but --format " + format + " needs a " +
                         (want == MeasurementKind::kRange ? "range-beacon" : "WiFi RSSI") + " map");
      }
    }
    if (format == "session") return TrackSessions(args, method);
    if (method == "multi-user-ekf" && !args.Has("map")) {
      throw UsageError("--method multi-user-ekf needs --map FILE (a map saved by an earlier run)");
    }
    return TrackPlaza(args, method);
  };
  return c;
}

}  // namespace iloc::tools
