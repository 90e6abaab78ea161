// A trained Beta-LSTM run (thesis §3.2.2): its resolved config, loading
// RUN/best.pt, and per-step predictions as at run time; the out-of-fold tracks
// of a k-fold run. Training (train/beta_lstm_task.h) writes what this reads.
#pragma once
#include <torch/serialize.h>

#include <string>
#include <vector>

#include "teleintent/core/run_config.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/target_data.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::runs {

struct BetaLstmModelConfig {
  std::string kind = "beta_lstm";
  int64_t hidden = 100, dense1 = 50, dense2 = 20;
  double dropout = 0.1;
  std::string loss = "param";
  bool fused_lstm = true;
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, {"beta_lstm"}, "model kind");
    v("hidden", hidden, 1, 4096, "LSTM units (thesis Fig. 3.4: 100)");
    v("dense1", dense1, 1, 4096, "first dense layer (thesis: 50)");
    v("dense2", dense2, 1, 4096, "second dense layer (thesis: 20)");
    v("dropout", dropout, 0.0, 0.9, "dropout after the LSTM and the first dense layer");
    v.choice("loss", loss, {"param", "nll", "cell"},
             "param: regression of (alpha, beta) (thesis); nll: -log Beta(target); cell: -log P(target's cell)");
    v("fused_lstm", fused_lstm,
      "CPU: the written-out LSTM forward/backward (same results, faster); false = torch::nn::LSTM's");
  }
};

struct BetaLstmRunConfig {
  RunCommon common{"beta_lstm"};
  TargetDataConfig data;
  BetaLstmModelConfig model;
  TrainerConfig train;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("data", data);
    v.section("model", model);
    v.section("train", train);
  }
};

// A trained Beta-LSTM run, ready for inference.
struct BetaLstmRun {
  std::string dir, checkpoint;
  BetaLstmRunConfig cfg;
  models::BetaLstm model{nullptr};
  data::Normalizer norm;
  TargetSplits splits;
  int num_objects = 0;
  CheckpointInfo info;
};
// Loads RUN/best.pt (falling back to best.prev.pt).
BetaLstmRun load_beta_lstm_run(const std::string& run_dir);

// Per-step Beta parameters of an episode, as at run time: window t sees
// samples [t-L+1, t] (lookback L), or the whole prefix (lookback 0).
struct BetaTrack {
  std::vector<float> alpha, beta;
};
std::vector<BetaTrack> predict_beta(BetaLstmRun& run, const std::vector<PreparedEpisode>& eps);

// Out-of-fold Beta tracks of a k-fold run (RUN/oof_beta.pt): per episode name.
void save_oof_tracks(const std::string& path, const std::vector<std::string>& names, const std::vector<BetaTrack>& tracks);
// Returns false when the file does not exist.
bool load_oof_tracks(const std::string& path, std::vector<std::string>& names, std::vector<BetaTrack>& tracks);

void write_string_list(torch::serialize::OutputArchive& ar, const std::string& key, const std::vector<std::string>& v);
std::vector<std::string> read_string_list(torch::serialize::InputArchive& ar, const std::string& key);

}  // namespace teleintent::runs
