#include "iloc/radio/path_loss_fit.h"
#include "iloc/radio/path_loss.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace iloc {

std::vector<RangeSample> RangeSamples(const RadioDataset& d) {
  std::vector<RangeSample> out;
  for (const RadioSample& s : d.samples) {
    for (std::size_t a = 0; a < d.ap_ids.size() && a < s.rssi_dbm.size(); ++a) {
      if (!Heard(s.rssi_dbm[a]) || !d.ap_xy[a]) continue;
      out.push_back({static_cast<int>(a),
                     std::hypot(s.x_m - d.ap_xy[a]->x(), s.y_m - d.ap_xy[a]->y()), s.rssi_dbm[a]});
    }
  }
  return out;
}

namespace {
constexpr double kMaxGridPoints = 1e7;

const PathLossParams& ParamsFor(const std::vector<PathLossParams>& per_ap, int ap) {
  return per_ap.size() == 1 ? per_ap[0] : per_ap[ap];
}
}  // namespace

DistanceErrorStats DistanceErrors(const std::vector<RangeSample>& samples,
                                  const std::vector<PathLossParams>& per_ap, double max_range_m) {
  DistanceErrorStats st;
  double sum = 0, sum2 = 0;
  for (const RangeSample& s : samples) {
    const double d = DistanceFromRssiM(s.rssi_dbm, ParamsFor(per_ap, s.ap));
    if (max_range_m > 0 && d > max_range_m) continue;
    const double e = d - s.distance_m;
    sum += e;
    sum2 += e * e;
    ++st.n;
  }
  if (st.n == 0) return st;
  st.mean_m = sum / st.n;
  st.sd_m = std::sqrt(std::max(0.0, sum2 / st.n - st.mean_m * st.mean_m));
  return st;
}

double RssiResidualRms(const std::vector<RangeSample>& samples,
                       const std::vector<PathLossParams>& per_ap) {
  double sum2 = 0;
  for (const RangeSample& s : samples) {
    const PathLossParams& p = ParamsFor(per_ap, s.ap);
    const double r = s.rssi_dbm - PredictRssiDbm(s.distance_m, p.a_dbm, p.gamma);
    sum2 += r * r;
  }
  return samples.empty() ? 0.0 : std::sqrt(sum2 / samples.size());
}

bool GridFitOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "GridFitOptions: " + what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(gamma_min)) return fail("gamma_min must be finite and > 0");
  if (!(std::isfinite(gamma_max) && gamma_max >= gamma_min)) {
    return fail("gamma_max must be finite and >= gamma_min");
  }
  if (!positive(gamma_step)) return fail("gamma_step must be finite and > 0");
  if (!std::isfinite(a_min_dbm)) return fail("a_min_dbm must be finite");
  if (!(std::isfinite(a_max_dbm) && a_max_dbm >= a_min_dbm)) {
    return fail("a_max_dbm must be finite and >= a_min_dbm");
  }
  if (!positive(a_step_db)) return fail("a_step_db must be finite and > 0");
  // A step too small for its range would search (nearly) for ever.
  const double points = (std::floor((gamma_max - gamma_min) / gamma_step) + 1) *
                        (std::floor((a_max_dbm - a_min_dbm) / a_step_db) + 1);
  if (!(points <= kMaxGridPoints)) {
    return fail("gamma_step and a_step_db: the grid must have at most 1e7 points");
  }
  if (!(std::isfinite(max_range_m) && max_range_m >= 0)) {
    return fail("max_range_m must be finite and >= 0 (0: none)");
  }
  if (!(max_abs_mean_m > 0)) return fail("max_abs_mean_m must be > 0");
  return true;
}

PathLossFit FitPathLossGrid(const std::vector<RangeSample>& samples, const GridFitOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  if (samples.empty()) throw std::invalid_argument("FitPathLossGrid: no samples");
  PathLossFit best;
  double best_sd = std::numeric_limits<double>::infinity();
  for (double g = o.gamma_min; g <= o.gamma_max + 1e-9; g += o.gamma_step) {
    for (double a = o.a_min_dbm; a <= o.a_max_dbm + 1e-9; a += o.a_step_db) {
      const DistanceErrorStats st = DistanceErrors(samples, {{a, g}}, o.max_range_m);
      // At least half the readings must stay inside the delimiter.
      if (st.n * 2 < samples.size()) continue;
      if (std::abs(st.mean_m) > o.max_abs_mean_m) continue;
      if (st.sd_m < best_sd) {
        best_sd = st.sd_m;
        best.global = {a, g};
        best.distance = st;
      }
    }
  }
  best.samples = samples.size();
  best.sigma_db = RssiResidualRms(samples, {best.global});
  return best;
}

}  // namespace iloc
