// Checkpoints: model, optimiser, epoch and step, RNG and sampler state, the
// task's extras (normaliser, splits) and the resolved config, in one torch
// archive written atomically: temporary file, fsync, then the current file is
// kept as `<name>.prev.pt` and the new one renamed into place. A crash at any
// point leaves a loadable checkpoint; a corrupt latest one falls back to the
// previous with a warning.
#pragma once
#include <torch/nn/module.h>
#include <torch/serialize.h>

#include <cstdint>
#include <functional>
#include <string>

#include "teleintent/core/error.h"
#include "teleintent/runs/model_kinds.h"

namespace teleintent::runs {

struct TrainState {
  int64_t epoch = 0;        // last completed epoch
  int64_t step = 0;         // optimiser steps so far
  double best_val = 1e300;  // best validation loss
  int64_t best_epoch = 0;
  int64_t since_best = 0;   // epochs without improvement
  int64_t since_lr_drop = 0;
  double lr = 0.0;
  double best_train_loss = 0.0;  // mean training loss of the best epoch
};

using ArchiveWriter = std::function<void(torch::serialize::OutputArchive&)>;
using ArchiveReader = std::function<void(torch::serialize::InputArchive&)>;

// Writes `path` (e.g. RUN/last.pt) atomically, keeping the previous file as RUN/last.prev.pt.
void save_checkpoint(const std::string& path, const ArchiveWriter& write);
// Loads `path`, or its `.prev.pt` with a warning when `path` is missing or corrupt.
// Returns the file that was loaded; throws when neither loads.
std::string load_checkpoint(const std::string& path, const ArchiveReader& read);

std::string prev_path(const std::string& path);

// Loads `m`'s parameters and buffers from `ar` and refuses a checkpoint that
// is not this architecture: torch's Module::load replaces each tensor
// whatever its shape, so a checkpoint of another size would load silently.
// Every tensor must keep the name and shape the config's model has, and every
// floating value must be finite and |v| <= 1e6 (no trained weight of these
// models comes near; a damaged or edited checkpoint does). Throws DataError
// naming the tensor.
void load_module_checked(torch::nn::Module& m, torch::serialize::InputArchive& ar);

// A sound checkpoint whose run's own input is gone or has changed since it
// was trained (the autoencoder of an LSTM-MDN): thrown by a loader's reader
// and passed through by load_checkpoint, which would otherwise take it for
// damage and try the .prev.pt, which names the same input.
struct RunInputError : DataError {
  using DataError::DataError;
};

// The trainer state as every checkpoint stores it.
void write_train_state(torch::serialize::OutputArchive& ar, const TrainState& s);
void read_train_state(torch::serialize::InputArchive& ar, TrainState& s);

// Every file save_checkpoint writes carries a `checksum` record: a hash over
// every other record (tensors by dtype, shape and bytes; values; nested
// archives), computed as the archive reads back. load_checkpoint refuses a
// file without one or whose content does not match (DataError, then the
// .prev.pt fallback). Not a defence against a deliberate forger, who can
// recompute it: against damage and hand edits.
std::string archive_checksum(torch::serialize::InputArchive& ar);
void verify_checksum(torch::serialize::InputArchive& ar, const std::string& file);

// A model checkpoint's identity: the kind, the resolved config (its text and
// hash) and the architecture signature (every parameter's and buffer's name
// and shape). Resuming refuses a checkpoint of another config or signature;
// loading a run refuses one whose config is not the run folder's config.yaml.
std::string config_hash(const std::string& config_yaml);
std::string module_signature(const torch::nn::Module& m);
void write_model_identity(torch::serialize::OutputArchive& ar, const std::string& kind, const std::string& config_yaml,
                          const torch::nn::Module& m);

// Reads the model-independent part of a checkpoint (for eval and inspection);
// DataError when the config's hash does not match its text.
struct CheckpointInfo {
  std::string kind, config_yaml, config_hash, signature;
  std::string checksum;  // the payload checksum (empty in checkpoints from before it): the weights' identity
  TrainState state;
  int64_t epochs_run = 0;  // from RUN/last.pt when present (the best checkpoint's epoch otherwise)
  int64_t last_since_best = 0;  // the same checkpoint's epochs without improvement
};
CheckpointInfo read_checkpoint_info(torch::serialize::InputArchive& ar);
// Loads RUN/best.pt (falling back to best.prev.pt), checks that it holds a
// `kind` model and hands the archive and its info to `read`; fills epochs_run.
// Returns the checkpoint file used.
std::string load_run_checkpoint(const std::string& run_dir, ModelTask task, CheckpointInfo& info,
                                const std::function<void(torch::serialize::InputArchive&)>& read);

// Warns when `data` is sampled at another rate than the data the run in
// `run_dir` was trained on (`trained_hz`; 0 = not recorded: silent). Its
// look-back of samples and its velocity estimates assume that rate, so its
// predictions on other rates are not those it was scored on.
void warn_other_rate(const std::string& run_dir, double trained_hz, const std::string& data, double data_hz);

// The state of the run's last checkpoint (RUN/last.pt), or `fallback`.
TrainState last_train_state(const std::string& run_dir, const TrainState& fallback);

// Why a loaded run's training has not finished, "" when it has: neither its
// train.epochs (`epochs`) nor early stopping (`patience`) ended it, e.g. a
// run stopped by a signal. Its best.pt is the best of the epochs it ran.
std::string unfinished_training(const CheckpointInfo& info, int64_t epochs, int64_t patience);
// Logs unfinished_training as a warning naming the folder and `train --resume`,
// once per run folder in a process; a folder given to skip_unfinished_warning
// (the run `train --resume` continues) is not warned about.
void warn_unfinished(const std::string& run_dir, const CheckpointInfo& info, int64_t epochs, int64_t patience);
void skip_unfinished_warning(const std::string& run_dir);

// Test hook (TELEINTENT_TEST_KILL=<point>:<n>): SIGKILLs the process at
// `point` when the counter equals n. Points: step, before_rename, after_rename.
// With TELEINTENT_TEST_KILL_RANK=R only data-parallel rank R (env RANK) dies.
void maybe_kill(const char* point, int64_t n);

}  // namespace teleintent::runs
