// iloc track: dead reckoning and (multi-user) EKF SLAM over recordings.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <limits>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "commands.h"
#include "option_flags.h"
#include "scoring.h"
#include "iloc/core/angles.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/map_io.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/io/session_io.h"
#include "iloc/solvers/session_tracker.h"

namespace iloc::tools {
namespace {

// auto|on|off for an estimate in the state.
std::vector<std::pair<std::string, StateSwitch>> StateSwitches() {
  return {{"auto", StateSwitch::kAuto}, {"on", StateSwitch::kOn}, {"off", StateSwitch::kOff}};
}

// The dead reckoning's noise (SessionTrackerOptions::filter): the EKF's
// prediction, and the dead reckoning's covariance (--method dr). Their
// defaults are the struct's: the sessions' unless the command starts from
// PlazaDefaults().
OptionFlags<SessionTrackerOptions> MotionNoiseFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("odometry-sigma-fraction", "F", "odometry distance noise, fraction of the distance",
           "filter.distance_sigma_fraction",
           [](O& o) -> double& { return o.filter.distance_sigma_fraction; });
  f.Number("heading-sigma-per-m", "R",
           "heading noise per metre travelled (rad/m; sessions: the random walk of the heading's "
           "bias where the bias is estimated, else of the heading, decaying with its error)",
           "filter.heading_sigma_per_m",
           [](O& o) -> double& { return o.filter.heading_sigma_per_m; });
  // auto: sessions SessionTrackerOptions::odometry_scale's rule, plaza off.
  f.Custom(
      {"odometry-scale", "WHEN",
       "a scale on the odometry distances in the state: auto (sessions: estimated by "
       "multi-user-ekf with --map, or with --landmark-power off; else carried at "
       "--odometry-scale-consider-sigma, never corrected, as the filter's own landmarks' power "
       "trades with it; plaza: off) | on (estimated) | off"},
      "filter.estimate_odometry_scale", [](const O&) { return std::string("auto"); },
      [](const Args& args, O* o) {
        const std::string v = args.GetChoice("odometry-scale", {"auto", "on", "off"});
        o->odometry_scale = v == "auto" ? StateSwitch::kAuto
                            : v == "on" ? StateSwitch::kOn
                                        : StateSwitch::kOff;
        if (v != "auto") o->filter.estimate_odometry_scale = v == "on";
      });
  f.Number("odometry-scale-sigma", "S",
           "prior sigma of an estimated odometry scale (around 1; a carried one has "
           "--odometry-scale-consider-sigma)",
           "filter.odometry_scale_sigma",
           [](O& o) -> double& { return o.filter.odometry_scale_sigma; });
  f.Number("odometry-scale-consider-sigma", "S",
           "sessions, --odometry-scale auto where nothing measures the scale: the sigma it is "
           "carried with, never corrected (the spread of walkers' step length)",
           "odometry_scale_consider_sigma",
           [](O& o) -> double& { return o.odometry_scale_consider_sigma; });
  return f;
}

// The sessions' absolute heading (PredictStep): its error and bias. Not
// Plaza's, whose odometry turns are relative.
OptionFlags<SessionTrackerOptions> HeadingErrorFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  // measured: SessionTrackerOptions::measure_heading_error; a number: that
  // sigma for every session.
  f.Custom(
      {"heading-error", "WHEN",
       "sessions: the measured heading's error as a Gauss-Markov process: measured (each "
       "session's heading source against its gyroscope; without one or under 30 steps: off) | "
       "off "
       "(the random walk of --heading-sigma-per-m alone) | a sigma in degrees (0-90) for every "
       "session",
       "measured"},
      "measure_heading_error", [](const O&) { return std::string("measured"); },
      [](const Args& args, O* o) {
        const std::string v = args.Get("heading-error");
        if (v == "measured") return;
        o->measure_heading_error = false;
        o->filter.heading_error_sigma_rad = 0;
        if (v == "off") return;
        char* end = nullptr;
        std::strtod(v.c_str(), &end);
        if (v.empty() || end == v.c_str() || *end != '\0') {
          throw UsageError("--heading-error '" + v +
                           "': not measured, off or a number of degrees (0-90)");
        }
        o->filter.heading_error_sigma_rad = args.GetDouble("heading-error", 0, 90) * kPi / 180.0;
      });
  // Only with a given sigma: a measured one comes with its own length.
  f.Custom(
      {"heading-error-length-m", "M",
       "sessions, with --heading-error DEG: the error's correlation length (0.1-1000 m "
       "walked)"},
      "filter.heading_error_length_m",
      [](const O& o) { return DefaultText(o.filter.heading_error_length_m); },
      [](const Args& args, O* o) {
        if (!args.Has("heading-error-length-m")) return;
        const std::string v = args.Get("heading-error");
        if (v == "measured" || v == "off") {
          throw UsageError("--heading-error-length-m applies only with --heading-error DEG (" + v +
                           ": " +
                           (v == "off" ? std::string("no error to correlate")
                                       : std::string("each session measures its own")) +
                           ")");
        }
        o->filter.heading_error_length_m = args.GetFinite("heading-error-length-m");
      });
  f.Number(
      "ekf-heading-bias-sigma-deg", "DEG",
      "sessions: prior sigma of the measured heading's constant bias (0-90 deg; the "
      "particles' is --heading-bias-sigma-deg; --ekf-heading-bias says where it goes); 0: none",
      "filter.heading_bias_sigma_rad",
      [](O& o) -> double& { return o.filter.heading_bias_sigma_rad; }, kPi, 180.0);
  // auto: SessionTrackerOptions::heading_bias's rule.
  f.Choice<StateSwitch>(
      "ekf-heading-bias", "WHEN",
      "sessions: the measured heading's constant bias: auto (estimated in the EKF's state by "
      "multi-user-ekf with --map; else held: the turn about the first mark the measured "
      "heading's, as the filter's own landmarks turn with the walk, its "
      "--ekf-heading-bias-sigma-deg added to the reported covariance) | on (estimated) | off "
      "(neither)",
      "heading_bias", [](O& o) -> StateSwitch& { return o.heading_bias; }, StateSwitches());
  return f;
}

// The EKF's own flags (SessionTrackerOptions::filter), for plaza and
// sessions; not the dead reckoning's or the particles'.
OptionFlags<SessionTrackerOptions> FilterFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("gate", "D2", "innovation gate, squared Mahalanobis (0 = off)", "filter.gate",
           [](O& o) -> double& { return o.filter.gate; });
  f.Integer<int>(
      "rssi-iterations", "N",
      "session --measurement rssi: Gauss-Newton iterations of each RSSI update (an iterated "
      "EKF, relinearised at each estimate); 1 = the EKF",
      "filter.rssi_iterations", [](O& o) -> int& { return o.filter.rssi_iterations; }, 1, 100);
  f.Custom(
      {"range-calibration", "", "estimate a range scale and offset in the state"},
      "filter.estimate_range_calibration", [](const O&) { return std::string(); },
      [](const Args& args, O* o) {
        o->filter.estimate_range_calibration = args.Flag("range-calibration");
      });
  f.Integer<int>(
      "init-min-observations", "N", "delayed initialisation: buffered ranges needed (plaza: 3)",
      "filter.init", [](O& o) -> int& { return o.filter.init.min_observations; }, 3, 1000);
  f.Number("init-min-spread-m", "M",
           "delayed initialisation: smaller principal spread of their positions, m (plaza: 1.5)",
           "filter.init.min_spread_m", [](O& o) -> double& { return o.filter.init.min_spread_m; });
  f.Number("map-power-sigma-db", "DB",
           "multi-user-ekf with --map and --landmark-power: sigma of a map landmark's RSSI at "
           "1 m where the map gives none (build-map's maps)",
           "filter.map_power_sigma_db",
           [](O& o) -> double& { return o.filter.map_power_sigma_db; });
  return f;
}

// Which of a session's readings are used: the EKF's and the particles'.
OptionFlags<SessionTrackerOptions> ReadingFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("min-rssi-dbm", "DBM",
           "session: weaker readings are not used (dBm; refine's particles read the default)",
           "min_rssi_dbm", [](O& o) -> double& { return o.min_rssi_dbm; });
  return f;
}

// How the EKF reads a session's WiFi (SessionTrackerOptions); its
// --rssi-sigma-db is also the particles' with --map.
OptionFlags<SessionTrackerOptions> SessionFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("a-dbm", "DBM", "session: path-loss A (dBm at 1 m) of APs no map gives",
           "path_loss.a_dbm", [](O& o) -> double& { return o.path_loss.a_dbm; });
  f.Number("gamma", "G", "session: path-loss exponent of APs no map gives", "path_loss.gamma",
           [](O& o) -> double& { return o.path_loss.gamma; });
  f.Number("rssi-sigma-db", "DB",
           "session: RSSI noise about the model (dB): shadowing plus walls and model error; "
           "--method particle with --map uses 6 unless this is given, and the EKF's grid update "
           "(multi-user-ekf with --map) the map's ekf_grid_rssi_sigma_db when the map measured it "
           "tracking as this run does (with a floor plan or without; 0 there: the map's WiFi not "
           "used), else 6",
           "rssi_sigma_db", [](O& o) -> double& { return o.rssi_sigma_db; });
  f.Choice<StateSwitch>(
      "landmark-power", "WHEN",
      "session, rssi form: each landmark's RSSI at 1 m in the state, placed from the readings' "
      "shape (auto: on)",
      "landmark_power", [](O& o) -> StateSwitch& { return o.landmark_power; }, StateSwitches());
  f.Number("init-min-rssi-dbm", "DBM",
           "session: new landmarks start only from readings this strong (dBm)", "init_min_rssi_dbm",
           [](O& o) -> double& { return o.init_min_rssi_dbm; });
  f.Choice<RssiMeasurement>(
      "measurement", "FORM",
      "session: rssi (h = path loss of |p - m|, in dB) | range (RSSI -> metres, the thesis's)",
      "measurement", [](O& o) -> RssiMeasurement& { return o.measurement; },
      {{"rssi", RssiMeasurement::kRssi}, {"range", RssiMeasurement::kRange}});
  return f;
}

// The RSSI form only: the device's offset in the state.
OptionFlags<SessionTrackerOptions> RssiOffsetFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Choice<StateSwitch>(
      "rssi-offset", "WHEN",
      "session EKF: the device's RSSI offset in the state (auto: on with --landmark-power unless "
      "--map knows this device's offset; not with the grid update, which profiles each scan's)",
      "rssi_offset", [](O& o) -> StateSwitch& { return o.rssi_offset; }, StateSwitches());
  return f;
}

// With each landmark's power in the state only (its prior and how a
// landmark is placed from the readings' shape).
OptionFlags<SessionTrackerOptions> PowerFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("landmark-power-sigma-db", "DB",
           "prior sigma of a new landmark's RSSI at 1 m around --a-dbm",
           "filter.landmark_power_sigma_db",
           [](O& o) -> double& { return o.filter.landmark_power_sigma_db; });
  f.Number("init-ambiguity-chi2", "X",
           "with --landmark-power: refuse a landmark while another place fits within X "
           "(chi-square)",
           "filter.init.ambiguity_chi2",
           [](O& o) -> double& { return o.filter.init.ambiguity_chi2; });
  f.Number("init-min-likelihood-share", "S",
           "with --landmark-power: place a landmark only if this share of its readings' "
           "likelihood over the area they allow lies within 3 sigma of the fit; 0: no test",
           "filter.init.min_likelihood_share",
           [](O& o) -> double& { return o.filter.init.min_likelihood_share; });
  f.Custom(
      {"init-max-sigma-m", "M", "place a landmark only if its position sigma is below this (m)"},
      "filter.init.max_sigma_m",
      [](const O& o) {
        return o.filter.init.max_sigma_m >= LandmarkInitOptions{}.max_sigma_m
                   ? std::string("none")
                   : DefaultText(o.filter.init.max_sigma_m);
      },
      [](const Args& args, O* o) {
        o->filter.init.max_sigma_m = args.GetFinite("init-max-sigma-m");
      });
  f.Custom(
      {"init-max-sigma-fraction", "F",
       "with --landmark-power: place a landmark only if its position sigma is below this "
       "fraction of its distance to the nearest place it was read from (at least 1 m); none: no "
       "bound"},
      "filter.init.max_sigma_fraction",
      [](const O& o) {
        return std::isinf(o.filter.init.max_sigma_fraction)
                   ? std::string("none")
                   : DefaultText(o.filter.init.max_sigma_fraction);
      },
      [](const Args& args, O* o) {
        o->filter.init.max_sigma_fraction = args.Get("init-max-sigma-fraction") == "none"
                                                ? std::numeric_limits<double>::infinity()
                                                : args.GetFinite("init-max-sigma-fraction");
      });
  return f;
}

// Multi-user EKF with each landmark's power in the state: how it reads the
// landmarks an earlier session placed.
OptionFlags<SessionTrackerOptions> LoadedLandmarkFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Custom(
      {"loaded-max-sigma-fraction", "F",
       "multi-user-ekf: a landmark an earlier session's filter placed (not a --map file's) "
       "corrects an RSSI reading only where its position sigma relative to the pose is below "
       "this fraction of their distance (at least 1 m); the others are skipped "
       "(readings_deferred); a number >= 0.01, init (--init-max-sigma-fraction's) or none (no "
       "test)"},
      "filter.loaded_max_sigma_fraction",
      [](const O& o) {
        const double f = o.filter.loaded_max_sigma_fraction;
        return std::isnan(f)   ? std::string("init")
               : std::isinf(f) ? std::string("none")
                               : DefaultText(f);
      },
      [](const Args& args, O* o) {
        const std::string v = args.Get("loaded-max-sigma-fraction");
        o->filter.loaded_max_sigma_fraction = v == "none" ? std::numeric_limits<double>::infinity()
                                              : v == "init"
                                                  ? std::numeric_limits<double>::quiet_NaN()
                                                  : args.GetFinite("loaded-max-sigma-fraction");
      });
  return f;
}

// --method particle with a floor plan only (otherwise it does not apply).
OptionFlags<SessionTrackerOptions> WalkableFlags() {
  OptionFlags<SessionTrackerOptions> f;
  f.Number("walkable-sigma-m", "M",
           "with --floor-plan, --method particle: how far outside the walkable area a pose may "
           "be (m)",
           "walkable_sigma_m",
           [](SessionTrackerOptions& o) -> double& { return o.walkable_sigma_m; });
  return f;
}

// The EKF's corrections (not dead reckoning), sessions and plaza.
OptionFlags<SessionTrackerOptions> CheckFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Integer<int>(
      "landmark-check-window", "N",
      "take a landmark out of the state (and place it afresh) when its last N normalised "
      "squared innovations fail the chi-square test at --landmark-check-level; 0 = no check",
      "filter.landmark_check_window", [](O& o) -> int& { return o.filter.landmark_check_window; },
      0, 10000);
  f.Number("landmark-check-level", "P", "the landmark check's chi-square level, in (0.5, 1)",
           "filter.landmark_check_level",
           [](O& o) -> double& { return o.filter.landmark_check_level; });
  return f;
}

// The session EKF (ekf-slam, multi-user-ekf) only.
OptionFlags<SessionTrackerOptions> EkfSessionFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("scan-weight", "W",
           "session EKF: a scan's readings of landmarks in the state weigh together as W readings "
           "(each one's variance times n / W for n > W); 0 = each reading alone, else >= 1 (with "
           "the grid update: the landmarks this filter places)",
           "scan_weight", [](O& o) -> double& { return o.scan_weight; });
  return f;
}

// multi-user-ekf only (the grid reads a map).
OptionFlags<SessionTrackerOptions> MultiUserFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Choice<ScanUpdate>(
      "scan-update", "HOW",
      "multi-user-ekf with --map, rssi form: a scan's readings of the map's landmarks correct the "
      "EKF one by one, linearised, and move those landmarks (readings), or update the position "
      "at once by their likelihood on a grid as the particles weigh a scan, the map's landmarks "
      "held as the map has them (grid, and auto); readings of landmarks the filter places are "
      "corrected one by one either way; the report's scan_update says which ran",
      "scan_update", [](O& o) -> ScanUpdate& { return o.scan_update; },
      {{"auto", ScanUpdate::kAuto},
       {"readings", ScanUpdate::kReadings},
       {"grid", ScanUpdate::kGrid}});
  return f;
}

// The session EKF with a floor plan only.
OptionFlags<SessionTrackerOptions> EkfWalkableFlags() {
  using O = SessionTrackerOptions;
  OptionFlags<O> f;
  f.Number("ekf-walkable-sigma-m", "M",
           "session EKF with --floor-plan: sigma of its correction towards the walkable area "
           "after each step (m; with the grid update, of the plan's weight exp(-d^2 / 2 sigma^2) "
           "on the grid)",
           "ekf_walkable_sigma_m", [](O& o) -> double& { return o.ekf_walkable_sigma_m; });
  return f;
}

// --method particle only.
OptionFlags<ParticleMapMatcherOptions> ParticleFlags() {
  using O = ParticleMapMatcherOptions;
  OptionFlags<O> f;
  f.Integer<int>(
      "particles", "N", "--method particle: particles", "particles",
      [](O& o) -> int& { return o.particles; }, 10, 1000000);
  f.Integer<std::uint64_t>(
      "seed", "N", "--method particle: random seed", "seed",
      [](O& o) -> std::uint64_t& { return o.seed; }, 0, 1000000000);
  f.Number("step-scale-prior", "S", "--method particle: prior mean of the step-length scale",
           "step_scale", [](O& o) -> double& { return o.step_scale; });
  f.Number("step-scale-sigma", "S", "--method particle: prior sigma of the step-length scale",
           "step_scale_sigma", [](O& o) -> double& { return o.step_scale_sigma; });
  f.Number("resample-jitter-m", "M",
           "--method particle: position noise added to the particles after each resampling "
           "(m; 0 with a tight --walkable-sigma-m starves them)",
           "resample_jitter_m", [](O& o) -> double& { return o.resample_jitter_m; });
  f.Number(
      "heading-bias-sigma-deg", "DEG", "--method particle: prior sigma of the heading bias (deg)",
      "heading_bias_sigma_rad", [](O& o) -> double& { return o.heading_bias_sigma_rad; }, kPi, 180);
  return f;
}

// --method particle with --map only.
OptionFlags<ParticleMapMatcherOptions> ParticleWifiFlags() {
  using O = ParticleMapMatcherOptions;
  OptionFlags<O> f;
  f.Number("wifi-weight", "W",
           "--method particle with --map: exponent on each scan's WiFi likelihood over its "
           "number of readings (a scan weighs as one reading; 0 = the floor plan alone)",
           "wifi_weight", [](O& o) -> double& { return o.wifi_weight; });
  return f;
}

// Plaza's filter: radio ranges, placed from fewer readings, no step scale.
SessionTrackerOptions PlazaDefaults() {
  SessionTrackerOptions o;
  o.filter = RangeSlamOptions{};
  o.measurement = RssiMeasurement::kRange;
  return o;
}

int TrackPlaza(const Args& args, const std::string& method, const LandmarkMap* map) {
  const PlazaData d = ReadPlaza(args.Get("input"));
  SessionTrackerOptions options = PlazaDefaults();
  MotionNoiseFlags().Apply(args, &options);
  if (method != "dr") {
    FilterFlags().Apply(args, &options);
    CheckFlags().Apply(args, &options);
  }
  RangeSlamEkf ekf(options.filter);
  if (map != nullptr) ekf.LoadMap(ToSlamMap(*map));
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  if (!d.truth.empty()) start << d.truth[0].x_m, d.truth[0].y_m, d.truth[0].yaw_radians;
  ekf.SetPose(start, Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
  const double sigma = args.GetDouble("range-sigma-m", 0.01, 100);
  const auto t0 = std::chrono::steady_clock::now();
  ScoreInput sc;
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
                        {"landmarks_placed", ekf.landmarks_placed()},
                        {"landmarks_reset", ekf.landmarks_reset()},
                        {"landmarks_dropped", ekf.landmarks_dropped()},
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

// The EKF's innovations larger than its covariance predicts: their mean
// NIS above what n chi-square(1) readings reach once in a thousand
// (chi-square(n) / n at 0.999; the gate cuts their tail, so a consistent
// filter stays below it). Empty when consistent or under 10 readings.
std::string NisWarning(const std::string& session, const SessionTrack& t) {
  if (t.nis_readings < 10 || !std::isfinite(t.nis_mean)) return "";
  const int n = static_cast<int>(std::min<std::size_t>(t.nis_readings, 1000000));
  const double bound = ChiSquareQuantile(n, 0.999) / n;
  if (!(t.nis_mean > bound)) return "";
  std::ostringstream w;
  w << std::setprecision(3) << "session '" << session
    << "': the EKF's innovations are larger than its covariance predicts (mean NIS " << t.nis_mean
    << " over " << t.nis_readings << " readings; a consistent filter's is about 1, under " << bound
    << " here): its reported uncertainty is too small (overconfident), its landmarks or "
       "its RSSI noise (--rssi-sigma-db) wrong for this walk";
  return w.str();
}

// One session's row of the report.
nlohmann::json SessionRow(const SessionTrack& t, const Session& s, const GroundTruth* truth) {
  nlohmann::json row = {
      {"session", s.id},
      {"method", ToString(t.method)},
      {"steps", t.steps},
      {"readings_used", t.readings_used},
      {"readings_gated", t.readings_gated},
      {"nis_readings", t.nis_readings},
      {"nis_mean", std::isfinite(t.nis_mean) ? nlohmann::json(t.nis_mean) : nlohmann::json()},
      {"readings_deferred", t.readings_deferred},
      {"landmarks_initialised", t.landmarks_initialised},
      {"landmarks_placed", t.landmarks_placed},
      {"landmarks_reset", t.landmarks_reset},
      {"landmarks_dropped", t.landmarks_dropped},
      {"odometry_scale", t.odometry_scale},
      {"rssi_offset_db", t.rssi_offset_db},
      {"scan_update", t.method == TrackMethod::kEkfSlam || t.method == TrackMethod::kMultiUserEkf
                          ? (t.scan_update_grid ? "grid" : "readings")
                          : "none"},
      {"walkable_corrections", t.walkable_corrections},
      {"particle_resamples", t.particle_resamples},
      {"particle_scans_used", t.particle_scans_used},
      {"seconds", t.seconds}};
  if (t.method != TrackMethod::kParticle) {  // the EKF's (dr's covariance too)
    row["heading_error_from"] = t.heading_error_from;
    // The process's sigma and length only where one is modelled (measured
    // or given), as build-map's per_session: without one, 0 deg would read
    // as a perfect heading.
    if (t.heading_error_from == "measured" || t.heading_error_from == "given") {
      row["heading_error_sigma_deg"] = t.heading_error_sigma_rad * 180.0 / kPi;
      row["heading_error_length_m"] = t.heading_error_length_m;
    }
  }
  const std::vector<double> mark_errors = MarkErrorsM(t, s);
  if (!mark_errors.empty()) {
    row["mark_error_mean_m"] = Summarise(mark_errors).mean;
    row["mark_errors_m"] = mark_errors;
  }
  const SessionTruth* st = nullptr;
  if (truth != nullptr) {
    for (const SessionTruth& c : truth->sessions) {
      if (c.session_id == s.id) st = &c;
    }
  }
  if (st == nullptr) return row;
  const SessionTrackTruthScore score = ScoreAgainstTruth(t, *st, truth->aps);
  AddScores(score.input, &row);
  if (score.poses > 0 && t.has_covariance) {
    row["nees_mean"] = score.nees_mean;
    row["inside_2sigma_pct"] = score.inside_2sigma_pct;
    row["final_sigma_x_m"] = std::sqrt(t.final_covariance(0, 0));
    row["final_sigma_y_m"] = std::sqrt(t.final_covariance(1, 1));
  }
  if (!score.landmark_errors_m.empty()) {
    const std::vector<double>& le = score.landmark_errors_m;
    const Stats ls = Summarise(le);
    row["landmark_error_mean_m"] = ls.mean;
    double var = 0;
    for (double v : le) var += (v - ls.mean) * (v - ls.mean) / le.size();
    row["landmark_error_sd_m"] = std::sqrt(var);
  }
  return row;
}

// --out: the pose after every step and its 1-sigma from the filter (none
// for the particles); an id with a comma, quote or line break is quoted.
void AppendPoses(const SessionTrack& t, std::string* csv) {
  const std::string csv_id = CsvField(t.session_id);
  char buf[256];
  for (std::size_t k = 0; k < t.t_ns.size(); ++k) {
    if (!t.has_covariance) {
      std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,,\n", NsToSeconds(t.t_ns[k]), t.xy_m[k].x(),
                    t.xy_m[k].y());
    } else {
      std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,%.3f,%.3f\n", NsToSeconds(t.t_ns[k]),
                    t.xy_m[k].x(), t.xy_m[k].y(), std::sqrt(t.covariance[k](0, 0)),
                    std::sqrt(t.covariance[k](1, 1)));
    }
    *csv += csv_id + buf;
  }
}

SessionTrackerOptions SessionOptionsFromFlags(const Args& args, TrackMethod method) {
  SessionTrackerOptions o;
  o.method = method;
  // Flags read only where they apply: the others are reported as not
  // applying (main.cc), not silently taken.
  const bool ekf = method == TrackMethod::kEkfSlam || method == TrackMethod::kMultiUserEkf;
  if (method != TrackMethod::kParticle) {
    MotionNoiseFlags().Apply(args, &o);
    HeadingErrorFlags().Apply(args, &o);
  }
  // The particles read a scan's readings only against a map.
  if (ekf || (method == TrackMethod::kParticle && args.Has("map"))) ReadingFlags().Apply(args, &o);
  if (ekf) {
    FilterFlags().Apply(args, &o);
    SessionFlags().Apply(args, &o);
  }
  if (method == TrackMethod::kMultiUserEkf) MultiUserFlags().Apply(args, &o);  // read below
  const bool grid = ekf && o.UsesGrid(args.Has("map"));
  if (ekf && o.measurement == RssiMeasurement::kRssi && !grid) RssiOffsetFlags().Apply(args, &o);
  if (ekf && o.FilterFor(nullptr, "").estimate_landmark_power) PowerFlags().Apply(args, &o);
  if (method == TrackMethod::kMultiUserEkf && o.FilterFor(nullptr, "").estimate_landmark_power) {
    LoadedLandmarkFlags().Apply(args, &o);
  }
  if (ekf) {
    CheckFlags().Apply(args, &o);
    EkfSessionFlags().Apply(args, &o);
    // The grid reads a scan as the particles do, with their sigma unless one is given.
    if (grid && args.Has("rssi-sigma-db")) o.particles.rssi_sigma_db = o.rssi_sigma_db;
    if (args.Has("floor-plan")) EkfWalkableFlags().Apply(args, &o);
  }
  if (method == TrackMethod::kParticle && args.Has("floor-plan")) {
    WalkableFlags().Apply(args, &o);
  } else if (method == TrackMethod::kParticle && args.Has("walkable-sigma-m")) {
    throw UsageError("--walkable-sigma-m needs --floor-plan DIR");
  }
  if (method == TrackMethod::kParticle) {
    if (!args.Has("floor-plan") && !args.Has("map")) {
      throw UsageError("--method particle needs --floor-plan DIR, --map FILE or both");
    }
    ParticleFlags().Apply(args, &o.particles);
    if (args.Has("map")) ParticleWifiFlags().Apply(args, &o.particles);
    // The particles' own RSSI sigma unless one is given (with --map: they read
    // no WiFi without one), within the EKF's bounds for the same flag.
    if (args.Has("map") && args.Has("rssi-sigma-db")) {
      o.particles.rssi_sigma_db = args.GetDouble("rssi-sigma-db", 0.1, 30);
    }
  }
  // Every given value is checked, also where its flag does not apply (a
  // typo is a typo): each table applied to a copy of the run's options, so
  // its bounds are checked in the run's context. The check does not count
  // as applying a flag (main.cc still says it was ignored).
  args.CheckOnly([&args, &o] {
    for (const OptionFlags<SessionTrackerOptions>& group :
         {MotionNoiseFlags(), HeadingErrorFlags(), ReadingFlags(), FilterFlags(), SessionFlags(),
          MultiUserFlags(), RssiOffsetFlags(), PowerFlags(), LoadedLandmarkFlags(), CheckFlags(),
          EkfSessionFlags(), EkfWalkableFlags(), WalkableFlags()}) {
      // Where the table applies: its flags' bounds, not the method's.
      SessionTrackerOptions copy = o;
      copy.method = TrackMethod::kMultiUserEkf;
      group.Apply(args, &copy);
    }
    for (const OptionFlags<ParticleMapMatcherOptions>& group :
         {ParticleFlags(), ParticleWifiFlags()}) {
      ParticleMapMatcherOptions copy = o.particles;
      group.Apply(args, &copy);
    }
  });
  return o;
}

// The map-seeded EKF's grid sigma: --rssi-sigma-db, else the map's
// ekf_grid_rssi_sigma_db when it was chosen tracking as this run does (with
// a floor plan or without), else the particles' default. Returns the JSON's
// grid_rssi_sigma_db and grid_rssi_sigma_from (null: no grid update).
nlohmann::json ApplyMapGridSigma(const Args& args, TrackMethod method, const LandmarkMap* model,
                                 SessionTrackerOptions* o, std::vector<std::string>* warnings,
                                 std::vector<std::string>* notes) {
  // Dead reckoning reads neither map nor plan (main.cc says --floor-plan was
  // ignored, as --map: not read here).
  if (method == TrackMethod::kDeadReckoning) return {};
  const bool plan = args.Has("floor-plan");
  // The particles weigh the map's WiFi by the same likelihood as the
  // seeded EKF's grid: where the map measured it to mislead walks like this
  // one (with or without a plan alike), that is said; the particles still
  // use it at their own sigma (their defaults are measured on their own).
  if (method == TrackMethod::kParticle && model != nullptr && !args.Has("rssi-sigma-db") &&
      model->ekf_grid_rssi_sigma_db == 0 && model->ekf_grid_with_plan == plan) {
    std::ostringstream w;
    w << "the map measured its WiFi to place its own held-out walks no better than without it "
         "(ekf_grid_rssi_sigma_db 0, measured "
      << (plan ? "with" : "without") << " a floor plan); the particles weigh it at their default "
      << o->particles.rssi_sigma_db << " dB (leave out --map, or give --rssi-sigma-db)";
    warnings->push_back(w.str());
  }
  if (method != TrackMethod::kMultiUserEkf || model == nullptr || !o->UsesGrid(true)) return {};
  std::string from = "default";
  if (args.Has("rssi-sigma-db")) {
    from = "--rssi-sigma-db";
  } else if (model->ekf_grid_rssi_sigma_db >= 0 && model->ekf_grid_with_plan == plan) {
    from = "map (ekf_grid_rssi_sigma_db)";
    if (model->ekf_grid_rssi_sigma_db > 0) {
      o->particles.rssi_sigma_db = model->ekf_grid_rssi_sigma_db;
    } else {
      o->particles.wifi_weight = 0;  // the map's WiFi measured to mislead: not used
      notes->push_back(
          "the map's WiFi is not used: when the map was built, its held-out walks were placed no "
          "better with it (ekf_grid_rssi_sigma_db 0); the filter keeps the dead reckoning" +
          std::string(plan ? " on the plan" : "") +
          " and its own landmarks of APs the map lacks (give --rssi-sigma-db DB to use it)");
    }
  } else if (model->ekf_grid_rssi_sigma_db >= 0) {
    from = std::string("default (the map's was chosen ") +
           (model->ekf_grid_with_plan ? "with" : "without") + " a floor plan)";
    // Said in the JSON and where a log keeps it (unless --quiet): the map's
    // measurement does not apply here.
    std::ostringstream w;
    w << "the map's ekf_grid_rssi_sigma_db was measured "
      << (model->ekf_grid_with_plan ? "with" : "without") << " a floor plan; tracking "
      << (plan ? "with" : "without") << " one uses the default " << o->particles.rssi_sigma_db
      << " dB (build the map " << (plan ? "with" : "without")
      << " --floor-plan to measure it for this)";
    warnings->push_back(w.str());
  }
  nlohmann::json j;
  if (o->particles.wifi_weight == 0) {
    j["grid_rssi_sigma_db"] = "off";
  } else {
    j["grid_rssi_sigma_db"] = o->particles.rssi_sigma_db;
  }
  j["grid_rssi_sigma_from"] = from;
  return j;
}

int TrackSessions(const Args& args, TrackMethod method, const LandmarkMap* model) {
  GroundTruth truth;
  if (args.Has("truth")) truth = ReadGroundTruth(args.Get("truth"));
  SessionTrackerOptions options = SessionOptionsFromFlags(args, method);
  // Said in the JSON and on stderr: a session of another floor than the
  // map's, a grid sigma the map measured for the other mode.
  std::vector<std::string> warnings, notes;
  const nlohmann::json grid_sigma =
      ApplyMapGridSigma(args, method, model, &options, &warnings, &notes);
  // A floor plan: each step is kept where people walk (map matching).
  std::unique_ptr<WalkableGrid> walkable;
  std::string plan_floor;  // the floor the plan names
  // The dead reckoning keeps to no plan: --floor-plan does not apply to it.
  if (method != TrackMethod::kDeadReckoning && args.Has("floor-plan")) {
    walkable = LoadFloorPlan(args.Get("floor-plan"), 0.25, &plan_floor);
  }
  SessionTracker tracker(options, model, walkable.get());
  // EKF SLAM's sessions that used none of their readings (no landmark met
  // the initialisation's bounds): their walks are their dead reckoning,
  // said once after them (a map's WiFi left unused says so above).
  const bool filter_without_map =
      model == nullptr && (method == TrackMethod::kEkfSlam || method == TrackMethod::kMultiUserEkf);
  std::size_t dead_reckoned = 0;
  nlohmann::json rows = nlohmann::json::array();
  std::set<std::string> seen;
  std::string csv = "session,t_s,x_m,y_m,sigma_x_m,sigma_y_m\n";  // --out
  Progress progress(args, "tracking", 0);
  auto print_warnings = [&] {
    if (args.Flag("quiet")) return;
    for (const std::string& w : warnings) std::cerr << "iloc track: warning: " << w << "\n";
  };
  if (!args.Flag("quiet")) {
    for (const std::string& n : notes) std::cerr << "iloc track: note: " << n << "\n";
  }
  // A session that fails stops the run; what was warned of before it is
  // still said on stderr, before the error.
  try {
    ForEachSession(
        args.Get("format"), args.GetAll("input"),
        [&](const Session& s) {
          progress.Step(s.id);
          if (!seen.insert(s.id).second) {
            throw UsageError("session '" + s.id +
                             "' is given twice: the map would learn from it twice");
          }
          if (s.marks.empty())
            throw UsageError("session '" + s.id +
                             "' has no marks within its IMU's time span (those outside it are "
                             "left out): the start is unknown");
          if (args.Has("truth")) CheckTruthOverlaps(truth, args.Get("truth"), s);
          if (model != nullptr) {
            const std::string w = OtherFloorWarning(*model, s);
            if (!w.empty()) warnings.push_back(w);
          }
          // A plan of another floor fits the walk into corridors it never
          // walked: refused, as refine does.
          if (walkable != nullptr) {
            const std::string w = OtherFloorPlanWarning(args.Get("floor-plan"), plan_floor, s);
            if (!w.empty()) {
              throw UsageError(w +
                               " (a plan of another floor fits the walk into corridors it "
                               "never walked: give its own floor's plan)");
            }
          }
          const SessionTrack t = tracker.Track(s);
          if (filter_without_map && t.readings_used == 0) ++dead_reckoned;
          const std::string nis = NisWarning(s.id, t);
          if (!nis.empty()) warnings.push_back(nis);
          rows.push_back(SessionRow(t, s, args.Has("truth") ? &truth : nullptr));
          // A walk with no step (a trace cut short, a phone at rest): said,
          // not a silent row that stays at its first mark.
          if (t.steps == 0) {
            warnings.push_back("session '" + s.id +
                               "': no step was detected, so its walk stays at its first mark "
                               "(a trace cut short, or a phone at rest?)");
          }
          if (args.Has("out")) AppendPoses(t, &csv);
        },
        "--format ilc");  // what reads ILC traces given with --format session
  } catch (...) {
    progress.Abandon();
    print_warnings();
    throw;
  }
  progress.Done();
  if (args.Has("truth")) CheckTruthCovers(truth, args.Get("truth"), {seen.begin(), seen.end()});
  if (args.Has("save-map") && tracker.has_map()) {
    WriteLandmarkMap(args.Get("save-map"), tracker.MadeMap());
  }
  // Written only once every session has been tracked: a failed run leaves
  // no partial trajectory file.
  if (args.Has("out")) WriteStringAtomically(args.Get("out"), csv);
  if (dead_reckoned > 0) {
    std::ostringstream n;
    n << "the EKF used no reading on " << dead_reckoned << " of " << rows.size()
      << " session(s), so those walks are their dead reckoning (readings_used 0): no landmark "
         "was placed (e.g. none met the initialisation's bounds, --init-max-sigma-fraction and "
         "--init-min-likelihood-share, or no reading above --min-rssi-dbm)";
    notes.push_back(n.str());
    if (!args.Flag("quiet")) std::cerr << "iloc track: note: " << notes.back() << "\n";
  }
  nlohmann::json out = {
      {"method", ToString(method)}, {"sessions", rows.size()}, {"per_session", rows}};
  out["warnings"] = warnings;  // always an array (PrintJson adds the inputs' warnings)
  print_warnings();
  if (!notes.empty()) out["notes"] = notes;
  // Over every session: the mean over all their marks after the first (each
  // mark weighs alike, as bench/ilc_floors.sh pools them), and over the
  // sessions of each session's mean.
  double sum = 0, session_sum = 0;
  std::size_t marks = 0, scored = 0;
  for (const nlohmann::json& row : rows) {
    if (!row.contains("mark_errors_m")) continue;
    for (const nlohmann::json& e : row["mark_errors_m"]) sum += e.get<double>();
    marks += row["mark_errors_m"].size();
    session_sum += row["mark_error_mean_m"].get<double>();
    ++scored;
  }
  if (marks > 0) {
    out["marks_scored"] = marks;
    out["mark_error_mean_m"] = sum / static_cast<double>(marks);
    out["sessions_scored"] = scored;
    out["session_mark_error_mean_m"] = session_sum / static_cast<double>(scored);
  }
  // One session: its row's fields at the top level too (as before), and the
  // same per_session as with many, so a script reads either the same way.
  if (rows.size() == 1) {
    nlohmann::json one = rows[0];
    for (const auto& [key, value] : out.items()) {
      if (!one.contains(key)) one[key] = value;
    }
    out = std::move(one);
  }
  if (!grid_sigma.is_null()) out.update(grid_sigma);
  PrintJson(out);  // the report is JSON with or without --json
  return 0;
}

// What the method and format cannot do.
void CheckTrackOutputs(const Args& args, const std::string& method, const std::string& format) {
  if (method == "particle" && format == "plaza") {
    throw UsageError("--method particle needs --format session or ilc");
  }
  if (method == "particle" && args.Has("save-map")) {
    throw UsageError("--save-map: map matching (--method particle) makes no map");
  }
  if (args.Has("save-map")) {
    if (method == "dr") throw UsageError("--save-map: dead reckoning (--method dr) makes no map");
    CheckOutputFile(args.Get("save-map"));
  }
  if (args.Has("out")) {
    if (format == "plaza")
      throw UsageError("--out: the tracked poses are written for --format session or ilc");
    CheckOutputFile(args.Get("out"));
  }
}

// --map, read once, refused when of the other kind (it would be used
// silently otherwise); empty without --map.
std::optional<LandmarkMap> ReadTrackMap(const Args& args, const std::string& format) {
  if (!args.Has("map")) return std::nullopt;
  LandmarkMap m = ReadLandmarkMap(args.Get("map"));
  const MeasurementKind want = format == "plaza" ? MeasurementKind::kRange : MeasurementKind::kRssi;
  if (m.kind != want) {
    throw UsageError("--map " + args.Get("map") + ": a " +
                     (m.kind == MeasurementKind::kRange ? "range-beacon" : "WiFi RSSI") +
                     " map, but --format " + format + " needs a " +
                     (want == MeasurementKind::kRange ? "range-beacon" : "WiFi RSSI") + " map");
  }
  return m;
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
      "--format ilc: PATH... are ILC traces or folders of them, read as iloc import reads them\n"
      "and tracked as sessions.\n"
      "The report on stdout is always one JSON object (with or without --json).";
  c.flags = {
      {"method", "METHOD",
       "dr|ekf-slam|multi-user-ekf|particle (session: map matching over --floor-plan, and "
       "with --map WiFi against the map)",
       "", true},
      {"format", "FORMAT", "plaza|session|ilc", "plaza"},
      {"input", "PATH", "recording (plaza: the file prefix); session, ilc: files or folders", "",
       true, true},
      {"map", "FILE",
       "iloc.map/1 map to start from (multi-user-ekf); particle: the APs its "
       "readings are weighed against"},
      {"save-map", "FILE", "write the landmarks and their covariance (iloc.map/1)"},
      {"out", "FILE",
       "session, ilc: write the tracked poses, one row per step (CSV: session,t_s,x_m,"
       "y_m,sigma_x_m,sigma_y_m; no sigmas for particles)"},
      {"truth", "FILE", "session, ilc: iloc.truth/1 for scoring"},
      {"floor-plan", "DIR",
       "session, ilc: a floor plan (an ILC floor folder); every step of the "
       "filters is kept where people walk"},
      {"range-sigma-m", "M", "plaza: range noise (m)", "0.5"},
  };
  const SessionTrackerOptions defaults;
  for (FlagSpec& f : MotionNoiseFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : HeadingErrorFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : FilterFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : ReadingFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : SessionFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : RssiOffsetFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : PowerFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : CheckFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : EkfSessionFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : MultiUserFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : LoadedLandmarkFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : EkfWalkableFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : WalkableFlags().Specs(defaults)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : ParticleFlags().Specs(defaults.particles)) c.flags.push_back(std::move(f));
  for (FlagSpec& f : ParticleWifiFlags().Specs(defaults.particles)) c.flags.push_back(std::move(f));
  c.run = [](const Args& args) {
    const std::string method =
        args.GetChoice("method", {"dr", "ekf-slam", "multi-user-ekf", "particle"});
    const std::string format = args.GetChoice("format", {"plaza", "session", "ilc"});
    // Plaza (the default) reads a file prefix: a trace of another format
    // given without --format is said as what it is.
    if (format == "plaza") {
      for (const std::string& in : args.GetAll("input")) {
        const bool session = IsSessionFileName(in);
        if (IsIlcPathFile(in) || session) {
          throw UsageError("--input " + in + ": " +
                           (session ? "a session file: --format session"
                                    : "an ILC path file: "
                                      "--format ilc") +
                           " reads it (--format plaza, the default, reads a file prefix)");
        }
      }
    }
    CheckTrackOutputs(args, method, format);
    // Dead reckoning reads no map: --map does not apply to it (main.cc says so).
    const std::optional<LandmarkMap> map =
        method == "dr" ? std::nullopt : ReadTrackMap(args, format);
    const LandmarkMap* model = map ? &*map : nullptr;
    if (format != "plaza" && method == "ekf-slam" && model != nullptr) {
      std::cerr << "iloc track: note: --method ekf-slam takes --map's path loss and phone "
                   "offsets, not its landmarks (--method multi-user-ekf starts from them)\n";
    }
    if (format != "plaza") {
      const TrackMethod m = method == "dr"         ? TrackMethod::kDeadReckoning
                            : method == "ekf-slam" ? TrackMethod::kEkfSlam
                            : method == "particle" ? TrackMethod::kParticle
                                                   : TrackMethod::kMultiUserEkf;
      return TrackSessions(args, m, model);
    }
    if (method == "multi-user-ekf" && !args.Has("map")) {
      throw UsageError("--method multi-user-ekf needs --map FILE (a map saved by an earlier run)");
    }
    return TrackPlaza(args, method, model);
  };
  return c;
}

}  // namespace iloc::tools
