// How a step-counter setting is judged: only on walks it was not chosen on.
//
// Over the Oxford walks in ../shared/data/steps/oxford (24 optimisation
// walks of two users in six placements, and the validation walk of a third
// user in the hand), each counter's settings grid is scored by
//   - leave-one-user-out: for each user, the setting that does best on the
//     other users' walks counts that user's (chosen by the least mean error
//     or the least median + worst, whichever an inner cross-validation over
//     those other users' walks prefers; --criterion mean|median+worst: that
//     one alone);
//   - leave-one-placement-out: the same with placements;
// and, for reference, its defaults on every walk (chosen on all of them:
// not evidence). Printed per placement and per user, and per walk.
//
// Counters: the thesis's Algorithm 1 as SPEC writes it (iloc::Algorithm1Options),
// and iloc's StepDetector (stride-locked, docs/motion.md).
//
// Usage: step_counter_cv [OXFORD_ROOT] [--walks] [--criterion nested|mean|median+worst]

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "iloc/io/oxford_reader.h"
#include "iloc/motion/step_detector.h"

namespace {

struct Walk {
  iloc::AccelRecording rec;
  std::string user, placement;
};

// "Samsung_Dario_Hard_Backpocket_2" -> Dario, BackPocket;
// "user2_hand_1506421987098" -> user2, InHand.
Walk Describe(iloc::AccelRecording rec) {
  Walk w;
  std::vector<std::string> parts;
  std::string part;
  for (char c : rec.name + "_") {
    if (c == '_') {
      parts.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  std::string where;
  if (parts.size() >= 5) {
    w.user = parts[1];
    where = parts[3];
  } else if (parts.size() >= 2) {
    w.user = parts[0];
    where = parts[1];
  }
  std::string lower;
  for (char c : where) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const std::map<std::string, std::string> names = {{"armband", "Armband"},
                                                    {"backpocket", "BackPocket"},
                                                    {"frontpocket", "FrontPocket"},
                                                    {"inhand", "InHand"},
                                                    {"hand", "InHand"},
                                                    {"neckpouch", "NeckPouch"},
                                                    {"purse", "Bag"},
                                                    {"bag", "Bag"}};
  const auto it = names.find(lower);
  w.placement = it != names.end() ? it->second : where;
  w.rec = std::move(rec);
  return w;
}

using Counter = std::function<std::size_t(const iloc::AccelRecording&)>;

struct Setting {
  std::string label;
  Counter count;
};

struct Method {
  std::string name;
  std::vector<Setting> grid;
  std::size_t defaults = 0;  // index into grid
};

double ErrorPct(const Walk& w, std::size_t steps) {
  return 100.0 * std::abs(static_cast<double>(steps) - static_cast<double>(w.rec.truth_steps)) /
         static_cast<double>(w.rec.truth_steps);
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// What a setting is chosen by on the training walks: their mean error,
// median + worst, or (nested, the default) whichever of the two does better
// in an inner cross-validation over the training walks alone (the same
// folds, one of them left out in turn; the inner held-out mean error
// decides, a tie the mean). So the criterion too is chosen without the
// fold it is scored on.
enum class Criterion { kMean, kMedianWorst, kNested };
Criterion g_criterion = Criterion::kNested;

const char* CriterionName(Criterion c) {
  return c == Criterion::kMean ? "mean" : c == Criterion::kMedianWorst ? "median+worst" : "nested";
}

double Score(const std::vector<double>& errors, Criterion c) {
  if (c == Criterion::kMedianWorst) {
    return Median(errors) + *std::max_element(errors.begin(), errors.end());
  }
  double mean = 0;
  for (double e : errors) mean += e / static_cast<double>(errors.size());
  return mean;
}

// The setting with the least score over the walks in `train` (indices).
std::size_t Choose(const std::vector<std::vector<double>>& errors,
                   const std::vector<std::size_t>& train, Criterion c) {
  std::size_t best = 0;
  double best_score = 1e300;
  for (std::size_t s = 0; s < errors.size(); ++s) {
    std::vector<double> e;
    for (std::size_t i : train) e.push_back(errors[s][i]);
    const double score = Score(e, c);
    if (score < best_score) {
      best_score = score;
      best = s;
    }
  }
  return best;
}

// The mean held-out error over the walks in `train` when each of their
// folds is chosen for on the others by criterion c (inf with one fold).
double InnerHeldOut(const std::vector<Walk>& walks, const std::vector<std::vector<double>>& errors,
                    const std::vector<std::size_t>& train,
                    const std::function<std::string(const Walk&)>& key, Criterion c) {
  std::vector<std::string> folds;
  for (std::size_t i : train) {
    if (std::find(folds.begin(), folds.end(), key(walks[i])) == folds.end()) {
      folds.push_back(key(walks[i]));
    }
  }
  if (folds.size() < 2) return 1e300;
  double sum = 0;
  for (const std::string& fold : folds) {
    std::vector<std::size_t> inner;
    for (std::size_t i : train) {
      if (key(walks[i]) != fold) inner.push_back(i);
    }
    const std::size_t s = Choose(errors, inner, c);
    for (std::size_t i : train) {
      if (key(walks[i]) == fold) sum += errors[s][i];
    }
  }
  return sum / static_cast<double>(train.size());
}

// errors[s][w]: setting s on walk w. Returns the held-out error of each walk
// when the folds are the distinct values of key(walk), and which setting
// (and, nested, which criterion) each fold chose.
std::vector<double> CrossValidate(const std::vector<Walk>& walks,
                                  const std::vector<std::vector<double>>& errors,
                                  const std::function<std::string(const Walk&)>& key,
                                  std::map<std::string, std::size_t>* chosen,
                                  std::map<std::string, Criterion>* criteria) {
  std::vector<double> held(walks.size(), 0.0);
  std::vector<std::string> folds;
  for (const Walk& w : walks) {
    if (std::find(folds.begin(), folds.end(), key(w)) == folds.end()) folds.push_back(key(w));
  }
  if (folds.size() < 2) {
    std::fprintf(stderr, "step_counter_cv: one fold only: nothing to choose on\n");
    std::exit(1);
  }
  for (const std::string& fold : folds) {
    std::vector<std::size_t> train;
    for (std::size_t i = 0; i < walks.size(); ++i) {
      if (key(walks[i]) != fold) train.push_back(i);
    }
    Criterion c = g_criterion;
    if (c == Criterion::kNested) {
      c = InnerHeldOut(walks, errors, train, key, Criterion::kMedianWorst) <
                  InnerHeldOut(walks, errors, train, key, Criterion::kMean)
              ? Criterion::kMedianWorst
              : Criterion::kMean;
    }
    const std::size_t best = Choose(errors, train, c);
    (*chosen)[fold] = best;
    (*criteria)[fold] = c;
    for (std::size_t i = 0; i < walks.size(); ++i) {
      if (key(walks[i]) == fold) held[i] = errors[best][i];
    }
  }
  return held;
}

void PrintRow(const std::string& method, const std::string& scheme, const std::vector<Walk>& walks,
              const std::vector<double>& e, const std::vector<std::string>& placements,
              const std::vector<std::string>& users) {
  std::printf(
      "%-22s %-12s %6.2f %6.2f %6.2f |", method.c_str(), scheme.c_str(), Median(e),
      [&] {
        double m = 0;
        for (double x : e) m += x / e.size();
        return m;
      }(),
      *std::max_element(e.begin(), e.end()));
  auto group_mean = [&](const std::function<bool(const Walk&)>& in) {
    double sum = 0;
    int n = 0;
    for (std::size_t i = 0; i < walks.size(); ++i) {
      if (in(walks[i])) {
        sum += e[i];
        ++n;
      }
    }
    return n ? sum / n : 0.0;
  };
  for (const std::string& p : placements) {
    std::printf(" %6.2f", group_mean([&](const Walk& w) { return w.placement == p; }));
  }
  std::printf(" |");
  for (const std::string& u : users) {
    std::printf(" %6.2f", group_mean([&](const Walk& w) { return w.user == u; }));
  }
  std::printf("\n");
}

std::vector<Method> Methods() {
  std::vector<Method> methods;
  {
    Method m{"Algorithm 1 (SPEC)", {}, 0};
    iloc::Algorithm1Options d;
    for (double eps : {1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0}) {
      for (double tau : {0.3, 0.35, 0.4, 0.45, 0.5, 0.6}) {
        for (double smooth : {0.0, 0.05, 0.1, 0.15}) {
          iloc::Algorithm1Options o;
          o.activity_threshold_mps2 = eps;
          o.min_step_interval_s = tau;
          o.smoothing_time_constant_s = smooth;
          if (eps == d.activity_threshold_mps2 && tau == d.min_step_interval_s &&
              smooth == d.smoothing_time_constant_s) {
            m.defaults = m.grid.size();
          }
          char label[96];
          std::snprintf(label, sizeof(label), "eps %.2f tau %.2f smooth %.2f", eps, tau, smooth);
          m.grid.push_back({label, [o](const iloc::AccelRecording& r) {
                              return iloc::DetectStepsAlgorithm1(r.t_ns, r.accel_mps2, o).size();
                            }});
        }
      }
    }
    methods.push_back(std::move(m));
  }
  {
    Method m{"iloc StepDetector", {}, 0};
    const iloc::StepDetectorOptions d;
    for (double eps : {0.6, 1.0, 1.4}) {
      for (double periodicity : {0.3, 0.45, 0.6}) {
        for (double gap : {2.5, 4.0, 10.0}) {
          for (double walking : {0.3, 0.5, 0.7}) {
            iloc::StepDetectorOptions o;
            o.activity_threshold_mps2 = eps;
            o.min_periodicity = periodicity;
            o.run_max_gap_periods = gap;
            o.walking_activity_ratio = walking;
            if (eps == d.activity_threshold_mps2 && periodicity == d.min_periodicity &&
                gap == d.run_max_gap_periods && walking == d.walking_activity_ratio) {
              m.defaults = m.grid.size();
            }
            char label[128];
            std::snprintf(label, sizeof(label), "eps %.2f periodicity %.2f gap %.1f walking %.1f",
                          eps, periodicity, gap, walking);
            m.grid.push_back({label, [o](const iloc::AccelRecording& r) {
                                return iloc::DetectSteps(r.t_ns, r.accel_mps2, o).size();
                              }});
          }
        }
      }
    }
    methods.push_back(std::move(m));
  }
  return methods;
}

}  // namespace

int main(int argc, char** argv) {
  std::string root = std::string(ILOC_SHARED_DATA_DIR) + "/steps/oxford";
  bool per_walk = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--walks") == 0) {
      per_walk = true;
    } else if (std::strcmp(argv[i], "--criterion") == 0 && i + 1 < argc) {
      const std::string c = argv[++i];
      if (c != "mean" && c != "median+worst" && c != "nested") {
        std::fprintf(stderr, "step_counter_cv: --criterion nested|mean|median+worst, not '%s'\n",
                     c.c_str());
        return 1;
      }
      g_criterion = c == "mean"           ? Criterion::kMean
                    : c == "median+worst" ? Criterion::kMedianWorst
                                          : Criterion::kNested;
    } else {
      root = argv[i];
    }
  }
  std::vector<Walk> walks;
  for (const std::string& p : iloc::FindOxfordRecordings(root)) {
    iloc::AccelRecording rec = iloc::ReadOxfordRecording(p);
    if (rec.truth_steps > 0) walks.push_back(Describe(std::move(rec)));
  }
  if (walks.empty()) {
    std::fprintf(stderr, "step_counter_cv: no Oxford walks with ground truth under %s\n",
                 root.c_str());
    return 1;
  }
  std::vector<std::string> placements, users;
  for (const Walk& w : walks) {
    if (std::find(placements.begin(), placements.end(), w.placement) == placements.end()) {
      placements.push_back(w.placement);
    }
    if (std::find(users.begin(), users.end(), w.user) == users.end()) users.push_back(w.user);
  }
  std::printf(
      "%zu walks, %zu users, %zu placements; error = |counted - truth| / truth (%%); "
      "chosen by the %s\n\n",
      walks.size(), users.size(), placements.size(), CriterionName(g_criterion));
  std::printf("%-22s %-12s %6s %6s %6s |", "counter", "scheme", "median", "mean", "worst");
  for (const std::string& p : placements) std::printf(" %6.6s", p.c_str());
  std::printf(" |");
  for (const std::string& u : users) std::printf(" %6.6s", u.c_str());
  std::printf("\n");

  for (const Method& m : Methods()) {
    std::vector<std::vector<double>> errors(m.grid.size());
    std::vector<std::vector<std::size_t>> counts(m.grid.size());
    for (std::size_t s = 0; s < m.grid.size(); ++s) {
      for (const Walk& w : walks) {
        counts[s].push_back(m.grid[s].count(w.rec));
        errors[s].push_back(ErrorPct(w, counts[s].back()));
      }
    }
    std::map<std::string, std::size_t> by_user, by_placement;
    std::map<std::string, Criterion> user_criterion, placement_criterion;
    const auto louo = CrossValidate(
        walks, errors, [](const Walk& w) { return w.user; }, &by_user, &user_criterion);
    const auto lopo = CrossValidate(
        walks, errors, [](const Walk& w) { return w.placement; }, &by_placement,
        &placement_criterion);
    PrintRow(m.name, "defaults*", walks, errors[m.defaults], placements, users);
    PrintRow(m.name, "leave-user", walks, louo, placements, users);
    PrintRow(m.name, "leave-place", walks, lopo, placements, users);
    std::printf("  defaults: %s (* chosen on all walks: not evidence)\n",
                m.grid[m.defaults].label.c_str());
    for (const auto& [fold, s] : by_user) {
      std::printf("  without user %-10s chose %s (by the %s)\n", fold.c_str(),
                  m.grid[s].label.c_str(), CriterionName(user_criterion[fold]));
    }
    for (const auto& [fold, s] : by_placement) {
      std::printf("  without %-15s chose %s (by the %s)\n", fold.c_str(), m.grid[s].label.c_str(),
                  CriterionName(placement_criterion[fold]));
    }
    if (per_walk) {
      for (std::size_t i = 0; i < walks.size(); ++i) {
        std::printf(
            "    %-36s truth %4ld defaults %4zu (%+6.2f%%) leave-user %5.2f%% "
            "leave-place %5.2f%%\n",
            walks[i].rec.name.c_str(), walks[i].rec.truth_steps, counts[m.defaults][i],
            100.0 *
                (static_cast<double>(counts[m.defaults][i]) -
                 static_cast<double>(walks[i].rec.truth_steps)) /
                static_cast<double>(walks[i].rec.truth_steps),
            louo[i], lopo[i]);
      }
    }
    std::printf("\n");
  }
  return 0;
}
