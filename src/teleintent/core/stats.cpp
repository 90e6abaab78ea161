#include "teleintent/core/stats.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "teleintent/core/rng.h"

namespace teleintent::stats {

double mean(const std::vector<double>& x) {
  if (x.empty()) return NAN;
  double s = 0;
  for (double v : x) s += v;
  return s / x.size();
}

double stddev(const std::vector<double>& x) {
  if (x.size() < 2) return NAN;
  const double m = mean(x);
  double s = 0;
  for (double v : x) s += (v - m) * (v - m);
  return std::sqrt(s / (x.size() - 1));
}

double quantile(std::vector<double> x, double q) {
  if (x.empty()) return NAN;
  std::sort(x.begin(), x.end());
  const double pos = q * (x.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(i + 1, x.size() - 1);
  return x[i] + (pos - i) * (x[j] - x[i]);
}

double median(const std::vector<double>& x) { return quantile(x, 0.5); }

Interval bootstrap_mean(const std::vector<double>& x, uint64_t seed, int resamples, double level) {
  Interval r{mean(x), NAN, NAN};
  if (x.empty()) return r;
  Rng rng(seed, 0xB00757A9ull);
  std::vector<double> means(resamples);
  const int64_t n = static_cast<int64_t>(x.size());
  for (int b = 0; b < resamples; ++b) {
    double s = 0;
    for (int64_t i = 0; i < n; ++i) s += x[rng.uniform_int(0, n - 1)];
    means[b] = s / n;
  }
  r.lo = quantile(means, (1 - level) / 2);
  r.hi = quantile(means, 1 - (1 - level) / 2);
  return r;
}

}  // namespace teleintent::stats
