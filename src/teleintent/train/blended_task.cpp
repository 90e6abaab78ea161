#include "teleintent/train/blended_task.h"

#include <torch/torch.h>

#include <algorithm>

#include "teleintent/core/config.h"
#include "teleintent/dist/beta.h"

namespace teleintent::train {

int64_t blend_input_dim(int K, int max_obstacles) { return K + 2 + K + K + 4 * max_obstacles + 2; }

BlendInputs blend_inputs(const PreparedEpisode& e, const BetaTrack& beta, double baseline_beta, int max_obstacles,
                         double k_max) {
  const auto& ep = *e.source;
  BlendInputs in;
  in.T = e.T;
  in.K = static_cast<int64_t>(e.u.size());
  in.dim = blend_input_dim(static_cast<int>(in.K), max_obstacles);
  in.x.reserve(in.T * in.dim);
  baselines::GoalPosterior gp(baselines::episode_goals(ep), baseline_beta);
  const auto path = baselines::episode_path(ep);
  gp.reset(path[0]);
  const double sx = ep.scene.start[0], sy = ep.scene.start[1];
  for (int64_t t = 0; t < in.T; ++t) {
    const auto lp = dist::cell_probabilities(beta.alpha[t], beta.beta[t], e.u);
    const auto& bp = t == 0 ? gp.posterior() : gp.update(path[t]);
    for (double p : lp) in.x.push_back(static_cast<float>(p)), in.lstm_p.push_back(p);
    in.x.push_back(static_cast<float>(beta.alpha[t] / k_max));
    in.x.push_back(static_cast<float>(beta.beta[t] / k_max));
    for (double p : bp) in.x.push_back(static_cast<float>(p)), in.base_p.push_back(p);
    for (double u : e.u) in.x.push_back(static_cast<float>(u));
    for (int m = 0; m < max_obstacles; ++m) {
      if (m < static_cast<int>(ep.scene.obstacles.size())) {
        const auto& o = ep.scene.obstacles[m];
        in.x.insert(in.x.end(), {static_cast<float>(o.x - sx), static_cast<float>(o.y - sy), o.radius, 1.f});
      } else {
        in.x.insert(in.x.end(), {0.f, 0.f, 0.f, 0.f});
      }
    }
    in.x.push_back(static_cast<float>(path[t].x - sx));
    in.x.push_back(static_cast<float>(path[t].y - sy));
  }
  return in;
}

BlendedTask::BlendedTask(const BlendedRunConfig& cfg, models::BlendedMlp model, std::vector<float> train_x,
                         std::vector<int64_t> train_y, std::vector<float> val_x, std::vector<int64_t> val_y, int64_t dim,
                         double baseline_beta, std::string lstm_run)
    : cfg_(cfg), model_(std::move(model)), train_x_(std::move(train_x)), val_x_(std::move(val_x)),
      train_y_(std::move(train_y)), val_y_(std::move(val_y)), dim_(dim), baseline_beta_(baseline_beta),
      lstm_run_(std::move(lstm_run)) {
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
}

BlendedRun load_blended_run(const std::string& run_dir) {
  BlendedRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, "blended_mlp", run.info, [&](torch::serialize::InputArchive& ar) {
    run.cfg = config::resolve<BlendedRunConfig>(YAML::Load(run.info.config_yaml));
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    c10::IValue v;
    extra.read("baseline_beta", v), run.baseline_beta = v.toDouble();
    extra.read("input_dim", v), run.dim = v.toInt();
    extra.read("lstm_run", v), run.lstm_run = v.toStringRef();
    const int64_t K = run.dim - 4 * run.cfg.blend.max_obstacles - 4;
    run.model = models::BlendedMlp(models::BlendedMlpOptions(run.dim, K / 3)
                                       .dense1(run.cfg.model.dense1)
                                       .dense2(run.cfg.model.dense2)
                                       .dropout(run.cfg.model.dropout));
    ar.read("model", model);
    run.model->load(model);
  });
  run.model->eval();
  return run;
}

std::vector<double> predict_blended(BlendedRun& run, const BlendInputs& in) {
  torch::NoGradGuard ng;
  const auto x = torch::from_blob(const_cast<float*>(in.x.data()), {in.T, in.dim});
  const auto p = torch::softmax(run.model->forward(x), 1).to(torch::kDouble).contiguous();
  return std::vector<double>(p.data_ptr<double>(), p.data_ptr<double>() + p.numel());
}

}  // namespace teleintent::train
