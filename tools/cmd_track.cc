// iloc track: dead reckoning and (multi-user) EKF SLAM over recordings.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "commands.h"
#include "iloc/core/alignment.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/map_io.h"
#include "iloc/io/plaza_reader.h"
#include "iloc/motion/pdr.h"
#include "iloc/radio/path_loss.h"

namespace iloc::tools {
namespace {

struct Scores {
  std::vector<Eigen::Vector2d> est, truth;  // paired trajectory points
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> landmarks;  // est, truth
};

double Rms(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b,
           const Rigid2d& T) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (T.Apply(a[i]) - b[i]).squaredNorm();
  return a.empty() ? std::nan("") : std::sqrt(s / a.size());
}

void AddScores(const Scores& sc, nlohmann::json* out) {
  const Rigid2d identity;
  const Rigid2d T = AlignRigid2d(sc.est, sc.truth);
  (*out)["trajectory_rmse_m"] = Rms(sc.est, sc.truth, identity);
  (*out)["trajectory_rmse_aligned_m"] = Rms(sc.est, sc.truth, T);
  (*out)["final_error_m"] = sc.est.empty() ? std::nan("") : (sc.est.back() - sc.truth.back()).norm();
  if (!sc.landmarks.empty()) {
    std::vector<Eigen::Vector2d> e, t;
    for (const auto& [a, b] : sc.landmarks) {
      e.push_back(a);
      t.push_back(b);
    }
    (*out)["landmark_rmse_m"] = Rms(e, t, identity);
    // Landmarks in the frame that aligns the trajectory (one gauge for both).
    (*out)["landmark_rmse_aligned_m"] = Rms(e, t, T);
  }
}

RangeSlamOptions OptionsFromFlags(const Args& args) {
  RangeSlamOptions o;
  o.distance_sigma_fraction = args.GetDouble("odometry-sigma-fraction", 0, 1);
  o.heading_sigma_per_m = args.GetDouble("heading-sigma-per-m", 0, 1);
  o.gate = args.GetDouble("gate", 0, 1e6);
  o.estimate_range_calibration = args.Flag("range-calibration");
  return o;
}

int TrackPlaza(const Args& args, const std::string& method) {
  const PlazaData d = ReadPlaza(args.Get("input"));
  RangeSlamEkf ekf(OptionsFromFlags(args));
  if (args.Has("map")) ekf.LoadMap(ReadSlamMap(args.Get("map")));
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
  if (!sc.est.empty()) AddScores(sc, &out);
  if (args.Has("save-map")) WriteSlamMap(args.Get("save-map"), ekf.Map(), "plaza");
  if (args.Flag("json")) {
    PrintJson(out);
  } else {
    std::cout << out.dump(2) << "\n";
  }
  return 0;
}

}  // namespace

Command MakeTrackCommand() {
  Command c;
  c.name = "track";
  c.summary = "dead reckoning and (multi-user) range-only EKF SLAM, scored against truth";
  c.usage =
      "--format plaza: PATH is a prefix (PATH_DR.txt odometry, PATH_TD.txt ranges, and for\n"
      "scoring PATH_GT.txt and PATH_TL.txt). The start pose is the first GT row. Scores\n"
      "raw and after a rigid 2-D alignment of the trajectory to the truth (docs/filters.md).\n"
      "--map starts from a saved map (multi-user); --save-map writes the map part.";
  c.flags = {
      {"method", "METHOD", "dr|ekf-slam|multi-user-ekf", "", true},
      {"format", "FORMAT", "plaza", "plaza"},
      {"input", "PATH", "recording (plaza: the file prefix)", "", true},
      {"map", "FILE", "iloc.map/1 map to start from (multi-user-ekf)"},
      {"save-map", "FILE", "write the landmarks and their covariance (iloc.map/1)"},
      {"range-sigma-m", "M", "range noise (m)", "0.5"},
      {"odometry-sigma-fraction", "F", "odometry distance noise, fraction of the distance",
       "0.05"},
      {"heading-sigma-per-m", "R", "heading noise per metre travelled (rad/m)", "0.01"},
      {"gate", "D2", "innovation gate, squared Mahalanobis (0 = off)", "9"},
      {"range-calibration", "", "estimate a range scale and offset in the state"},
  };
  c.run = [](const Args& args) {
    const std::string method = args.GetChoice("method", {"dr", "ekf-slam", "multi-user-ekf"});
    args.GetChoice("format", {"plaza"});
    if (method == "multi-user-ekf" && !args.Has("map")) {
      throw UsageError("--method multi-user-ekf needs --map FILE (a map saved by an earlier run)");
    }
    return TrackPlaza(args, method);
  };
  return c;
}

}  // namespace iloc::tools
