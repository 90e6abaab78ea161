#include "teleintent/train/mdn_task.h"

#include <torch/torch.h>

#include "teleintent/dist/mixture.h"
#include "teleintent/runs/target_batches.h"

namespace teleintent::train {

MdnTask::MdnTask(const MdnRunConfig& cfg, models::LstmMdn model, std::vector<MdnEpisode> train, std::vector<MdnEpisode> val,
                 int window, std::vector<float> hand_mean, std::vector<float> hand_std, std::string ae_run,
                 std::string ae_checksum)
    : cfg_(cfg), model_(std::move(model)), train_(std::move(train)), val_(std::move(val)), window_(window),
      mean_(std::move(hand_mean)), std_(std::move(hand_std)), ae_run_(std::move(ae_run)),
      ae_checksum_(std::move(ae_checksum)) {
  for (size_t i = 0; i < train_.size(); ++i)
    for (int64_t t = 0; t < train_[i].T; t += cfg_.data.stride) train_w_.push_back({int32_t(i), int32_t(t)});
  for (size_t i = 0; i < val_.size(); ++i)
    for (int64_t t = 0; t < val_[i].T; ++t) val_w_.push_back({int32_t(i), int32_t(t)});
  if (train_w_.empty()) throw DataError("lstm_mdn: no training windows");
}

int64_t MdnTask::batches_per_epoch() const {
  return (static_cast<int64_t>(train_w_.size()) + cfg_.train.batch_size - 1) / cfg_.train.batch_size;
}

torch::Tensor MdnTask::loss(const Batch& b) {
  const auto [raw, palm] = model_->forward(mdn_latent(cfg_.model, b.latent).to(device_), b.hand.to(device_));
  const auto h = dist::mdn_head(raw, cfg_.model.components, cfg_.model.scale_floor);
  const auto y = b.target.to(device_);
  const auto nll = cfg_.model.mask_prior ? dist::mdn_masked_nll(h, y, b.latent.to(device_), cfg_.model.mask_grid,
                                                                 cfg_.model.mask_floor)
                                         : dist::mdn_nll(h, y);
  return nll.mean() +
         cfg_.model.palm_weight * (palm - b.palm.to(device_)).pow(2).sum(1).mean();
}

void MdnTask::start_epoch(int64_t epoch) {
  order_ = epoch_order(static_cast<int64_t>(train_w_.size()), static_cast<uint64_t>(cfg_.common.seed), epoch);
  loader_.start(
      [this](int64_t b) {
        const auto [first, end] = batch_slice(b, static_cast<int64_t>(train_w_.size()), cfg_.train.batch_size);
        return make(train_, train_w_, order_.data() + first, end - first);
      },
      batches_per_epoch());
}

BatchLoss MdnTask::next_loss() {
  const Batch b = loader_.next();
  if (b.latent.size(0) == 0) return {};
  return {loss(b), static_cast<double>(b.latent.size(0))};
}

LossTotal MdnTask::validation_total() {
  torch::NoGradGuard ng;
  const int64_t n = static_cast<int64_t>(val_w_.size());
  std::vector<int64_t> idx(n);
  for (int64_t i = 0; i < n; ++i) idx[i] = i;
  const auto [first, end] = shard(n);
  return batched_loss_total(first, end, cfg_.train.batch_size,
                           [&](int64_t s, int64_t m) { return loss(make(val_, val_w_, idx.data() + s, m)).item<double>(); });
}

void MdnTask::to(torch::Device d) {
  device_ = d;
  model_->to(d);
}

void MdnTask::save_extra(torch::serialize::OutputArchive& ar) const {
  ar.write("hand_mean", torch::tensor(mean_));
  ar.write("hand_std", torch::tensor(std_));
  ar.write("window", c10::IValue(static_cast<int64_t>(window_)));
  ar.write("autoencoder_run", c10::IValue(ae_run_));
  ar.write("autoencoder_checksum", c10::IValue(ae_checksum_));
  if (rate_hz_ > 0) ar.write("rate_hz", c10::IValue(rate_hz_));
}

}  // namespace teleintent::train
