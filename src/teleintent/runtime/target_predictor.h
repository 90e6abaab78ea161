// Run-time target-intent predictor (thesis §3.2 at run time, issue: run
// time): one step() per sensor sample runs the Beta-LSTM, the goal-posterior
// baseline and the blended MLP and returns the object probabilities of all
// three, alpha and beta, and the blended choice.
//
// It keeps the state the model was trained with: for look-back L, the L
// windows ending at the next L samples advance together (the window ending
// now has seen exactly samples [t-L+1, t], the first sample repeated before
// the start, as in training); look-back 0 keeps one LSTM state over the whole
// prefix. A sample that is untracked, contains NaN, is not newer than the last
// one, or is reported missing is not fed to any model: the previous
// prediction is returned marked stale, and the models continue when samples
// return. step() allocates nothing (tested); reset() and load may.
#pragma once
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/data/features.h"

namespace teleintent::runtime {

constexpr int kMaxObjects = 8;

// One sample as the predictors take it: hand fields in the sensor frame, the
// effector (the gripper, world; x, y drive the baseline). The same struct the
// feature extractor reads, so the run time maps nothing itself.
using HandSample = data::FeatureSample;

enum class StaleReason { kNone, kNoSample, kUntracked, kNan, kLate, kMissing, kNoCamera };
const char* stale_reason_name(StaleReason r);

struct TargetPrediction {
  double time = 0;  // of the sample that produced it
  int K = 0;
  std::array<double, kMaxObjects> lstm_p{}, baseline_p{}, blended_p{};
  double alpha = 1, beta = 1;
  float raw[2] = {0, 0};  // the Beta-LSTM's output before the Beta head
  int choice = -1;        // argmax of blended_p
  bool stale = true;      // held (or none yet)
  StaleReason reason = StaleReason::kNoSample;
  int64_t steps = 0;      // samples accepted since reset
};

enum class Backend { kFused, kLibtorch };
// The fused backend where the run's networks have it (every kind but the Beta
// sequence kinds without a fused path, runs/model_kinds.h), else libtorch.
Backend default_backend(const std::string& run_dir);
// "auto" | "fused" | "libtorch" (the CLI's --backend) for `run_dir`.
Backend parse_backend(const std::string& name, const std::string& run_dir);

class TargetPredictor {
 public:
  // From a blended_mlp run folder (its Beta-LSTM run is found from it).
  TargetPredictor(const std::string& blended_run_dir, Backend backend);
  ~TargetPredictor();
  TargetPredictor(TargetPredictor&&) noexcept;

  // New scene: objects (their count must be the model's), obstacles, line, start.
  void reset(const data::Scene& scene);
  const TargetPrediction& step(const HandSample& s);
  // A sample that should have arrived at `time` did not (sensor dropout).
  const TargetPrediction& missing(double time);
  const TargetPrediction& last() const;

  int num_objects() const;
  int lookback() const;
  Backend backend() const;
  const std::string& lstm_run() const;
  double trained_rate_hz() const;  // of the sequence model's training data; 0 when its run does not record it

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// HandSample of step t of a stored episode.
HandSample episode_sample(const data::Episode& ep, int64_t t);

}  // namespace teleintent::runtime
