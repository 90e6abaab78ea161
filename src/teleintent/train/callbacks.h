// The trainer's callbacks (in the style of ensmallen's): each behaviour of the
// training loop beyond the optimiser step is one of them. Trainer registers
// the defaults in this order: NanGuard, LrSchedule, Checkpointing, MetricsLog,
// EarlyStopping; add_callback appends more. A hook returns true to ask the
// trainer to stop; an error (TrainingError) stops training at once.
#pragma once
#include <torch/optim/optimizer.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "teleintent/core/error.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::train {

struct EpochStats {
  int64_t epoch = 0, step = 0;
  double train_loss = 0, val_loss = 0, lr = 0, seconds = 0;
  bool improved = false;
  double train_seconds = 0;  // the training steps alone (no validation, no checkpoint)
  double comm_seconds = 0;   // inside all-reduces during the epoch (data-parallel)
  double rows = 0;           // training rows (windows, target steps) over all ranks
};

// Raised by the NaN guard: the message names the epoch and the step.
class TrainingError : public Error {
 public:
  explicit TrainingError(const std::string& what) : Error(what, 6) {}
};

// What the callbacks see of a fit and may change.
struct FitContext {
  const runs::TrainerConfig& cfg;
  runs::TrainState& state;
  std::string run_dir;
  bool main = true;      // rank 0 (or alone): the rank that writes files and logs
  bool parallel = false;  // data-parallel group
  std::function<void(double)> set_lr;                      // the optimiser's learning rate (and state.lr)
  std::function<void(const std::string&)> write_checkpoint;  // RUN/<file> with the current state
  std::string last_checkpoint() const { return run_dir + "/last.pt"; }
  std::string best_checkpoint() const { return run_dir + "/best.pt"; }
};

class Callback {
 public:
  virtual ~Callback() = default;
  // Before the first epoch, after a resume restored the state; true = the
  // run is already finished.
  virtual bool on_fit_begin(FitContext&, bool resumed) { return false; }
  virtual void on_epoch_begin(FitContext&, int64_t epoch) {}
  // A batch's loss (over all ranks: `finite` is false when any rank's was not).
  virtual void on_batch_loss(FitContext&, int64_t epoch, double loss, bool finite) {}
  // The clipped gradient's norm before the step.
  virtual void on_grad_norm(FitContext&, int64_t epoch, double norm) {}
  // After validation and the best-epoch bookkeeping of the state.
  virtual bool on_epoch_end(FitContext&, const EpochStats&) { return false; }
};

// Non-finite loss, gradient or validation loss: a TrainingError naming the
// epoch, the step and the last good checkpoint.
class NanGuard : public Callback {
 public:
  void on_batch_loss(FitContext& c, int64_t epoch, double loss, bool finite) override;
  void on_grad_norm(FitContext& c, int64_t epoch, double norm) override;
  bool on_epoch_end(FitContext& c, const EpochStats& st) override;
};

// train.schedule: cosine sets the rate at each epoch's start; plateau
// multiplies it by lr_factor after lr_patience epochs without improvement.
class LrSchedule : public Callback {
 public:
  void on_epoch_begin(FitContext& c, int64_t epoch) override;
  bool on_epoch_end(FitContext& c, const EpochStats& st) override;
};

// RUN/best.pt when the validation loss improved, RUN/last.pt every epoch (rank 0).
class Checkpointing : public Callback {
 public:
  bool on_epoch_end(FitContext& c, const EpochStats& st) override;
};

// RUN/metrics.csv (one row per epoch, kept across --resume) and the log line.
class MetricsLog : public Callback {
 public:
  bool on_fit_begin(FitContext& c, bool resumed) override;
  bool on_epoch_end(FitContext& c, const EpochStats& st) override;
  const std::vector<EpochStats>& history() const { return history_; }

 private:
  void write(const FitContext& c) const;
  std::vector<EpochStats> history_;
};

// Stops after `patience` epochs without validation improvement; a resumed run
// that had already stopped is finished.
class EarlyStopping : public Callback {
 public:
  explicit EarlyStopping(int64_t patience) : patience_(patience) {}
  bool on_fit_begin(FitContext& c, bool resumed) override { return resumed && c.state.since_best >= patience_; }
  bool on_epoch_end(FitContext& c, const EpochStats&) override { return c.state.since_best >= patience_; }

 private:
  int64_t patience_;
};

}  // namespace teleintent::train
