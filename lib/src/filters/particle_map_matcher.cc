#include "iloc/filters/particle_map_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "iloc/core/angles.h"
#include "internal/random.h"

namespace iloc {

std::vector<MatcherAp> MatcherApsFromMap(const LandmarkMap& map,
                                         std::unordered_map<std::string, std::uint32_t>* index) {
  std::vector<MatcherAp> aps;
  aps.reserve(map.aps.size());
  for (const MapAp& ap : map.aps) {
    (*index)[ap.id] = static_cast<std::uint32_t>(aps.size());
    aps.push_back({ap.xy_m, std::sqrt(std::max(0.0, 0.5 * ap.covariance_m2.trace())),
                   ap.path_loss.a_dbm, ap.path_loss.gamma});
  }
  return aps;
}

WifiEvidence WifiEvidenceFromMap(const std::vector<ParticleInput::Scan>& scans,
                                 const LandmarkMap& map, const std::string& device) {
  WifiEvidence wifi;
  std::unordered_map<std::string, std::uint32_t> index;
  wifi.aps = MatcherApsFromMap(map, &index);
  const auto dev = map.device_offsets_db.find(device);
  if (dev != map.device_offsets_db.end()) wifi.device_offset_db = dev->second;
  for (const ParticleInput::Scan& scan : scans) {
    MatcherScan ms{scan.t_ns, {}};
    for (const auto& [id, rssi_dbm] : scan.readings) {
      const auto it = index.find(id);
      if (it != index.end()) ms.readings.push_back({it->second, rssi_dbm});
    }
    if (!ms.readings.empty()) wifi.scans.push_back(std::move(ms));
  }
  return wifi;
}

bool ParticleMapMatcherOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* what) {
    if (error != nullptr) *error = what;
    return false;
  };
  if (particles < 10 || particles > 1000000) return fail("particles must be in [10, 1e6]");
  // A scale's spread beyond 1, a bias beyond half a turn, or jitter beyond a
  // building's size describe no walk: bounded so a slip of the finger is
  // refused, not run.
  if (!(step_scale_sigma >= 0 && step_scale_sigma <= 1))
    return fail("step_scale_sigma must be within [0, 1]");
  if (!(step_scale >= 0.2 && step_scale <= 5)) return fail("step_scale must be within [0.2, 5]");
  if (!(heading_bias_sigma_rad >= 0 && heading_bias_sigma_rad <= kPi + 1e-12))
    return fail("heading_bias_sigma_rad must be within [0, pi] (180 degrees)");
  if (!(resample_jitter_m >= 0 && resample_jitter_m <= 100))
    return fail("resample_jitter_m must be within [0, 100]");
  if (!(wifi_weight >= 0 && wifi_weight <= 100)) return fail("wifi_weight must be within [0, 100]");
  for (double v : {start_sigma_m, heading_bias_sigma_rad, step_scale_sigma, heading_walk_rad,
                   step_noise_fraction, resample_jitter_m}) {
    if (!(v >= 0) || !std::isfinite(v)) return fail("the sigmas must be finite and >= 0");
  }
  if (!(walkable_sigma_m > 0) || !std::isfinite(walkable_sigma_m)) {
    return fail("walkable_sigma_m must be > 0");
  }
  if (!(step_scale > 0) || !std::isfinite(step_scale)) return fail("step_scale must be > 0");
  for (double v : {rssi_sigma_db, rssi_offset_sigma_db, rssi_dof}) {
    if (!(v > 0) || !std::isfinite(v))
      return fail("rssi_sigma_db, rssi_offset_sigma_db and rssi_dof must be > 0");
  }
  if (!(wifi_weight >= 0) || !std::isfinite(wifi_weight)) return fail("wifi_weight must be >= 0");
  if (min_scan_readings < 1) return fail("min_scan_readings must be >= 1");
  if (max_scan_readings < min_scan_readings)
    return fail("max_scan_readings must be >= min_scan_readings");
  return true;
}

double ScanLogLikelihood(const MatcherScan& scan, const WifiEvidence& wifi,
                         const Eigen::Vector2d& p, const ParticleMapMatcherOptions& o) {
  const std::size_t n = scan.readings.size();
  if (n < static_cast<std::size_t>(o.min_scan_readings)) return 0.0;
  const double s2 = o.rssi_sigma_db * o.rssi_sigma_db;
  const double inv_offset_var = 1.0 / (o.rssi_offset_sigma_db * o.rssi_offset_sigma_db);
  // Reading i's residual about the prediction and its inverse variance.
  auto residual = [&](std::size_t i, double* inv_var) {
    const MatcherAp& ap = wifi.aps.at(scan.readings[i].first);
    // Floored at 1 m: the model's reference distance, and log10(0) never happens.
    const double d = std::max(1.0, (p - ap.xy_m).norm());
    const double predicted = ap.a_dbm - 10.0 * ap.gamma * std::log10(d);
    // The AP's own position spread, through dh/dd = -10 gamma / (d ln 10).
    const double slope = 10.0 * ap.gamma / (d * std::log(10.0)) * ap.position_sigma_m;
    *inv_var = 1.0 / (s2 + slope * slope);
    return scan.readings[i].second - wifi.device_offset_db - predicted;
  };
  // The common offset (phone, body) at its most probable value given the
  // readings and its Gaussian prior about 0: a weighted mean, so a wall
  // behind one AP pulls it a little; the Student-t below limits the rest.
  double num = 0, den = inv_offset_var, inv_var = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = residual(i, &inv_var);
    num += r * inv_var;
    den += inv_var;
  }
  const double offset = num / den;
  double ll = -0.5 * offset * offset * inv_offset_var;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = residual(i, &inv_var) - offset;
    // Student-t: walls and bodies give heavy tails. The normaliser's sigma
    // term differs by position (the AP spread term), so it is kept.
    ll += -0.5 * (o.rssi_dof + 1.0) * std::log1p(e * e * inv_var / o.rssi_dof) +
          0.5 * std::log(inv_var);
  }
  return ll;
}

namespace {

// Weighted points of a grid over `center` +- 3.5 sigma of `span` in its
// principal axes: 15 to 41 points an axis, half a sigma apart or closer,
// down to 0.5 m. `log_weight` gives each point's log-weight (minus any
// constant). Returns false for a span that is not positive definite or a
// non-finite weight; *spacing gets the larger spacing, in sigmas of span.
template <typename LogWeight>
bool GridMoments(const Eigen::Vector2d& center, const Eigen::Matrix2d& span, LogWeight log_weight,
                 Eigen::Vector2d* mean, Eigen::Matrix2d* cov, double* spacing) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(span);
  if (eig.info() != Eigen::Success || !(eig.eigenvalues().minCoeff() > 0)) return false;
  const Eigen::Vector2d sd = eig.eigenvalues().cwiseSqrt();
  constexpr double kHalfWidth = 3.5, kMaxSpacingM = 0.5;
  constexpr int kMinPoints = 15, kMaxPoints = 41;
  int points[2];
  double step[2];  // in sigmas
  *spacing = 0;
  for (int a = 0; a < 2; ++a) {
    const double wanted = std::ceil(2 * kHalfWidth * sd(a) / kMaxSpacingM) + 1;
    points[a] =
        static_cast<int>(std::min<double>(kMaxPoints, std::max<double>(kMinPoints, wanted)));
    points[a] |= 1;  // odd: the centre is a point
    step[a] = 2 * kHalfWidth / (points[a] - 1);
    *spacing = std::max(*spacing, step[a]);
  }
  std::vector<double> lw;
  std::vector<Eigen::Vector2d> at;
  lw.reserve(static_cast<std::size_t>(points[0] * points[1]));
  at.reserve(lw.capacity());
  double best = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < points[0]; ++i) {
    for (int j = 0; j < points[1]; ++j) {
      const Eigen::Vector2d u(-kHalfWidth + i * step[0], -kHalfWidth + j * step[1]);
      const Eigen::Vector2d p = center + eig.eigenvectors() * sd.cwiseProduct(u);
      const double l = log_weight(p);
      if (!std::isfinite(l)) return false;
      best = std::max(best, l);
      lw.push_back(l);
      at.push_back(p);
    }
  }
  double total = 0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < lw.size(); ++k) {
    lw[k] = std::exp(lw[k] - best);
    total += lw[k];
    m += lw[k] * at[k];
  }
  m /= total;
  Eigen::Matrix2d c = Eigen::Matrix2d::Zero();
  for (std::size_t k = 0; k < lw.size(); ++k) {
    c += lw[k] / total * (at[k] - m) * (at[k] - m).transpose();
  }
  *mean = m;
  *cov = 0.5 * (c + c.transpose());
  return m.allFinite() && cov->allFinite();
}

}  // namespace

bool PositionPosteriorOnGrid(const MatcherScan* scan, const MatcherEvidence& evidence,
                             const ParticleMapMatcherOptions& o, Eigen::Vector2d* mean,
                             Eigen::Matrix2d* covariance) {
  const bool use_wifi = scan != nullptr && evidence.wifi != nullptr && o.wifi_weight > 0 &&
                        scan->readings.size() >= static_cast<std::size_t>(o.min_scan_readings);
  const WalkableGrid* plan = evidence.plan;
  if (!use_wifi && plan == nullptr) return false;
  if (!mean->allFinite() || !covariance->allFinite()) return false;
  // The strongest readings, as the particles read a scan.
  MatcherScan kept;
  double weight = 0;
  if (use_wifi) {
    for (const auto& [ap, rssi] : scan->readings) {
      if (ap >= evidence.wifi->aps.size() || !std::isfinite(rssi)) {
        throw std::invalid_argument(
            "PositionPosteriorOnGrid: a reading of an unknown landmark or a non-finite RSSI");
      }
      const MatcherAp& a = evidence.wifi->aps[ap];
      if (!a.xy_m.allFinite() || !std::isfinite(a.a_dbm) || !(a.gamma > 0) ||
          !std::isfinite(a.gamma) || !(a.position_sigma_m >= 0) ||
          !std::isfinite(a.position_sigma_m)) {
        throw std::invalid_argument("PositionPosteriorOnGrid: landmark " + std::to_string(ap) +
                                    " needs a finite position, A, gamma > 0 and spread >= 0");
      }
    }
    kept = *scan;
    std::stable_sort(kept.readings.begin(), kept.readings.end(),
                     [](const auto& x, const auto& y) { return x.second > y.second; });
    if (kept.readings.size() > static_cast<std::size_t>(o.max_scan_readings)) {
      kept.readings.resize(static_cast<std::size_t>(o.max_scan_readings));
    }
    weight = o.wifi_weight / static_cast<double>(kept.readings.size());
  }
  const Eigen::LLT<Eigen::Matrix2d> prior_llt(*covariance);
  if (prior_llt.info() != Eigen::Success) return false;
  const Eigen::Vector2d mu = *mean;
  const double inv2s2 = 1.0 / (2.0 * o.walkable_sigma_m * o.walkable_sigma_m);
  bool off_plan = false;
  auto evidence_at = [&](const Eigen::Vector2d& p) {
    double l = 0;
    if (use_wifi) l += weight * ScanLogLikelihood(kept, *evidence.wifi, p, o);
    if (plan != nullptr) {
      const double d = plan->DistanceAt(p);
      off_plan = off_plan || d > 0;
      l -= d * d * inv2s2;
    }
    return l;
  };
  auto log_prior = [&](const Eigen::Vector2d& p) {
    return -0.5 * prior_llt.matrixL().solve(p - mu).squaredNorm();
  };
  // First over the prior. The grid's own bias (a finite square, finite
  // spacing), measured on the prior alone on the same points, is taken off:
  // evidence that weighs every point alike returns the prior exactly.
  Eigen::Vector2d m, m0;
  Eigen::Matrix2d c, c0;
  double h = 0;
  if (!GridMoments(
          mu, *covariance, [&](const Eigen::Vector2d& p) { return log_prior(p) + evidence_at(p); },
          &m, &c, &h)) {
    return false;
  }
  if (!use_wifi && !off_plan) return false;  // walkable everywhere: the plan says nothing
  if (!GridMoments(mu, *covariance, log_prior, &m0, &c0, &h)) return false;
  m += mu - m0;
  c += *covariance - c0;
  // A posterior within about a spacing and a half of the grid (in the
  // prior's sigmas) is not resolved by it: once more, over the posterior
  // widened by a spacing, the prior read as a weight (no bias to take off:
  // the posterior lies well inside that grid).
  const Eigen::Matrix2d L = prior_llt.matrixL();
  const Eigen::Matrix2d whitened =
      L.triangularView<Eigen::Lower>().solve(L.triangularView<Eigen::Lower>().solve(c).transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> post(0.5 *
                                                            (whitened + whitened.transpose()));
  if (post.info() != Eigen::Success || post.eigenvalues().minCoeff() < 2.25 * h * h) {
    const Eigen::Matrix2d span = c + h * h * *covariance;
    double h2 = 0;
    if (!GridMoments(
            m, span, [&](const Eigen::Vector2d& p) { return log_prior(p) + evidence_at(p); }, &m,
            &c, &h2)) {
      return false;
    }
  }
  c = 0.5 * (c + c.transpose()).eval();
  if (!m.allFinite() || !c.allFinite() || Eigen::LLT<Eigen::Matrix2d>(c).info() != Eigen::Success) {
    return false;
  }
  *mean = m;
  *covariance = c;
  return true;
}

MapMatchedPath MatchParticles(const std::vector<MatcherStep>& steps, TimeNs start_t_ns,
                              const Eigen::Vector2d& start_xy_m, const MatcherEvidence& evidence,
                              const ParticleMapMatcherOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("ParticleMapMatcher: " + error);
  const WalkableGrid* plan = evidence.plan;
  const WifiEvidence* wifi = evidence.wifi;
  if (plan == nullptr && wifi == nullptr) {
    throw std::invalid_argument("ParticleMapMatcher: needs a floor plan, WiFi or both");
  }
  // Readings of one scan share walls, bodies and the phone: hundreds of
  // them are not hundreds of independent looks. The strongest few carry the
  // position (the offline solver keeps 20 per scan too).
  WifiEvidence strongest;
  if (wifi != nullptr) {
    for (std::size_t a = 0; a < wifi->aps.size(); ++a) {
      const MatcherAp& ap = wifi->aps[a];
      if (!ap.xy_m.allFinite() || !std::isfinite(ap.a_dbm) || !(ap.gamma > 0) ||
          !std::isfinite(ap.gamma) || !(ap.position_sigma_m >= 0) ||
          !std::isfinite(ap.position_sigma_m)) {
        throw std::invalid_argument("ParticleMapMatcher: landmark " + std::to_string(a) +
                                    " needs a finite position, A, gamma > 0 and spread >= 0");
      }
    }
    strongest.aps = wifi->aps;
    strongest.device_offset_db = wifi->device_offset_db;
    for (std::size_t j = 0; j < wifi->scans.size(); ++j) {
      if (j > 0 && wifi->scans[j].t_ns < wifi->scans[j - 1].t_ns) {
        throw std::invalid_argument("ParticleMapMatcher: scan " + std::to_string(j) +
                                    " is earlier than the one before it");
      }
      MatcherScan kept = wifi->scans[j];
      for (const auto& [ap, rssi] : kept.readings) {
        if (ap >= wifi->aps.size() || !std::isfinite(rssi)) {
          throw std::invalid_argument("ParticleMapMatcher: scan " + std::to_string(j) +
                                      " reads an unknown landmark or a non-finite RSSI");
        }
      }
      std::stable_sort(kept.readings.begin(), kept.readings.end(),
                       [](const auto& x, const auto& y) { return x.second > y.second; });
      if (kept.readings.size() > static_cast<std::size_t>(o.max_scan_readings)) {
        kept.readings.resize(static_cast<std::size_t>(o.max_scan_readings));
      }
      strongest.scans.push_back(std::move(kept));
    }
    wifi = &strongest;
  }
  std::size_t scan = 0;  // the next WiFi scan
  const std::size_t n = static_cast<std::size_t>(o.particles);
  const std::size_t m = steps.size();
  internal::Rng rng(o.seed);
  struct Particle {
    Eigen::Vector2d p;
    double bias, scale, walk;
  };
  std::vector<Particle> cur(n), next(n);
  // Log-weights: the plan's and the WiFi's evidence add without underflow.
  std::vector<double> lw(n, 0.0), w(n, 1.0 / static_cast<double>(n));
  // History for the ancestral paths: position after each step, and parent.
  std::vector<Eigen::Vector2d> pos((m + 1) * n);
  std::vector<std::uint32_t> parent(m * n);
  for (std::size_t i = 0; i < n; ++i) {
    cur[i] = {start_xy_m + o.start_sigma_m * Eigen::Vector2d(rng.Normal(), rng.Normal()),
              o.heading_bias_sigma_rad * rng.Normal(),
              o.step_scale + o.step_scale_sigma * rng.Normal(), 0.0};
    pos[i] = cur[i].p;
  }
  const double inv2s2 = 1.0 / (2.0 * o.walkable_sigma_m * o.walkable_sigma_m);
  MapMatchedPath out;
  std::vector<std::uint32_t> index(n);
  // Scans before `until` (all that remain when `until` is null), each at
  // the particles' present positions.
  auto weigh_scans = [&](const TimeNs* until) {
    for (; wifi != nullptr && o.wifi_weight > 0 && scan < wifi->scans.size() &&
           (until == nullptr || wifi->scans[scan].t_ns < *until);
         ++scan) {
      const MatcherScan& sc = wifi->scans[scan];
      if (sc.readings.size() < static_cast<std::size_t>(o.min_scan_readings)) continue;
      // One scan weighs as one look, however many readings it has: they
      // share walls, bodies and the phone, so their likelihoods are not
      // independent (at full weight the map's WiFi cost the particles over
      // the plan 2.15 -> 2.66 m on ILC F3 and 3.35 -> 5.70 m on F4).
      const double weight = o.wifi_weight / static_cast<double>(sc.readings.size());
      for (std::size_t i = 0; i < n; ++i)
        lw[i] += weight * ScanLogLikelihood(sc, *wifi, cur[i].p, o);
      ++out.scans_used;
    }
  };
  for (std::size_t k = 0; k < m; ++k) {
    const MatcherStep& st = steps[k];
    // A scan between steps k-1 and k was heard where step k-1 ended.
    weigh_scans(&st.t_ns);
    for (std::size_t i = 0; i < n; ++i) {
      Particle& q = cur[i];
      q.walk += o.heading_walk_rad * rng.Normal();
      const double yaw = st.yaw_radians + q.bias + q.walk;
      const double len =
          std::max(0.0, q.scale * st.length_m * (1.0 + o.step_noise_fraction * rng.Normal()));
      const Eigen::Vector2d from = q.p;
      q.p += len * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
      if (plan != nullptr) {
        const double d = std::max(plan->DistanceAt(q.p), plan->DistanceAt(0.5 * (from + q.p)));
        lw[i] -= d * d * inv2s2;
      }
    }
    if (k + 1 == m) weigh_scans(nullptr);  // the scans after the last step
    const double best = *std::max_element(lw.begin(), lw.end());
    double total = 0;
    if (std::isfinite(best)) {
      for (std::size_t i = 0; i < n; ++i) total += (w[i] = std::exp(lw[i] - best));
    }
    if (!(total > 0) || !std::isfinite(total)) {
      // No particle has a finite weight (every one off the grid): keep
      // them, reset the weights.
      std::fill(w.begin(), w.end(), 1.0 / static_cast<double>(n));
    } else {
      for (double& v : w) v /= total;
    }
    for (std::size_t i = 0; i < n; ++i) lw[i] = std::log(w[i]);
    double sum2 = 0;
    for (double v : w) sum2 += v * v;
    const double ess = 1.0 / sum2;
    for (std::size_t i = 0; i < n; ++i) index[i] = static_cast<std::uint32_t>(i);
    if (ess < 0.5 * static_cast<double>(n)) {
      // Systematic resampling.
      const double u0 = rng.Uniform() / static_cast<double>(n);
      double c = w[0];
      std::size_t j = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const double u = u0 + static_cast<double>(i) / static_cast<double>(n);
        while (u > c && j + 1 < n) c += w[++j];
        index[i] = static_cast<std::uint32_t>(j);
        next[i] = cur[j];
      }
      cur.swap(next);
      // Regularised: the copies of one particle spread out again, so a
      // tight plan likelihood does not leave a few identical survivors.
      for (Particle& q : cur)
        q.p += o.resample_jitter_m * Eigen::Vector2d(rng.Normal(), rng.Normal());
      std::fill(w.begin(), w.end(), 1.0 / static_cast<double>(n));
      std::fill(lw.begin(), lw.end(), 0.0);
      ++out.resamples;
    }
    for (std::size_t i = 0; i < n; ++i) {
      parent[k * n + i] = index[i];
      pos[(k + 1) * n + i] = cur[i].p;
    }
    if (k + 1 == m) out.final_ess = ess;
  }
  // The weighted mean of the final particles' ancestral paths.
  out.t_ns.push_back(start_t_ns);
  for (const MatcherStep& st : steps) out.t_ns.push_back(st.t_ns);
  out.xy_m.assign(m + 1, Eigen::Vector2d::Zero());
  std::vector<std::uint32_t> line(n);
  for (std::size_t i = 0; i < n; ++i) line[i] = static_cast<std::uint32_t>(i);
  for (std::size_t k = m + 1; k-- > 0;) {
    for (std::size_t i = 0; i < n; ++i) out.xy_m[k] += w[i] * pos[k * n + line[i]];
    if (k > 0) {
      for (std::size_t i = 0; i < n; ++i) line[i] = parent[(k - 1) * n + line[i]];
    }
  }
  out.step_scale = 0;
  for (std::size_t i = 0; i < n; ++i) {
    out.heading_bias_radians += w[i] * cur[i].bias;
    out.step_scale += w[i] * cur[i].scale;
  }
  return out;
}

}  // namespace iloc
