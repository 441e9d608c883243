// iloc fit-pathloss: fits the log-distance model to labelled readings.

#include <cmath>
#include <cstdio>
#include <iostream>

#include "commands.h"
#include "iloc/radio/path_loss_fit.h"
#include "iloc/solvers/path_loss_fit_ls.h"
#include "iloc/radio/path_loss.h"
#include "radio_common.h"

namespace iloc::tools {
namespace {

nlohmann::json FitJson(const PathLossFit& f) {
  return {{"gamma", f.global.gamma},
          {"a_dbm", f.global.a_dbm},
          {"sigma_db", f.sigma_db},
          {"distance_error_mean_m", f.distance.mean_m},
          {"distance_error_sd_m", f.distance.sd_m},
          {"samples", f.samples}};
}

int RunFit(const Args& args) {
  const std::string format = args.GetChoice("format", {"sod", "mannheim", "feng", "session"});
  const RadioDataset d =
      LoadRadioDataset(format, args.Get("train"), args.Has("aps") ? args.Get("aps") : "");
  const std::vector<RangeSample> samples = RangeSamples(d);
  if (samples.empty()) {
    throw UsageError("no readings of APs with known positions (give --aps for " + format + ")");
  }
  const std::string method = args.GetChoice("method", {"ls", "grid"});
  PathLossFit fit;
  if (method == "grid") {
    GridFitOptions o;
    o.max_range_m = args.GetDouble("max-range-m", 0, 1e4);
    fit = FitPathLossGrid(samples, o);
  } else {
    LsFitOptions o;
    o.per_ap = args.Flag("per-ap");
    o.huber_db = args.GetDouble("huber-db", 0, 100);
    fit = FitPathLossLeastSquares(samples, d.NumAps(), o);
  }
  nlohmann::json out = FitJson(fit);
  out["method"] = method;
  // A fit whose exponent is outside what radio does indoors (or that did not
  // converge to numbers) is not a model: the readings do not determine it.
  const bool usable = std::isfinite(fit.global.gamma) && std::isfinite(fit.global.a_dbm) &&
                      fit.global.gamma >= 1.0 && fit.global.gamma <= 8.0 &&
                      std::isfinite(fit.distance.mean_m);
  out["usable"] = usable;
  if (!usable) {
    std::cerr << "iloc fit-pathloss: not usable: gamma " << fit.global.gamma
              << " is outside [1, 8] or not finite (too few readings, or all at about one "
                 "distance)\n";
  }
  out["aps_with_positions"] = d.NumApsWithPositions();
  // Thesis form at d0 = 1 m for reference.
  const ThesisPathLoss thesis = ToThesis(fit.global, 1.0, 2437);
  out["thesis_pt_dbm_at_d0_1m_2437mhz"] = thesis.pt_dbm;
  if (!fit.per_ap.empty()) {
    nlohmann::json per = nlohmann::json::array();
    for (std::size_t a = 0; a < fit.per_ap.size(); ++a) {
      if (!d.ap_xy[a]) continue;
      std::vector<RangeSample> mine;
      for (const RangeSample& s : samples) {
        if (s.ap == static_cast<int>(a)) mine.push_back(s);
      }
      if (mine.empty()) continue;
      const DistanceErrorStats de = DistanceErrors(mine, {fit.per_ap[a]});
      per.push_back({{"ap", d.ap_ids[a]},
                     {"gamma", fit.per_ap[a].gamma},
                     {"a_dbm", fit.per_ap[a].a_dbm},
                     {"sigma_db", RssiResidualRms(mine, {fit.per_ap[a]})},
                     {"distance_error_mean_m", de.mean_m},
                     {"distance_error_sd_m", de.sd_m},
                     {"samples", mine.size()}});
    }
    out["per_ap"] = per;
  }
  if (args.Flag("json")) {
    PrintJson(out);
  } else {
    std::printf(
        "%s fit on %zu readings: gamma %.3f, A %.2f dBm at 1 m, sigma %.2f dB; "
        "distance error mean %.2f m, sd %.2f m\n",
        method.c_str(), fit.samples, fit.global.gamma, fit.global.a_dbm, fit.sigma_db,
        fit.distance.mean_m, fit.distance.sd_m);
    if (out.contains("per_ap")) {
      for (const auto& p : out["per_ap"]) {
        std::printf("  %-20s gamma %.2f  A %7.2f dBm  sigma %.2f dB  n %zu\n",
                    p["ap"].get<std::string>().c_str(), p["gamma"].get<double>(),
                    p["a_dbm"].get<double>(), p["sigma_db"].get<double>(),
                    p["samples"].get<std::size_t>());
      }
    }
  }
  return usable ? 0 : 2;
}

}  // namespace

Command MakeFitPathLossCommand() {
  Command c;
  c.name = "fit-pathloss";
  c.summary = "fit the log-distance path-loss model (gamma, A, sigma) to labelled readings";
  c.usage =
      "rssi = A - 10 gamma log10(d / 1 m) + noise (docs/radio.md). --method ls\n"
      "(default): Ceres least squares in dB with a Huber loss, one model or one\n"
      "per AP (--per-ap); --method grid: the thesis's brute force, minimising\n"
      "the spread of the distance error (optionally with a maximum range).";
  c.flags = {
      {"format", "FORMAT", "sod|mannheim|feng|session", "", true},
      {"train", "FILE", "labelled readings (session: a file or folder)", "", true},
      {"aps", "FILE", "AP positions (session: iloc.truth/1)"},
      {"method", "METHOD", "ls|grid", "ls"},
      {"per-ap", "", "ls: also one model per AP"},
      {"huber-db", "DB", "ls: Huber loss scale (dB); 0 = plain least squares", "3"},
      {"max-range-m", "M", "grid: maximum range delimiter (m); 0 = none", "0"},
  };
  c.run = RunFit;
  return c;
}

}  // namespace iloc::tools
