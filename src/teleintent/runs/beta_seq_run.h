// A trained Beta sequence-model run (thesis §3.2.2; model.kind beta_lstm or
// any other target sequence kind of runs/model_kinds.h): its resolved config,
// loading RUN/best.pt, and per-step predictions as at run time; the
// out-of-fold tracks of a k-fold run. Training (train/beta_seq_task.h) writes
// what this reads.
#pragma once
#include <torch/serialize.h>

#include <string>
#include <vector>

#include "teleintent/core/run_config.h"
#include "teleintent/models/beta_sequence.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/runs/target_data.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::runs {

struct BetaSeqModelConfig {
  std::string kind = "beta_lstm";
  int64_t hidden = 100, dense1 = 50, dense2 = 20;
  double dropout = 0.1;
  double input_noise = 0.0;
  std::string loss = "param";
  bool fused_lstm = true;
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, model_kind_names(ModelTask::kTargetSequence), "model kind (runs/model_kinds.h)");
    v("hidden", hidden, 1, 4096, "recurrent units (thesis Fig. 3.4: LSTM(100))");
    v("dense1", dense1, 1, 4096, "first dense layer (thesis: 50)");
    v("dense2", dense2, 1, 4096, "second dense layer (thesis: 20)");
    v("dropout", dropout, 0.0, 0.9, "dropout after the LSTM and the first dense layer");
    v("input_noise", input_noise, 0.0, 10.0,
      "training only: sd of the Gaussian noise added to every input feature as the model sees it (standardised "
      "units; raw ones with data.normalize false); 0 = off");
    v.choice("loss", loss, {"param", "nll", "cell"},
             "param: regression of (alpha, beta) (thesis); nll: -log Beta(target); cell: -log P(target's cell)");
    v("fused_lstm", fused_lstm,
      "beta_lstm only: the written-out LSTM forward/backward on CPU (same results, faster); false = torch::nn::LSTM's");
  }
};

struct BetaSeqRunConfig {
  RunCommon common{"beta_lstm"};
  TargetDataConfig data;
  BetaSeqModelConfig model;
  TrainerConfig train;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("data", data);
    v.section("model", model);
    v.section("train", train);
  }
};

// A trained sequence-model run, ready for inference.
struct BetaSeqRun {
  std::string dir, checkpoint;
  BetaSeqRunConfig cfg;
  const ModelKind* kind = nullptr;
  models::BetaSequence model;
  data::Normalizer norm;
  TargetSplits splits;
  int num_objects = 0;
  double rate_hz = 0;  // of its training data; 0 in runs from before it was kept
  CheckpointInfo info;
};
// Loads RUN/best.pt (falling back to best.prev.pt); a run of another task is a ConfigError.
BetaSeqRun load_beta_seq_run(const std::string& run_dir);


// Per-step Beta parameters of an episode, as at run time: window t sees
// samples [t-L+1, t] (lookback L), or the whole prefix (lookback 0).
struct BetaTrack {
  std::vector<float> alpha, beta;
};
std::vector<BetaTrack> predict_beta(BetaSeqRun& run, const std::vector<PreparedEpisode>& eps);

// Out-of-fold Beta tracks of a k-fold run (RUN/oof_beta.pt): per episode name.
void save_oof_tracks(const std::string& path, const std::vector<std::string>& names, const std::vector<BetaTrack>& tracks);
// Returns false when the file does not exist.
bool load_oof_tracks(const std::string& path, std::vector<std::string>& names, std::vector<BetaTrack>& tracks);

void write_string_list(torch::serialize::OutputArchive& ar, const std::string& key, const std::vector<std::string>& v);
std::vector<std::string> read_string_list(torch::serialize::InputArchive& ar, const std::string& key);

}  // namespace teleintent::runs
