#include "teleintent/train/trainer.h"

#include <ATen/CPUGeneratorImpl.h>
#include <spdlog/spdlog.h>
#include <torch/cuda.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>

#include <chrono>
#include <cmath>
#include <cstdlib>

#include "teleintent/core/progress.h"
#include "teleintent/core/rng.h"
#include "teleintent/train/parallel.h"

namespace teleintent::train {

torch::Device resolve_device(const std::string& name) {
  if (name == "cpu") return torch::kCPU;
  if (name == "cuda") {
    if (!torch::cuda::is_available())
      throw ConfigError("config key 'train.device': expected a device this libtorch supports, got 'cuda' (no CUDA)");
    return torch::kCUDA;
  }
  return torch::cuda::is_available() ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);
}

void Trainer::set_parallel(std::shared_ptr<DataParallel> p, uint64_t seed) {
  parallel_ = std::move(p);
  seed_ = seed;
  if (parallel_) task_.set_shard(parallel_->rank(), parallel_->world());
}

bool Trainer::is_main() const { return !parallel_ || parallel_->is_main(); }

Trainer::Trainer(TrainerConfig cfg, TrainTask& task, std::string run_dir, std::string config_yaml, std::string kind)
    : cfg_(std::move(cfg)), task_(task), run_dir_(std::move(run_dir)), config_yaml_(std::move(config_yaml)),
      kind_(std::move(kind)) {
  add_callback(std::make_shared<NanGuard>());
  add_callback(std::make_shared<LrSchedule>());
  // the epoch's metrics row before its checkpoint: a run killed between the two resumes with every row
  // of the epochs its checkpoint covers (the other way round it lost the last one)
  add_callback(std::make_shared<MetricsLog>());
  add_callback(std::make_shared<Checkpointing>());
  add_callback(std::make_shared<EarlyStopping>(cfg_.patience));
}

namespace {
void set_lr(torch::optim::Optimizer& opt, double lr) {
  for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
}
int64_t env_int(const char* name, int64_t fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoll(v) : fallback;
}
}  // namespace

void Trainer::write_checkpoint(const std::string& path, const TrainState& s, torch::optim::Optimizer& opt) {
  save_checkpoint(path, [&](torch::serialize::OutputArchive& ar) {
    write_model_identity(ar, kind_, config_yaml_, task_.module());
    // The sampler is a pure function of (seed, epoch) (the seed is in the
    // config); checkpoints fall on epoch boundaries, so its state is the next epoch.
    ar.write("sampler_next_epoch", c10::IValue(s.epoch + 1));
    write_train_state(ar, s);
    {
      auto gen = at::detail::getDefaultCPUGenerator();
      std::lock_guard<std::mutex> lock(gen.mutex());
      ar.write("torch_rng", gen.get_state());
    }
    torch::serialize::OutputArchive model, optim, extra;
    task_.module().save(model);
    opt.save(optim);
    task_.save_extra(extra);
    ar.write("model", model);
    ar.write("optimizer", optim);
    ar.write("task", extra);
  });
}

void Trainer::read_checkpoint(const std::string& path, TrainState& s, torch::optim::Optimizer& opt) {
  CheckpointInfo info;
  const std::string used = load_checkpoint(path, [&](torch::serialize::InputArchive& ar) {
    info = read_checkpoint_info(ar);
    // another run's checkpoint: refused below, not taken as damage (no .prev.pt fallback)
    const bool same_net = info.signature.empty() || info.signature == module_signature(task_.module());
    if (info.config_hash != config_hash(config_yaml_) || info.kind != kind_ || !same_net) return;
    TrainState tmp;
    read_train_state(ar, tmp);
    torch::Tensor rng;
    ar.read("torch_rng", rng);
    torch::serialize::InputArchive model, optim, extra;
    ar.read("model", model);
    ar.read("optimizer", optim);
    ar.read("task", extra);
    runs::load_module_checked(task_.module(), model);
    opt.load(optim);
    task_.load_extra(extra);
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(rng);
    s = tmp;
  });
  if (info.kind != kind_ || info.config_hash != config_hash(config_yaml_))
    throw ConfigError(used + ": a checkpoint of another run (a '" + info.kind + "' model, config hash " + info.config_hash +
                      "; this run trains a '" + kind_ + "' model, config.yaml hash " + config_hash(config_yaml_) +
                      "): it cannot be resumed here");
  if (!info.signature.empty() && info.signature != module_signature(task_.module()))
    throw DataError(used + ": the checkpoint's architecture (" + info.signature.substr(0, 120) +
                    "...) is not the one this config builds (" + module_signature(task_.module()).substr(0, 120) + "...)");
  spdlog::info("resumed from {} (epoch {}, step {})", used, s.epoch, s.step);
}

bool Trainer::fire_fit_begin(FitContext& c, bool resumed) {
  bool finished = false;
  for (auto& cb : callbacks_) finished |= cb->on_fit_begin(c, resumed);
  return finished;
}

bool Trainer::fire_epoch_end(FitContext& c, const EpochStats& st) {
  bool stop = false;
  for (auto& cb : callbacks_) stop |= cb->on_epoch_end(c, st);
  return stop;
}

// The epoch's optimiser steps: forward, the NaN guard's checks (over all
// ranks), backward, gradient averaging (data-parallel), clipping, step.
Trainer::EpochLoss Trainer::train_epoch(FitContext& c, int64_t epoch, torch::optim::Optimizer& opt,
                                        std::vector<torch::Tensor>& params, bool show_progress) {
  auto& s = c.state;
  task_.module().train();
  task_.start_epoch(epoch);
  const int64_t nb = task_.batches_per_epoch();
  EpochLoss el;
  Progress bar("epoch " + std::to_string(epoch) + "/" + std::to_string(cfg_.epochs), nb,
               show_progress && is_main() ? stderr : nullptr);
  for (int64_t b = 0; b < nb; ++b) {
    maybe_kill("step", s.step + 1);
    BatchLoss bl = task_.next_loss();
    opt.zero_grad();
    double lv = 0;
    bool bad = false;
    if (bl.loss.defined()) {
      if (s.step + 1 == nan_step_) bl.loss = bl.loss * std::nan("");
      lv = bl.loss.item<double>();
      bad = !std::isfinite(lv);
      if (!bad) bl.loss.backward();
    }
    if (parallel_) {
      // Ranks without rows (or with a bad loss) send zeros with weight 0,
      // so every rank runs the same collectives and stops together.
      std::vector<torch::Tensor> grads;
      for (auto& p : params) {
        if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
        grads.push_back(p.grad());
      }
      bool any_bad = false;
      parallel_->average_gradients(grads, bad || !bl.loss.defined() ? 0.0 : bl.weight, bad, any_bad);
      bad = any_bad;
    }
    for (auto& cb : callbacks_) cb->on_batch_loss(c, epoch, lv, !bad);
    const double gnorm = torch::nn::utils::clip_grad_norm_(
        params, cfg_.grad_clip > 0 ? cfg_.grad_clip : std::numeric_limits<double>::infinity());
    for (auto& cb : callbacks_) cb->on_grad_norm(c, epoch, gnorm);
    opt.step();
    ++s.step;
    el.sum += lv * bl.weight;
    el.rows += bl.weight;
    bar.add(1);
  }
  return el;
}

// Validation loss (summed over ranks) and the best-epoch bookkeeping.
EpochStats Trainer::validate(FitContext& c, int64_t epoch, EpochLoss loss, double comm_e0) {
  auto& s = c.state;
  EpochStats st;
  st.epoch = epoch;
  st.step = s.step;
  task_.module().eval();
  LossTotal val = task_.validation_total();
  if (parallel_) {
    const auto r = parallel_->sum({loss.sum, loss.rows, val.sum, val.weight});
    loss.sum = r[0], loss.rows = r[1], val.sum = r[2], val.weight = r[3];
  }
  st.train_loss = loss.rows > 0 ? loss.sum / loss.rows : NAN;
  st.rows = loss.rows;
  if (parallel_) st.comm_seconds = parallel_->stats().allreduce_seconds - comm_e0;
  st.val_loss = val.weight > 0 ? val.sum / val.weight : NAN;
  st.lr = s.lr;
  st.improved = st.val_loss < s.best_val;
  s.epoch = epoch;
  if (st.improved) {
    s.best_val = st.val_loss;
    s.best_epoch = epoch;
    s.best_train_loss = st.train_loss;
    s.since_best = 0;
  } else {
    ++s.since_best;
  }
  return st;
}

TrainSummary Trainer::fit(bool resume, bool show_progress) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  task_.to(resolve_device(cfg_.device));
  auto params = task_.module().parameters();
  torch::optim::Adam opt(params, torch::optim::AdamOptions(cfg_.lr).weight_decay(cfg_.weight_decay));
  TrainState s;
  s.lr = cfg_.lr;
  FitContext c{cfg_, s, run_dir_, is_main(), parallel_ != nullptr, {}, {}};
  c.set_lr = [&](double lr) { s.lr = lr, set_lr(opt, lr); };
  c.write_checkpoint = [&](const std::string& path) { write_checkpoint(path, s, opt); };
  if (resume) {
    read_checkpoint(c.last_checkpoint(), s, opt);
    set_lr(opt, s.lr);
  }
  // Every rank starts from rank 0's weights (a resumed run loads the same
  // checkpoint everywhere; broadcasting anyway costs one call).
  if (parallel_) parallel_->broadcast_module(task_.module());
  const double comm0 = parallel_ ? parallel_->stats().allreduce_seconds : 0.0;
  nan_step_ = env_int("TELEINTENT_TEST_NAN_STEP", -1);
  TrainSummary sum;
  const bool finished = fire_fit_begin(c, resume);
  if (resume && (finished || s.epoch >= cfg_.epochs)) {
    spdlog::info("run already finished at epoch {} (best epoch {}); nothing to resume", s.epoch, s.best_epoch);
    sum.stopped_early = finished;
  }
  for (int64_t epoch = s.epoch + 1; !finished && epoch <= cfg_.epochs; ++epoch) {
    const auto e0 = clock::now();
    const double comm_e0 = parallel_ ? parallel_->stats().allreduce_seconds : 0.0;
    for (auto& cb : callbacks_) cb->on_epoch_begin(c, epoch);
    if (parallel_) {
      // Per (seed, rank, epoch): dropout masks differ across ranks and a
      // resumed run draws the same ones.
      Rng r(seed_, 0xDD900000ull + static_cast<uint64_t>(parallel_->rank()) * 1000003ull + static_cast<uint64_t>(epoch));
      torch::manual_seed(r.next_u64());
    }
    const EpochLoss el = train_epoch(c, epoch, opt, params, show_progress);
    const double train_seconds = std::chrono::duration<double>(clock::now() - e0).count();
    EpochStats st = validate(c, epoch, el, comm_e0);
    st.train_seconds = train_seconds;
    st.seconds = std::chrono::duration<double>(clock::now() - e0).count();
    ++sum.epochs_run;
    if (fire_epoch_end(c, st)) {
      sum.stopped_early = true;
      spdlog::info("early stopping after epoch {} (best epoch {}, val {:.6f})", epoch, s.best_epoch, s.best_val);
      break;
    }
  }
  // Rank 0 has written its checkpoints before any rank reads them.
  if (parallel_) parallel_->barrier();
  sum.state = s;
  sum.seconds = std::chrono::duration<double>(clock::now() - t0).count();
  sum.comm_seconds = parallel_ ? parallel_->stats().allreduce_seconds - comm0 : 0.0;
  sum.best_checkpoint = c.best_checkpoint();
  sum.last_checkpoint = c.last_checkpoint();
  return sum;
}

}  // namespace teleintent::train
