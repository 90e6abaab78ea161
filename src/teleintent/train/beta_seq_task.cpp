#include "teleintent/train/beta_seq_task.h"

#include <torch/torch.h>

#include <filesystem>
#include <sstream>

#include "teleintent/core/config.h"

namespace teleintent::train {

BetaSeqTask::BetaSeqTask(const BetaSeqRunConfig& cfg, models::BetaSequence model, std::vector<PreparedEpisode> train,
                           std::vector<PreparedEpisode> val, data::Normalizer norm, TargetSplits splits, int num_objects)
    : cfg_(cfg), model_(std::move(model)), train_(std::move(train)), val_(std::move(val)), norm_(std::move(norm)),
      splits_(std::move(splits)), num_objects_(num_objects), loss_(dist::parse_beta_loss(cfg.model.loss)) {
  if (cfg_.data.lookback > 0) {
    train_windows_ = make_windows(train_, cfg_.data.phase);
    val_windows_ = make_windows(val_, cfg_.data.phase);
  }
}

int64_t BetaSeqTask::batches_per_epoch() const {
  const int64_t n = cfg_.data.lookback > 0 ? static_cast<int64_t>(train_windows_.size()) : static_cast<int64_t>(train_.size());
  const int64_t bs = rows_per_batch();
  return (n + bs - 1) / bs;
}

int64_t BetaSeqTask::rows_per_batch() const {
  // Whole-prefix batches hold episodes (~250 steps each): batch_size/256 episodes.
  return cfg_.data.lookback == 0 ? std::max<int64_t>(1, cfg_.train.batch_size / 256) : cfg_.train.batch_size;
}

TargetBatch BetaSeqTask::make_batch(const std::vector<PreparedEpisode>& eps, const std::vector<Window>& windows,
                                     const int64_t* index, int64_t n) const {
  return cfg_.data.lookback == 0 ? make_sequence_batch(eps, index, n, cfg_.data.phase)
                                 : make_window_batch(eps, windows, index, n, cfg_.data.lookback);
}

void BetaSeqTask::start_epoch(int64_t epoch) {
  const int64_t n = cfg_.data.lookback > 0 ? static_cast<int64_t>(train_windows_.size()) : static_cast<int64_t>(train_.size());
  order_ = epoch_order(n, static_cast<uint64_t>(cfg_.common.seed), epoch);
  loader_.start(
      [this, n](int64_t b) {
        const auto [first, end] = batch_slice(b, n, rows_per_batch());
        return make_batch(train_, train_windows_, order_.data() + first, end - first);
      },
      batches_per_epoch());
}

torch::Tensor BetaSeqTask::batch_loss(const TargetBatch& b) {
  auto x = b.x.to(device_);
  // Input-noise augmentation, training batches only (torch's generator,
  // seeded by train like dropout's masks).
  if (cfg_.model.input_noise > 0 && model_->is_training()) x = x + cfg_.model.input_noise * torch::randn_like(x);
  const double k_max = cfg_.data.k_max;
  if (cfg_.data.lookback > 0) {
    const auto raw = model_->forward_last(x);  // (B, 2): the window's last step
    const auto h = dist::beta_head(raw, k_max);
    return dist::beta_loss(loss_, h, b.alpha.to(device_), b.beta.to(device_), b.m.to(device_), b.lo.to(device_),
                           b.hi.to(device_), k_max)
        .mean();
  }
  const auto raw = model_->forward(x);  // (B, S, 2)
  const auto B = raw.size(0), S = raw.size(1);
  const auto h = dist::beta_head(raw.reshape({B * S, 2}), k_max);
  const auto l = dist::beta_loss(loss_, h, b.alpha.reshape(-1).to(device_), b.beta.reshape(-1).to(device_),
                                 b.m.reshape(-1).to(device_), b.lo.reshape(-1).to(device_),
                                 b.hi.reshape(-1).to(device_), k_max);
  const auto mask = b.mask.reshape(-1).to(device_);
  return (l * mask).sum() / mask.sum().clamp_min(1.0);
}

BatchLoss BetaSeqTask::next_loss() {
  const TargetBatch b = loader_.next();
  if (b.x.size(0) == 0) return {};
  return {batch_loss(b), static_cast<double>(b.rows)};
}

LossTotal BetaSeqTask::validation_total() {
  torch::NoGradGuard ng;
  const int64_t n = cfg_.data.lookback > 0 ? static_cast<int64_t>(val_windows_.size()) : static_cast<int64_t>(val_.size());
  std::vector<int64_t> order(n);
  for (int64_t i = 0; i < n; ++i) order[i] = i;
  const int64_t bs = rows_per_batch();
  const auto [first, end] = shard(n);
  LossTotal t;
  for (int64_t s = first; s < end; s += bs) {
    const TargetBatch batch = make_batch(val_, val_windows_, order.data() + s, std::min(bs, end - s));
    t.sum += batch_loss(batch).item<double>() * batch.rows;
    t.weight += batch.rows;
  }
  return t;
}

void BetaSeqTask::to(torch::Device d) {
  device_ = d;
  model_->to(d);
}

void BetaSeqTask::save_extra(torch::serialize::OutputArchive& ar) const {
  ar.write("norm_mean", torch::tensor(norm_.mean));
  ar.write("norm_std", torch::tensor(norm_.stdev));
  ar.write("num_objects", c10::IValue(static_cast<int64_t>(num_objects_)));
  write_string_list(ar, "split_lstm_train", splits_.lstm_train);
  write_string_list(ar, "split_blend", splits_.blend);
  write_string_list(ar, "split_val", splits_.val);
  write_string_list(ar, "split_test", splits_.test);
  if (rate_hz_ > 0) ar.write("rate_hz", c10::IValue(rate_hz_));
}

}  // namespace teleintent::train
