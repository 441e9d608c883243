#include "iloc/solvers/seeded_ekf_choice.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include "held_out_choice.h"
#include "parallel_for.h"

namespace iloc {

bool SeededEkfWifiOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error != nullptr) *error = "SeededEkfWifiOptions: " + m;
    return false;
  };
  if (rssi_sigma_db.empty() && !try_off) return fail("no candidates");
  for (double s : rssi_sigma_db) {
    // The bounds of track's --rssi-sigma-db and of the map file's field.
    if (!(s >= 0.1 && s <= 30)) return fail("rssi_sigma_db must be within [0.1, 30]");
  }
  if (!std::is_sorted(rssi_sigma_db.begin(), rssi_sigma_db.end())) {
    return fail("rssi_sigma_db must be in increasing order (a tie keeps the smaller)");
  }
  if (min_sessions < 1) return fail("min_sessions must be at least 1");
  if (!(std::isfinite(no_harm_z) && no_harm_z >= 0)) {
    return fail("no_harm_z must be finite and >= 0");
  }
  if (threads < 1) return fail("threads must be at least 1");
  return true;
}

namespace {

// Six significant digits (the fold maps' Ceres sums differ in the last bits).
double Rounded(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return std::strtod(buf, nullptr);
}

std::string Name(double sigma) {
  if (sigma == 0) return "off";
  std::ostringstream s;
  s << sigma;
  return s.str();
}

struct Job {
  const Session* session;
  const LandmarkMap* map;
};

}  // namespace

double ChooseSeededEkfWifi(const std::map<std::string, Session>& sessions,
                           const std::vector<FoldMap>& folds, const SessionTrackerOptions& base,
                           const WalkableGrid* plan, const SeededEkfWifiOptions& options,
                           ModelChoice* choice) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  {
    // Bad tracker options are the caller's fault, not a candidate's.
    SessionTrackerOptions check = base;
    check.method = TrackMethod::kMultiUserEkf;
    if (!check.IsValid(&error)) throw std::invalid_argument(error);
  }
  std::vector<double> cand = options.rssi_sigma_db;
  if (options.try_off) cand.push_back(0.0);
  const std::size_t nc = cand.size();
  choice->model = "ekf_grid_rssi_sigma_db";
  choice->evidence.clear();
  {
    std::ostringstream c;
    c << "held-out marks: each fold map's held-out sessions (two marks or more) tracked from "
         "their first mark against it (multi-user-ekf --map"
      << (plan != nullptr ? " --floor-plan" : "")
      << "), by every candidate: the grid's RSSI sigma (";
    for (std::size_t i = 0; i < options.rssi_sigma_db.size(); ++i) {
      c << (i > 0 ? ", " : "") << options.rssi_sigma_db[i];
    }
    c << " dB)" << (options.try_off ? " or off (the map's WiFi not used)" : "")
      << "; the sessions' mean errors at their other marks averaged (a session a candidate "
         "cannot track scored by its dead reckoning); "
      << (options.try_off && options.no_harm_z > 0
              ? "off unless a sigma's average is lower by " +
                    [&] {
                      std::ostringstream z;
                      z << options.no_harm_z;
                      return z.str();
                    }() +
                    " standard errors of the paired per-session differences "
                    "(z_off_vs_chosen), then the lowest of those (a tie: the "
                    "smaller sigma)"
              : "the lowest (a tie: the smaller sigma, off last)");
    choice->criterion = c.str();
  }
  std::vector<Job> jobs;
  for (const FoldMap& f : folds) {
    for (const std::string& id : f.held_out) {
      const auto it = sessions.find(id);
      if (it != sessions.end() && it->second.marks.size() >= 2)
        jobs.push_back({&it->second, &f.map});
    }
  }
  if (jobs.size() < options.min_sessions) {
    choice->chosen = "none: " + std::to_string(jobs.size()) +
                     " held-out session(s) with two marks or more (" +
                     std::to_string(options.min_sessions) + " needed)";
    return -1;
  }
  // Per job: each candidate's mean mark error (NaN: failed), then the dead
  // reckoning's. Each tracker tracks one session, as `iloc track --map` does
  // a session given alone.
  std::vector<std::vector<double>> err(jobs.size(), std::vector<double>(nc + 1, NAN));
  std::vector<std::size_t> marks(jobs.size(), 0);
  auto mean_error = [&](const Job& job, const SessionTrackerOptions& o) {
    SessionTracker tracker(o, job.map, plan);
    const std::vector<double> e = MarkErrorsM(tracker.Track(*job.session), *job.session);
    return e.empty() ? NAN : std::accumulate(e.begin(), e.end(), 0.0) / e.size();
  };
  // A fault (not a candidate's failure) is thrown after every thread joined.
  solvers_internal::ParallelFor(jobs.size(), options.threads, [&](std::size_t j) {
    marks[j] = jobs[j].session->marks.size() - 1;
    for (std::size_t c = 0; c <= nc; ++c) {
      SessionTrackerOptions o = base;
      if (c == nc) {
        o.method = TrackMethod::kDeadReckoning;
      } else {
        o.method = TrackMethod::kMultiUserEkf;
        o.scan_update = ScanUpdate::kGrid;
        if (cand[c] > 0) {
          o.particles.rssi_sigma_db = cand[c];
        } else {
          o.particles.wifi_weight = 0;
        }
      }
      try {
        err[j][c] = mean_error(jobs[j], o);
      } catch (const std::invalid_argument&) {
        // This candidate cannot track the session (NaN: scored below).
      }
    }
  });
  // Sessions the dead reckoning scores; a candidate that failed one is
  // scored there by it.
  std::vector<double> average(nc + 1, 0.0);
  std::vector<std::size_t> failed(nc, 0);
  std::vector<std::vector<double>> per_session;  // scored sessions: each candidate's error
  std::size_t scored = 0, scored_marks = 0;
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    if (!std::isfinite(err[j][nc])) continue;
    ++scored;
    scored_marks += marks[j];
    per_session.emplace_back();
    for (std::size_t c = 0; c <= nc; ++c) {
      const bool ok = std::isfinite(err[j][c]);
      if (c < nc && !ok) ++failed[c];
      average[c] += ok ? err[j][c] : err[j][nc];
      per_session.back().push_back(ok ? err[j][c] : err[j][nc]);
    }
  }
  if (scored < options.min_sessions) {
    choice->chosen = "none: " + std::to_string(scored) + " held-out session(s) scored (" +
                     std::to_string(options.min_sessions) + " needed)";
    return -1;
  }
  for (double& a : average) a /= static_cast<double>(scored);
  // The candidates' averages (average[nc] is the dead reckoning's).
  const std::vector<double> cand_average(average.begin(), average.begin() + nc);
  const std::size_t lowest = solvers_internal::Lowest(cand_average);
  auto paired_z = [&](std::size_t a, std::size_t b) {
    return solvers_internal::PairedZ(per_session, cand_average, a, b);
  };
  // With no_harm_z > 0: off (the map's WiFi not used) unless a sigma is
  // better by no_harm_z standard errors, then the lowest of those. Not the
  // default (SeededEkfWifiOptions::no_harm_z): measured on ILC it cost the
  // filter more than it spared it.
  const std::size_t best =
      options.try_off && options.no_harm_z > 0
          ? solvers_internal::ChooseNoHarm(per_session, cand_average, nc - 1, options.no_harm_z)
          : lowest;
  for (std::size_t c = 0; c < nc; ++c) {
    choice->evidence.push_back({Name(cand[c]), Rounded(average[c])});
    if (failed[c] > 0) {
      choice->evidence.push_back({"failed " + Name(cand[c]), static_cast<double>(failed[c])});
    }
  }
  choice->evidence.push_back({"dead_reckoning", Rounded(average[nc])});
  if (options.try_off) {
    choice->evidence.push_back({"z_off_vs_chosen", Rounded(paired_z(nc - 1, best))});
    choice->evidence.push_back({"z_off_vs_lowest", Rounded(paired_z(nc - 1, lowest))});
  }
  choice->evidence.push_back({"fold_maps", static_cast<double>(folds.size())});
  choice->evidence.push_back({"sessions", static_cast<double>(scored)});
  choice->evidence.push_back({"marks", static_cast<double>(scored_marks)});
  choice->chosen = Name(cand[best]);
  return cand[best];
}

}  // namespace iloc
