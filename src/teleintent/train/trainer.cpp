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
#include "teleintent/core/rng.h"
#include "teleintent/train/parallel.h"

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

LossTotal batched_loss_total(int64_t first, int64_t end, int64_t bs,
                             const std::function<double(int64_t, int64_t)>& batch_mean) {
  LossTotal t;
  for (int64_t s = first; s < end; s += bs) {
    const int64_t m = std::min(bs, end - s);
    t.sum += batch_mean(s, m) * m;
    t.weight += m;
  }
  return t;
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
  if (!is_main()) return;
  std::ostringstream o;
  o << "epoch,step,train_loss,val_loss,lr,seconds,improved,train_seconds,comm_seconds,rows\n";
  o.precision(10);
  for (const auto& h : history_)
    o << h.epoch << ',' << h.step << ',' << h.train_loss << ',' << h.val_loss << ',' << h.lr << ',' << h.seconds << ','
      << int(h.improved) << ',' << h.train_seconds << ',' << h.comm_seconds << ',' << h.rows << '\n';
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
      if (ls >> c) ls >> e.train_seconds >> c >> e.comm_seconds >> c >> e.rows;
      if (e.epoch >= 1 && e.epoch <= s.epoch) history_.push_back(e);
    }
  }
  // Every rank starts from rank 0's weights (a resumed run loads the same
  // checkpoint everywhere; broadcasting anyway costs one call).
  if (parallel_) parallel_->broadcast_module(task_.module());
  const double comm0 = parallel_ ? parallel_->stats().allreduce_seconds : 0.0;
  const int64_t nan_step = env_int("TELEINTENT_TEST_NAN_STEP", -1);  // test hook
  TrainSummary sum;
  if (resume && (s.since_best >= cfg_.patience || s.epoch >= cfg_.epochs)) {
    spdlog::info("run already finished at epoch {} (best epoch {}); nothing to resume", s.epoch, s.best_epoch);
    sum.stopped_early = s.since_best >= cfg_.patience;
  }
  auto last_good = [&] {
    return fs::exists(last) ? last + " (epoch " + std::to_string(s.epoch) + ")" : std::string("none");
  };
  for (int64_t epoch = s.epoch + 1; epoch <= cfg_.epochs; ++epoch) {
    const auto e0 = std::chrono::steady_clock::now();
    const double comm_e0 = parallel_ ? parallel_->stats().allreduce_seconds : 0.0;
    if (cfg_.schedule == "cosine") {
      s.lr = cfg_.min_lr + (cfg_.lr - cfg_.min_lr) * 0.5 * (1 + std::cos(M_PI * (epoch - 1) / cfg_.epochs));
      set_lr(opt, s.lr);
    }
    if (parallel_) {
      // Per (seed, rank, epoch): dropout masks differ across ranks and a
      // resumed run draws the same ones.
      Rng r(seed_, 0xDD900000ull + static_cast<uint64_t>(parallel_->rank()) * 1000003ull + static_cast<uint64_t>(epoch));
      torch::manual_seed(r.next_u64());
    }
    task_.module().train();
    task_.start_epoch(epoch);
    const int64_t nb = task_.batches_per_epoch();
    double loss_sum = 0, rows = 0;
    {
      Progress bar("epoch " + std::to_string(epoch) + "/" + std::to_string(cfg_.epochs), nb,
                   show_progress && is_main() ? stderr : nullptr);
      for (int64_t b = 0; b < nb; ++b) {
        maybe_kill("step", s.step + 1);
        BatchLoss bl = task_.next_loss();
        opt.zero_grad();
        double lv = 0;
        bool bad = false;
        if (bl.loss.defined()) {
          if (s.step + 1 == nan_step) bl.loss = bl.loss * std::nan("");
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
        if (bad)
          throw TrainingError("non-finite loss" + (parallel_ ? std::string(" on a rank") : " (" + std::to_string(lv) + ")") +
                              " at epoch " + std::to_string(epoch) + ", step " + std::to_string(s.step + 1) +
                              "; training stopped, the last good checkpoint is " + last_good());
        const double gnorm = torch::nn::utils::clip_grad_norm_(
            params, cfg_.grad_clip > 0 ? cfg_.grad_clip : std::numeric_limits<double>::infinity());
        if (!std::isfinite(gnorm))
          throw TrainingError("non-finite gradient at epoch " + std::to_string(epoch) + ", step " +
                              std::to_string(s.step + 1) + "; training stopped, the last good checkpoint is " +
                              (fs::exists(last) ? last : std::string("none")));
        opt.step();
        ++s.step;
        loss_sum += lv * bl.weight;
        rows += bl.weight;
        bar.add(1);
      }
    }
    EpochStats st;
    st.epoch = epoch;
    st.step = s.step;
    st.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - e0).count();
    task_.module().eval();
    LossTotal val = task_.validation_total();
    if (parallel_) {
      const auto r = parallel_->sum({loss_sum, rows, val.sum, val.weight});
      loss_sum = r[0], rows = r[1], val.sum = r[2], val.weight = r[3];
    }
    st.train_loss = rows > 0 ? loss_sum / rows : NAN;
    st.rows = rows;
    if (parallel_) st.comm_seconds = parallel_->stats().allreduce_seconds - comm_e0;
    st.val_loss = val.weight > 0 ? val.sum / val.weight : NAN;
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
    if (is_main()) {
      if (st.improved) write_checkpoint(best, s, opt);
      write_checkpoint(last, s, opt);
      write_metrics();
      std::string comm;
      if (parallel_) comm = fmt::format("  all-reduce {:.2f}s", st.comm_seconds);
      spdlog::info("epoch {:4d} step {:7d}  train {:.6f}  val {:.6f}{}  lr {:.2e}  {:.1f}s{}", epoch, s.step,
                   st.train_loss, st.val_loss, st.improved ? " *" : "  ", s.lr, st.seconds, comm);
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
  // Rank 0 has written its checkpoints before any rank reads them.
  if (parallel_) parallel_->barrier();
  sum.state = s;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sum.comm_seconds = parallel_ ? parallel_->stats().allreduce_seconds - comm0 : 0.0;
  sum.best_checkpoint = best;
  sum.last_checkpoint = last;
  return sum;
}

}  // namespace teleintent::train
