#include "iloc/radio/path_loss_fit.h"

#include <cmath>
#include <stdexcept>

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

PathLossFit FitPathLossGrid(const std::vector<RangeSample>& samples, const GridFitOptions& o) {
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
