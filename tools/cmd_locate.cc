// iloc locate: WiFi positioning with one of the locators, scored on a test set.

#include <cmath>
#include <cstdio>
#include <map>
#include <iostream>

#include "commands.h"
#include "iloc/io/atomic_file.h"
#include "iloc/radio/evaluation.h"
#include "iloc/solvers/radio_locators.h"
#include "radio_common.h"

namespace iloc::tools {
namespace {

// The locator the flags describe.
LocatorSpec LocatorFromFlags(const Args& args) {
  LocatorSpec setup;
  setup.method = args.GetChoice("method", LocatorMethods());
  // --k: 10 neighbours for knn/wknn, the 3 loudest APs for ap-knn
  // (docs/radio.md: the best measured across the datasets).
  setup.k = args.Has("k") ? static_cast<int>(args.GetInt("k", 1, 1000))
                          : (setup.method == "ap-knn" ? 3 : 10);
  setup.n_aps = static_cast<int>(args.GetInt("n-aps", 3, 1000));
  setup.knn.on_prototypes = args.GetChoice("knn-on", {"prototypes", "scans"}) == "prototypes";
  setup.knn.representation = args.GetChoice("representation", {"dbm", "powed"}) == "powed"
                                 ? RssiRepresentation::kPowed
                                 : RssiRepresentation::kDbm;
  const std::string metric = args.GetChoice("metric", {"euclidean", "manhattan", "sorensen"});
  setup.knn.metric = metric == "manhattan"  ? SignalMetric::kManhattan
                     : metric == "sorensen" ? SignalMetric::kSorensen
                                            : SignalMetric::kEuclidean;
  return setup;
}

// The training and test sets (--test, or scan I of every spot held out),
// with labels that cannot be trusted (numbered row by row, or never
// matching the test set's) set aside before they steer the neighbours.
struct LocateSets {
  RadioDataset train, test;
  LabelCheck labels;
};

LocateSets LoadSets(const Args& args) {
  const std::string format =
      args.GetChoice("format", {"uji", "sod", "mannheim", "feng", "session", "radiomap"});
  const std::string test_format =
      args.Has("test-format")
          ? args.GetChoice("test-format", {"uji", "sod", "mannheim", "feng", "session"})
          : format;
  if (test_format == "radiomap" && args.Has("test")) {
    throw UsageError("--format radiomap: give the test set's format with --test-format");
  }
  const std::string aps = args.Has("aps") ? args.Get("aps") : "";
  LocateSets sets;
  sets.train = LoadRadioDataset(format, args.Get("train"), aps);
  if (!args.Has("holdout-scan")) {
    if (!args.Has("test"))
      throw UsageError("missing required flag --test FILE (or --holdout-scan I)");
    sets.test = AlignAps(LoadRadioDataset(test_format, args.Get("test"), aps), sets.train);
    sets.labels = TrustLabels(&sets.train, &sets.test);
    return sets;
  }
  // The spots are found by their location ids, which carry the labels:
  // labels that cannot be trusted are set aside before the split.
  sets.labels = TrustLabels(&sets.train, nullptr);
  const long held = args.GetInt("holdout-scan", 0, 1000);
  if (args.Has("test")) throw UsageError("--holdout-scan and --test exclude each other");
  sets.test = sets.train;
  sets.test.samples.clear();
  std::vector<RadioSample> kept;
  std::map<std::string, long> seen;
  for (RadioSample& r : sets.train.samples) {
    (seen[r.location]++ == held ? sets.test.samples : kept).push_back(std::move(r));
  }
  sets.train.samples = std::move(kept);
  if (sets.test.samples.empty()) throw UsageError("--holdout-scan: no spot has that many scans");
  return sets;
}

nlohmann::json LocateJson(const LocatorSpec& setup, const ErrorSummary& s, bool average,
                          const LocateSets& sets) {
  nlohmann::json within = nlohmann::json::object();
  for (int r = 0; r <= 10; ++r) within[std::to_string(r)] = s.within_pct[r];
  nlohmann::json out = {{"method", setup.method}, {"n", s.n},           {"mean_m", s.mean_m},
                        {"median_m", s.median_m}, {"p90_m", s.p90_m},   {"sd_m", s.sd_m},
                        {"within_m", within},     {"averaged", average}};
  if (setup.method == "knn" || setup.method == "wknn" || setup.method == "ap-knn")
    out["k"] = setup.k;
  if (setup.method.rfind("lateration", 0) == 0) out["n_aps"] = setup.n_aps;
  if (s.building_hit_pct >= 0) out["building_hit"] = s.building_hit_pct;
  if (s.floor_hit_pct >= 0) out["floor_hit"] = s.floor_hit_pct;
  auto verdict = [](bool trusted, bool has) {
    return !trusted ? "set aside" : has ? "trusted" : "none";
  };
  out["labels"] = {{"buildings", verdict(sets.labels.buildings_trusted, sets.train.has_buildings)},
                   {"floors", verdict(sets.labels.floors_trusted, sets.train.has_floors)}};
  out["warnings"] = sets.labels.warnings;
  return out;
}

// --out: one row per test point.
void WriteLocateCsv(const std::string& path, const std::vector<LocateRecord>& records) {
  std::string csv =
      "location,true_x_m,true_y_m,true_floor,true_building,x_m,y_m,floor,building,error_m\n";
  char buf[512];
  for (const LocateRecord& r : records) {
    std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%d,%d,%.3f,%.3f,%d,%d,%.3f\n", r.true_x_m,
                  r.true_y_m, r.true_floor, r.true_building, r.estimate.x_m, r.estimate.y_m,
                  r.estimate.floor, r.estimate.building, r.error_m);
    csv += CsvQuoted(r.location) + buf;
  }
  WriteStringAtomically(path, csv);
}

void PrintLocateText(const LocatorSpec& setup, const ErrorSummary& s, bool average) {
  std::printf("%s on %zu test %s: mean %.2f m, median %.2f m, p90 %.2f m", setup.method.c_str(),
              s.n, average ? "locations" : "scans", s.mean_m, s.median_m, s.p90_m);
  if (s.building_hit_pct >= 0) std::printf(", building hit %.1f %%", s.building_hit_pct);
  if (s.floor_hit_pct >= 0) std::printf(", floor hit %.1f %%", s.floor_hit_pct);
  std::printf("\nwithin 0..10 m (%%):");
  for (int r = 0; r <= 10; ++r) std::printf(" %.1f", s.within_pct[r]);
  std::printf("\n");
}

int RunLocate(const Args& args) {
  if (args.Has("out")) CheckOutputFile(args.Get("out"));
  const LocatorSpec setup = LocatorFromFlags(args);
  const bool average = args.Flag("average") || setup.method == "lateration-avg";
  const LocateSets sets = LoadSets(args);
  if (!args.Flag("quiet")) {
    for (const std::string& w : sets.labels.warnings)
      std::cerr << "iloc locate: warning: " << w << "\n";
  }
  const auto locator = MakeLocator(setup, sets.train);
  const std::vector<LocateRecord> records = EvaluateLocator(*locator, sets.test, average);
  const ErrorSummary s = Summarise(records, sets.train.has_buildings, sets.train.has_floors);
  nlohmann::json out = LocateJson(setup, s, average, sets);
  if (args.Has("by-ap-count")) {
    const int repeats = static_cast<int>(args.GetInt("by-ap-count", 1, 1000));
    if (sets.train.NumAps() > 64)
      throw UsageError("--by-ap-count: more than 64 APs; too many subsets");
    const std::vector<double> curve = ErrorByApCount(
        sets.train, sets.test, repeats, 2014,
        [&](const RadioDataset& tr) { return MakeLocator(setup, tr); }, average);
    nlohmann::json c = nlohmann::json::object();
    for (std::size_t n = 1; n < curve.size(); ++n) c[std::to_string(n)] = curve[n];
    out["mean_m_by_ap_count"] = c;
  }
  if (args.Has("out")) WriteLocateCsv(args.Get("out"), records);
  // A point that hears no AP of the training set has no estimate: the
  // figures would be inf/NaN, so say so and exit 2 (not usable).
  std::size_t unlocated = 0;
  for (const LocateRecord& r : records) unlocated += !std::isfinite(r.error_m);
  const bool usable = s.n > 0 && unlocated == 0;
  out["unlocated"] = unlocated;
  out["usable"] = usable;
  if (!usable) {
    std::cerr << "iloc locate: not usable: " << unlocated << " of " << records.size()
              << " test points could not be located (they hear no AP of the training set, or "
                 "the method has no AP positions or model for them)\n";
  }
  if (args.Flag("json")) {
    PrintJson(out);
  } else {
    PrintLocateText(setup, s, average);
  }
  return usable ? 0 : 2;
}

}  // namespace

Command MakeLocateCommand() {
  Command c;
  c.name = "locate";
  c.summary = "WiFi positioning (fingerprint, KNN, lateration) scored on a test set";
  c.usage =
      "Builds a locator from --train and scores it on --test (docs/radio.md):\n"
      "fingerprint (nearest reference-point prototype), knn / wknn (k nearest\n"
      "in signal space, weighted), ap-knn (mean of the k loudest APs'\n"
      "positions), lateration (linear least squares on the n loudest APs),\n"
      "lateration-avg (the same on the scans of each spot averaged), and\n"
      "lateration-robust (Cauchy-loss nonlinear least squares in dB, started\n"
      "from the linear one). Lateration fits the path-loss model on --train.";
  c.flags = {
      {"method", "METHOD",
       "fingerprint|knn|wknn|ap-knn|lateration|lateration-avg|lateration-robust", "", true},
      {"format", "FORMAT", "uji|sod|mannheim|feng|session|radiomap (build-map's radio_map.json)",
       "", true},
      {"test-format", "FORMAT", "format of --test when it differs (default: --format)"},
      {"train", "FILE", "training (reference) data", "", true},
      {"test", "FILE", "test data"},
      {"holdout-scan", "I",
       "instead of --test: scan I (0-based) of every spot of --train is "
       "the test set"},
      {"aps", "FILE", "AP positions (session: iloc.truth/1)"},
      {"k", "N", "neighbours (knn, wknn; default 10) or loudest APs (ap-knn; default 3)"},
      {"n-aps", "N", "lateration: the n loudest APs", "4"},
      {"knn-on", "WHAT", "knn/wknn compare with: scans | prototypes (per-spot means)", "scans"},
      {"representation", "R",
       "knn/wknn signal values: powed ((rssi - missing) / -missing)^e "
       "| dbm",
       "powed"},
      {"metric", "M", "knn/wknn signal-space distance: sorensen|euclidean|manhattan", "sorensen"},
      {"average", "", "average each test spot's scans per AP first (one estimate per spot)"},
      {"by-ap-count", "R", "also the mean error with random AP subsets of every size, R repeats"},
      {"out", "FILE", "write one estimate per test point (CSV)"},
  };
  c.run = RunLocate;
  return c;
}

}  // namespace iloc::tools
