#include "teleintent/train/mdn_task.h"

#include <torch/torch.h>

#include "teleintent/dist/mixture.h"
#include "teleintent/train/target_batches.h"

namespace teleintent::train {

std::vector<MdnEpisode> prepare_mdn_episodes(models::ConvBiLstmAutoencoder& ae, const std::vector<const data::Episode*>& eps,
                                             int window, double depth_scale_m) {
  torch::NoGradGuard ng;
  ae->eval();
  std::vector<MdnEpisode> out;
  for (size_t i = 0; i < eps.size(); ++i) {
    const auto& ep = *eps[i];
    const auto& g = ep.grasp;
    MdnEpisode m;
    m.T = ep.num_samples();
    // per-frame CNN features once, then the frozen BiLSTM over each window
    std::vector<const data::Episode*> one{&ep};
    std::vector<FrameWindow> fw;
    std::vector<int64_t> idx;
    for (int64_t f = 0; f < m.T; ++f) fw.push_back({0, static_cast<int32_t>(f)}), idx.push_back(f);
    const auto frames = make_frame_batch(one, fw, idx.data(), m.T, 1, depth_scale_m).x;  // (T, 1, 1, H, W)
    const auto feat = ae->frame_features(frames.view({1, m.T, 1, g.height, g.width})).squeeze(0);  // (T, F)
    std::vector<torch::Tensor> wins;
    for (int64_t t = 0; t < m.T; ++t) {
      std::vector<int64_t> rows;
      for (int s = 0; s < window; ++s) rows.push_back(std::max<int64_t>(0, t - (window - 1) + s));
      wins.push_back(feat.index_select(0, torch::tensor(rows)));
    }
    const auto lat = ae->latent(torch::stack(wins)).contiguous();  // (T, latent)
    m.latent.assign(lat.data_ptr<float>(), lat.data_ptr<float>() + lat.numel());
    const auto& p0 = ep.hand_position[0];
    for (int64_t t = 0; t < m.T; ++t) {
      const auto &v = ep.hand_velocity[t], &p = ep.hand_position[t], &n = ep.hand_palm_normal[t];
      m.hand.insert(m.hand.end(), {v[0], v[1], v[2], p[0] - p0[0], p[1] - p0[1], p[2] - p0[2], n[0], n[1], n[2]});
    }
    m.target[0] = static_cast<float>(g.contact_pixel[0] / g.width);
    m.target[1] = static_cast<float>(g.contact_pixel[1] / g.height);
    for (int k = 0; k < 3; ++k) m.palm[k] = g.contact_palm_normal[k];
    out.push_back(std::move(m));
  }
  return out;
}

MdnTask::MdnTask(const MdnRunConfig& cfg, models::LstmMdn model, std::vector<MdnEpisode> train, std::vector<MdnEpisode> val,
                 int window, std::vector<float> hand_mean, std::vector<float> hand_std, std::string ae_run)
    : cfg_(cfg), model_(std::move(model)), train_(std::move(train)), val_(std::move(val)), window_(window),
      mean_(std::move(hand_mean)), std_(std::move(hand_std)), ae_run_(std::move(ae_run)) {
  for (size_t i = 0; i < train_.size(); ++i)
    for (int64_t t = 0; t < train_[i].T; t += cfg_.data.stride) train_w_.push_back({int32_t(i), int32_t(t)});
  for (size_t i = 0; i < val_.size(); ++i)
    for (int64_t t = 0; t < val_[i].T; ++t) val_w_.push_back({int32_t(i), int32_t(t)});
  if (train_w_.empty()) throw DataError("lstm_mdn: no training windows");
}

int64_t MdnTask::batches_per_epoch() const {
  return (static_cast<int64_t>(train_w_.size()) + cfg_.train.batch_size - 1) / cfg_.train.batch_size;
}
int64_t MdnTask::batch_rows(int64_t b) const {
  return std::min<int64_t>(cfg_.train.batch_size, static_cast<int64_t>(train_w_.size()) - b * cfg_.train.batch_size);
}

MdnTask::Batch MdnTask::make(const std::vector<MdnEpisode>& eps, const std::vector<std::pair<int32_t, int32_t>>& w,
                             const int64_t* idx, int64_t n) const {
  const int64_t L = static_cast<int64_t>(eps[0].latent.size() / eps[0].T);
  Batch b{torch::empty({n, L}), torch::empty({n, window_, 9}), torch::empty({n, 2}), torch::empty({n, 3})};
  float *pl = b.latent.data_ptr<float>(), *ph = b.hand.data_ptr<float>(), *pt = b.target.data_ptr<float>(),
        *pp = b.palm.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    const auto& [e, t] = w[idx[i]];
    const auto& m = eps[e];
    std::copy_n(m.latent.data() + int64_t(t) * L, L, pl + i * L);
    for (int s = 0; s < window_; ++s) {
      const int64_t k = std::max<int64_t>(0, t - (window_ - 1) + s);
      for (int j = 0; j < 9; ++j) ph[(i * window_ + s) * 9 + j] = (m.hand[k * 9 + j] - mean_[j]) / std_[j];
    }
    pt[2 * i] = m.target[0], pt[2 * i + 1] = m.target[1];
    for (int j = 0; j < 3; ++j) pp[3 * i + j] = m.palm[j];
  }
  return b;
}

torch::Tensor MdnTask::loss(const Batch& b) {
  const auto [raw, palm] = model_->forward(b.latent.to(device_), b.hand.to(device_));
  const auto h = dist::mdn_head(raw, cfg_.model.components, cfg_.model.scale_floor);
  return dist::mdn_nll(h, b.target.to(device_)).mean() +
         cfg_.model.palm_weight * (palm - b.palm.to(device_)).pow(2).sum(1).mean();
}

void MdnTask::start_epoch(int64_t epoch) {
  order_ = epoch_order(static_cast<int64_t>(train_w_.size()), static_cast<uint64_t>(cfg_.common.seed), epoch);
  loader_.start([this](int64_t b) { return make(train_, train_w_, order_.data() + b * cfg_.train.batch_size, batch_rows(b)); },
                batches_per_epoch());
}

torch::Tensor MdnTask::next_loss() { return loss(loader_.next()); }

double MdnTask::validation_loss() {
  torch::NoGradGuard ng;
  const int64_t n = static_cast<int64_t>(val_w_.size());
  std::vector<int64_t> idx(n);
  for (int64_t i = 0; i < n; ++i) idx[i] = i;
  return batched_mean_loss(n, cfg_.train.batch_size,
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
}

}  // namespace teleintent::train
