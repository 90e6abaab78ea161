// A loss summed over rows, and its evaluation in batches (validation,
// test-set losses in eval).
#pragma once
#include <algorithm>
#include <cstdint>
#include <functional>

namespace teleintent::runs {

// A sum of per-row losses and its row count (a mean is sum / weight).
struct LossTotal {
  double sum = 0, weight = 0;
};

// Loss total over rows [first, end) evaluated in batches of `bs`:
// batch_mean(begin, count) returns the mean loss of rows [begin, begin + count).
inline LossTotal batched_loss_total(int64_t first, int64_t end, int64_t bs,
                                    const std::function<double(int64_t, int64_t)>& batch_mean) {
  LossTotal t;
  for (int64_t s = first; s < end; s += bs) {
    const int64_t m = std::min(bs, end - s);
    t.sum += batch_mean(s, m) * m;
    t.weight += m;
  }
  return t;
}

}  // namespace teleintent::runs
