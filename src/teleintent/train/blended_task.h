// The blended model (thesis §3.2.4, BRIEF §4): an MLP that combines the
// Beta-LSTM's prediction, the goal-posterior baseline and the scene, trained
// with cross-entropy on LSTM outputs for episodes the LSTM never trained on
// (the run's `blend` split; early stopping on `val`).
#pragma once
#include <string>
#include <vector>

#include "teleintent/baselines/goal_posterior.h"
#include "teleintent/core/run_config.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/train/beta_lstm_task.h"

namespace teleintent::train {

struct BlendConfig {
  std::string lstm_run = "latest";
  std::string file;  // empty: the LSTM run's data file
  std::string phase = "reach";
  int max_obstacles = 2;
  template <class V>
  void visit(V& v) {
    v("lstm_run", lstm_run, "Beta-LSTM run folder, or 'latest' (newest RUNS_DIR/beta_lstm-*)");
    v("file", file, "data file; empty = the LSTM run's data.file");
    v.choice("phase", phase, {"all", "reach"}, "steps used as training targets");
    v("max_obstacles", max_obstacles, 0, 16, "obstacles (x, y, r, present) padded to this count");
  }
};

struct BlendedModelConfig {
  std::string kind = "blended_mlp";
  int64_t dense1 = 50, dense2 = 20;
  double dropout = 0.1;
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, {"blended_mlp"}, "model kind");
    v("dense1", dense1, 1, 4096, "first hidden layer (thesis Fig. 3.5, like Fig. 3.4: 50)");
    v("dense2", dense2, 1, 4096, "second hidden layer (20)");
    v("dropout", dropout, 0.0, 0.9, "dropout after the first hidden layer");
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

class BlendedTask : public TrainTask {
 public:
  BlendedTask(const BlendedRunConfig& cfg, models::BlendedMlp model, std::vector<float> train_x,
              std::vector<int64_t> train_y, std::vector<float> val_x, std::vector<int64_t> val_y, int64_t dim,
              double baseline_beta, std::string lstm_run);
  torch::nn::Module& module() override { return *model_; }
  int64_t batches_per_epoch() const override;
  void start_epoch(int64_t epoch) override;
  BatchLoss next_loss() override;
  LossTotal validation_total() override;
  void to(torch::Device d) override;
  void save_extra(torch::serialize::OutputArchive& ar) const override;

 private:
  struct Batch {
    torch::Tensor x, y;
  };
  Batch make(const std::vector<float>& x, const std::vector<int64_t>& y, const int64_t* idx, int64_t n) const;
  BlendedRunConfig cfg_;
  models::BlendedMlp model_;
  std::vector<float> train_x_, val_x_;
  std::vector<int64_t> train_y_, val_y_;
  int64_t dim_;
  double baseline_beta_;
  std::string lstm_run_;
  torch::Device device_ = torch::kCPU;
  std::vector<int64_t> order_;
  Prefetcher<Batch> loader_;
};

struct BlendedRun {
  std::string dir, checkpoint, lstm_run;
  BlendedRunConfig cfg;
  models::BlendedMlp model{nullptr};
  double baseline_beta = 0;
  int64_t dim = 0;
  CheckpointInfo info;
};
BlendedRun load_blended_run(const std::string& run_dir);

// Softmax probabilities (T, K) of the blended model for one episode's inputs.
std::vector<double> predict_blended(BlendedRun& run, const BlendInputs& in);

}  // namespace teleintent::train
