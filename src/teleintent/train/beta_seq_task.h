// Training of a Beta sequence model (thesis §3.2.2; the Beta-LSTM, the Beta-GRU,
// any kind of task kTargetSequence): its TrainTask. The run config,
// loading a trained run and predictions live in runs/beta_seq_run.h.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "teleintent/dist/beta_loss.h"
#include "teleintent/runs/beta_seq_run.h"
#include "teleintent/runs/target_batches.h"
#include "teleintent/train/prefetch.h"
#include "teleintent/train/trainer.h"

namespace teleintent::train {

class BetaSeqTask : public TrainTask {
 public:
  BetaSeqTask(const BetaSeqRunConfig& cfg, models::BetaSequence model, std::vector<PreparedEpisode> train,
               std::vector<PreparedEpisode> val, data::Normalizer norm, TargetSplits splits, int num_objects);
  torch::nn::Module& module() override { return *model_; }
  int64_t batches_per_epoch() const override;
  void start_epoch(int64_t epoch) override;
  BatchLoss next_loss() override;
  LossTotal validation_total() override;
  void to(torch::Device d) override;
  void save_extra(torch::serialize::OutputArchive& ar) const override;

  torch::Tensor batch_loss(const TargetBatch& b);  // mean loss of one batch
  // The sample rate of the training data (the data file's rate_hz), kept in
  // the checkpoint: a look-back of N samples spans N / rate seconds.
  void set_rate_hz(double hz) { rate_hz_ = hz; }

 private:
  int64_t rows_per_batch() const;  // windows, or episodes for whole prefixes
  TargetBatch make_batch(const std::vector<PreparedEpisode>& eps, const std::vector<Window>& windows,
                         const int64_t* index, int64_t n) const;
  BetaSeqRunConfig cfg_;
  models::BetaSequence model_;
  std::vector<PreparedEpisode> train_, val_;
  std::vector<Window> train_windows_, val_windows_;
  data::Normalizer norm_;
  TargetSplits splits_;
  int num_objects_;
  double rate_hz_ = 0;
  dist::BetaLoss loss_;
  torch::Device device_ = torch::kCPU;
  std::vector<int64_t> order_;
  Prefetcher<TargetBatch> loader_;
};

}  // namespace teleintent::train
