// The generic trainer every model reuses: Adam, a learning-rate schedule,
// early stopping on the validation loss, gradient clipping, per-epoch metrics
// (metrics.csv and the log), a progress bar, best and last checkpoints, a
// `device` key, --resume, and a NaN/Inf guard. Model specifics live in a
// TrainTask; everything beyond the optimiser step is a callback
// (train/callbacks.h), and a callback can ask to stop.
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
#include "teleintent/train/callbacks.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/loss_total.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::train {

// train/ builds on runs/: the run configs, data pipelines and checkpoint
// format it writes are declared there, and read back there by eval/ and runtime/.
using namespace teleintent::runs;

class DataParallel;

// The mean loss of one batch and the number of rows (or target steps) it
// averages; an undefined loss with weight 0 is an empty shard.
struct BatchLoss {
  torch::Tensor loss;
  double weight = 0;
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

class Trainer {
 public:
  // Registers the default callbacks (callbacks.h): NanGuard, LrSchedule,
  // Checkpointing, MetricsLog, EarlyStopping(cfg.patience).
  Trainer(TrainerConfig cfg, TrainTask& task, std::string run_dir, std::string config_yaml, std::string kind);
  void add_callback(std::shared_ptr<Callback> cb) { callbacks_.push_back(std::move(cb)); }
  TrainSummary fit(bool resume, bool progress = true);

  // Data-parallel group (null: one process). `seed` seeds each rank's torch
  // generator per epoch (dropout differs across ranks, reproducibly on resume).
  void set_parallel(std::shared_ptr<DataParallel> p, uint64_t seed);
  bool is_main() const;

 private:
  struct EpochLoss {
    double sum = 0, rows = 0;
  };
  EpochLoss train_epoch(FitContext& c, int64_t epoch, torch::optim::Optimizer& opt,
                        std::vector<torch::Tensor>& params, bool show_progress);
  EpochStats validate(FitContext& c, int64_t epoch, EpochLoss loss, double comm_e0);
  void write_checkpoint(const std::string& path, const TrainState& s, torch::optim::Optimizer& opt);
  void read_checkpoint(const std::string& path, TrainState& s, torch::optim::Optimizer& opt);
  bool fire_fit_begin(FitContext& c, bool resumed);
  bool fire_epoch_end(FitContext& c, const EpochStats& st);

  TrainerConfig cfg_;
  TrainTask& task_;
  std::string run_dir_, config_yaml_, kind_;
  std::vector<std::shared_ptr<Callback>> callbacks_;
  std::shared_ptr<DataParallel> parallel_;
  uint64_t seed_ = 0;
  int64_t nan_step_ = -1;  // test hook TELEINTENT_TEST_NAN_STEP: that step's loss becomes NaN
};

}  // namespace teleintent::train
