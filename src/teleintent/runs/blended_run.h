// A trained blended model (thesis §3.2.4, BRIEF §4): its config, its
// per-step inputs (LSTM prediction, goal posterior, scene), loading and
// prediction. Training: train/blended_task.h.
#pragma once
#include <string>
#include <vector>

#include "teleintent/baselines/goal_posterior.h"
#include "teleintent/core/run_config.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/runs/beta_seq_run.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/runs/trainer_config.h"

namespace YAML {
class Node;
}

namespace teleintent::runs {

struct BlendConfig {
  std::string lstm_run = "latest";
  std::string file;  // empty: the LSTM run's data file
  std::string phase = "reach";
  int max_obstacles = 2;
  template <class V>
  void visit(V& v) {
    v("lstm_run", lstm_run, "Beta-LSTM run folder, 'latest' (newest RUNS_DIR/beta_lstm-*) or 'latest:NAME' (newest NAME-*)");
    v("file", file, "data file; empty = the LSTM run's data.file");
    v.choice("phase", phase, {"all", "reach"}, "steps used as training targets");
    v("max_obstacles", max_obstacles, 0, 16, "obstacles (x, y, r, present) padded to this count");
  }
};

struct BlendedModelConfig {
  std::string kind = "blended_mlp";
  int64_t dense1 = 50, dense2 = 20;
  double dropout = 0.1;
  std::string combine = "pool";
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, model_kind_names(ModelTask::kTargetBlend), "model kind (runs/model_kinds.h)");
    v.choice("combine", combine, {"residual", "mlp", "pool"},
             "residual: logits = log(baseline posterior) + MLP correction initialised at zero (never starts below the "
             "baseline); mlp: the thesis's MLP from scratch; pool: w_lstm log p_lstm + w_base log p_base, weights >= 0 "
             "from an MLP over the two predictions' confidence only (models/beta_lstm.h)");
    v("dense1", dense1, 1, 4096, "first hidden layer (thesis Fig. 3.5, like Fig. 3.4: 50)");
    v("dense2", dense2, 1, 4096, "second hidden layer (20)");
    v("dropout", dropout, 0.0, 0.9, "dropout after the first hidden layer");
    v.retired("residual", "use model.combine (residual: true was combine: residual, false was combine: mlp)");
  }
};

struct BlendedRunConfig {
  RunCommon common{"blended_mlp"};
  BlendConfig blend;
  BlendedModelConfig model;
  TrainerConfig train;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("blend", blend);
    v.section("model", model);
    v.section("train", train);
  }
};

// Per-step inputs of the blended model for one episode, and the two
// predictions it blends (kept for evaluation).
struct BlendInputs {
  int64_t T = 0, dim = 0, K = 0;
  std::vector<float> x;          // (T, dim)
  std::vector<double> lstm_p;    // (T, K) Beta cell probabilities
  std::vector<double> base_p;    // (T, K) goal posterior
};
int64_t blend_input_dim(int K, int max_obstacles);
BlendInputs blend_inputs(const PreparedEpisode& e, const BetaTrack& beta, double baseline_beta, int max_obstacles,
                         double k_max);

struct BlendedRun {
  std::string dir, checkpoint, lstm_run;
  std::string lstm_checksum;  // the LSTM checkpoint's payload checksum at training (empty: trained before it was kept)
  BlendedRunConfig cfg;
  models::BlendedMlp model{nullptr};
  double baseline_beta = 0;
  int64_t dim = 0;
  CheckpointInfo info;
};
BlendedRun load_blended_run(const std::string& run_dir);
// Refuses (DataError) an LSTM run whose checkpoint is not the one the blended
// model was trained on: its folder replaced or retrained since, which would
// feed the blender another model's outputs. Silent for runs without a record.
void check_blend_lstm(const BlendedRun& blend, const BetaSeqRun& lstm);

// A stored run config from before model.combine: `residual: true` is
// combine residual, `residual: false` or no key (before model.residual
// existed) the thesis's MLP, combine mlp.
void upgrade_blended_config(YAML::Node& stored);

// The model a run config describes, for `dim` inputs over K objects (the
// baseline posterior's columns follow the K LSTM cell probabilities and alpha, beta).
models::BlendedMlp make_blended_model(const BlendedModelConfig& m, int64_t dim, int64_t K);

// Softmax probabilities (T, K) of the blended model for one episode's inputs.
std::vector<double> predict_blended(BlendedRun& run, const BlendInputs& in);

}  // namespace teleintent::runs
