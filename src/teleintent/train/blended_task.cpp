#include "teleintent/train/blended_task.h"

#include <torch/torch.h>

#include "teleintent/runs/target_batches.h"

#include <algorithm>

#include "teleintent/core/config.h"
#include "teleintent/dist/beta.h"

namespace teleintent::train {

BlendedTask::BlendedTask(const BlendedRunConfig& cfg, models::BlendedMlp model, std::vector<float> train_x,
                         std::vector<int64_t> train_y, std::vector<float> val_x, std::vector<int64_t> val_y, int64_t dim,
                         double baseline_beta, std::string lstm_run, std::string lstm_checksum)
    : cfg_(cfg), model_(std::move(model)), train_x_(std::move(train_x)), val_x_(std::move(val_x)),
      train_y_(std::move(train_y)), val_y_(std::move(val_y)), dim_(dim), baseline_beta_(baseline_beta),
      lstm_run_(std::move(lstm_run)), lstm_checksum_(std::move(lstm_checksum)) {
  if (train_y_.empty()) throw DataError("blended model: no training rows (is the LSTM run's blend split empty?)");
}

int64_t BlendedTask::batches_per_epoch() const {
  return (static_cast<int64_t>(train_y_.size()) + cfg_.train.batch_size - 1) / cfg_.train.batch_size;
}


BlendedTask::Batch BlendedTask::make(const std::vector<float>& x, const std::vector<int64_t>& y, const int64_t* idx,
                                     int64_t n) const {
  Batch b{torch::empty({n, dim_}), torch::empty({n}, torch::kLong)};
  float* px = b.x.data_ptr<float>();
  int64_t* py = b.y.data_ptr<int64_t>();
  for (int64_t i = 0; i < n; ++i) {
    std::copy_n(x.data() + idx[i] * dim_, dim_, px + i * dim_);
    py[i] = y[idx[i]];
  }
  return b;
}

void BlendedTask::start_epoch(int64_t epoch) {
  order_ = epoch_order(static_cast<int64_t>(train_y_.size()), static_cast<uint64_t>(cfg_.common.seed), epoch);
  loader_.start(
      [this](int64_t b) {
        const auto [first, end] = batch_slice(b, static_cast<int64_t>(train_y_.size()), cfg_.train.batch_size);
        return make(train_x_, train_y_, order_.data() + first, end - first);
      },
      batches_per_epoch());
}

BatchLoss BlendedTask::next_loss() {
  const Batch b = loader_.next();
  if (b.y.size(0) == 0) return {};
  return {torch::nn::functional::cross_entropy(model_->forward(b.x.to(device_)), b.y.to(device_)),
          static_cast<double>(b.y.size(0))};
}

LossTotal BlendedTask::validation_total() {
  torch::NoGradGuard ng;
  const int64_t n = static_cast<int64_t>(val_y_.size());
  std::vector<int64_t> idx(n);
  for (int64_t i = 0; i < n; ++i) idx[i] = i;
  const auto [first, end] = shard(n);
  return batched_loss_total(first, end, cfg_.train.batch_size, [&](int64_t s, int64_t m) {
    const Batch b = make(val_x_, val_y_, idx.data() + s, m);
    return torch::nn::functional::cross_entropy(model_->forward(b.x.to(device_)), b.y.to(device_)).item<double>();
  });
}

void BlendedTask::to(torch::Device d) {
  device_ = d;
  model_->to(d);
}

void BlendedTask::save_extra(torch::serialize::OutputArchive& ar) const {
  ar.write("baseline_beta", c10::IValue(baseline_beta_));
  ar.write("input_dim", c10::IValue(dim_));
  ar.write("lstm_run", c10::IValue(lstm_run_));
  ar.write("lstm_checksum", c10::IValue(lstm_checksum_));
}

}  // namespace teleintent::train
