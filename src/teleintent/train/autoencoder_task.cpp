#include "teleintent/train/autoencoder_task.h"

#include <torch/torch.h>

#include "teleintent/runs/target_batches.h"

namespace teleintent::train {

AutoencoderTask::AutoencoderTask(const AutoencoderRunConfig& cfg, models::ConvBiLstmAutoencoder model,
                                 std::vector<const data::Episode*> train, std::vector<const data::Episode*> val)
    : cfg_(cfg), model_(std::move(model)), train_(std::move(train)), val_(std::move(val)) {
  train_w_ = make_frame_windows(train_, cfg_.data.window, cfg_.data.stride);
  val_w_ = make_frame_windows(val_, cfg_.data.window, cfg_.data.stride);
  if (train_w_.empty()) throw DataError("autoencoder: no training windows (episodes shorter than the window?)");
}

int64_t AutoencoderTask::batches_per_epoch() const {
  return (static_cast<int64_t>(train_w_.size()) + cfg_.train.batch_size - 1) / cfg_.train.batch_size;
}

void AutoencoderTask::start_epoch(int64_t epoch) {
  order_ = epoch_order(static_cast<int64_t>(train_w_.size()), static_cast<uint64_t>(cfg_.common.seed), epoch);
  loader_.start(
      [this, epoch](int64_t b) {
        const auto [first, end] = batch_slice(b, static_cast<int64_t>(train_w_.size()), cfg_.train.batch_size);
        auto batch = make_frame_batch(train_, train_w_, order_.data() + first, end - first, cfg_.data.window, cfg_.data,
                                      targets());
        augment_frame_batch(batch, cfg_.data, static_cast<uint64_t>(cfg_.common.seed), epoch, order_.data() + first);
        return batch;
      },
      batches_per_epoch());
}

torch::Tensor AutoencoderTask::batch_loss(const FrameBatch& b) {
  const auto logits = model_->forward(b.x.to(device_));
  return mask_loss(cfg_.model.loss, logits, decoded_targets(b, logits.size(1)).to(device_));
}

BatchLoss AutoencoderTask::next_loss() {
  const FrameBatch b = loader_.next();
  if (b.rows == 0) return {};
  return {batch_loss(b), static_cast<double>(b.rows)};
}

LossTotal AutoencoderTask::validation_total() {
  torch::NoGradGuard ng;
  const int64_t n = static_cast<int64_t>(val_w_.size());
  std::vector<int64_t> idx(n);
  for (int64_t i = 0; i < n; ++i) idx[i] = i;
  const auto [first, end] = shard(n);
  return batched_loss_total(first, end, cfg_.train.batch_size, [&](int64_t s, int64_t m) {
    return batch_loss(make_frame_batch(val_, val_w_, idx.data() + s, m, cfg_.data.window, cfg_.data, targets()))
        .item<double>();
  });
}

void AutoencoderTask::to(torch::Device d) {
  device_ = d;
  model_->to(d);
}

}  // namespace teleintent::train

namespace teleintent::train {

void AutoencoderTask::save_extra(torch::serialize::OutputArchive& ar) const {
  ar.write("image", c10::IValue(static_cast<int64_t>(train_[0]->grasp.height)));
}

}  // namespace teleintent::train
