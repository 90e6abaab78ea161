// `teleintent assist` (docs/assist.md): N seeded scenes in closed loop per
// predictor x arbitration, scored against no assistance on the same scenes,
// written as assist_results.json, tables, REPORT.md and figures.
#pragma once
#include <algorithm>
#include <string>
#include <vector>

#include "teleintent/assist/arbitration.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/stats.h"
#include "teleintent/sim/pick_place_config.h"

namespace teleintent::assist {

struct AssistConfig {
  static bool no_repeats(std::vector<std::string> v) {
    std::sort(v.begin(), v.end());
    return std::adjacent_find(v.begin(), v.end()) == v.end();
  }
  // arbitration_names() as text for errors: "a, b or c"
  static std::string names_text() {
    const auto& n = arbitration_names();
    std::string t;
    for (size_t i = 0; i < n.size(); ++i) t += (i == 0 ? "" : i + 1 == n.size() ? " or " : ", ") + n[i];
    return t;
  }
  std::string blended_run = "latest";
  std::string backend = "auto";
  int64_t episodes = 200;
  int64_t scene_seed = 11;
  std::vector<std::string> predictors{"none", "baseline", "lstm", "blended", "oracle"};
  std::vector<std::string> arbitrations{"ramp", "entropy", "concentration"};
  ArbitrationParams arbitration;
  int bootstrap = 2000;
  bool plots = true;
  std::string figure_arbitration;  // the rows of the trajectory and alpha figures (not listed or "": the first listed)
  template <class V>
  void visit(V& v) {
    v("blended_run", blended_run, "blended-MLP run folder of the learned predictors (its Beta-LSTM run is found from it), 'latest' or 'latest:NAME'");
    v.choice("backend", backend, {"auto", "fused", "libtorch"}, "run-time backend of the predictors (runtime/target_predictor.h)");
    v("episodes", episodes, 1, 100000, "seeded scenes, each run with every predictor x arbitration");
    v("scene_seed", scene_seed, 0, INT64_MAX, "seed of the scenes and operators (episode i is episode i of `simulate` with this seed)");
    v.list("predictors", predictors, {"none", "baseline", "lstm", "blended", "oracle"},
           "predictors driving the policy: none (no assistance), the goal-posterior baseline, the Beta-LSTM, the blended model, an oracle");
    v.list("arbitrations", arbitrations, {"ramp", "entropy", "concentration", "handover"}, "arbitration functions (docs/assist.md)");
    v.require(!predictors.empty() && predictors.front() == "none", "predictors",
              "a list that starts with none (the reference every row is paired with)");
    v.require(!arbitrations.empty(), "arbitrations", "at least one arbitration");
    v.require(no_repeats(predictors), "predictors", "each predictor once (a repeat would be a duplicate row)");
    v.require(no_repeats(arbitrations), "arbitrations", "each arbitration once (a repeat would be a duplicate row)");
    v.section("arbitration", arbitration);
    v("bootstrap", bootstrap, 100, 1000000, "bootstrap resamples of the 95 % intervals");
    v("plots", plots, "draw the figures (gnuplot)");
    v("figure_arbitration", figure_arbitration,
      "arbitration whose rows the trajectory and alpha figures show, when listed in arbitrations (otherwise, or "
      "empty: the first listed)");
    v.require(figure_arbitration.empty() || std::find(arbitration_names().begin(), arbitration_names().end(),
                                                      figure_arbitration) != arbitration_names().end(),
              "figure_arbitration", "empty or an arbitration: " + names_text());
  }
};

struct AssistRunConfig {
  RunCommon common{"assist"};
  AssistConfig assist;
  sim::ClosedLoopSimConfig sim;  // the scenes and the operator (sim.*: configs/sim/pick_place.yaml's keys but episodes and splits)
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("assist", assist);
    v.section("sim", sim);
  }
};

// One predictor x arbitration over the scenes.
struct AssistRow {
  std::string predictor, arbitration;  // arbitration "-" for none
  int64_t episodes = 0;
  stats::Interval success_rate{}, time_s{}, path_m{}, effort{};
  stats::Interval time_saved_s{};      // none - this, paired over scenes
  stats::Interval success_diff{};      // this - none, paired
  double time_saved_fraction = 0;      // time saved / none's mean time
  int64_t collisions = 0, wrong_object = 0;
  int64_t collisions_in_reach = 0;     // of `collisions`: episodes with an obstacle entered during the reach
  double mean_alpha = 0;
  // the episodes whose robot share reached 0.5 in the reach: how many, the
  // mean reach time when it first did (NaN: none), the fraction of them
  // whose robot object was then the operator's
  int64_t onset_episodes = 0;
  double onset_s = 0, onset_right = 0;
};

struct StyleRows {
  std::string style;
  std::vector<AssistRow> rows;  // the rows over this style's scenes only
};

struct AssistResult {
  std::vector<AssistRow> rows;
  std::vector<StyleRows> per_style;  // with sim.operator.style mixed: one entry per style met
  double seconds = 0;  // wall time of the closed-loop episodes
  std::vector<std::string> files;
};

// Checks what the config names before anything is written: the predictors'
// run loads and takes sim.scene.num_objects objects (ConfigError naming the key).
void check_assist_inputs(const AssistRunConfig& cfg);
// Runs every row into `out_dir` (the resolved blended run in cfg.assist.blended_run).
AssistResult run_assist(const AssistRunConfig& cfg, const std::string& out_dir);

}  // namespace teleintent::assist
