// Batches of the target-object task, built straight from prepared episodes
// (windows index into them): one tensor allocation per batch, never per sample.
#pragma once
#include <torch/types.h>

#include <vector>

#include "teleintent/runs/target_data.h"

namespace teleintent::runs {

struct TargetBatch {
  torch::Tensor x;                       // (B, L, F) windows | (B, Tmax, F) whole prefixes
  torch::Tensor alpha, beta, m, lo, hi;  // (B) | (B, Tmax)
  torch::Tensor mask;                    // whole prefixes: (B, Tmax), 1 = a target step; else undefined
  int64_t rows = 0;                      // number of target steps
};

// Windows of `lookback` samples ending at each window's t; samples before the
// episode start repeat its first sample (as the run-time ring buffer does).
TargetBatch make_window_batch(const std::vector<PreparedEpisode>& eps, const std::vector<Window>& windows,
                              const int64_t* index, int64_t n, int lookback);
// Whole episodes (lookback 0), zero-padded to the longest; `phase` picks the target steps.
TargetBatch make_sequence_batch(const std::vector<PreparedEpisode>& eps, const int64_t* index, int64_t n,
                                const std::string& phase);

// Fisher-Yates order of [0, n) seeded by (seed, epoch).
std::vector<int64_t> epoch_order(int64_t n, uint64_t seed, int64_t epoch);

}  // namespace teleintent::runs
