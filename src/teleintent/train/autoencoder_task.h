// Training glue of the CNN-BiLSTM autoencoder (thesis §3.3.1): windows of
// `window` consecutive depth frames (stride configurable) index into the
// stored frames (never copied per window); input = depth in metres / scale
// (0 = no return), target = the object masks; loss MSE on sigmoid outputs
// (thesis) or BCE.
#pragma once
#include <string>
#include <vector>

#include "teleintent/runs/autoencoder_run.h"
#include "teleintent/train/prefetch.h"
#include "teleintent/train/trainer.h"

namespace teleintent::train {

class AutoencoderTask : public TrainTask {
 public:
  AutoencoderTask(const AutoencoderRunConfig& cfg, models::ConvBiLstmAutoencoder model,
                  std::vector<const data::Episode*> train, std::vector<const data::Episode*> val);
  torch::nn::Module& module() override { return *model_; }
  int64_t batches_per_epoch() const override;
  void start_epoch(int64_t epoch) override;
  BatchLoss next_loss() override;
  LossTotal validation_total() override;
  void to(torch::Device d) override;
  torch::Tensor batch_loss(const FrameBatch& b);
  void save_extra(torch::serialize::OutputArchive& ar) const override;

 private:
  // the masks a batch needs: the decoded steps (1 with model.decode_last)
  int targets() const { return static_cast<int>(model_->decoded_steps(cfg_.data.window)); }
  AutoencoderRunConfig cfg_;
  models::ConvBiLstmAutoencoder model_;
  std::vector<const data::Episode*> train_, val_;
  std::vector<FrameWindow> train_w_, val_w_;
  torch::Device device_ = torch::kCPU;
  std::vector<int64_t> order_;
  Prefetcher<FrameBatch> loader_;
};

}  // namespace teleintent::train
