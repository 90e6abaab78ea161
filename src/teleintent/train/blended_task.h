// The blended model (thesis §3.2.4, BRIEF §4): an MLP that combines the
// Beta-LSTM's prediction, the goal-posterior baseline and the scene, trained
// with cross-entropy on LSTM outputs for episodes the LSTM never trained on
// (the run's `blend` split; early stopping on `val`).
#pragma once
#include <string>
#include <vector>

#include "teleintent/runs/blended_run.h"
#include "teleintent/train/prefetch.h"
#include "teleintent/train/trainer.h"

namespace teleintent::train {

class BlendedTask : public TrainTask {
 public:
  BlendedTask(const BlendedRunConfig& cfg, models::BlendedMlp model, std::vector<float> train_x,
              std::vector<int64_t> train_y, std::vector<float> val_x, std::vector<int64_t> val_y, int64_t dim,
              double baseline_beta, std::string lstm_run, std::string lstm_checksum);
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
  std::string lstm_checksum_;  // the payload checksum of the LSTM checkpoint it was trained on
  torch::Device device_ = torch::kCPU;
  std::vector<int64_t> order_;
  Prefetcher<Batch> loader_;
};

}  // namespace teleintent::train
