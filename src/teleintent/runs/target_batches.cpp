#include "teleintent/runs/target_batches.h"

#include <algorithm>
#include <numeric>

#include "teleintent/core/rng.h"

namespace teleintent::runs {

TargetBatch make_window_batch(const std::vector<PreparedEpisode>& eps, const std::vector<Window>& windows,
                              const int64_t* index, int64_t n, int lookback) {
  const int64_t F = static_cast<int64_t>(eps[0].x.size() / eps[0].T);
  const int64_t L = lookback;
  TargetBatch b;
  b.x = torch::empty({n, L, F});
  b.alpha = torch::empty({n});
  b.beta = torch::empty({n});
  b.m = torch::empty({n});
  b.lo = torch::empty({n});
  b.hi = torch::empty({n});
  float* x = b.x.data_ptr<float>();
  float *pa = b.alpha.data_ptr<float>(), *pb = b.beta.data_ptr<float>(), *pm = b.m.data_ptr<float>();
  float *plo = b.lo.data_ptr<float>(), *phi = b.hi.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    const Window& w = windows[index[i]];
    const PreparedEpisode& e = eps[w.episode];
    for (int64_t j = 0; j < L; ++j) {
      const int64_t t = std::max<int64_t>(0, w.t - (L - 1) + j);
      std::copy_n(e.x.data() + t * F, F, x + (i * L + j) * F);
    }
    pa[i] = e.alpha[w.t];
    pb[i] = e.beta[w.t];
    pm[i] = e.m;
    plo[i] = e.cell_lo;
    phi[i] = e.cell_hi;
  }
  b.rows = n;
  return b;
}

TargetBatch make_sequence_batch(const std::vector<PreparedEpisode>& eps, const int64_t* index, int64_t n,
                                const std::string& phase) {
  const int64_t F = static_cast<int64_t>(eps[0].x.size() / eps[0].T);
  int64_t Tmax = 0;
  for (int64_t i = 0; i < n; ++i) Tmax = std::max(Tmax, eps[index[i]].T);
  TargetBatch b;
  b.x = torch::zeros({n, Tmax, F});
  b.alpha = torch::full({n, Tmax}, 2.0f);
  b.beta = torch::full({n, Tmax}, 2.0f);
  b.m = torch::full({n, Tmax}, 0.5f);
  b.lo = torch::zeros({n, Tmax});
  b.hi = torch::ones({n, Tmax});
  b.mask = torch::zeros({n, Tmax});
  float* x = b.x.data_ptr<float>();
  float *pa = b.alpha.data_ptr<float>(), *pb = b.beta.data_ptr<float>(), *pm = b.m.data_ptr<float>();
  float *plo = b.lo.data_ptr<float>(), *phi = b.hi.data_ptr<float>(), *mk = b.mask.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    const PreparedEpisode& e = eps[index[i]];
    std::copy(e.x.begin(), e.x.end(), x + i * Tmax * F);
    const int64_t end = phase == "reach" ? std::max<int64_t>(1, e.reach_end) : e.T;
    for (int64_t t = 0; t < e.T; ++t) {
      const int64_t k = i * Tmax + t;
      pa[k] = e.alpha[t];
      pb[k] = e.beta[t];
      pm[k] = e.m;
      plo[k] = e.cell_lo;
      phi[k] = e.cell_hi;
      mk[k] = t < end ? 1.f : 0.f;
    }
    b.rows += end;
  }
  return b;
}

std::vector<int64_t> epoch_order(int64_t n, uint64_t seed, int64_t epoch) {
  std::vector<int64_t> o(n);
  std::iota(o.begin(), o.end(), 0);
  Rng rng(seed, 0xE90C0000ull + static_cast<uint64_t>(epoch));
  for (int64_t i = n; i > 1; --i) std::swap(o[i - 1], o[rng.uniform_int(0, i - 1)]);
  return o;
}

}  // namespace teleintent::runs
