// The offline solver's problem: anchors, landmarks and their initial
// positions, devices, and the factors (Builder::Assemble).

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>

#include "iloc/core/angles.h"
#include "iloc/factors/odometry_factor.h"
#include "iloc/factors/position_prior_factor.h"
#include "iloc/factors/prior_factors.h"
#include "iloc/factors/range_factor.h"
#include "iloc/factors/rssi_factor.h"
#include "iloc/factors/walkable_factor.h"
#include "iloc/filters/landmark_init.h"
#include "iloc/radio/path_loss.h"
#include "iloc/solvers/refine.h"
#include "iloc/solvers/solver_options.h"
#include "map_builder_internal.h"
#include "piecewise_path.h"

namespace iloc {
namespace builder_internal {

double SmallerSpread(const std::vector<Eigen::Vector2d>& p) {
  if (p.size() < 2) return 0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (const auto& q : p) m += q / p.size();
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  for (const auto& q : p) S += (q - m) * (q - m).transpose() / p.size();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
  return std::sqrt(std::max(0.0, eig.eigenvalues()(0)));
}

// Dead reckoning bent through the anchors: the correction at each anchor,
// linearly interpolated (in node index) between anchors, held outside.
std::vector<Eigen::Vector2d> InitialNodes(const Track& t, const std::vector<std::size_t>& anchors) {
  std::vector<Eigen::Vector2d> x = t.dr_xy_m;
  if (anchors.empty()) {
    if (t.known_start_xy_m && !x.empty()) {
      const Eigen::Vector2d c = *t.known_start_xy_m - x.front();
      for (auto& p : x) p += c;
    }
    return x;
  }
  std::vector<std::pair<int, Eigen::Vector2d>> corr;
  for (std::size_t a : anchors) {
    const TrackMark& m = t.marks[a];
    corr.push_back({m.node, m.xy_m - t.dr_xy_m[m.node]});
  }
  std::sort(corr.begin(), corr.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t k = 0; k < x.size(); ++k) {
    const int n = static_cast<int>(k);
    Eigen::Vector2d c;
    if (n <= corr.front().first) {
      c = corr.front().second;
    } else if (n >= corr.back().first) {
      c = corr.back().second;
    } else {
      std::size_t j = 1;
      while (corr[j].first < n) ++j;
      const double w = static_cast<double>(n - corr[j - 1].first) /
                       std::max(1, corr[j].first - corr[j - 1].first);
      c = (1 - w) * corr[j - 1].second + w * corr[j].second;
    }
    x[k] += c;
  }
  return x;
}

void Builder::SelectAnchorsAndGauge() {
  anchors_.resize(tracks_.size());
  std::size_t n_anchors = 0, n_start = 0;
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    const Track& t = tracks_[i];
    if (aside_.sessions.count(t.id) > 0) continue;  // set aside: anchors nothing
    for (std::size_t m = 0; m < t.marks.size(); ++m) {
      if (o_.anchors.IsAnchor(m, t.marks.size())) anchors_[i].push_back(m);
    }
    n_anchors += anchors_[i].size();
    n_start += t.known_start_xy_m.has_value();
  }
  std::vector<std::string> how;
  if (n_anchors > 0) how.push_back(std::to_string(n_anchors) + " anchors");
  if (n_start > 0 && n_anchors == 0) how.push_back(std::to_string(n_start) + " known starts");
  if (prior_.map != nullptr)
    how.push_back(std::string("prior map (") + (prior_.hold ? "held" : "soft") + ")");
  if (how.empty()) {
    std::size_t n_marks = 0;
    for (const Track& t : tracks_) n_marks += t.marks.size();
    if (n_marks == 0) {
      throw std::invalid_argument(
          "cannot fix the gauge (translation, rotation): no session has a marked location, none "
          "a known start pose, and there is no prior map; record marks (at least one) or give "
          "--prior-map");
    }
    throw std::invalid_argument(
        "cannot fix the gauge (translation, rotation): no anchors (marks used as anchors: "
        "none), no known start pose and no prior map; use --anchors first or give --prior-map");
  }
  for (std::size_t i = 0; i < how.size(); ++i) res_.summary.gauge += (i ? " + " : "") + how[i];
}

void Builder::CollectLandmarks() {
  std::map<std::string, ApState> by_id;
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    const Track& t = tracks_[ti];
    if (aside_.sessions.count(t.id) > 0) continue;
    for (std::size_t r = 0; r < t.readings.size(); ++r) {
      if (aside_.aps.count(t.readings[r].landmark) > 0) continue;
      // A held-out reading neither initialises nor admits an AP.
      if (HeldOut(t, t.readings[r])) continue;
      ApState& ap = by_id[t.readings[r].landmark];
      ap.id = t.readings[r].landmark;
      ap.obs.push_back({static_cast<int>(ti), static_cast<int>(r)});
      ap.sessions.insert(t.id);
    }
  }
  for (auto& [id, ap] : by_id) {
    if (prior_.map != nullptr) ap.prior = prior_.map->Find(id);
    if (ap.prior != nullptr && std::sqrt(ap.prior->covariance_m2.trace()) > prior_.max_ap_sigma_m) {
      std::ostringstream s;
      s << "map position too uncertain (sigma " << std::sqrt(ap.prior->covariance_m2.trace())
        << " m > " << prior_.max_ap_sigma_m << " m)";
      res_.dropped.push_back({id, ap.obs.size(), s.str(), "prior_too_uncertain"});
      res_.summary.readings_dropped += ap.obs.size();
      continue;
    }
    if (ap.prior == nullptr) {
      std::vector<Eigen::Vector2d> where;
      for (const auto& [ti, r] : ap.obs) {
        const Vec2& n = nodes_[ti][tracks_[ti].readings[r].node];
        where.push_back({n[0], n[1]});
      }
      std::string reason, kind;
      if (ap.obs.size() < o_.min_readings) {
        reason = "read " + std::to_string(ap.obs.size()) + " times (fewer than " +
                 std::to_string(o_.min_readings) + ")";
        kind = "few_readings";
      } else if (SmallerSpread(where) < o_.min_spread_m) {
        std::ostringstream s;
        s << "read from positions too close to a line (spread " << SmallerSpread(where) << " m < "
          << o_.min_spread_m << " m)";
        reason = s.str();
        kind = "collinear";
      }
      if (!reason.empty()) {
        res_.dropped.push_back({id, ap.obs.size(), reason, kind});
        res_.summary.readings_dropped += ap.obs.size();
        continue;
      }
    }
    ap_index_[id] = static_cast<int>(aps_.size());
    aps_.push_back(std::move(ap));
  }
}

void Builder::InitialiseLandmarks() {
  const PathLossParams pl0 = o_.initial_path_loss;
  shared_pl_ = {pl0.a_dbm, pl0.gamma};
  // One pair against a prior map (refine's default): start from, and hold
  // A's prior around, the median of the map's own pairs.
  shared_a_prior_ = pl0.a_dbm;
  if (kind_ == MeasurementKind::kRssi && !o_.per_ap_path_loss && !o_.fixed_path_loss &&
      o_.shared_path_loss_from_prior && prior_.map != nullptr && !prior_.map->aps.empty()) {
    std::vector<double> a, g;
    for (const MapAp& m : prior_.map->aps) {
      a.push_back(m.path_loss.a_dbm);
      g.push_back(m.path_loss.gamma);
    }
    std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
    std::nth_element(g.begin(), g.begin() + g.size() / 2, g.end());
    shared_pl_ = {a[a.size() / 2], std::clamp(g[g.size() / 2], o_.gamma_min, o_.gamma_max)};
    shared_a_prior_ = shared_pl_[0];
  }
  for (ApState& ap : aps_) {
    ap.pl = {pl0.a_dbm, pl0.gamma};
    if (ap.prior != nullptr) {
      ap.xy = {ap.prior->xy_m.x(), ap.prior->xy_m.y()};
      if (kind_ == MeasurementKind::kRssi)
        ap.pl = {ap.prior->path_loss.a_dbm, ap.prior->path_loss.gamma};
      continue;
    }
    // Multi-start trilateration from the initial poses; the strongest
    // readings' centroid where it is refused.
    std::vector<RangeObservation> obs;
    std::vector<std::pair<double, Eigen::Vector2d>> strength;
    for (const auto& [ti, r] : ap.obs) {
      const TrackReading& rd = tracks_[ti].readings[r];
      const Eigen::Vector2d p(nodes_[ti][rd.node][0], nodes_[ti][rd.node][1]);
      RangeObservation ob;
      ob.from_xy_m = p;
      if (kind_ == MeasurementKind::kRssi) {
        ob.range_m = DistanceFromRssiM(rd.value, pl0);
        ob.sigma_m = std::max(0.5, DistanceSigmaM(rd.value, pl0, o_.rssi_sigma_db));
        strength.push_back({rd.value, p});
      } else {
        ob.range_m = rd.value;
        ob.sigma_m = o_.range_sigma_m;
        strength.push_back({-rd.value, p});
      }
      obs.push_back(ob);
    }
    LandmarkInitOptions io;
    io.min_observations = 3;
    io.min_spread_m = 0;
    io.max_rms_sigma = 1e9;  // biased ranges fit poorly; the solver refines
    const LandmarkInitResult init = InitializeLandmark(obs, io);
    if (init.ok) {
      ap.xy = {init.xy_m.x(), init.xy_m.y()};
      ++res_.summary.aps_trilaterated;
      continue;
    }
    std::sort(strength.begin(), strength.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    const std::size_t k = std::max<std::size_t>(1, std::min<std::size_t>(10, strength.size() / 5));
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (std::size_t i = 0; i < k; ++i) c += strength[i].second / static_cast<double>(k);
    ap.xy = {c.x(), c.y()};
    ++res_.summary.aps_centroid;
  }
}

void Builder::SetUpDevices() {
  if (kind_ != MeasurementKind::kRssi) return;
  const std::map<std::string, double> none;
  const std::map<std::string, double>& known =
      prior_.map != nullptr ? prior_.map->device_offsets_db : none;
  // Every device's offset is free with a prior (the map's value, else 0 dB);
  // the A priors and the offset priors together fix their common level. A
  // held map holds the devices it knows.
  for (const Track& t : tracks_) {
    offsets_[t.device] = known.count(t.device) ? known.at(t.device) : 0.0;
    const bool held = known.count(t.device) > 0 && prior_.hold;
    if (o_.estimate_device_offsets && !held) free_devices_.insert(t.device);
  }
}

ceres::LossFunction* Builder::Loss(double f) const {
  // The loss of the residual whitened by f sigma, written for the residual
  // whitened by sigma: rho_a(s / f^2) = rho_{a f}(s) / f^2.
  ceres::LossFunction* base = nullptr;
  switch (o_.loss) {
    case MapBuilderOptions::Loss::kNone:
      base = nullptr;
      break;
    case MapBuilderOptions::Loss::kHuber:
      base = new ceres::HuberLoss(o_.loss_scale * f);
      break;
    case MapBuilderOptions::Loss::kCauchy:
      base = new ceres::CauchyLoss(o_.loss_scale * f);
      break;
  }
  if (f == 1.0) return base;
  if (base == nullptr) return new ceres::ScaledLoss(nullptr, 1.0 / (f * f), ceres::TAKE_OWNERSHIP);
  return new ceres::ScaledLoss(base, 1.0 / (f * f), ceres::TAKE_OWNERSHIP);
}

ceres::CostFunction* Builder::RadioFactor(std::size_t ti, const TrackReading& r, ApState* ap,
                                          double f, std::vector<double*>* blocks) {
  const Track& t = tracks_[ti];
  double* node = nodes_[ti][static_cast<std::size_t>(r.node)].data();
  double* pl = o_.per_ap_path_loss ? ap->pl.data() : shared_pl_.data();
  if (kind_ == MeasurementKind::kRssi) {
    const double sigma = o_.rssi_sigma_db * f;
    if (free_devices_.count(t.device)) {
      *blocks = {node, ap->xy.data(), pl, &offsets_[t.device]};
      return RssiFactorWithOffset::Create(r.value, sigma, r.lever_m);
    }
    *blocks = {node, ap->xy.data(), pl};
    return RssiFactor::Create(r.value, sigma, offsets_[t.device], r.lever_m);
  }
  if (o_.estimate_range_calibration) {
    *blocks = {node, ap->xy.data(), range_cal_.data()};
    return CalibratedRangeFactor::Create(r.value, o_.range_sigma_m * f);
  }
  *blocks = {node, ap->xy.data()};
  return RangeFactor::Create(r.value, o_.range_sigma_m * f);
}

bool Builder::HeldOut(const Track& t, const TrackReading& r) const {
  if (holdout_ == nullptr || holdout_->block_ns <= 0) return false;
  const TimeNs since = t.node_t_ns[static_cast<std::size_t>(r.node)] - t.node_t_ns.front();
  return (since / holdout_->block_ns) % holdout_->folds == holdout_->fold;
}

void Builder::ScoreHeldOut() {
  const std::unique_ptr<ceres::LossFunction> loss(Loss(1.0));
  for (const auto& [ti, r] : held_out_) {
    ApState& ap = aps_[static_cast<std::size_t>(ap_index_.at(r->landmark))];
    std::vector<double*> blocks;
    const std::unique_ptr<ceres::CostFunction> factor(
        RadioFactor(static_cast<std::size_t>(ti), *r, &ap, 1.0, &blocks));
    // Only what the solve estimated can predict (a device only held-out
    // readings use cannot).
    if (!std::all_of(blocks.begin(), blocks.end(),
                     [&](double* b) { return problem_->HasParameterBlock(b); })) {
      continue;
    }
    double e = 0;
    if (!factor->Evaluate(blocks.data(), &e, nullptr) || !std::isfinite(e)) continue;
    const double e2 = std::min(e * e, 1e300);
    double rho[3] = {e2, 1, 0};
    if (loss) loss->Evaluate(e2, rho);
    const Track& t = tracks_[static_cast<std::size_t>(ti)];
    const TimeNs block =
        (t.node_t_ns[static_cast<std::size_t>(r->node)] - t.node_t_ns.front()) / holdout_->block_ns;
    auto& [n, cost] = held_out_blocks_[{ti, block}];
    ++n;
    cost += 0.5 * rho[0];
  }
}

// Session ti's odometry (with its heading drift when modelled) and the
// prior on its heading bias and step scale.
void Builder::AddOdometry(ceres::Problem* P, std::size_t ti, bool count) {
  MapBuildSummary& sm = res_.summary;
  const Track& t = tracks_[ti];
  const bool bias = o_.estimate_heading_bias;
  const bool scale = scale_free_[ti];
  std::vector<Vec2>& x = nodes_[ti];
  for (std::size_t k = 0; k + 1 < x.size(); ++k) {
    const Eigen::Vector2d delta = t.dr_xy_m[k + 1] - t.dr_xy_m[k];
    if (bias && !drift_[ti].empty()) {
      P->AddResidualBlock(PdrOdometryFactorWithDrift::Create(delta, t.delta_covariance_m2[k]),
                          nullptr, x[k].data(), x[k + 1].data(), session_[ti].data(),
                          &drift_[ti][k]);
      if (k == 0) {
        P->SetParameterBlockConstant(&drift_[ti][0]);  // the bias is the session's
      } else {
        // Between the two displacements' midpoints.
        const double walked =
            std::max(0.1, 0.5 * ((t.dr_xy_m[k] - t.dr_xy_m[k - 1]).norm() + delta.norm()));
        P->AddResidualBlock(RandomWalkFactor<1>::Create(Eigen::Matrix<double, 1, 1>(
                                o_.heading_drift_sigma_rad_per_sqrt_m * std::sqrt(walked))),
                            nullptr, &drift_[ti][k - 1], &drift_[ti][k]);
        if (count) ++sm.anchor_residuals;
      }
    } else if (bias || scale) {
      P->AddResidualBlock(PdrOdometryFactorWithBias::Create(delta, t.delta_covariance_m2[k]),
                          nullptr, x[k].data(), x[k + 1].data(), session_[ti].data());
    } else {
      P->AddResidualBlock(PdrOdometryFactor::Create(delta, t.delta_covariance_m2[k]), nullptr,
                          x[k].data(), x[k + 1].data());
    }
    if (count) ++sm.odometry_residuals;
  }
  if ((bias || scale) && x.size() >= 2) {
    P->AddResidualBlock(GaussianPriorFactor<2>::Create(
                            Eigen::Vector2d(0.0, 1.0),
                            Eigen::Vector2d(SessionPriorSigma(ti, 0), SessionPriorSigma(ti, 1))),
                        nullptr, session_[ti].data());
    if (count) ++sm.anchor_residuals;
    if (!(bias && scale)) {
      P->SetManifold(session_[ti].data(), new ceres::SubsetManifold(2, {bias ? 1 : 0}));
    }
  }
}

// The priors on the landmarks (a previous map), their path loss, the
// devices' offsets and the range calibration.
void Builder::AddLandmarkAndModelPriors(ceres::Problem* P, bool hold_path_loss, bool count) {
  MapBuildSummary& sm = res_.summary;
  // Landmark priors (a previous map) and path-loss priors.
  const bool hold_map = prior_.map != nullptr && prior_.hold;
  for (ApState& ap : aps_) {
    if (!P->HasParameterBlock(ap.xy.data())) continue;
    if (ap.prior != nullptr) {
      if (hold_map) {
        P->SetParameterBlockConstant(ap.xy.data());
      } else {
        // Robust: an AP that really moved breaks free of where it was.
        const ceres::ResidualBlockId id = P->AddResidualBlock(
            PositionPriorFactor::Create(ap.prior->xy_m,
                                        ap.prior->covariance_m2 * prior_.covariance_scale),
            prior_loss_, ap.xy.data());
        if (count) {
          ++sm.anchor_residuals;
          prior_blocks_[&ap - aps_.data()] = id;
        }
      }
    }
    if (kind_ != MeasurementKind::kRssi || !o_.per_ap_path_loss) continue;
    if (hold_path_loss || (hold_map && ap.prior != nullptr)) {
      P->SetParameterBlockConstant(ap.pl.data());
      continue;
    }
    const double a_mean =
        ap.prior != nullptr ? ap.prior->path_loss.a_dbm : o_.initial_path_loss.a_dbm;
    P->AddResidualBlock(PathLossPriorFactor::Create(a_mean, o_.path_loss_a_sigma_db, o_.gamma_min,
                                                    o_.gamma_max, kGammaPenaltySigma),
                        nullptr, ap.pl.data());
    if (count) ++sm.anchor_residuals;
  }
  if (kind_ == MeasurementKind::kRssi && !o_.per_ap_path_loss &&
      P->HasParameterBlock(shared_pl_.data())) {
    if (hold_path_loss) {
      P->SetParameterBlockConstant(shared_pl_.data());
    } else {
      P->AddResidualBlock(
          PathLossPriorFactor::Create(shared_a_prior_, o_.path_loss_a_sigma_db, o_.gamma_min,
                                      o_.gamma_max, kGammaPenaltySigma),
          nullptr, shared_pl_.data());
    }
  }
  for (const std::string& dev : free_devices_) {
    if (!P->HasParameterBlock(&offsets_[dev])) continue;
    const double mean = prior_.map != nullptr && prior_.map->device_offsets_db.count(dev)
                            ? prior_.map->device_offsets_db.at(dev)
                            : 0.0;
    P->AddResidualBlock(
        GaussianPriorFactor<1>::Create(Eigen::Matrix<double, 1, 1>(mean),
                                       Eigen::Matrix<double, 1, 1>(o_.device_offset_sigma_db)),
        nullptr, &offsets_[dev]);
  }
  if (kind_ == MeasurementKind::kRange && o_.estimate_range_calibration &&
      P->HasParameterBlock(range_cal_.data())) {
    if (hold_path_loss) P->SetParameterBlockConstant(range_cal_.data());
    P->AddResidualBlock(GaussianPriorFactor<2>::Create(
                            Eigen::Vector2d(1.0, 0.0),
                            Eigen::Vector2d(o_.range_scale_sigma, o_.range_offset_sigma_m)),
                        nullptr, range_cal_.data());
  }
}

void Builder::Assemble(ceres::Problem* P, double f, bool hold_path_loss) {
  MapBuildSummary& sm = res_.summary;
  const bool count = P == problem_.get();  // the fine problem: counted, its radio blocks kept
  if (count) gauge_blocks_.clear();        // set below when this problem holds the turn or scale
  // One loss object for all radio residuals (the problem does not own it).
  ceres::LossFunction* loss = Loss(f);
  if (loss != nullptr) losses_.emplace_back(loss);
  auto prior2 = [&](double* block, const Eigen::Vector2d& xy, const Eigen::Matrix2d& cov) {
    P->AddResidualBlock(PositionPriorFactor::Create(xy, cov), nullptr, block);
    if (count) ++sm.anchor_residuals;
  };
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    if (!placed_[ti]) continue;
    const Track& t = tracks_[ti];
    std::vector<Vec2>& x = nodes_[ti];
    AddOdometry(P, ti, count);
    for (std::size_t a : anchors_[ti]) {
      const TrackMark& m = t.marks[a];
      prior2(x[m.node].data(), m.xy_m,
             o_.anchor_sigma_m * o_.anchor_sigma_m * Eigen::Matrix2d::Identity());
    }
    if (o_.walkable != nullptr) {
      for (Vec2& node : x) {
        P->AddResidualBlock(WalkableFactor::Create(*o_.walkable, o_.walkable_sigma_m), nullptr,
                            node.data());
        if (count) ++sm.walkable_residuals;
      }
    }
    for (const TrackFix& fx : t.fixes) {
      P->AddResidualBlock(PositionPriorFactor::Create(
                              fx.xy_m, fx.sigma_m * fx.sigma_m * Eigen::Matrix2d::Identity()),
                          fix_loss_, x[fx.node].data());
      if (count) ++sm.fix_residuals;
    }
    if (anchors_[ti].empty() && t.known_start_xy_m) {
      prior2(x[0].data(), *t.known_start_xy_m,
             o_.start_sigma_m * o_.start_sigma_m * Eigen::Matrix2d::Identity());
    }
    for (const TrackReading& r : t.readings) {
      const auto it = ap_index_.find(r.landmark);
      if (it == ap_index_.end()) continue;
      ApState& ap = aps_[it->second];
      if (HeldOut(t, r)) {
        if (count) held_out_.push_back({static_cast<int>(ti), &r});
        continue;
      }
      std::vector<double*> blocks;
      ceres::CostFunction* factor = RadioFactor(ti, r, &ap, f, &blocks);
      const ceres::ResidualBlockId id = P->AddResidualBlock(factor, loss, blocks);
      if (count) {
        ++sm.rssi_residuals;
        if (ap.prior != nullptr) ++sm.map_readings;
        radio_blocks_.push_back(id);
        radio_block_track_.push_back(static_cast<int>(ti));
      }
    }
  }
  // A gauge held at its priors' mode: coordinate `index` of the sessions'
  // blocks (where `free`), its mean weighted by their priors' information
  // (a loosened prior weighs less) at `mean`. Held for the solve, not for
  // the covariance (ComputeCovariance).
  auto hold_mean = [&](int index, double mean, double sigma, auto free) {
    std::vector<double*> blocks;
    std::vector<double> weights;
    for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
      if (placed_[ti] && free(ti) && P->HasParameterBlock(session_[ti].data())) {
        blocks.push_back(session_[ti].data());
        const double prior = SessionPriorSigma(ti, index);
        weights.push_back(1.0 / (prior * prior));
      }
    }
    if (blocks.empty()) return;
    const ceres::ResidualBlockId id =
        P->AddResidualBlock(new MeanPriorFactor(weights, 2, index, mean, sigma), nullptr, blocks);
    if (count) gauge_blocks_.push_back(id);
  };
  // The turn: the heading biases' mean at 0.
  if (hold_rotation_) hold_mean(0, 0.0, kHeldGaugeSigmaRad, [](std::size_t) { return true; });
  // The scale, at 1 (the dead reckoning's own): the free step scales' mean.
  // Sessions that share APs still fix their relative scales.
  if (hold_scale_) {
    hold_mean(1, 1.0, kHeldGaugeScale, [&](std::size_t ti) { return scale_free_[ti]; });
  }
  AddLandmarkAndModelPriors(P, hold_path_loss, count);
}

}  // namespace builder_internal
}  // namespace iloc
