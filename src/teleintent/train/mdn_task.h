// Training glue of the LSTM-MDN (thesis §3.3.2): the autoencoder's encoder is
// loaded from its run and frozen; its latent for every frame window is
// computed once (no gradient ever flows into it), the hand LSTM sees the last
// `window` steps of (velocity, position relative to the start, palm normal),
// and the loss is the mixture NLL of the contact pixel (in units of the image
// size) plus a weighted MSE of the palm normal at contact.
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "teleintent/runs/mdn_run.h"
#include "teleintent/train/prefetch.h"
#include "teleintent/train/trainer.h"

namespace teleintent::train {

class MdnTask : public TrainTask {
 public:
  MdnTask(const MdnRunConfig& cfg, models::LstmMdn model, std::vector<MdnEpisode> train, std::vector<MdnEpisode> val,
          int window, std::vector<float> hand_mean, std::vector<float> hand_std, std::string ae_run,
          std::string ae_checksum);
  torch::nn::Module& module() override { return *model_; }
  int64_t batches_per_epoch() const override;
  void start_epoch(int64_t epoch) override;
  BatchLoss next_loss() override;
  LossTotal validation_total() override;
  void to(torch::Device d) override;
  void save_extra(torch::serialize::OutputArchive& ar) const override;
  void set_rate_hz(double hz) { rate_hz_ = hz; }  // of the training data, kept in the checkpoint

 private:
  using Batch = MdnBatch;
  Batch make(const std::vector<MdnEpisode>& eps, const std::vector<std::pair<int32_t, int32_t>>& w, const int64_t* idx,
             int64_t n) const {
    return make_mdn_batch(eps, w, idx, n, window_, mean_, std_);
  }
  torch::Tensor loss(const Batch& b);
  MdnRunConfig cfg_;
  models::LstmMdn model_;
  std::vector<MdnEpisode> train_, val_;
  std::vector<std::pair<int32_t, int32_t>> train_w_, val_w_;
  int window_;
  std::vector<float> mean_, std_;
  std::string ae_run_;
  std::string ae_checksum_;  // the payload checksum of the autoencoder checkpoint it was trained on
  double rate_hz_ = 0;
  torch::Device device_ = torch::kCPU;
  std::vector<int64_t> order_;
  Prefetcher<Batch> loader_;
};

}  // namespace teleintent::train
