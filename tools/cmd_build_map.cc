// iloc build-map and iloc refine: the offline solver from the command line.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <unistd.h>

#include "commands.h"
#include "iloc/core/angles.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/core/walkable_grid.h"
#include "iloc/io/map_io.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/io/radio_map_io.h"
#include "iloc/solvers/fingerprint_table.h"
#include "iloc/solvers/global_start.h"
#include "iloc/solvers/radio_locators.h"
#include "iloc/solvers/build_outputs.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/map_changes.h"
#include "iloc/solvers/refine.h"
#include "iloc/solvers/seeded_ekf_choice.h"
#include "iloc/solvers/session_tracker.h"
#include "iloc/solvers/track_builder.h"
#include "map_outputs.h"
#include "option_flags.h"
#include "scoring.h"

namespace iloc::tools {
namespace {

// The map builder's flags, bound to MapBuilderOptions (option_flags.h): the
// defaults that --help shows are those of the struct the command starts
// from (BuildMapDefaults(), RefineSolverDefaults()). The plan's sigma is
// bound apart: it applies only with --floor-plan.
OptionFlags<MapBuilderOptions> MapBuilderFlags() {
  using O = MapBuilderOptions;
  OptionFlags<O> f;
  f.Custom(
      {"anchors", "WHICH", "marks used as anchors: none|all|first|first-last|every:K"}, "anchors",
      [](const O& o) { return o.anchors.ToString(); },
      [](const Args& args, O* o) {
        try {
          o->anchors = AnchorPolicy::Parse(args.Get("anchors"));
        } catch (const std::invalid_argument& e) {
          throw UsageError(std::string("--") + e.what());
        }
      });
  f.Number("anchor-sigma-m", "M", "anchor (marked location) sigma (m)", "anchor_sigma_m",
           [](O& o) -> double& { return o.anchor_sigma_m; });
  f.Number("rssi-sigma-db", "DB", "RSSI noise (dB)", "rssi_sigma_db",
           [](O& o) -> double& { return o.rssi_sigma_db; });
  f.Number("range-sigma-m", "M", "range noise (m, plaza)", "range_sigma_m",
           [](O& o) -> double& { return o.range_sigma_m; });
  f.Choice<O::Loss>(
      "loss", "LOSS", "robust loss on the radio residuals", "loss",
      [](O& o) -> O::Loss& { return o.loss; },
      {{"cauchy", O::Loss::kCauchy}, {"huber", O::Loss::kHuber}, {"none", O::Loss::kNone}});
  f.Number("loss-scale", "SIGMAS", "robust loss scale, in sigmas", "loss_scale",
           [](O& o) -> double& { return o.loss_scale; });
  // Given explicitly, --a-dbm and --gamma start a shared pair even against
  // a prior map (else the map's medians do).
  f.Custom(
      {"a-dbm", "DBM",
       "path-loss A (RSSI at 1 m, dBm): start value and prior mean (a shared pair "
       "against a map starts from the map's median unless this or --gamma is given)"},
      "initial_path_loss.a_dbm", [](const O& o) { return DefaultText(o.initial_path_loss.a_dbm); },
      [](const Args& args, O* o) {
        o->initial_path_loss.a_dbm = args.GetFinite("a-dbm");
        o->shared_path_loss_from_prior = false;
      });
  f.Number("a-sigma-db", "DB", "prior sigma of A (dB)", "path_loss_a_sigma_db",
           [](O& o) -> double& { return o.path_loss_a_sigma_db; });
  f.Custom(
      {"gamma", "G", "path-loss exponent: start value"}, "initial_path_loss.gamma",
      [](const O& o) { return DefaultText(o.initial_path_loss.gamma); },
      [](const Args& args, O* o) {
        o->initial_path_loss.gamma = args.GetFinite("gamma");
        o->shared_path_loss_from_prior = false;
      });
  f.Number("device-offset-sigma-db", "DB", "prior sigma of each device's RSSI offset (dB)",
           "device_offset_sigma_db", [](O& o) -> double& { return o.device_offset_sigma_db; });
  f.Custom(
      {"device-offsets", "HOW",
       "an RSSI offset per device: on | off (held at the prior map's, else 0 dB) | auto "
       "(with two devices or more, solved both ways with blocks of readings held out; off "
       "unless on predicts them better, summary.json models; one device: on)"},
      "estimate_device_offsets choose_device_offsets",
      [](const O& o) {
        return std::string(o.choose_device_offsets     ? "auto"
                           : o.estimate_device_offsets ? "on"
                                                       : "off");
      },
      [](const Args& args, O* o) {
        const std::string how = args.GetChoice("device-offsets", {"on", "off", "auto"});
        o->estimate_device_offsets = how != "off";
        o->choose_device_offsets = how == "auto";
      });
  f.Custom(
      {"path-loss", "MODEL",
       "per-ap (A, gamma per AP) | shared (one pair) | fixed (held at --a-dbm, --gamma: a "
       "known model) | auto (per-ap or shared, solved both ways with blocks of readings held "
       "out; shared unless per-ap predicts them better, summary.json models)"},
      "per_ap_path_loss choose_path_loss",
      [](const O& o) {
        return std::string(o.fixed_path_loss    ? "fixed"
                           : o.choose_path_loss ? "auto"
                           : o.per_ap_path_loss ? "per-ap"
                                                : "shared");
      },
      [](const Args& args, O* o) {
        const std::string model =
            args.GetChoice("path-loss", {"per-ap", "shared", "fixed", "auto"});
        o->per_ap_path_loss = model == "per-ap" || model == "auto";
        o->fixed_path_loss = model == "fixed";
        o->choose_path_loss = model == "auto";
      });
  f.Custom(
      {"shared-path-loss", "", "the same as --path-loss shared"}, "",
      [](const O&) { return std::string(); },
      [](const Args& args, O* o) {
        if (args.Has("path-loss")) {
          throw UsageError("--shared-path-loss and --path-loss exclude each other");
        }
        o->per_ap_path_loss = false;
        o->fixed_path_loss = false;
        o->choose_path_loss = false;
      });
  f.Custom(
      {"range-calibration", "WHEN", "estimate a range scale and offset: auto (plaza) | on | off"},
      "estimate_range_calibration", [](const O&) { return std::string("auto"); },
      [](const Args& args, O* o) {
        const std::string cal = args.GetChoice("range-calibration", {"auto", "on", "off"});
        if (cal != "auto") o->estimate_range_calibration = cal == "on";
      });
  f.OnOff("coarse-to-fine", "first solve with loose sigmas and held path loss", "coarse_to_fine",
          [](O& o) -> bool& { return o.coarse_to_fine; });
  f.Choice<O::MultiStart>(
      "multi-start", "WHEN",
      "where no map is held, solve both from the trilaterated start and through the coarse "
      "stage (--coarse-to-fine says which first), each re-seeded, and keep the lower cost "
      "(summary starts_tried, start_kept_how); auto: where a walk has fewer than two anchors",
      "multi_start", [](O& o) -> O::MultiStart& { return o.multi_start; },
      {{"auto", O::MultiStart::kAuto}, {"on", O::MultiStart::kOn}, {"off", O::MultiStart::kOff}});
  f.Integer<int>(
      "max-iterations", "N", "Levenberg-Marquardt iterations per stage", "max_iterations",
      [](O& o) -> int& { return o.max_iterations; }, 1, 100000);
  f.Choice<bool>("set-aside", "HOW",
                 "on: a session, AP or device that does not fit is set aside (with its reason in "
                 "summary.json) and the rest solved again, and build-map sets aside an input file "
                 "that cannot be read or tracked (its file and line in excluded_sessions); off: "
                 "the one makes the solution not usable, the other is an error",
                 "set_aside_outliers", [](O& o) -> bool& { return o.set_aside_outliers; },
                 {{"on", true}, {"off", false}});
  f.Integer<int>(
      "threads", "N", "threads for Ceres (more than the machine's cores are not used)", "threads",
      [](O& o) -> int& { return o.threads; }, 1, 256);
  f.Choice<ceres::LinearSolverType>(
      "linear-solver", "NAME",
      "sparse-normal-cholesky (exact, SuiteSparse), cgnr (conjugate gradients, less memory on "
      "large jobs) or dense-qr (tiny problems)",
      "linear_solver", [](O& o) -> ceres::LinearSolverType& { return o.linear_solver; },
      {{"sparse-normal-cholesky", ceres::SPARSE_NORMAL_CHOLESKY},
       {"cgnr", ceres::CGNR},
       {"dense-qr", ceres::DENSE_QR}});
  f.OnOff("covariance", "AP covariances (ceres::Covariance)", "compute_covariance",
          [](O& o) -> bool& { return o.compute_covariance; });
  // The heading: its bias, then the drift's size, then whether it drifts
  // (which reads both).
  f.Custom(
      {"heading-bias", "ON", "estimate a heading bias per session: on|off"},
      "estimate_heading_bias",
      [](const O& o) { return std::string(o.estimate_heading_bias ? "on" : "off"); },
      [](const Args& args, O* o) {
        o->estimate_heading_bias = args.GetChoice("heading-bias", {"on", "off"}) == "on";
        // No bias, nothing for a drift to turn.
        if (!o->estimate_heading_bias) o->choose_heading_drift = false;
      });
  f.Number(
      "heading-bias-sigma-deg", "DEG", "prior sigma of the heading bias (degrees)",
      "heading_bias_sigma_radians", [](O& o) -> double& { return o.heading_bias_sigma_radians; },
      kPi, 180);
  f.Custom(
      {"heading-drift-deg", "DEG",
       "the heading drift's random walk per square-root metre walked (given alone: "
       "--heading-drift on)"},
      "auto_heading_drift_sigma_rad_per_sqrt_m heading_drift_sigma_rad_per_sqrt_m",
      [](const O& o) { return DefaultText(o.auto_heading_drift_sigma_rad_per_sqrt_m * 180 / kPi); },
      [](const Args& args, O* o) {
        const double drift = args.GetFinite("heading-drift-deg") * kPi / 180;
        if (drift < 0) throw UsageError("--heading-drift-deg: must be >= 0");
        if (drift > 0) o->auto_heading_drift_sigma_rad_per_sqrt_m = drift;
        if (!args.Has("heading-drift")) {  // alone: on at this size (0: off)
          o->heading_drift_sigma_rad_per_sqrt_m = drift;
          o->choose_heading_drift = false;
        }
      });
  f.Custom(
      {"heading-drift", "HOW",
       "with --heading-bias on, whether the heading also drifts (a random walk of "
       "--heading-drift-deg per square-root metre walked): off | on | auto (solved both "
       "ways with blocks of readings held out; the model that predicts them better is "
       "kept, summary.json models)"},
      "heading_drift_sigma_rad_per_sqrt_m",
      [](const O& o) {
        return std::string(o.choose_heading_drift                     ? "auto"
                           : o.heading_drift_sigma_rad_per_sqrt_m > 0 ? "on"
                                                                      : "off");
      },
      [](const Args& args, O* o) {
        const std::string mode = args.GetChoice("heading-drift", {"auto", "on", "off"});
        if (mode != "off" && !o->estimate_heading_bias) {
          throw UsageError("--heading-drift " + mode +
                           " needs --heading-bias on (the drift turns the bias)");
        }
        if (mode != "off" && args.Has("heading-drift-deg") &&
            !(args.GetFinite("heading-drift-deg") > 0)) {
          throw UsageError("--heading-drift " + mode + " needs --heading-drift-deg > 0");
        }
        o->choose_heading_drift = mode == "auto";
        o->heading_drift_sigma_rad_per_sqrt_m =
            mode == "on" ? o->auto_heading_drift_sigma_rad_per_sqrt_m : 0.0;
      });
  f.Custom(
      {"step-scale", "WHEN",
       "estimate a step-length scale per session: auto (unless it trades exactly with an "
       "estimated range scale; with RSSI and every anchor at one place, the scales' mean held at "
       "1, as nothing but the priors sees it) | on (estimated, the mean left to the priors) | "
       "off"},
      "estimate_step_scale",
      [](const O& o) {
        return std::string(!o.estimate_step_scale ? "off" : o.force_step_scale ? "on" : "auto");
      },
      [](const Args& args, O* o) {
        const std::string scale = args.GetChoice("step-scale", {"auto", "on", "off"});
        o->estimate_step_scale = scale != "off";
        o->force_step_scale = scale == "on";
      });
  f.Integer<std::size_t>(
      "min-readings", "N", "APs read fewer times are not used", "min_readings",
      [](O& o) -> std::size_t& { return o.min_readings; }, 1, 1000000000);
  f.Number("max-ap-sigma-out-m", "M",
           "solved APs with a larger position sigma are left out of the map (m)", "max_ap_sigma_m",
           [](O& o) -> double& { return o.max_ap_sigma_m; });
  f.Custom(
      {"reseed-rounds", "N|auto",
       "after the joint solve, each AP searched for over the region its readings were taken in "
       "(all else held) and moved where they fit clearly better; the problem solved again and "
       "kept only at a lower cost; up to N times (0: off; auto: 5 where the two starts of "
       "--multi-start run, else 0; summary aps_reseeded)"},
      "reseed_rounds",
      [](const O& o) {
        return o.reseed_rounds < 0 ? std::string("auto") : std::to_string(o.reseed_rounds);
      },
      [](const Args& args, O* o) {
        const std::string v = args.Get("reseed-rounds");
        if (v == "auto") {
          o->reseed_rounds = -1;
          return;
        }
        try {
          o->reseed_rounds = static_cast<int>(args.GetInt("reseed-rounds", 0, 100));
        } catch (const UsageError&) {
          throw UsageError("--reseed-rounds: '" + v + "' is not auto or an integer in [0, 100]");
        }
      });
  f.Number("min-spread-m", "M",
           "APs read from a smaller spread (the smaller principal spread of the reading "
           "positions) are not used (m)",
           "min_spread_m", [](O& o) -> double& { return o.min_spread_m; });
  return f;
}

// build-map's own (WiFi sessions): the choice of refine's settings.
OptionFlags<MapBuilderOptions> RefineWeightFlags() {
  OptionFlags<MapBuilderOptions> f;
  f.Choice<bool>("refine-weight", "HOW",
                 "sessions: the RSSI sigma (4, 8, 16, 32 dB, or 1000: the WiFi ignored) that "
                 "iloc refine uses against this map, with --floor-plan the start it keeps, and "
                 "the heading drift it models (off, 3, 6, 12 deg per sqrt(m)), chosen by "
                 "held-out marks (half the sessions refined against a map of the others; "
                 "map.json refine_rssi_sigma_db, refine_start and "
                 "refine_heading_drift_deg_per_sqrt_m, summary.json models); on the same "
                 "halves, the grid sigma of the map-seeded EKF (6, 12, 24 dB or off; "
                 "ekf_grid_rssi_sigma_db, with --floor-plan for tracking with the plan)",
                 "choose_refine_rssi_sigma",
                 [](MapBuilderOptions& o) -> bool& { return o.choose_refine_rssi_sigma; },
                 {{"auto", true}, {"off", false}});
  return f;
}

OptionFlags<MapBuilderOptions> FloorPlanFlags() {
  OptionFlags<MapBuilderOptions> f;
  f.Number("walkable-sigma-m", "M",
           "with --floor-plan: how far outside the walkable area a pose may be (m)",
           "walkable_sigma_m", [](MapBuilderOptions& o) -> double& { return o.walkable_sigma_m; });
  f.Number("disagreement-margin-m", "M",
           "refine with --floor-plan: a refined path farther on average than this (m) plus 1.5 "
           "times its dead reckoning's distance to the particles over the plan from both of them "
           "is not usable (M >= 0; 0 = off)",
           "refine_disagreement_margin_m",
           [](MapBuilderOptions& o) -> double& { return o.refine_disagreement_margin_m; });
  return f;
}

// How build-map and refine read sessions into tracks (TrackFromSessionOptions).
OptionFlags<TrackFromSessionOptions> TrackFlags() {
  using O = TrackFromSessionOptions;
  OptionFlags<O> f;
  f.Integer<std::size_t>(
      "max-readings-per-scan", "N", "sessions: only the N strongest readings of a scan (0 = all)",
      "max_readings_per_scan", [](O& o) -> std::size_t& { return o.max_readings_per_scan; }, 0,
      1000000);
  f.Number("min-rssi-dbm", "DBM", "sessions: weaker readings are not used (dBm)", "min_rssi_dbm",
           [](O& o) -> double& { return o.min_rssi_dbm; });
  f.Number("node-merge-s", "S", "sessions: readings heard closer in time share a pose node (s)",
           "node_merge_s", [](O& o) -> double& { return o.node_merge_s; });
  f.Number("max-reading-age-s", "S",
           "sessions: readings first reported longer after they were heard are not used (s)",
           "max_reading_age_s", [](O& o) -> double& { return o.max_reading_age_s; });
  f.Number("step-sigma-m", "M", "sessions: odometry noise per step, length (m)",
           "step_length_sigma_m", [](O& o) -> double& { return o.step_length_sigma_m; });
  f.Number(
      "heading-sigma-deg", "DEG",
      "sessions: odometry noise per step, heading (degrees), where the heading error is not "
      "measured",
      "heading_sigma_radians", [](O& o) -> double& { return o.heading_sigma_radians; }, kPi, 180);
  f.Custom(
      {"heading-error", "WHEN",
       "sessions: the odometry's heading error: measured (each session's heading source "
       "against its gyroscope, as the EKF measures it: a Gauss-Markov process correlated "
       "within each node-to-node displacement, plus 1 deg per step; no gyroscope or under "
       "30 steps: --heading-sigma-deg) | off (--heading-sigma-deg per step, independent; "
       "track's --heading-error also takes a sigma in degrees, build-map's does not)",
       "measured"},
      "measure_heading_error",
      [](const O& o) { return std::string(o.measure_heading_error ? "measured" : "off"); },
      [](const Args& args, O* o) {
        o->measure_heading_error =
            args.GetChoice("heading-error", {"measured", "off"}) == "measured";
      });
  return f;
}

// The command's map builder options: its defaults (build-map's or
// refine's), then the flags given.
MapBuilderOptions OptionsFromFlags(const Args& args, bool plaza, bool refine) {
  MapBuilderOptions o = refine ? RefineSolverDefaults() : BuildMapDefaults();
  // Range beacons: no refine settings to choose (they are for WiFi), and
  // the range calibration estimated unless --range-calibration says.
  if (plaza) o.choose_refine_rssi_sigma = false;
  o.estimate_range_calibration = plaza;
  MapBuilderFlags().Apply(args, &o);
  // Against the map refine holds (--hold fixed, the default) no AP is
  // re-seeded and no second start is solved.
  const bool held = refine && !(args.Has("hold") && args.Get("hold") == "soft");
  if (held && args.Has("reseed-rounds") && o.reseed_rounds != 0) {
    Warn("iloc " + args.command(),
         "--reseed-rounds does not apply here and was ignored (refine holds the map's APs)");
  }
  if (held && args.Has("multi-start") && o.multi_start != MapBuilderOptions::MultiStart::kOff) {
    Warn("iloc " + args.command(),
         "--multi-start does not apply here and was ignored (refine holds the map's APs, "
         "--hold fixed; its starts are the walk's: --global-start, --keep-start)");
  }
  // The range model's flags on WiFi: read by the table, but they change
  // nothing; said as main.cc says it of a flag never read (also --quiet).
  if (!plaza) {
    for (const char* flag : {"range-sigma-m", "range-calibration"}) {
      if (args.Has(flag)) {
        Warn("iloc " + args.command(), std::string("--") + flag +
                                           " does not apply here and was ignored (ranges: "
                                           "--format plaza)");
      }
    }
  }
  // Against the map refine holds, per-AP holds the map's pairs and its
  // devices' offsets: neither is then the richer model to choose.
  if (refine && o.choose_path_loss) {
    throw UsageError(
        "--path-loss auto: build-map chooses it; refine takes per-ap, shared or fixed");
  }
  if (refine && o.choose_device_offsets) {
    throw UsageError("--device-offsets auto: build-map chooses it; refine takes on or off");
  }
  return o;
}

struct Inputs {
  std::vector<Track> tracks;
  GroundTruth truth;  // simulator truth (--truth), or Plaza's
  bool have_truth = false;
  std::map<std::string, Session> sessions;  // kept for the radio map
  /// Input files that could not be read or made into a track, set aside
  /// (build-map with --set-aside on): one bad trace does not sink a night.
  std::vector<ExcludedSession> unreadable;
};

// The id an unreadable input is set aside under: an ILC trace's own (its
// file name less the extension), a session file's name less
// ".session.jsonl" (its header, which names it, may be what is broken).
std::string IdOfFile(const std::string& path, bool ilc) {
  const std::filesystem::path p(path);
  if (ilc) return p.stem().string();
  std::string name = p.filename().string();
  const std::string ext = ".session.jsonl";
  if (name.size() > ext.size() && name.compare(name.size() - ext.size(), ext.size(), ext) == 0) {
    return name.substr(0, name.size() - ext.size());
  }
  return name;
}

// `set_aside`: a file that cannot be read (ParseError) or a session that
// makes no track (std::invalid_argument from TrackFromSession) is set aside
// in Inputs::unreadable with its reason, and the rest read on; when more
// than half are set aside (none left, too), the first one's error is
// thrown. Without it, the first is an error (refine's one session;
// build-map --set-aside off).
Inputs LoadInputs(const Args& args, bool set_aside) {
  Inputs in;
  const std::string format = args.GetChoice("format", {"session", "ilc", "plaza"});
  if (format == "plaza") {
    std::set<std::string> ids;
    for (const std::string& prefix : args.GetAll("input")) {
      const PlazaData d = ReadPlaza(prefix);
      const std::string id = std::filesystem::path(prefix).filename().string();
      if (!ids.insert(id).second) throw UsageError("--input: '" + id + "' is given twice");
      in.tracks.push_back(TrackFromPlaza(d, id));
      if (!d.truth.empty()) {
        SessionTruth st;
        st.session_id = id;
        st.trajectory = d.truth;
        in.truth.sessions.push_back(st);
        in.have_truth = true;
      }
      for (const auto& [beacon, xy] : d.beacons) {
        TrueAp ap;
        ap.bssid = std::to_string(beacon);
        ap.x_m = xy.x();
        ap.y_m = xy.y();
        in.truth.aps.push_back(ap);
      }
    }
    return in;
  }
  if (args.Has("truth")) {
    in.truth = ReadGroundTruth(args.Get("truth"));
    in.have_truth = true;
  }
  TrackFromSessionOptions track_options;
  TrackFlags().Apply(args, &track_options);
  // The particles read the session as `iloc track --method particle` does:
  // only with a floor plan (refine's particle starts and their choice).
  track_options.keep_particle_input = args.Has("floor-plan");
  // A floor plan constrains the path between scans too: a node every second.
  if (args.Has("floor-plan"))
    track_options.node_every_s = args.GetDouble("floor-plan-node-s", 0.1, 60);
  Progress progress(args, "reading", 0);
  std::map<std::string, std::string> recordings;  // RecordingKey -> session id
  {
    // Settings that fail every session are the user's error, not the inputs'.
    std::string error;
    if (!track_options.IsValid(&error)) throw UsageError(error);
  }
  std::string first_error;    // the first input set aside, its error as thrown
  std::set<std::string> ids;  // every session read, tracked or set aside
  auto aside = [&](const std::string& id, const std::string& error) {
    if (first_error.empty()) first_error = error;
    in.unreadable.push_back({id, error +
                                     " (set aside: it could not be read or tracked; --set-aside "
                                     "off makes it an error)"});
  };
  std::map<std::size_t, std::string> unread_files;  // in.unreadable index -> its file
  const std::function<void(const ParseError&)> unreadable = [&](const ParseError& e) {
    unread_files[in.unreadable.size()] = e.path();
    aside(IdOfFile(e.path(), format == "ilc"), e.what());
  };
  ForEachSessionFile(
      format, args.GetAll("input"),
      [&](const Session& s, const std::string& file) {
        progress.Step(s.id);
        if (!ids.insert(s.id).second) {
          throw UsageError("session '" + s.id +
                           "' is given twice (the same file twice, or two "
                           "files with one id): it would be counted twice");
        }
        // A copy under another name (an ILC trace's id is its file name).
        const auto [same, fresh] = recordings.emplace(RecordingKey(s), s.id);
        if (!fresh) {
          throw UsageError("sessions '" + same->second + "' and '" + s.id + "' (" + s.source +
                           ") are one recording (the same device, times and readings: a copy under "
                           "another name): it would be counted twice");
        }
        try {
          in.tracks.push_back(TrackFromSession(s, track_options));
        } catch (const std::invalid_argument& e) {
          if (!set_aside) throw UsageError(std::string(e.what()));
          aside(s.id, file + ": " + e.what());
          return;
        }
        in.sessions[s.id] = s;
      },
      "--format ilc", set_aside ? unreadable : nullptr);
  progress.Done();
  // A file set aside under a name a session read has (its header named it
  // otherwise): its path, so that the report greys out no walk it mapped.
  for (const auto& [i, file] : unread_files) {
    if (ids.count(in.unreadable[i].id) > 0) in.unreadable[i].id = file;
  }
  // As the solve's own setting aside (MapBuilderOptions::
  // max_set_aside_fraction): more than half of the inputs unreadable is not
  // one bad file but a broken night, and mapping the rest would hide it.
  const std::size_t all = in.tracks.size() + in.unreadable.size();
  if (!first_error.empty() &&
      static_cast<double>(in.unreadable.size()) >
          MapBuilderOptions{}.max_set_aside_fraction * static_cast<double>(all)) {
    throw UsageError(first_error + " (" + std::to_string(in.unreadable.size()) + " of " +
                     std::to_string(all) +
                     " inputs could not be read or tracked: too few left to map)");
  }
  if (args.Has("truth")) {
    std::vector<std::string> ids;
    for (const Track& t : in.tracks) ids.push_back(t.id);
    try {
      CheckTruthCovers(in.truth, args.Get("truth"), ids);
    } catch (const UsageError& e) {
      if (in.unreadable.empty()) throw;
      throw UsageError(std::string(e.what()) + " (" + std::to_string(in.unreadable.size()) +
                       " input(s) set aside, unreadable: excluded_sessions)");
    }
    for (const auto& [id, s] : in.sessions) CheckTruthOverlaps(in.truth, args.Get("truth"), s);
  }
  return in;
}

// The folder of each input: the input itself when it is a folder, else the
// folder it lies in (absolute; an input that cannot be made absolute left out).
std::vector<std::filesystem::path> InputFolders(const std::vector<std::string>& inputs) {
  namespace fs = std::filesystem;
  std::vector<fs::path> folders;
  for (const std::string& in : inputs) {
    std::error_code ec;
    const fs::path p = fs::absolute(in, ec).lexically_normal();
    if (ec) continue;
    folders.push_back(fs::is_directory(p, ec) ? p : p.parent_path());
  }
  return folders;
}

// The one ILC floor plan (geojson_map.json and floor_info.json) in an input
// folder or the folder above an input (a floor folder holds its plan beside
// path_data_files/); empty when there is none or more than one.
std::string FloorPlanBesideInputs(const std::vector<std::string>& inputs) {
  namespace fs = std::filesystem;
  std::set<std::string> found;
  for (const fs::path& dir : InputFolders(inputs)) {
    std::error_code ec;
    for (const fs::path& d : {dir, dir.parent_path()}) {
      if (IsIlcFloorPlanDir(d)) {
        const fs::path c = fs::canonical(d, ec);
        if (!ec) found.insert(c.string());
      }
    }
  }
  return found.size() == 1 ? *found.begin() : std::string();
}

// The one simulator truth (truth.json, iloc.truth/1, as iloc simulate writes
// it beside its sessions) in an input folder; empty when there is none, more
// than one, it does not read as a truth file, or it lacks one of `sessions`
// (the ids of tonight's tracks: a truth of another simulation is not theirs).
std::string TruthBesideInputs(const std::vector<std::string>& inputs,
                              const std::set<std::string>& sessions) {
  namespace fs = std::filesystem;
  std::set<std::string> found;
  for (const fs::path& dir : InputFolders(inputs)) {
    std::error_code ec;
    const fs::path file = dir / "truth.json";
    if (!fs::is_regular_file(file, ec)) continue;
    const fs::path c = fs::canonical(file, ec);
    if (!ec) found.insert(c.string());
  }
  if (found.size() != 1) return std::string();
  GroundTruth truth;
  try {
    truth = ReadGroundTruth(*found.begin());
  } catch (const std::exception&) {
    return std::string();
  }
  std::set<std::string> known;
  for (const SessionTruth& st : truth.sessions) known.insert(st.session_id);
  for (const std::string& id : sessions) {
    if (!known.count(id)) return std::string();
  }
  return *found.begin();
}

// Scores the result against the truth and the marks not used as anchors.
void Score(const Inputs& in, const MapBuildResult& r, nlohmann::json* out) {
  std::map<std::string, const Track*> tracks;
  for (const Track& t : in.tracks) tracks[t.id] = &t;
  std::vector<double> mark_err, dr_mark_err;
  ScoreInput sc;
  for (std::size_t k = 0; k < r.tracks.size(); ++k) {
    const RefinedTrack& rt = r.tracks[k];
    const Track& t = *tracks.at(rt.id);
    nlohmann::json& row = (*out)["per_session"][k];
    std::vector<double> errs, dr_errs;
    for (std::size_t m = 0; m < t.marks.size(); ++m) {
      if (std::find(rt.anchor_marks.begin(), rt.anchor_marks.end(), m) != rt.anchor_marks.end()) {
        continue;
      }
      const TimeNs tm = t.node_t_ns[t.marks[m].node];
      errs.push_back((rt.PositionAt(tm) - t.marks[m].xy_m).norm());
      dr_errs.push_back((t.dr_xy_m[t.marks[m].node] - t.marks[m].xy_m).norm());
    }
    if (!errs.empty()) {
      row["mark_error_mean_m"] = Summarise(errs).mean;
      row["dr_mark_error_mean_m"] = Summarise(dr_errs).mean;
      // Each scored mark's error, in time order, as track reports them.
      row["mark_errors_m"] = errs;
      row["dr_mark_errors_m"] = dr_errs;
      mark_err.insert(mark_err.end(), errs.begin(), errs.end());
      dr_mark_err.insert(dr_mark_err.end(), dr_errs.begin(), dr_errs.end());
    }
    if (!in.have_truth) continue;
    for (const SessionTruth& st : in.truth.sessions) {
      if (st.session_id != rt.id) continue;
      for (const TruePose& p : st.trajectory) {
        if (p.t_ns < rt.node_t_ns.front() || p.t_ns > rt.node_t_ns.back()) continue;
        sc.est.push_back(rt.PositionAt(p.t_ns));
        sc.truth.push_back({p.x_m, p.y_m});
      }
    }
  }
  // Every mark an anchor (--anchors all): nothing left to score, and the
  // count says so rather than the error keys going missing unexplained.
  (*out)["marks_scored"] = mark_err.size();
  if (!mark_err.empty()) {
    (*out)["mark_error_mean_m"] = Summarise(mark_err).mean;
    (*out)["dr_mark_error_mean_m"] = Summarise(dr_mark_err).mean;
  }
  if (!in.have_truth) return;
  for (const TrueAp& ap : in.truth.aps) {
    if (const MapAp* m = r.map.Find(ap.bssid)) sc.landmarks.push_back({m->xy_m, {ap.x_m, ap.y_m}});
  }
  AddScores(sc, out);
}

// The solver's progress while Ceres works (ProgressOutput): "iteration,
// cost, elapsed" of the current solve; in a log, the first iteration of the
// run, then every --progress-every-s, and a line when all solves are done
// (a build runs several: the model choices, the refine starts).
// The solves' progress (a Ceres callback on the solves of the main thread:
// the map's and its model choices' map solves). In a log, a line at least
// every --progress-every-s also while no solve reports (the held-out
// refinements run on worker threads without it): a nightly job's log never
// goes quiet for minutes.
class SolveProgress : public ceres::IterationCallback {
 public:
  explicit SolveProgress(const Args& args)
      : out_(args),
        every_s_(args.GetDouble("progress-every-s", 0, 1e6)),
        start_s_(ElapsedSeconds()) {
    if (out_.log() && every_s_ > 0) heartbeat_ = std::thread([this] { Beat(); });
  }
  ~SolveProgress() override { Done(); }
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++iterations_;
    // Steps as MapBuildSummary::iterations() counts them: not iteration 0.
    if (s.iteration > 0) ++steps_;
    if (s.iteration == 0) ++solves_;
    if (out_.on()) {
      last_ = "solve " + std::to_string(solves_) + ": iteration " + std::to_string(s.iteration) +
              ", cost " + Fmt("%.6g", s.cost) + ", " + Fmt("%.1f", s.cumulative_time_in_seconds) +
              " s";
      last_s_ = ElapsedSeconds();
      // The heartbeat's clock counts lines written, not iterations seen.
      if (out_.Show(last_, iterations_ == 1)) last_shown_s_ = ElapsedSeconds();
    }
    return ceres::SOLVER_CONTINUE;
  }
  void Done() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (done_) return;
      done_ = true;
    }
    wake_.notify_all();
    if (heartbeat_.joinable()) heartbeat_.join();
    wall_s_ = ElapsedSeconds() - start_s_;
    out_.Clear();
    if (out_.log() && iterations_ > 0) {
      out_.Show("solve: " + std::to_string(steps_) + " iterations in " + std::to_string(solves_) +
                    (solves_ == 1 ? " solve, " : " solves, ") + Fmt("%.1f", wall_s_) + " s",
                true);
    }
  }
  long iterations() const { return steps_; }
  long solves() const { return solves_; }
  /// From the start to Done (the model choices, held-out refinements and
  /// covariances included): the time stderr's last line gives.
  double wall_seconds() const { return wall_s_; }

 private:
  void Beat() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!done_) {
      wake_.wait_for(lock, std::chrono::milliseconds(250));
      if (done_) break;
      if (ElapsedSeconds() - last_shown_s_ < every_s_) continue;
      // How long ago the last iteration came: a line that repeats it is
      // not a solve stuck at that iteration (refinements on worker threads
      // and the covariances report none).
      const double now = ElapsedSeconds();
      out_.Show("solving, " + Fmt("%.0f", now - start_s_) + " s in (" +
                    (last_.empty() ? std::string("no solve yet")
                                   : "last solver iteration " + Fmt("%.0f", now - last_s_) +
                                         " s ago: " + last_) +
                    ")",
                true);
      last_shown_s_ = ElapsedSeconds();
    }
  }
  ProgressOutput out_;
  double every_s_;
  double start_s_;
  double last_shown_s_ = ElapsedSeconds();
  double last_s_ = 0;  // when last_ came
  double wall_s_ = 0;  // start to Done
  std::string last_;
  long iterations_ = 0, steps_ = 0, solves_ = 0;  // callbacks, steps (not iteration 0), solves
  bool done_ = false;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::thread heartbeat_;
};

// One build-map or refine run: what its stages share.
struct BuildRun {
  explicit BuildRun(const Args& a) : args(a) {}
  const Args& args;
  bool refine = false, plaza = false;
  std::unique_ptr<WalkableGrid> walkable;
  std::string plan_floor;  ///< the floor the plan names (FloorPlan::floor)
  Inputs in;
  /// Sessions of another floor than the plan's, left out before the solve
  /// (SetAsideOtherFloors).
  std::vector<ExcludedSession> other_floor;
  /// Every landmark the inputs heard and how often (HeardCounts), once the
  /// map is solved: summary.json's `heard` and changes.json's evidence.
  std::map<std::string, std::size_t> heard;
  MapBuilderOptions options;
  LandmarkMap prior_map;
  PriorMap prior;  // .map points at prior_map
  std::string prior_flag;
  RefineOptions refine_options;
  double grid_m = 0, moved_threshold_m = 0, changes_near_m = 0;
  std::size_t n_fixes = 0;
};

// --map (refine) or --prior-map (build-map).
void ReadPriorMap(BuildRun* b) {
  const Args& args = b->args;
  const bool refine = b->refine, plaza = b->plaza;
  LandmarkMap& prior_map = b->prior_map;
  PriorMap& prior = b->prior;
  const std::string& prior_flag = b->prior_flag;
  const double moved_threshold_m = b->moved_threshold_m;
  if (args.Has(prior_flag)) {
    prior_map = ReadLandmarkMap(args.Get(prior_flag));  // its path checked in RunBuild
    const MeasurementKind kind = plaza ? MeasurementKind::kRange : MeasurementKind::kRssi;
    if (prior_map.kind != kind) {
      throw UsageError("--" + prior_flag + " " + args.Get(prior_flag) + ": a " +
                       (prior_map.kind == MeasurementKind::kRange ? "range-beacon" : "WiFi RSSI") +
                       " map, but the input is " + (plaza ? "ranges (plaza)" : "WiFi sessions"));
    }
    prior.map = &prior_map;
    prior.hold = refine ? args.GetChoice("hold", {"fixed", "soft"}) == "fixed" : false;
    prior.require_readings = refine;
    prior.max_ap_sigma_m = args.GetDouble("max-ap-sigma-m", 0.01, 1e9);
    // One notion of "moved": the release and changes.json use the same threshold.
    if (!refine) {
      prior.release_min_move_m = moved_threshold_m;
      prior.release_moved = args.GetChoice("release-moved", {"on", "off"}) == "on";
    }
  }
}

// Refine's own settings (build-map's: the choice of them).
void SetRefineOptions(BuildRun* b) {
  const Args& args = b->args;
  const bool refine = b->refine, plaza = b->plaza;
  const PriorMap& prior = b->prior;
  const std::unique_ptr<WalkableGrid>& walkable = b->walkable;
  RefineOptions& refine_options = b->refine_options;
  MapBuilderOptions& options = b->options;
  // Refine: global, then local (the particles' paths as further starts,
  // RefineTrack), with the map's RSSI sigma unless one is given.
  if (refine) {
    refine_options.hold_map = prior.hold;
    refine_options.max_ap_sigma_m = prior.max_ap_sigma_m;
    refine_options.global_start =
        args.GetChoice("global-start", {"particles", "off"}) == "particles";
    refine_options.use_map_rssi_sigma = !args.Has("rssi-sigma-db");
    refine_options.use_map_heading_drift =
        !args.Has("heading-drift") && !args.Has("heading-drift-deg");
    const std::string keep = args.GetChoice(
        "keep-start", {"map", "lowest-cost", "particles+plan", "particles+plan+wifi"});
    const bool particles = keep == "particles+plan" || keep == "particles+plan+wifi";
    if (particles && !walkable) {
      throw UsageError("--keep-start " + keep +
                       " is a start the floor plan gives: " + "it needs --floor-plan");
    }
    if (particles && !refine_options.global_start) {
      throw UsageError("--keep-start " + keep +
                       " needs the particles' path: not with --global-start off");
    }
    refine_options.use_map_start = keep == "map";
    options.refine_start_from = particles ? keep : "";
  } else if (!plaza) {
    RefineWeightFlags().Apply(args, &options);
  }
}

// --fixes: fingerprint fixes from the map's radio map.
void AddFixes(BuildRun* b) {
  const Args& args = b->args;
  const PriorMap& prior = b->prior;
  const LandmarkMap& prior_map = b->prior_map;
  const std::string& prior_flag = b->prior_flag;
  Inputs& in = b->in;
  std::size_t& n_fixes = b->n_fixes;
  const std::string fixes = args.GetChoice("fixes", {"none", "wknn"});
  if (fixes != "none") {
    if (prior.map == nullptr) throw UsageError("--fixes needs a map (--map / --prior-map)");
    const std::string table_path =
        args.Has("radio-map")
            ? args.Get("radio-map")
            : (std::filesystem::path(args.Get(prior_flag)).parent_path() / "radio_map.json")
                  .string();
    RadioDataset table = ReadRadioMapFile(table_path);
    // The cells along the walks: measured, not predicted by the model.
    if (args.GetChoice("fix-cells", {"walk", "all"}) == "walk") {
      std::vector<RadioSample> walk;
      for (RadioSample& p : table.samples) {
        if (p.location.rfind("walk:", 0) == 0) walk.push_back(std::move(p));
      }
      table.samples = std::move(walk);
    }
    if (table.samples.empty())
      throw UsageError(table_path + ": no reference points to locate with");
    LocatorSpec spec;
    spec.method = "wknn";
    const auto locator = MakeLocator(spec, table);
    const double sigma = args.GetDouble("fix-sigma-m", 0.1, 100);
    for (Track& t : in.tracks) {
      n_fixes += AddFingerprintFixes(in.sessions.at(t.id), table, *locator, prior_map, sigma, &t);
    }
  }
}

void CheckRadioMapGrid(const BuildRun& b) {
  const Inputs& in = b.in;
  const MapBuilderOptions& options = b.options;
  const PriorMap& prior = b.prior;
  const double grid_m = b.grid_m;
  // The radio map's grid over the walks (their dead reckoning; the solve
  // moves them little) must fit: found now, not after an hour's solve.
  {
    Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
    std::map<std::string, std::size_t> readings;
    for (const Track& t : in.tracks) {
      for (const Eigen::Vector2d& p : t.dr_xy_m) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      for (const TrackReading& rd : t.readings) ++readings[rd.landmark];
    }
    // The APs the map can hold: those read often enough to be solved for.
    // (A prior map's APs stay whatever their count.)
    std::set<std::string> heard;
    for (const auto& [id, n] : readings) {
      if (n >= options.min_readings || (prior.map != nullptr && prior.map->Find(id) != nullptr)) {
        heard.insert(id);
      }
    }
    FingerprintTableOptions fo;
    fo.grid_m = grid_m;
    if (lo.x() <= hi.x() &&
        (!(FingerprintGridValues(lo, hi, heard.size(), fo) <= kMaxFingerprintValues) ||
         !(FingerprintGridValues(lo, hi, 1, fo) <= kMaxFingerprintCells))) {
      throw UsageError("--grid-m " + Fmt("%g", grid_m) + ": the radio map over the walks (" +
                       Fmt("%g", hi.x() - lo.x()) + " x " + Fmt("%g", hi.y() - lo.y()) + " m, " +
                       std::to_string(heard.size()) +
                       " APs) would hold more than 4e6 cells or 5e7 values: "
                       "use a coarser --grid-m");
    }
  }
}

// Every landmark the inputs heard and how often: RSSI, every reading of the
// raw scans (the tracks keep a scan's strongest only); ranges, the tracks'.
std::map<std::string, std::size_t> HeardCounts(const Inputs& in, MeasurementKind kind) {
  std::map<std::string, std::size_t> heard;
  if (kind == MeasurementKind::kRssi && !in.sessions.empty()) {
    for (const auto& [id, session] : in.sessions) {
      for (const WifiScan& scan : session.scans) {
        for (const WifiReading& w : scan.readings) ++heard[w.bssid];
      }
    }
  } else {
    for (const Track& t : in.tracks) {
      for (const TrackReading& x : t.readings) ++heard[x.landmark];
    }
  }
  return heard;
}

// summary "aps_left_out": the APs heard that never reached the solve.
void AddApsLeftOut(const BuildRun& b, const MapBuildResult& r, nlohmann::json* json) {
  const Inputs& in = b.in;
  nlohmann::json& out = *json;
  if (r.map.kind == MeasurementKind::kRssi && !in.sessions.empty()) {
    // APs the sessions heard that never reached the solve: every reading
    // left out by the tracks (weaker than their floor, too old, beyond a
    // scan's strongest) or heard only in sessions set aside or unplaced.
    std::set<std::string> accounted;
    for (const MapAp& a : r.map.aps) accounted.insert(a.id);
    for (const auto* list : {&r.dropped, &r.excluded_aps}) {
      for (const DroppedLandmark& d : *list) accounted.insert(d.id);
    }
    std::set<std::string> unused;
    for (const auto& [id, session] : in.sessions) {
      for (const WifiScan& scan : session.scans) {
        for (const WifiReading& reading : scan.readings) {
          if (!accounted.count(reading.bssid)) unused.insert(reading.bssid);
        }
      }
    }
    if (!unused.empty()) {
      nlohmann::json& left = out["aps_left_out"];
      left["by_reason"]["no_usable_readings"] = unused.size();
      left["total"] = left["total"].get<std::size_t>() + unused.size();
      nlohmann::json ids = nlohmann::json::array();
      for (const std::string& id : unused) {
        if (ids.size() == 20) break;
        ids.push_back(id);
      }
      left["no_usable_readings_ids"] = ids;  // the first 20, in id order
    }
  }
}

// refine: which sigma, drift and start it used, and where each came from.
void AddRefineSettingsUsed(const BuildRun& b, const MapBuildResult& r, nlohmann::json* json) {
  const Args& args = b.args;
  const LandmarkMap& prior_map = b.prior_map;
  const RefineOptions& refine_options = b.refine_options;
  nlohmann::json& out = *json;
  if (prior_map.kind == MeasurementKind::kRssi) {
    // Which sigma weighed the map's WiFi, and where it came from.
    out["rssi_sigma_db"] = RefineRssiSigmaDb(prior_map, refine_options);
    const bool applies = MapSettingsApply(prior_map, refine_options);
    // Chosen with a plan, refined without one: the dead reckoning as it is
    // (MapSettingsForThePlanOnly), said with the start below.
    const bool plan_only = MapSettingsForThePlanOnly(prior_map, refine_options);
    // Chosen without a plan, refined with one: the particles' path over the
    // plan and the map's WiFi as it is (MapSettingsWithoutThePlan).
    const bool without_plan = MapSettingsWithoutThePlan(prior_map, refine_options);
    // The map's sigma goes with its start kept as it is, which --keep-start
    // replaced (RefineRssiSigmaDb).
    const bool kept_start_replaced =
        applies && IsKeptAsIs(prior_map.refine_start) && !refine_options.use_map_start;
    out["rssi_sigma_from"] =
        args.Has("rssi-sigma-db") ? "--rssi-sigma-db"
        : kept_start_replaced
            ? std::string("default (the map's ") + Fmt("%g", prior_map.refine_rssi_sigma_db) +
                  " dB goes with its start '" + prior_map.refine_start +
                  "', which --keep-start replaced)"
        : applies   ? "map (refine_rssi_sigma_db)"
        : plan_only ? "map (its settings chosen with a floor plan: the dead reckoning kept as it "
                      "is without one, the WiFi ignored)"
        : without_plan
            ? "map (its settings chosen without a floor plan: with one, the particles' path over "
              "the plan and the map's WiFi kept as it is, no sigma read)"
        : prior_map.refine_rssi_sigma_db > 0
            ? std::string("default (the map's ") + Fmt("%g", prior_map.refine_rssi_sigma_db) +
                  " dB was chosen for refinements " +
                  (prior_map.RefineChosenWithPlan() ? "with" : "without") + " a floor plan)"
            : "default";
    // Said where a log keeps it, as track says it of the grid's sigma: the
    // default can be far from what the map measured for the other mode.
    if (!args.Has("rssi-sigma-db") && !applies && !plan_only && !without_plan &&
        prior_map.refine_rssi_sigma_db > 0) {
      const bool map_plan = prior_map.RefineChosenWithPlan();
      std::ostringstream w;
      w << "the map's refine_rssi_sigma_db (" << Fmt("%g", prior_map.refine_rssi_sigma_db)
        << " dB) was chosen for refinements " << (map_plan ? "with" : "without")
        << " a floor plan; this one, " << (map_plan ? "without" : "with")
        << " one, uses the default " << Fmt("%g", RefineRssiSigmaDb(prior_map, refine_options))
        << " dB (build the map " << (map_plan ? "without" : "with")
        << " --floor-plan to choose it for this, or give --rssi-sigma-db)";
      Warn("iloc refine", w.str(), !args.Flag("quiet"));
    }
    // The heading drift modelled, and where it came from (with
    // --heading-drift auto, the one the held-out readings chose).
    double drift = RefineHeadingDrift(prior_map, refine_options);
    if (refine_options.solver.choose_heading_drift) {
      for (const ModelChoice& m : r.summary.models) {
        if (m.model != "heading_drift") continue;
        drift =
            m.chosen == "on" ? refine_options.solver.auto_heading_drift_sigma_rad_per_sqrt_m : 0.0;
      }
    }
    out["heading_drift_deg_per_sqrt_m"] = drift * 180.0 / kPi;
    out["heading_drift_from"] = args.Has("heading-drift")       ? "--heading-drift"
                                : args.Has("heading-drift-deg") ? "--heading-drift-deg"
                                : applies && prior_map.refine_heading_drift_rad_per_sqrt_m >= 0 &&
                                        refine_options.solver.estimate_heading_bias
                                    ? "map (refine_heading_drift_deg_per_sqrt_m)"
                                    : "default";
    if (IsKeptAsIs(r.summary.start_kept_how)) {
      // A start kept as it is (the dead reckoning, the particles' path):
      // what only shapes the smoothing did nothing, which a flag given for
      // it should hear.
      for (const char* flag :
           {"heading-error", "heading-drift", "heading-drift-deg", "heading-sigma-deg"}) {
        if (args.Has(flag)) {
          Warn("iloc refine",
               std::string("--") + flag + " changed nothing: the walk is its start '" +
                   r.summary.start_kept_how + "' kept as it is (no smoothing)",
               !args.Flag("quiet"));
        }
      }
    }
    // A note: in the JSON's notes as on stderr.
    auto say_note = [&](const std::string& note) {
      out["notes"].push_back(note);
      if (!args.Flag("quiet")) std::cerr << "iloc refine: note: " << note << "\n";
    };
    if (r.summary.start_kept_how == LandmarkMap::kRefineDeadReckoningAsIs) {
      // In the JSON's notes as on stderr.
      const std::string note =
          plan_only
              ? "the map's refine settings were chosen for refinements with a floor plan; "
                "nothing measured how its WiFi places a walk without one (on site2's floors the "
                "maps built without a plan all kept the dead reckoning): the walk is its dead "
                "reckoning through its first mark (give --floor-plan, build the map without "
                "--floor-plan to measure it, or --rssi-sigma-db S to refine against the map's "
                "WiFi at S dB anyway)"
              : "the map's held-out marks did not find its WiFi better than the dead reckoning "
                "without a floor plan (map.json refine_start): the walk is its dead reckoning "
                "through its first mark (give --floor-plan, or --rssi-sigma-db S to refine "
                "against the map's WiFi at S dB anyway)";
      say_note(note);
    }
    if (IsKeptAsIs(r.summary.start_kept_how) &&
        r.summary.start_kept_how != LandmarkMap::kRefineDeadReckoningAsIs && !without_plan &&
        (!args.Has("keep-start") || args.Get("keep-start") == "map") &&
        r.summary.start_kept_how == prior_map.refine_start) {
      // The map's own choice (its held-out walks): what the JSON's solve
      // fields then describe.
      say_note("the walk is its start '" + r.summary.start_kept_how +
               "' kept as it is, as the map's held-out walks chose (map.json refine_start): no "
               "local solve ran (start_kept_unsolved), so converged, iterations and the radio "
               "residuals describe that path against the map, not a smoothing of it");
    }
    if (without_plan && IsKeptAsIs(r.summary.start_kept_how)) {
      const std::string note =
          "the map's refine settings were chosen for refinements without a floor plan; nothing "
          "measured how its WiFi places a walk over one: the walk is the particles' path over the "
          "plan (and the map's WiFi) kept as it is, '" +
          r.summary.start_kept_how +
          "', as every map built with a plan on site2's floors chose (build the map with "
          "--floor-plan to measure it, or --rssi-sigma-db S to refine against the map's WiFi at "
          "S dB)";
      say_note(note);
    }
    if (!b.prior.hold) {
      // --hold soft: the walk's starts (the map's refine_start, the
      // particles' paths, turned dead reckonings) are searched only against
      // a held map; here one solve from the dead reckoning.
      out["keep_start"] = "dead reckoning (--hold soft: one solve from it)";
      out["keep_start_from"] = "--hold soft";
      if (args.Has("floor-plan") || args.Has("keep-start")) {
        Warn("iloc refine",
             "--hold soft: the walk is solved once from its dead reckoning; the map's "
             "refine_start, --keep-start and the particles' starts over --floor-plan apply with "
             "--hold fixed only",
             !args.Flag("quiet"));
      }
    } else {
      // The policy asked for; start_kept_how says which start was kept.
      const std::string from = RefineStartFrom(prior_map, refine_options);
      out["keep_start"] = from.empty() ? "lowest-cost" : from;
      // A start the map keeps as it is reads no sigma: with --rssi-sigma-db
      // it is refined instead (RefineStartFrom).
      const bool refined_instead = refine_options.use_map_start && applies &&
                                   IsKeptAsIs(prior_map.refine_start) &&
                                   !refine_options.use_map_rssi_sigma;
      out["keep_start_from"] = refined_instead ? "map (refine_start '" + prior_map.refine_start +
                                                     "', refined instead: --rssi-sigma-db given)"
                               : refine_options.use_map_start && applies ? "map (refine_start)"
                               : plan_only ? "map (its settings chosen with a floor plan: the "
                                             "dead reckoning as it is without one)"
                               : without_plan
                                   ? "map (its settings chosen without a floor plan: with one, "
                                     "the particles' path as it is)"
                               : args.Has("keep-start") ? "--keep-start"
                                                        : "default";
    }
  }
}

// build-map's folder: the map and its products, summary.json, changes.json.
void WriteBuildFolder(const BuildRun& b, const MapBuildResult& r, nlohmann::json* json) {
  const Args& args = b.args;
  const bool plaza = b.plaza;
  const Inputs& in = b.in;
  const LandmarkMap& prior_map = b.prior_map;
  const PriorMap& prior = b.prior;
  const std::string& prior_flag = b.prior_flag;
  const double grid_m = b.grid_m, moved_threshold_m = b.moved_threshold_m,
               changes_near_m = b.changes_near_m;
  nlohmann::json& out = *json;
  const std::string dir = args.Get("out");
  // The report draws the plan under its figures (iloc report finds it here).
  if (args.Has("floor-plan")) {
    // Read above, so it exists: canonical resolves links and "..".
    out["floor_plan"] = std::filesystem::canonical(args.Get("floor-plan")).string();
  } else if (!plaza) {
    // Not given, but one lies beside the inputs (an ILC floor folder
    // holds its plan beside path_data_files/): the report draws it; the
    // solve did not use it.
    const std::string beside = FloorPlanBesideInputs(args.GetAll("input"));
    if (!beside.empty()) out["floor_plan_beside_inputs"] = beside;
  }
  // The report draws the simulator's walls and true APs from it.
  // (Plaza's truth comes with its files; --truth is not read for it.)
  if (args.Has("truth") && !plaza) {
    out["truth"] = std::filesystem::canonical(args.Get("truth")).string();
  } else if (!plaza) {
    std::set<std::string> ids;
    for (const Track& t : in.tracks) ids.insert(t.id);
    const std::string beside = TruthBesideInputs(args.GetAll("input"), ids);
    if (!beside.empty()) out["truth_beside_inputs"] = beside;
  }
  std::function<void(const std::string&)> write_changes;
  MapChangeOptions co;
  MapChanges changes;
  if (prior.map != nullptr) {
    // Nightly runs: what changed since the previous map.
    co.min_move_m = moved_threshold_m;
    co.near_radius_m = changes_near_m;
    changes = CompareMaps(prior_map, r.map, co);
    // Per changed AP what tonight saw of it: an operator judges by it.
    // Readings heard: every reading of tonight's raw scans (the tracks
    // keep a scan's strongest only); ranges: the tracks'.
    const std::map<std::string, std::size_t>& heard = b.heard;
    // The previous night's folder (beside its map.json): what it heard,
    // where it walked and its readings, for the verdicts on added and moved
    // APs. A folder that cannot be read gives none, and a note says why.
    PreviousNight previous;
    try {
      std::set<std::string> moved;
      for (const MovedAp& m : changes.moved) moved.insert(m.id);
      previous = ReadPreviousNight(args.Get(prior_flag), prior_map, moved);
    } catch (const std::exception& e) {
      previous.missing = e.what();
    }
    std::string note;
    if (!previous.present) {
      note =
          "changes.json: added APs have no verdict and no move can be confirmed without the "
          "previous night's build folder: " +
          previous.missing;
    } else if (!previous.readings_note.empty()) {
      note = "changes.json: " + previous.readings_note;
    }
    if (!note.empty()) {
      out["notes"].push_back(note);
      if (!args.Flag("quiet")) std::cerr << "iloc build-map: warning: " << note << "\n";
    }
    AddChangeEvidence(in.tracks, r.tracks, r.map, co, &changes,
                      in.sessions.empty() ? nullptr : &heard, &previous);
    write_changes = [&](const std::string& stage) {
      WriteMapChanges(stage + "/changes.json", changes, args.Get(prior_flag), co);
    };
    out["changes"] = {{"added", changes.added.size()},
                      {"removed", changes.removed.size()},
                      {"moved", changes.moved.size()},
                      {"unchanged", changes.kept.size()},
                      {"removed_confirmed", CountConfirmed(changes.removed)},
                      {"moved_confirmed", CountConfirmed(changes.moved)}};
    if (changes.previous_night) out["changes"]["added_confirmed"] = CountConfirmed(changes.added);
  }
  // summary.json without the timings: every file in DIR is a function of
  // the inputs, so a rerun writes the same folder.
  if (!SkippedInputsSoFar().empty()) out["skipped_inputs"] = SkippedInputsSoFar();
  // Always an array: with what the inputs and flags warned of on stderr.
  WithSaidWarnings(&out);
  nlohmann::json kept = out;
  kept.erase("solve_seconds");
  kept.erase("solve_wall_seconds");
  kept.erase("covariance_seconds");
  ProgressOutput writing(args);
  writing.Show("writing " + dir, true);
  {
    // A stop signal now would leave a half-written staging folder: it
    // waits for the folder to be whole.
    const DeferStopSignals whole;
    WriteMapOutputs(dir, r, in.tracks, in.sessions, in.have_truth ? &in.truth : nullptr, kept,
                    grid_m, write_changes);
  }
  writing.Clear();
}

// build-map's output folder while the run writes it: one run at a time
// (OutputLock), and a folder this run created goes again if the run wrote
// nothing into it (after the lock, whose file goes first): a failed build
// leaves no empty folder behind.
class BuildFolder {
 public:
  explicit BuildFolder(const std::string& dir) {
    // A stop signal between the folder's making and the lock's arming
    // waits, so that the folder goes with the lock.
    const DeferStopSignals armed_first;
    std::error_code ec;
    if (!std::filesystem::exists(dir, ec)) created_ = dir;
    EnsureDirectory(dir);
    try {
      lock_ = std::make_unique<OutputLock>(dir, created_);
    } catch (...) {
      RemoveIfLeftEmpty();
      throw;
    }
  }
  ~BuildFolder() {
    // A stop signal between the lock's removal and the folder's waits for
    // the folder's (then the run dies of it).
    const DeferStopSignals folder_too;
    lock_.reset();
    RemoveIfLeftEmpty();
  }
  BuildFolder(const BuildFolder&) = delete;
  BuildFolder& operator=(const BuildFolder&) = delete;

 private:
  void RemoveIfLeftEmpty() {
    std::error_code ec;
    if (!created_.empty() && std::filesystem::is_empty(created_, ec) && !ec) {
      std::filesystem::remove(created_, ec);
    }
  }
  std::string created_;
  std::unique_ptr<OutputLock> lock_;
};

// The flags read before the inputs: every one is checked before the work
// starts (a bad one must not cost a solve, nor leave some files written).
void ReadRunFlags(BuildRun* b) {
  const Args& args = b->args;
  if (!b->refine) {
    b->grid_m = args.GetDouble("grid-m", 0.25, 100);
    // Only with a prior map; without one they are still checked, and said
    // not to apply.
    auto read_prior_flags = [&] {
      b->moved_threshold_m = args.GetDouble("moved-threshold-m", 0, 1e6);
      b->changes_near_m = args.GetDouble("changes-near-m", 0.1, 1e4);
    };
    if (args.Has("prior-map")) {
      read_prior_flags();
    } else {
      args.CheckOnly(read_prior_flags);
    }
  } else {
    CheckOutputFile(args.Get("out"));
  }
  if (args.Get("fixes") != "none" && b->plaza) {
    throw UsageError("--fixes needs WiFi sessions (--format session or ilc), not ranges");
  }
  // A floor plan: every pose is kept where people can walk (map matching).
  if (args.Has("floor-plan")) {
    if (b->plaza) throw UsageError("--floor-plan needs sessions or ILC traces, not Plaza");
    b->walkable = LoadFloorPlan(args.Get("floor-plan"),
                                args.GetDouble("floor-plan-cell-m", 0.05, 10), &b->plan_floor);
  }
  b->prior_flag = b->refine ? "map" : "prior-map";
}

// Sessions that name another floor than the floor plan's: a plan of
// another floor fits a walk into corridors it never walked. build-map sets
// them aside (excluded_sessions, with the reason) and maps the rest; refine,
// whose one session it is, and a build left with none refuse (exit 1).
void SetAsideOtherFloors(BuildRun* b) {
  if (!b->walkable || b->plan_floor.empty()) return;
  const std::string dir = b->args.Get("floor-plan");
  std::vector<Track> kept;
  std::string first;  // the first session set aside, what is wrong
  for (Track& t : b->in.tracks) {
    const auto s = b->in.sessions.find(t.id);
    const std::string w =
        s == b->in.sessions.end() ? "" : OtherFloorPlanWarning(dir, b->plan_floor, s->second);
    if (w.empty()) {
      kept.push_back(std::move(t));
      continue;
    }
    if (b->refine) {
      throw UsageError(w +
                       " (a plan of another floor fits the walk into corridors it never "
                       "walked: give its own floor's plan)");
    }
    if (first.empty()) first = w;
    b->other_floor.push_back({t.id, w + " Set aside: a plan of another floor fits a walk into "
                                        "corridors it never walked."});
    b->in.sessions.erase(s);
  }
  if (kept.empty()) {
    throw UsageError("no session was recorded on the floor plan's floor: " + first +
                     " (give the sessions' own floor's plan)");
  }
  b->in.tracks = std::move(kept);
}

// The solve: refine's one track against the map, or build-map's all.
MapBuildResult Solve(BuildRun* b, SolveProgress* progress) {
  MapBuildResult r;
  try {
    if (b->refine) {
      b->refine_options.solver = b->options;
      r = RefineTrack(b->in.tracks.front(), b->prior_map, b->refine_options);
    } else {
      r = BuildMap(b->in.tracks, b->options, b->prior);
    }
  } catch (const std::invalid_argument& e) {
    progress->Done();
    throw UsageError(e.what());
  }
  progress->Done();
  r.map.frame = b->plaza ? "plaza" : (b->in.tracks.empty() ? "map" : "session");
  // Set aside before the solve: said first, as the solve's own are, in one
  // warning (excluded_sessions lists each).
  r.excluded_sessions.insert(r.excluded_sessions.begin(), b->other_floor.begin(),
                             b->other_floor.end());
  r.excluded_sessions.insert(r.excluded_sessions.begin(), b->in.unreadable.begin(),
                             b->in.unreadable.end());
  if (!b->other_floor.empty()) {
    std::string w = b->other_floor.front().reason;
    if (b->other_floor.size() > 1) {
      w += " (and " + std::to_string(b->other_floor.size() - 1) +
           " more session(s) of another floor than the plan's: excluded_sessions)";
    }
    r.summary.warnings.insert(r.summary.warnings.begin(), w);
  }
  if (!b->in.unreadable.empty()) {
    std::string w = b->in.unreadable.front().reason;
    if (b->in.unreadable.size() > 1) {
      w += " (and " + std::to_string(b->in.unreadable.size() - 1) +
           " more input(s) that could not be read or tracked: excluded_sessions)";
    }
    r.summary.warnings.insert(r.summary.warnings.begin(), w);
  }
  // The floor its sessions name (a night's keeps the prior map's when they
  // name none or several); a session of another floor than the held or
  // prior map's is said.
  std::vector<std::string> floors, buildings;
  std::vector<std::string> other_map_floor;  // one warning for all (stderr shows ten)
  for (const auto& [id, s] : b->in.sessions) {
    floors.push_back(s.floor);
    buildings.push_back(s.building);
    if (b->prior.map != nullptr) {
      const std::string w = OtherFloorWarning(b->prior_map, s);
      if (!w.empty()) other_map_floor.push_back(w);
      // A walk of another floor or building that heard none of the map's
      // APs: nothing ties it to this map, and a floor plan would only fit
      // it into corridors it never walked. Not usable, whatever else held.
      if (!w.empty() && b->refine && r.summary.map_readings == 0) {
        r.summary.message = w + " None of its readings of the map's landmarks could be used: " +
                            "it was not refined against this map (a map of its own floor " +
                            "refines it)" +
                            (r.summary.message.empty() ? "" : "; " + r.summary.message);
      }
    }
  }
  // First: stderr shows the first ten.
  if (!other_map_floor.empty()) {
    std::string w = other_map_floor.front();
    if (other_map_floor.size() > 1) {
      w += " (and " + std::to_string(other_map_floor.size() - 1) +
           " more session(s) recorded on another floor or building than the map's)";
    }
    r.summary.warnings.insert(r.summary.warnings.begin(), w);
  }
  // Sessions of several floors in one build: the map is one plane, in which
  // an AP heard from two floors is placed between them. Said, with how to
  // build one map per floor.
  std::map<std::string, int> per_floor;
  for (const std::string& f : floors) {
    if (!f.empty()) ++per_floor[f];
  }
  if (!b->refine && per_floor.size() >= 2) {
    std::ostringstream w;
    w << "the sessions were recorded on " << per_floor.size() << " floors (";
    for (auto f = per_floor.begin(); f != per_floor.end(); ++f) {
      w << (f == per_floor.begin() ? "" : ", ") << f->first << ": " << f->second;
    }
    w << "): the map is one floor's plane, and an AP heard from two floors is placed between "
         "them (iloc plan writes one build-map per floor)";
    r.summary.warnings.insert(r.summary.warnings.begin(), w.str());
  }
  if (!b->refine) {
    r.map.floor = CommonName(floors);
    if (r.map.floor.empty() && b->prior.map != nullptr) r.map.floor = b->prior_map.floor;
    r.map.building = CommonName(buildings);
    if (r.map.building.empty() && b->prior.map != nullptr) r.map.building = b->prior_map.building;
  }
  return r;
}

// How the map-seeded EKF weighs this map's WiFi (ekf_grid_rssi_sigma_db),
// measured on the fold maps refine's settings were chosen on with `iloc
// track`'s defaults and the build's floor plan (solvers/seeded_ekf_choice.h).
// A night that could not choose keeps its prior map's.
void ChooseEkfGrid(const BuildRun& b, MapBuildResult* r) {
  if (r->map.kind != MeasurementKind::kRssi || !r->summary.IsSolutionUsable()) return;
  // No fold maps: refine's choice made none (its models entry says why).
  ModelChoice choice{"ekf_grid_rssi_sigma_db",
                     "none: no fold maps (made with refine's settings; see refine_rssi_sigma_db)",
                     "",
                     {}};
  double sigma = -1;
  if (!r->fold_maps.empty()) {
    SessionTrackerOptions tracker;
    tracker.method = TrackMethod::kMultiUserEkf;
    SeededEkfWifiOptions o;
    o.threads = std::max(1, b.options.threads);
    try {
      sigma =
          ChooseSeededEkfWifi(b.in.sessions, r->fold_maps, tracker, b.walkable.get(), o, &choice);
    } catch (const std::exception& e) {
      // An optional step: the map stands without it.
      choice.model = "ekf_grid_rssi_sigma_db";
      choice.chosen = std::string("none: ") + e.what();
    }
  }
  if (sigma >= 0) {
    r->map.ekf_grid_rssi_sigma_db = sigma;
    r->map.ekf_grid_with_plan = b.walkable != nullptr;
  } else if (b.prior.map != nullptr && b.prior_map.ekf_grid_rssi_sigma_db >= 0) {
    r->map.ekf_grid_rssi_sigma_db = b.prior_map.ekf_grid_rssi_sigma_db;
    r->map.ekf_grid_with_plan = b.prior_map.ekf_grid_with_plan;
    choice.chosen += "; the prior map's setting is kept";
  }
  // Said where a choice was asked for (refine's, whose fold maps it uses).
  if (!r->fold_maps.empty() || b.options.choose_refine_rssi_sigma) {
    r->summary.models.push_back(choice);
  }
  r->fold_maps.clear();  // not needed past the choice
  // The map's own held-out walks found its WiFi of no use where no plan
  // carries it: said by the build (a new user on F8 read `usable: true` and
  // learned it from refine's note only). The APs stand either way.
  const bool refine_dr = r->map.refine_start == LandmarkMap::kRefineDeadReckoningAsIs;
  const bool ekf_none = r->map.ekf_grid_rssi_sigma_db == 0;  // tonight's, or the prior map's
  if (refine_dr || ekf_none) {
    std::ostringstream w;
    w << "on the map's held-out walks (each refined against a map of the others) its WiFi "
         "placed the marks no better than ";
    if (refine_dr && ekf_none) {
      w << "their dead reckoning, for refine (refine_start '" << r->map.refine_start
        << "') and for the map-seeded EKF (ekf_grid_rssi_sigma_db 0): both keep the dead "
           "reckoning";
    } else if (refine_dr) {
      w << "their dead reckoning: refine keeps it (refine_start '" << r->map.refine_start << "')";
    } else {
      w << (b.walkable ? "the plan alone" : "their dead reckoning")
        << ": the map-seeded EKF leaves the map's WiFi out (ekf_grid_rssi_sigma_db 0)";
    }
    w << "; the APs are mapped, but this map's radio model does not locate new walks here"
      << (b.walkable ? "" : " (with --floor-plan, refine and the particles use the plan)");
    r->summary.warnings.push_back(w.str());
  }
}

int RunBuild(const Args& args, bool refine) {
  BuildRun b(args);
  b.refine = refine;
  b.plaza = args.Get("format") == "plaza";
  std::unique_ptr<BuildFolder> folder;
  if (!refine) folder = std::make_unique<BuildFolder>(args.Get("out"));
  ReadRunFlags(&b);
  // The map's path checked before the inputs are read (which may take
  // long): a typo is said at once.
  if (args.Has(b.prior_flag)) {
    std::error_code ec;
    const std::string& path = args.Get(b.prior_flag);
    if (std::filesystem::is_directory(path, ec)) {
      throw UsageError("--" + b.prior_flag + " " + path + ": a folder; its map is " +
                       (std::filesystem::path(path) / "map.json").string());
    }
    if (!std::filesystem::exists(path, ec)) {
      throw UsageError("--" + b.prior_flag + " " + path + ": no such file");
    }
  }
  if (!refine && args.Has(b.prior_flag)) {
    // Tonight's folder replacing the previous night's would leave
    // changes.json naming a map.json that holds tonight's map.
    namespace fs = std::filesystem;
    std::error_code e1, e2;
    // The map itself resolved (a link to a night's map.json is that night's).
    const fs::path prior_dir =
        fs::weakly_canonical(fs::absolute(args.Get(b.prior_flag)), e1).parent_path();
    const fs::path out_dir = fs::weakly_canonical(fs::absolute(args.Get("out")), e2);
    if (!e1 && !e2 && prior_dir == out_dir) {
      throw UsageError("--out " + args.Get("out") + " is the folder of --" + b.prior_flag + " " +
                       args.Get(b.prior_flag) +
                       ": tonight's build would replace the map it is compared with; write it "
                       "to a folder of its own");
    }
  }
  // The solver's flags checked before the inputs are read too (a bad
  // --max-iterations or --anchors had been said after reading every trace).
  b.options = OptionsFromFlags(args, b.plaza, refine);
  // build-map sets an unreadable input aside as it sets aside one that does
  // not fit (--set-aside); refine's one session is an error.
  b.in = LoadInputs(args, !refine && b.options.set_aside_outliers);
  SetAsideOtherFloors(&b);
  if (refine && b.in.tracks.size() != 1) {
    throw UsageError("iloc refine takes one session (" + std::to_string(b.in.tracks.size()) +
                     " given)");
  }
  if (b.walkable) {
    b.options.walkable = b.walkable.get();
    FloorPlanFlags().Apply(args, &b.options);
  }
  SolveProgress progress(args);
  b.options.callback = &progress;
  ReadPriorMap(&b);
  SetRefineOptions(&b);
  AddFixes(&b);
  if (!refine && !b.plaza) CheckRadioMapGrid(b);
  MapBuildResult r = Solve(&b, &progress);
  if (!refine && !b.plaza) ChooseEkfGrid(b, &r);
  nlohmann::json out = nlohmann::json::parse(BuildSummaryJson(r));
  out["fixes"] = b.n_fixes;
  // The flags given and the version: summary.json alone reruns the build
  // (`iloc build-map --options DIR/summary.json`).
  out.update(RunOptionsJson(args));
  // Every solve of the main thread (the map's, the model choices' map
  // solves), as stderr's progress counts them; "iterations" is the final
  // map solve's.
  out["solves"] = progress.solves();
  out["iterations_all_solves"] = progress.iterations();
  out["solve_wall_seconds"] = progress.wall_seconds();  // solve_seconds: the map's final solve
  if (!refine) AddApsLeftOut(b, r, &out);
  // What tonight heard, for the next night's verdicts on its new APs
  // (map_changes.h PreviousNight).
  if (!refine) {
    b.heard = HeardCounts(b.in, r.map.kind);
    out["heard"] = b.heard;
  }
  if (refine) AddRefineSettingsUsed(b, r, &out);
  Score(b.in, r, &out);
  // The folder, also when nothing is written: iloc report --plan-root
  // matches a task's log to its plan line by it.
  if (!refine) out["out"] = args.Get("out");
  // The warnings (the iteration cap, a loosened prior, what was set aside,
  // a session of another floor) on stderr too, where a nightly job's log
  // keeps them.
  // On stderr, those the message printed before says already are not
  // repeated (the JSON keeps every one).
  auto print_warnings = [&](const std::string& said) {
    if (!args.Flag("quiet")) {
      const std::size_t shown = std::min<std::size_t>(r.summary.warnings.size(), 10);
      for (std::size_t i = 0; i < shown; ++i) {
        if (!said.empty() && said.find(r.summary.warnings[i]) != std::string::npos) continue;
        std::cerr << "iloc " << (refine ? "refine" : "build-map")
                  << ": warning: " << r.summary.warnings[i] << "\n";
      }
      if (r.summary.warnings.size() > shown) {
        std::cerr << "iloc " << (refine ? "refine" : "build-map") << ": warning: and "
                  << r.summary.warnings.size() - shown << " more (the JSON's warnings)\n";
      }
    }
  };
  if (!r.summary.IsSolutionUsable()) {
    // Nothing written: a previous map or trajectory in the way stays as it was.
    out["written"] = false;
    // The message names the warnings that made it not usable; with a
    // message of its own the others (a prior loosened on the way, what was
    // set aside) come before it, so that the verdict is the last line.
    std::string why = r.summary.message;
    if (why.empty()) {
      for (const std::string& w : r.summary.warnings) why += (why.empty() ? "" : "; ") + w;
    }
    if (!r.summary.message.empty()) print_warnings(why);
    std::cerr << "iloc " << (refine ? "refine" : "build-map")
              << ": solution not usable, nothing written: " << why << "\n";
  } else {
    if (refine) {
      WriteTrajectoryCsv(args.Get("out"), r.tracks.front());
    } else {
      WriteBuildFolder(b, r, &out);
    }
    print_warnings("");
  }
  WithSaidWarnings(&out);  // always an array, also when nothing was written
  PrintJson(out);
  return r.summary.IsSolutionUsable() ? 0 : 2;
}

// The flags build-map and refine share, with `defaults`' values (the
// struct the command starts from) shown as theirs.
std::vector<FlagSpec> SharedFlags(const MapBuilderOptions& defaults) {
  std::vector<FlagSpec> flags = {
      {"format", "FORMAT", "session|ilc|plaza (plaza: PATH is a file prefix)", "session"},
      {"truth", "FILE", "iloc.truth/1 (simulator) for scoring"}};
  for (FlagSpec& f : MapBuilderFlags().Specs(defaults)) flags.push_back(std::move(f));
  for (FlagSpec& f : TrackFlags().Specs(TrackFromSessionOptions{})) flags.push_back(std::move(f));
  const std::vector<FlagSpec> rest = {
      {"fixes", "KIND",
       "position fixes from the map's radio map: none | wknn (fingerprint "
       "weighted KNN per scan, a robust prior)",
       "none"},
      {"radio-map", "FILE", "radio map for --fixes (default: radio_map.json beside the map)"},
      {"fix-cells", "WHICH", "radio map cells for --fixes: walk (measured) | all", "walk"},
      {"fix-sigma-m", "M", "fix sigma (m), Cauchy loss at 1 sigma", "4"},
      {"floor-plan", "DIR",
       "sessions: a floor plan (an ILC floor folder: geojson_map.json, "
       "floor_info.json); every pose is kept where people walk"},
      {"floor-plan-cell-m", "M", "with --floor-plan: the plan's raster cell (m)", "0.25"},
      {"floor-plan-node-s", "S", "with --floor-plan: a pose node at least every S seconds",
       DefaultText(RefineSessionOptions{}.plan_node_every_s)}};
  flags.insert(flags.end(), rest.begin(), rest.end());
  for (FlagSpec& f : FloorPlanFlags().Specs(defaults)) flags.push_back(std::move(f));
  return flags;
}

}  // namespace

Command MakeBuildMapCommand() {
  Command c;
  c.always_json = true;
  c.name = "build-map";
  c.summary = "offline solver: sessions -> refined AP map, trajectories, radio map, EKF seed";
  c.usage =
      "Solves all inputs jointly (Ceres, sparse Cholesky): AP positions and path-loss\n"
      "parameters, device RSSI offsets, per-session heading bias and step-length scale,\n"
      "and the trajectories (docs/offline-solver.md). Writes DIR/map.json (iloc.map/1),\n"
      "DIR/ekf_seed.json (with the joint AP covariance), DIR/trajectories/SESSION.csv,\n"
      "DIR/radio_map.json (fingerprints usable by iloc locate), DIR/marks.csv,\n"
      "DIR/readings.csv, DIR/convergence.csv, DIR/summary.json and DIR/report.html\n"
      "(docs/map-format.md); with --prior-map also DIR/changes.json. Prints the JSON\n"
      "summary. Exit 2 (nothing written) when the solution is not usable.";
  c.flags = SharedFlags(BuildMapDefaults());
  for (FlagSpec& f : RefineWeightFlags().Specs(BuildMapDefaults())) c.flags.push_back(f);
  c.flags.insert(
      c.flags.begin(),
      {{"input", "PATH", "sessions, ILC traces, folders, or Plaza prefixes", "", true, true},
       {"out", "DIR", "output folder", "", true},
       {"prior-map", "FILE", "a previous map (iloc.map/1) as a prior"},
       {"max-ap-sigma-m", "M",
        "prior-map APs with a larger position sigma are not "
        "used (m; the default keeps all)",
        "1e9"},
       {"grid-m", "M", "radio map grid spacing (m)", "2"},
       {"moved-threshold-m", "M",
        "with --prior-map: an AP moved when its displacement is "
        "this large and significant under both covariances "
        "(DIR/changes.json)",
        "3"},
       {"changes-near-m", "M",
        "with --prior-map: changes.json's evidence counts the "
        "metres of tonight's walks within this distance of "
        "each changed AP (walked_near_m)",
        DefaultText(MapChangeOptions{}.near_radius_m)},
       {"release-moved", "ON",
        "with --prior-map: prior APs that tonight's readings alone "
        "place elsewhere lose their prior (on|off)",
        "on"}});
  c.run = [](const Args& args) { return RunBuild(args, false); };
  return c;
}

Command MakeRefineCommand() {
  Command c;
  c.always_json = true;
  c.name = "refine";
  c.summary = "one session smoothed against a map (held fixed or softly)";
  c.usage =
      "Smooths one session against --map (from build-map): the map's APs and known device\n"
      "offsets held (--hold fixed) or as priors (--hold soft), and one path-loss pair (A,\n"
      "gamma) fitted for the session, started from the map's medians (--path-loss per-ap\n"
      "holds the map's own pairs instead).\n"
      "Writes the refined trajectory (CSV: t_s,x_m,y_m,dr_x_m,dr_y_m: the refined position and\n"
      "the dead reckoning's) to --out; prints a JSON summary with mark_error_mean_m over the\n"
      "marks not used as anchors.";
  // Refine's defaults (RefineSolverDefaults): the first mark the only
  // anchor, one (A, gamma) for the session against the held map (measured
  // better than the map's per-AP pairs held: ILC five-fold, venue; docs),
  // and a constant heading bias (a drift choice would cost five
  // multi-start solves).
  c.flags = SharedFlags(RefineSolverDefaults());
  for (FlagSpec& f : c.flags) {
    if (f.name == "heading-drift") {
      f.help +=
          "; neither this nor --heading-drift-deg given: the map's "
          "refine_heading_drift_deg_per_sqrt_m (chosen by held-out marks when it was "
          "built), else off";
    }
    // The map's WiFi weighs what build-map measured it is worth.
    if (f.name == "rssi-sigma-db") {
      f.help =
          "RSSI noise (dB); not given: the map's refine_rssi_sigma_db (chosen by held-out "
          "marks when it was built), else the default";
    }
  }
  c.flags.insert(c.flags.begin(), {{"input", "FILE", "the session (or ILC trace)", "", true},
                                   {"map", "FILE", "the map (iloc.map/1)", "", true},
                                   {"out", "FILE", "refined trajectory (CSV)", "", true},
                                   {"hold", "HOW", "fixed|soft", "fixed"},
                                   {"max-ap-sigma-m", "M",
                                    "map APs with a larger position sigma "
                                    "are not used (m)",
                                    "5"},
                                   {"global-start", "HOW",
                                    "with --floor-plan, also solve from "
                                    "the particle map matcher's paths "
                                    "(over the plan, and over the plan "
                                    "with the map's WiFi) and keep the "
                                    "lowest cost: particles | off",
                                    "particles"},
                                   {"keep-start", "HOW",
                                    "which start's solution is kept: map (the "
                                    "map's refine_start, chosen by held-out "
                                    "marks: without --floor-plan the lowest "
                                    "cost or the dead reckoning as it is; else "
                                    "lowest-cost) | lowest-cost (of all "
                                    "starts) | particles+plan (with "
                                    "--floor-plan: the particles' path over "
                                    "the plan, refined alone) | "
                                    "particles+plan+wifi (over the plan and "
                                    "the map's WiFi, refined alone; the map's "
                                    "'... as is' starts: map)",
                                    "map"}});
  c.run = [](const Args& args) { return RunBuild(args, true); };
  return c;
}

}  // namespace iloc::tools
