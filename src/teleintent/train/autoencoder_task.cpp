#include "teleintent/train/autoencoder_task.h"

#include <torch/torch.h>

#include "teleintent/core/config.h"
#include "teleintent/core/hash.h"
#include "teleintent/train/target_batches.h"

namespace teleintent::train {

std::vector<FrameWindow> make_frame_windows(const std::vector<const data::Episode*>& eps, int window, int stride) {
  std::vector<FrameWindow> w;
  for (size_t i = 0; i < eps.size(); ++i)
    for (int64_t end = window - 1; end < eps[i]->num_samples(); end += stride)
      w.push_back({static_cast<int32_t>(i), static_cast<int32_t>(end)});
  return w;
}

FrameBatch make_frame_batch(const std::vector<const data::Episode*>& eps, const std::vector<FrameWindow>& w,
                            const int64_t* idx, int64_t n, int window, double depth_scale_m) {
  const auto& g0 = eps[0]->grasp;
  const int64_t H = g0.height, W = g0.width, px = H * W;
  FrameBatch b;
  b.x = torch::empty({n, window, 1, H, W});
  b.y = torch::empty({n, window, 1, H, W});
  float* x = b.x.data_ptr<float>();
  float* y = b.y.data_ptr<float>();
  const float k = static_cast<float>(1.0 / (1000.0 * depth_scale_m));
  for (int64_t i = 0; i < n; ++i) {
    const FrameWindow& fw = w[idx[i]];
    const auto& g = eps[fw.episode]->grasp;
    for (int s = 0; s < window; ++s) {
      const int64_t f = fw.end - (window - 1) + s;
      const uint16_t* d = g.depth.data() + f * px;
      const uint8_t* m = g.mask.data() + f * px;
      float* xo = x + (i * window + s) * px;
      float* yo = y + (i * window + s) * px;
      for (int64_t p = 0; p < px; ++p) xo[p] = d[p] * k, yo[p] = m[p];
    }
  }
  b.rows = n;
  return b;
}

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
      [this](int64_t b) {
        const auto [first, end] = batch_slice(b, static_cast<int64_t>(train_w_.size()), cfg_.train.batch_size);
        return make_frame_batch(train_, train_w_, order_.data() + first, end - first, cfg_.data.window,
                                cfg_.data.depth_scale_m);
      },
      batches_per_epoch());
}

torch::Tensor AutoencoderTask::batch_loss(const FrameBatch& b) {
  const auto logits = model_->forward(b.x.to(device_));
  const auto y = b.y.to(device_);
  if (cfg_.model.loss == "bce") return torch::nn::functional::binary_cross_entropy_with_logits(logits, y);
  return torch::mse_loss(torch::sigmoid(logits), y);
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
    return batch_loss(make_frame_batch(val_, val_w_, idx.data() + s, m, cfg_.data.window, cfg_.data.depth_scale_m))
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

AutoencoderRun load_autoencoder_run(const std::string& run_dir) {
  AutoencoderRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, "conv_bilstm_ae", run.info, [&](torch::serialize::InputArchive& ar) {
    run.cfg = config::resolve<AutoencoderRunConfig>(YAML::Load(run.info.config_yaml));
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    c10::IValue v;
    extra.read("image", v);
    run.model = models::ConvBiLstmAutoencoder(run.cfg.model.options(v.toInt()));
    ar.read("model", model);
    run.model->load(model);
  });
  run.model->eval();
  for (auto& p : run.model->parameters()) p.set_requires_grad(false);  // frozen
  // The hash keys the feature cache. It is taken right after loading, and
  // cached_mdn_episodes checks the file against it again before using or
  // writing the cache, so a best.pt replaced later (a run still training) is
  // refused instead of filing old latents under a new key.
  run.checkpoint_hash = file_hash(run.checkpoint);
  return run;
}

}  // namespace teleintent::train
