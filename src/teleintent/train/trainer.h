// The generic trainer every model reuses: Adam, a learning-rate schedule,
// early stopping on the validation loss, gradient clipping, per-epoch metrics
// (metrics.csv and the log), a progress bar, best and last checkpoints, a
// `device` key, --resume, and a NaN/Inf guard. Model specifics live in a
// TrainTask; stopping rules are callbacks that can ask to stop.
//
// Data-parallel training (train/parallel.h): with `parallel` set, every rank
// trains on its slice of each global batch (TrainTask::set_shard), gradients
// are averaged over ranks weighted by rows before clipping, the train and
// validation losses are summed over ranks, and only rank 0 logs and writes.
#pragma once
#include <torch/nn/module.h>
#include <torch/serialize.h>

#include <algorithm>
#include <functional>
#include <utility>
#include <memory>
#include <string>
#include <vector>

#include "teleintent/core/error.h"
#include "teleintent/train/checkpoint.h"

namespace teleintent::train {

class DataParallel;

struct TrainerConfig {
  int64_t epochs = 300;
  int64_t batch_size = 512;
  double lr = 1e-3;
  double weight_decay = 0.0;
  std::string schedule = "plateau";
  double lr_factor = 0.5;
  int64_t lr_patience = 8;
  double min_lr = 1e-5;
  int64_t patience = 25;
  double grad_clip = 1.0;
  std::string device = "auto";

  template <class V>
  void visit(V& v) {
    v("epochs", epochs, 1, 100000, "maximum epochs (thesis Table 4.2: 279 for the LSTM)");
    v("batch_size", batch_size, 1, 1 << 20, "batch size (thesis: 512)");
    v("lr", lr, 1e-7, 1.0, "Adam learning rate");
    v("weight_decay", weight_decay, 0.0, 1.0, "Adam weight decay");
    v.choice("schedule", schedule, {"none", "plateau", "cosine"},
             "learning-rate schedule: none, plateau (x lr_factor after lr_patience epochs without improvement), cosine");
    v("lr_factor", lr_factor, 0.01, 1.0, "plateau: factor per reduction");
    v("lr_patience", lr_patience, 1, 10000, "plateau: epochs without improvement before a reduction");
    v("min_lr", min_lr, 0.0, 1.0, "lower bound of the learning rate");
    v("patience", patience, 1, 100000, "early stopping: epochs without validation improvement");
    v("grad_clip", grad_clip, 0.0, 1e6, "clip the gradient norm to this (0 = off)");
    v.choice("device", device, {"auto", "cpu", "cuda"}, "auto = cuda when this libtorch has it, else cpu");
  }
};

struct EpochStats {
  int64_t epoch = 0, step = 0;
  double train_loss = 0, val_loss = 0, lr = 0, seconds = 0;
  bool improved = false;
  double train_seconds = 0;  // the training steps alone (no validation, no checkpoint)
  double comm_seconds = 0;   // inside all-reduces during the epoch (data-parallel)
  double rows = 0;           // training rows (windows, target steps) over all ranks
};

// A training-loop callback; return true from a hook to ask the trainer to stop.
class Callback {
 public:
  virtual ~Callback() = default;
  virtual bool on_epoch_end(const EpochStats&, const TrainState&) { return false; }
};

class EarlyStopping : public Callback {
 public:
  explicit EarlyStopping(int64_t patience) : patience_(patience) {}
  bool on_epoch_end(const EpochStats&, const TrainState& s) override { return s.since_best >= patience_; }

 private:
  int64_t patience_;
};

// Raised by the NaN guard: the message names the epoch and the step.
class TrainingError : public Error {
 public:
  explicit TrainingError(const std::string& what) : Error(what, 6) {}
};

// The mean loss of one batch and the number of rows (or target steps) it
// averages; an undefined loss with weight 0 is an empty shard.
struct BatchLoss {
  torch::Tensor loss;
  double weight = 0;
};
// A sum of per-row losses and its row count (a mean is sum / weight).
struct LossTotal {
  double sum = 0, weight = 0;
};

// Everything model-specific.
class TrainTask {
 public:
  virtual ~TrainTask() = default;
  virtual torch::nn::Module& module() = 0;
  // Global batches per epoch (the same on every rank).
  virtual int64_t batches_per_epoch() const = 0;
  // Prepares the epoch's batches (shuffle seeded by (seed, epoch), identical
  // on every rank; a loader thread prepares the next batch while the model
  // trains). Each batch holds this rank's slice of the global batch.
  virtual void start_epoch(int64_t epoch) = 0;
  // Forward pass of the next batch: its mean loss (with autograd).
  virtual BatchLoss next_loss() = 0;
  // Validation loss over this rank's slice of the validation rows (module in
  // eval mode, no grad).
  virtual LossTotal validation_total() = 0;
  // Rank `rank` of `world` takes rows shard_range(n, rank, world) of every
  // global batch and of the validation set.
  void set_shard(int rank, int world) { rank_ = rank, world_ = world; }
  virtual void to(torch::Device device) = 0;
  virtual void save_extra(torch::serialize::OutputArchive&) const {}
  virtual void load_extra(torch::serialize::InputArchive&) {}

 protected:
  // This rank's rows [first, second) of `n` (train/parallel.h shard_range).
  std::pair<int64_t, int64_t> shard(int64_t n) const { return {n * rank_ / world_, n * (rank_ + 1) / world_}; }
  // Positions [first, second) of the epoch order this rank takes from global
  // batch b, for batches of `bs` over `n` rows.
  std::pair<int64_t, int64_t> batch_slice(int64_t b, int64_t n, int64_t bs) const {
    const int64_t begin = b * bs;
    const auto [lo, hi] = shard(std::min(bs, n - begin));
    return {begin + lo, begin + hi};
  }
  int rank_ = 0, world_ = 1;
};

struct TrainSummary {
  TrainState state;
  int64_t epochs_run = 0;
  double seconds = 0;
  double comm_seconds = 0;  // inside all-reduces (data-parallel runs)
  bool stopped_early = false;
  std::string best_checkpoint, last_checkpoint;
};

torch::Device resolve_device(const std::string& name);

// Loss total over rows [first, end) evaluated in batches of `bs`:
// batch_mean(begin, count) returns the mean loss of rows [begin, begin + count).
LossTotal batched_loss_total(int64_t first, int64_t end, int64_t bs,
                             const std::function<double(int64_t, int64_t)>& batch_mean);

class Trainer {
 public:
  Trainer(TrainerConfig cfg, TrainTask& task, std::string run_dir, std::string config_yaml, std::string kind);
  void add_callback(std::shared_ptr<Callback> cb) { callbacks_.push_back(std::move(cb)); }
  TrainSummary fit(bool resume, bool progress = true);

  // Data-parallel group (null: one process). `seed` seeds each rank's torch
  // generator per epoch (dropout differs across ranks, reproducibly on resume).
  void set_parallel(std::shared_ptr<DataParallel> p, uint64_t seed);
  bool is_main() const;

 private:
  void write_checkpoint(const std::string& path, const TrainState& s, torch::optim::Optimizer& opt);
  void read_checkpoint(const std::string& path, TrainState& s, torch::optim::Optimizer& opt);
  void write_metrics();

  TrainerConfig cfg_;
  TrainTask& task_;
  std::string run_dir_, config_yaml_, kind_;
  std::vector<std::shared_ptr<Callback>> callbacks_;
  std::vector<EpochStats> history_;
  std::shared_ptr<DataParallel> parallel_;
  uint64_t seed_ = 0;
};

// Reads the model-independent part of a checkpoint (for eval and inspection).
struct CheckpointInfo {
  std::string kind, config_yaml;
  TrainState state;
  int64_t epochs_run = 0;  // from RUN/last.pt when present (the best checkpoint's epoch otherwise)
};
CheckpointInfo read_checkpoint_info(torch::serialize::InputArchive& ar);
// Loads RUN/best.pt (falling back to best.prev.pt), checks that it holds a
// `kind` model and hands the archive and its info to `read`; fills epochs_run.
// Returns the checkpoint file used.
std::string load_run_checkpoint(const std::string& run_dir, const std::string& kind, CheckpointInfo& info,
                                const std::function<void(torch::serialize::InputArchive&)>& read);

// Epochs completed by the run in `run_dir` (its last checkpoint), or `fallback`.
int64_t epochs_completed(const std::string& run_dir, int64_t fallback);

}  // namespace teleintent::train
