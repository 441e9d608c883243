#include "iloc/solvers/radio_locators.h"

#include <algorithm>
#include <stdexcept>

#include "iloc/radio/path_loss_fit.h"
#include "iloc/solvers/path_loss_fit_ls.h"
#include "iloc/solvers/robust_lateration.h"

namespace iloc {

std::vector<std::string> LocatorMethods() {
  return {"fingerprint",      "knn", "wknn", "ap-knn", "lateration", "lateration-avg",
          "lateration-robust"};
}

std::unique_ptr<Locator> MakeLocator(const LocatorSpec& spec, const RadioDataset& train) {
  const std::string& m = spec.method;
  if (m == "fingerprint") {  // the thesis's: nearest prototype, dBm, weakest seen
    KnnOptions o;
    o.k = 1;
    o.on_prototypes = true;
    o.weighted = false;
    o.representation = RssiRepresentation::kDbm;
    o.metric = SignalMetric::kEuclidean;
    o.missing = MissingPolicy::kWeakestSeen;
    return std::make_unique<KnnLocator>(train, o);
  }
  if (m == "knn" || m == "wknn") {
    KnnOptions o = spec.knn;
    o.k = spec.k > 0 ? spec.k : 10;
    o.weighted = m == "wknn";
    return std::make_unique<KnnLocator>(train, o);
  }
  const auto methods = LocatorMethods();
  if (std::find(methods.begin(), methods.end(), m) == methods.end()) {
    throw std::invalid_argument("unknown locator '" + m + "'");
  }
  if (train.NumApsWithPositions() == 0) {
    throw std::invalid_argument(m + " needs AP positions (none are known for this data set)");
  }
  if (m == "ap-knn") return std::make_unique<ApKnnLocator>(train.ap_xy, spec.k > 0 ? spec.k : 3);
  const std::vector<RangeSample> samples = RangeSamples(train);
  if (samples.empty())
    throw std::invalid_argument(m + ": no training readings of APs with positions");
  LsFitOptions fit_options;
  fit_options.per_ap = true;
  const PathLossFit fit = FitPathLossLeastSquares(samples, train.NumAps(), fit_options);
  double max_distance_m = 1.0;
  for (const RangeSample& r : samples) max_distance_m = std::max(max_distance_m, r.distance_m);
  max_distance_m *= 1.5;
  if (m == "lateration" || m == "lateration-avg") {
    return std::make_unique<LinearLaterationLocator>(train.ap_xy, fit.per_ap, spec.n_aps,
                                                     max_distance_m);
  }
  RobustLaterationOptions o;
  o.linear_n = spec.n_aps;
  o.max_distance_m = max_distance_m;
  o.sigma_db = std::max(1.0, fit.sigma_db);
  return std::make_unique<RobustLaterationLocator>(train.ap_xy, fit.per_ap, o);
}

}  // namespace iloc
