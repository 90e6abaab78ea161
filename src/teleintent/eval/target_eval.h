// Evaluation of the target-object task (thesis §4.1, BRIEF §5): the Beta-LSTM,
// the goal-posterior baseline and the blended model scored on the same test
// episodes over the reach phase, with the tables (4.2, 4.3, calibration,
// earliness) and figures (3.3, 4.1a, 4.1b, 4.2, reliability) of the thesis.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "teleintent/core/run_config.h"
#include "teleintent/core/stats.h"
#include "teleintent/data/episode.h"

namespace teleintent::eval {

struct TargetEvalConfig {
  std::string task = "target";
  std::string lstm_run = "latest";
  std::string blended_run = "latest";
  std::string file;
  std::string split = "test";
  int bins = 20;
  int bootstrap = 2000;
  int calibration_bins = 10;
  bool plots = true;
  std::string example_episode;
  std::vector<std::string> styles;
  template <class V>
  void visit(V& v) {
    v.choice("task", task, {"target"}, "evaluation task (target = pick_place models, grasp = point-of-grasp models)");
    v("lstm_run", lstm_run, "Beta-LSTM run folder, or 'latest'");
    v("blended_run", blended_run, "blended-MLP run folder, or 'latest'");
    v("file", file, "data file to score (any schema-v1 pick_place file); empty = the LSTM run's data.file");
    v.choice("split", split, {"test", "val", "all"}, "episodes scored: the file's test split (BRIEF §5), val, or all");
    v("bins", bins, 2, 1000, "normalised-time bins of the curves (thesis: 20 of 5 %)");
    v("bootstrap", bootstrap, 100, 1000000, "bootstrap resamples of the 95 % intervals");
    v("calibration_bins", calibration_bins, 2, 100, "confidence bins of the ECE and reliability diagram");
    v("plots", plots, "draw the figures (gnuplot)");
    v("example_episode", example_episode, "episode of Fig. 4.2 (empty: the one where LSTM and baseline disagree most)");
    v.list("styles", styles, {"default", "cautious", "fast", "curved", "tremor", "delayed", "drift"},
           "score only episodes of these simulated operator styles (attribute operator_style); empty = every episode");
  }
};

struct TargetEvalRunConfig {
  RunCommon common{"eval_pick_place"};
  TargetEvalConfig eval;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("eval", eval);
  }
};

struct MethodScore {
  std::string key;     // results.json key: lstm, baseline, blended
  std::string method;  // table label
  double thesis_rate = NAN;  // thesis Table 4.3 (%)
  stats::Interval correct;  // mean per-episode reach-phase correct rate
  double nll = 0, brier = 0, ece = 0;
  double earliness_mean = 0, earliness_median = 0, final_correct = 0;
  std::vector<double> curve, curve_p;  // per tau bin: correct rate, P(intended)
  std::vector<double> episode_rates;   // per episode: reach-phase correct fraction
};

// A paired comparison over the same episodes: the mean per-episode difference
// of the correct rate (a - b), with a percentile bootstrap over episodes.
struct PairedDifference {
  std::string a, b;
  std::string key;  // results.json key, e.g. blended_minus_baseline
  stats::Interval diff;
};

// The methods' correct rates on the episodes of one operator style.
struct StyleScore {
  std::string style;
  int64_t episodes = 0;
  std::vector<double> rate;  // per method, in TargetEvalResult::methods order
  stats::Interval blended_minus_baseline;
};

struct TargetEvalResult {
  std::vector<MethodScore> methods;  // lstm, baseline, blended
  std::vector<PairedDifference> paired;  // blended - baseline, lstm - baseline, blended - lstm
  std::vector<StyleScore> styles;        // per operator style, when the episodes record two or more
  int64_t episodes = 0, steps = 0;
  double baseline_beta = 0;
  std::vector<std::string> files;  // everything written
};

// A run folder given in config key eval.<key>: 'latest' = the newest
// RUNS_DIR/<prefix>-* holding best.pt, 'latest:NAME' the newest NAME-*. Throws ConfigError naming the key when
// there is none.
std::string resolve_run(const std::string& value, const std::string& runs_dir, const std::string& prefix,
                        const std::string& key);

// Episode names of `split` (test | val | all) of a data file; throws DataError
// naming the file when the split is empty.
std::vector<std::string> split_names(const data::Dataset& ds, const std::string& split, const std::string& file);
// The names among `names` whose episode has one of `styles` (empty: all);
// throws DataError naming the file and eval.styles when none is left.
std::vector<std::string> style_names(const data::Dataset& ds, const std::vector<std::string>& names,
                                     const std::vector<std::string>& styles, const std::string& file);

// Scores and writes every table and figure into `out_dir`.
TargetEvalResult evaluate_target(const TargetEvalRunConfig& cfg, const std::string& out_dir);

}  // namespace teleintent::eval
