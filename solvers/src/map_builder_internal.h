#pragma once
// The offline solver's builder (BuildMap, solvers/map_builder.h), shared by
// its files: map_builder_problem.cc (landmarks, devices and the factors),
// map_builder_solve.cc (solves, checks of the priors and the run), and
// map_builder_results.cc (covariance, results, release of moved APs).

#include <array>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <ceres/ceres.h>

#include "iloc/core/landmark_map.h"
#include "iloc/core/time.h"
#include "iloc/solvers/map_builder.h"
#include "iloc/solvers/track.h"

namespace iloc {
namespace builder_internal {

using Vec2 = std::array<double, 2>;

// Sigma of the one-sided penalty keeping gamma inside its bounds.
inline constexpr double kGammaPenaltySigma = 0.1;
// Sigma of the prior holding a gauge no measurement sees (the mean heading
// bias of a map anchored at one place): held, not weighed.
inline constexpr double kHeldGaugeSigmaRad = 1e-3;
inline constexpr double kHeldGaugeScale = 1e-3;  // sigma of a held scale mean

struct ApState {
  std::string id;
  Vec2 xy{};
  Vec2 pl{};                             // A, gamma (per AP; unused when shared)
  std::vector<std::pair<int, int>> obs;  // (track, reading index)
  std::set<std::string> sessions;
  const MapAp* prior = nullptr;
};

// One reading of an AP as the landmark re-seeding sees it: where it was
// heard and its value (RSSI less the device's offset, or the range).
struct SeenFrom {
  Eigen::Vector2d xy;
  double value;
};

double SmallerSpread(const std::vector<Eigen::Vector2d>& p);

// Dead reckoning bent through the anchors: the correction at each anchor,
// linearly interpolated (in node index) between anchors, held outside.
std::vector<Eigen::Vector2d> InitialNodes(const Track& t, const std::vector<std::size_t>& anchors);

// Copies the APs' positions after every iteration (the state is updated
// every iteration when this is installed).
class ConvergenceRecorder : public ceres::IterationCallback {
 public:
  ConvergenceRecorder(std::vector<const double*> blocks, ConvergenceTrace* trace)
      : blocks_(std::move(blocks)), trace_(trace) {}
  /// A solve that continues the trace: its iteration 0 is not a new entry.
  void Continue() { skip_next_start_ = true; }
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 && skip_next_start_) {
      skip_next_start_ = false;
      return ceres::SOLVER_CONTINUE;
    }
    trace_->cost.push_back(s.cost);
    std::vector<Eigen::Vector2d> xy;
    xy.reserve(blocks_.size());
    for (const double* b : blocks_) xy.emplace_back(b[0], b[1]);
    trace_->ap_xy_m.push_back(std::move(xy));
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::vector<const double*> blocks_;
  ConvergenceTrace* trace_;
  bool skip_next_start_ = false;
};

// What the rounds before set aside or loosened (BuildMap's outer loop).
struct SetAside {
  std::set<std::string> sessions, aps;
  /// Session id -> factor on its heading bias / step scale prior sigma.
  std::map<std::string, Vec2> loosen;
};

// Model choice by held-out readings: each walk cut into blocks of block_ns
// from its first node; the readings in blocks with index % folds == fold are
// left out of the solve and scored at its solution.
struct Holdout {
  TimeNs block_ns = 0;
  int folds = 2, fold = 0;
};

// Something that does not fit, found by CheckPriors.
struct Outlier {
  // kSessionImplausible: a step scale no prior excuses (all such sessions
  // go in one round); kSessionFit: the worst one goes per round.
  enum Kind { kSessionPrior, kSessionFit, kSessionImplausible, kAp, kDevice } kind;
  std::string id;    // session, AP or device
  double score = 0;  // how far out (sigmas), to pick the worst
  std::string reason;
  // kSessionPrior: which prior (0 heading bias, 1 step scale), the
  // estimate, and the prior's sigma it was measured against.
  int prior = -1;
  double value = 0, prior_sigma = 0;
  std::size_t readings = 0;  // kAp: its readings in the solve
};

inline constexpr const char* kSessionPriorName[2] = {"heading_bias", "step_scale"};

class Builder {
 public:
  Builder(const std::vector<Track>& tracks, const MapBuilderOptions& o, const PriorMap& prior,
          const SetAside& aside, const Holdout* holdout)
      : tracks_(tracks), o_(o), prior_(prior), aside_(aside), holdout_(holdout) {}

  MapBuildResult Run();
  const std::vector<Outlier>& outliers() const { return outliers_; }
  /// The sigma of session ti's heading bias (0) or step scale (1) prior.
  double SessionPriorSigma(std::size_t ti, int which) const;

 private:
  void SelectAnchorsAndGauge();
  void PlaceSessions();
  void CheckWhatWasMapped();
  void CollectLandmarks();
  void InitialiseLandmarks();
  void SetUpDevices();
  // Adds every residual; `sigma_factor` loosens the radio sigmas, and
  // `hold_path_loss` keeps the path-loss parameters constant.
  void Assemble(ceres::Problem* problem, double sigma_factor, bool hold_path_loss);
  void AddOdometry(ceres::Problem* problem, std::size_t ti, bool count);
  void AddLandmarkAndModelPriors(ceres::Problem* problem, bool hold_path_loss, bool count);
  ceres::LossFunction* Loss(double sigma_factor) const;
  // The factor of one radio reading of `ap` by track ti, radio sigmas times
  // f, and its parameter blocks (the order the factor takes them).
  ceres::CostFunction* RadioFactor(std::size_t ti, const TrackReading& r, ApState* ap, double f,
                                   std::vector<double*>* blocks);
  bool HeldOut(const Track& t, const TrackReading& r) const;
  // The held-out readings' robust cost at the solution, per block (Holdout).
  void ScoreHeldOut();

 public:
  /// (track, block) -> (held-out readings scored, their robust cost).
  using BlockCosts = std::map<std::pair<int, TimeNs>, std::pair<std::size_t, double>>;
  const BlockCosts& held_out_blocks() const { return held_out_blocks_; }

 private:
  ceres::Solver::Options SolverOptions() const;
  void ComputeCovariance();
  void CheckPriors();
  // A refinement with a plan against its two independent estimates
  // (MapBuilderOptions::refine_disagreement_margin_m).
  void CheckAgreement();
  double MultiStartRefinement(const ceres::Solver::Options& so,
                              const std::vector<std::vector<double>>& start_state);
  /// refine_start_from == LandmarkMap::kRefineDeadReckoningAsIs: one session
  /// against a held map kept as its dead reckoning (the state before the
  /// first solve), reported along its dead-reckoned path.
  void KeepDeadReckoningAsIs(const std::vector<std::vector<double>>& start_state);
  /// Why a start kept as it is (scored placed through the first mark
  /// alone, without fixes) does not fit the first walk; null when it does.
  const char* KeptAsIsDoesNotFit() const;
  /// Every parameter block's values, in the problem's block order.
  std::vector<std::vector<double>> State() const;
  void SetState(const std::vector<std::vector<double>>& state);
  // Nightly runs: each prior-map AP re-estimated from tonight's readings
  // alone (poses held as solved); those that moved significantly lose their
  // prior, and the problem is solved again. Returns how many.
  std::size_t ReleaseMovedLandmarks();
  // Each AP the map does not hold searched for over the region its readings
  // were taken in, everything else held as solved; those that fit clearly
  // better elsewhere are moved there (map_builder_reseed.cc). Returns how
  // many.
  std::size_t ReseedLandmarks();
  // The robust cost of `seen` with the AP at c, with the path loss *pl_in
  // when given, else the model's (the AP's own profiled out when it is
  // free; *pl_out: the pair used), and A's prior.
  double ReseedCost(const ApState& ap, const std::vector<SeenFrom>& seen, const Eigen::Vector2d& c,
                    const ceres::LossFunction* loss, const Vec2* pl_in, Vec2* pl_out) const;
  // Re-seeds and solves again while the joint cost falls (Run).
  void ReseedAndSolve(const ceres::Solver::Options& so, ConvergenceRecorder* recorder);
  // One start of the joint solve from the current state: the coarse stage
  // (when asked), the solve, the re-seeding; into res_.summary.
  void SolveFromStart(bool coarse_first, const ceres::Solver::Options& so,
                      const ceres::Solver::Options& fine_options, ConvergenceRecorder* recorder,
                      std::vector<std::vector<double>>* after_coarse);
  // Whether the two starts run (MapBuilderOptions::multi_start).
  bool TwoStarts() const;
  // MapBuilderOptions::multi_start: the other start, and the lower cost kept.
  void SolveFromTheOtherStart(const std::vector<std::vector<double>>& initial,
                              const ceres::Solver::Options& so,
                              const ceres::Solver::Options& fine_options,
                              ConvergenceRecorder* recorder);
  void Collect();

  const std::vector<Track>& tracks_;
  const MapBuilderOptions& o_;
  const PriorMap& prior_;
  const SetAside& aside_;
  const Holdout* holdout_;                                     // null: every reading in the solve
  std::vector<std::pair<int, const TrackReading*>> held_out_;  // (track, reading)
  BlockCosts held_out_blocks_;
  // The full-rate path of a start kept as it is (track 0), for its
  // RefinedTrack.
  std::vector<TimeNs> kept_path_t_ns_;
  std::vector<Eigen::Vector2d> kept_path_xy_m_;
  std::vector<Outlier> outliers_;
  bool released_resolve_ = false;                                 // a release's second solve ran
  ceres::TerminationType last_termination_ = ceres::CONVERGENCE;  // of that solve
  std::vector<std::pair<std::size_t, double>> session_fit_;       // per track: readings, median |r|
  std::vector<int> radio_block_track_;  // per radio_blocks_ entry: its track
  MeasurementKind kind_ = MeasurementKind::kRssi;
  MapBuildResult res_;
  std::vector<std::vector<std::size_t>> anchors_;  // per track, mark indices
  std::vector<std::vector<Vec2>> nodes_;
  std::vector<Vec2> session_;               // heading bias, step scale
  std::vector<std::vector<double>> drift_;  // per track, per displacement: heading drift (rad)
  std::vector<ApState> aps_;
  std::map<std::string, int> ap_index_;
  Vec2 shared_pl_{};
  double shared_a_prior_ = 0;  // prior mean of the shared A
  Vec2 range_cal_{1.0, 0.0};
  std::map<std::string, double> offsets_;
  std::set<std::string> free_devices_;
  std::vector<bool> placed_;
  std::vector<bool> scale_free_;  // per track: step-length scale estimated
  bool hold_rotation_ = false;    // the sessions' mean heading bias held at 0 (PlaceSessions)
  bool hold_scale_ = false;       // the free step scales' mean held at 1 (PlaceSessions)
  std::vector<ceres::ResidualBlockId> gauge_blocks_;  // those holds in the fine problem
  std::vector<std::vector<Eigen::Vector2d>> initial_nodes_;
  std::vector<std::unique_ptr<ceres::LossFunction>> losses_;
  ceres::LossFunction* fix_loss_ = nullptr;    // owned by losses_
  ceres::LossFunction* prior_loss_ = nullptr;  // owned by losses_
  std::unique_ptr<ceres::Problem> problem_;    // the fine stage's, for covariance
  // MapBuilderOptions::reseed_rounds, auto resolved (Run).
  static constexpr int kAutoReseedRounds = 5;
  int reseed_rounds_ = 0;
  std::vector<int> cov_aps_;                          // APs with a computed covariance
  std::vector<ceres::ResidualBlockId> radio_blocks_;  // the fine problem's radio residuals
  std::map<std::ptrdiff_t, ceres::ResidualBlockId> prior_blocks_;  // AP index -> its map prior
  Eigen::MatrixXd joint_cov_;
  bool joint_ = false;
};

void CheckTrack(const Track& t);

}  // namespace builder_internal
}  // namespace iloc
