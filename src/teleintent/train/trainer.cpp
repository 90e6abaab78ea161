#include "teleintent/train/trainer.h"

#include <ATen/CPUGeneratorImpl.h>
#include <spdlog/spdlog.h>
#include <torch/cuda.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleintent/core/progress.h"

namespace fs = std::filesystem;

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

double batched_mean_loss(int64_t n, int64_t bs, const std::function<double(int64_t, int64_t)>& batch_mean) {
  double sum = 0;
  for (int64_t s = 0; s < n; s += bs) {
    const int64_t m = std::min(bs, n - s);
    sum += batch_mean(s, m) * m;
  }
  return n ? sum / n : NAN;
}

Trainer::Trainer(TrainerConfig cfg, TrainTask& task, std::string run_dir, std::string config_yaml, std::string kind)
    : cfg_(std::move(cfg)), task_(task), run_dir_(std::move(run_dir)), config_yaml_(std::move(config_yaml)),
      kind_(std::move(kind)) {
  add_callback(std::make_shared<EarlyStopping>(cfg_.patience));
}

namespace {
void set_lr(torch::optim::Optimizer& opt, double lr) {
  for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
}
void write_state(torch::serialize::OutputArchive& ar, const TrainState& s) {
  ar.write("epoch", c10::IValue(s.epoch));
  ar.write("step", c10::IValue(s.step));
  ar.write("best_val", c10::IValue(s.best_val));
  ar.write("best_epoch", c10::IValue(s.best_epoch));
  ar.write("since_best", c10::IValue(s.since_best));
  ar.write("since_lr_drop", c10::IValue(s.since_lr_drop));
  ar.write("lr", c10::IValue(s.lr));
  ar.write("best_train_loss", c10::IValue(s.best_train_loss));
}
void read_state(torch::serialize::InputArchive& ar, TrainState& s) {
  c10::IValue v;
  ar.read("epoch", v), s.epoch = v.toInt();
  ar.read("step", v), s.step = v.toInt();
  ar.read("best_val", v), s.best_val = v.toDouble();
  ar.read("best_epoch", v), s.best_epoch = v.toInt();
  ar.read("since_best", v), s.since_best = v.toInt();
  ar.read("since_lr_drop", v), s.since_lr_drop = v.toInt();
  ar.read("lr", v), s.lr = v.toDouble();
  ar.read("best_train_loss", v), s.best_train_loss = v.toDouble();
}
int64_t env_int(const char* name, int64_t fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoll(v) : fallback;
}
}  // namespace

CheckpointInfo read_checkpoint_info(torch::serialize::InputArchive& ar) {
  CheckpointInfo info;
  c10::IValue v;
  ar.read("kind", v), info.kind = v.toStringRef();
  ar.read("config", v), info.config_yaml = v.toStringRef();
  read_state(ar, info.state);
  return info;
}

int64_t epochs_completed(const std::string& run_dir, int64_t fallback) {
  int64_t e = fallback;
  try {
    load_checkpoint(run_dir + "/last.pt", [&](torch::serialize::InputArchive& ar) { e = read_checkpoint_info(ar).state.epoch; });
  } catch (const Error&) {
  }
  return e;
}

std::string load_run_checkpoint(const std::string& run_dir, const std::string& kind, CheckpointInfo& info,
                                const std::function<void(torch::serialize::InputArchive&)>& read) {
  const std::string used = load_checkpoint(run_dir + "/best.pt", [&](torch::serialize::InputArchive& ar) {
    info = read_checkpoint_info(ar);
    if (info.kind != kind)
      throw DataError(run_dir + ": checkpoint holds a '" + info.kind + "' model, expected " + kind);
    read(ar);
  });
  info.epochs_run = epochs_completed(run_dir, info.state.epoch);
  return used;
}

void Trainer::write_checkpoint(const std::string& path, const TrainState& s, torch::optim::Optimizer& opt) {
  save_checkpoint(path, [&](torch::serialize::OutputArchive& ar) {
    ar.write("kind", c10::IValue(kind_));
    ar.write("config", c10::IValue(config_yaml_));
    // The sampler is a pure function of (seed, epoch) (the seed is in the
    // config); checkpoints fall on epoch boundaries, so its state is the next epoch.
    ar.write("sampler_next_epoch", c10::IValue(s.epoch + 1));
    write_state(ar, s);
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
  const std::string used = load_checkpoint(path, [&](torch::serialize::InputArchive& ar) {
    TrainState tmp;
    read_state(ar, tmp);
    torch::Tensor rng;
    ar.read("torch_rng", rng);
    torch::serialize::InputArchive model, optim, extra;
    ar.read("model", model);
    ar.read("optimizer", optim);
    ar.read("task", extra);
    task_.module().load(model);
    opt.load(optim);
    task_.load_extra(extra);
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(rng);
    s = tmp;
  });
  spdlog::info("resumed from {} (epoch {}, step {})", used, s.epoch, s.step);
}

void Trainer::write_metrics() {
  if (!is_main) return;
  std::ostringstream o;
  o << "epoch,step,train_loss,val_loss,lr,seconds,improved\n";
  o.precision(10);
  for (const auto& h : history_)
    o << h.epoch << ',' << h.step << ',' << h.train_loss << ',' << h.val_loss << ',' << h.lr << ',' << h.seconds << ','
      << int(h.improved) << '\n';
  write_file_atomic(run_dir_ + "/metrics.csv", o.str());
}

TrainSummary Trainer::fit(bool resume, bool show_progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const torch::Device device = resolve_device(cfg_.device);
  task_.to(device);
  auto params = task_.module().parameters();
  torch::optim::Adam opt(params, torch::optim::AdamOptions(cfg_.lr).weight_decay(cfg_.weight_decay));
  TrainState s;
  s.lr = cfg_.lr;
  const std::string last = run_dir_ + "/last.pt", best = run_dir_ + "/best.pt";
  if (resume) {
    read_checkpoint(last, s, opt);
    set_lr(opt, s.lr);
    // keep the metric rows of the epochs the checkpoint covers
    std::ifstream in(run_dir_ + "/metrics.csv");
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      EpochStats e;
      char c;
      std::istringstream ls(line);
      int improved = 0;
      ls >> e.epoch >> c >> e.step >> c >> e.train_loss >> c >> e.val_loss >> c >> e.lr >> c >> e.seconds >> c >> improved;
      e.improved = improved;
      if (e.epoch >= 1 && e.epoch <= s.epoch) history_.push_back(e);
    }
  }
  const int64_t nan_step = env_int("TELEINTENT_TEST_NAN_STEP", -1);  // test hook
  TrainSummary sum;
  if (resume && (s.since_best >= cfg_.patience || s.epoch >= cfg_.epochs)) {
    spdlog::info("run already finished at epoch {} (best epoch {}); nothing to resume", s.epoch, s.best_epoch);
    sum.stopped_early = s.since_best >= cfg_.patience;
  }
  for (int64_t epoch = s.epoch + 1; epoch <= cfg_.epochs; ++epoch) {
    const auto e0 = std::chrono::steady_clock::now();
    if (cfg_.schedule == "cosine") {
      s.lr = cfg_.min_lr + (cfg_.lr - cfg_.min_lr) * 0.5 * (1 + std::cos(M_PI * (epoch - 1) / cfg_.epochs));
      set_lr(opt, s.lr);
    }
    task_.module().train();
    task_.start_epoch(epoch);
    const int64_t nb = task_.batches_per_epoch();
    double loss_sum = 0;
    int64_t rows = 0;
    {
      Progress bar("epoch " + std::to_string(epoch) + "/" + std::to_string(cfg_.epochs), nb,
                   show_progress && is_main ? stderr : nullptr);
      for (int64_t b = 0; b < nb; ++b) {
        maybe_kill("step", s.step + 1);
        torch::Tensor loss = task_.next_loss();
        if (s.step + 1 == nan_step) loss = loss * std::nan("");
        const double lv = loss.item<double>();
        if (!std::isfinite(lv))
          throw TrainingError("non-finite loss (" + std::to_string(lv) + ") at epoch " + std::to_string(epoch) +
                              ", step " + std::to_string(s.step + 1) + "; training stopped, the last good checkpoint is " +
                              (fs::exists(last) ? last + " (epoch " + std::to_string(s.epoch) + ")" : std::string("none")));
        opt.zero_grad();
        loss.backward();
        if (gradient_hook) {
          std::vector<torch::Tensor> grads;
          for (auto& p : params)
            if (p.grad().defined()) grads.push_back(p.grad());
          gradient_hook(grads);
        }
        const double gnorm = torch::nn::utils::clip_grad_norm_(
            params, cfg_.grad_clip > 0 ? cfg_.grad_clip : std::numeric_limits<double>::infinity());
        if (!std::isfinite(gnorm))
          throw TrainingError("non-finite gradient at epoch " + std::to_string(epoch) + ", step " +
                              std::to_string(s.step + 1) + "; training stopped, the last good checkpoint is " +
                              (fs::exists(last) ? last : std::string("none")));
        opt.step();
        ++s.step;
        const int64_t n = task_.batch_rows(b);
        loss_sum += lv * n;
        rows += n;
        bar.add(1);
      }
    }
    EpochStats st;
    st.epoch = epoch;
    st.step = s.step;
    st.train_loss = rows ? loss_sum / rows : NAN;
    task_.module().eval();
    st.val_loss = task_.validation_loss();
    if (reduce_hook) st.val_loss = reduce_hook(st.val_loss);
    if (!std::isfinite(st.val_loss))
      throw TrainingError("non-finite validation loss at epoch " + std::to_string(epoch) + "; the last good checkpoint is " + last);
    st.lr = s.lr;
    st.improved = st.val_loss < s.best_val;
    s.epoch = epoch;
    if (st.improved) {
      s.best_val = st.val_loss;
      s.best_epoch = epoch;
      s.best_train_loss = st.train_loss;
      s.since_best = 0;
      s.since_lr_drop = 0;
    } else {
      ++s.since_best;
      if (cfg_.schedule == "plateau" && ++s.since_lr_drop >= cfg_.lr_patience) {
        s.lr = std::max(cfg_.min_lr, s.lr * cfg_.lr_factor);
        set_lr(opt, s.lr);
        s.since_lr_drop = 0;
      }
    }
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - e0).count();
    history_.push_back(st);
    if (is_main) {
      if (st.improved) write_checkpoint(best, s, opt);
      write_checkpoint(last, s, opt);
      write_metrics();
      spdlog::info("epoch {:4d} step {:7d}  train {:.6f}  val {:.6f}{}  lr {:.2e}  {:.1f}s", epoch, s.step,
                   st.train_loss, st.val_loss, st.improved ? " *" : "  ", s.lr, st.seconds);
    }
    ++sum.epochs_run;
    bool stop = false;
    for (auto& cb : callbacks_) stop |= cb->on_epoch_end(st, s);
    if (stop) {
      sum.stopped_early = true;
      spdlog::info("early stopping after epoch {} (best epoch {}, val {:.6f})", epoch, s.best_epoch, s.best_val);
      break;
    }
  }
  sum.state = s;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sum.best_checkpoint = best;
  sum.last_checkpoint = last;
  return sum;
}

}  // namespace teleintent::train
