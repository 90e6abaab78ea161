// Small statistics helpers used by inspect and eval: summaries and
// percentile bootstrap intervals over episodes (deterministic for a seed).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace teleintent::stats {

double mean(const std::vector<double>& x);
double stddev(const std::vector<double>& x);  // sample standard deviation (n-1)
// Linear-interpolated quantile, q in [0, 1]; the input need not be sorted.
double quantile(std::vector<double> x, double q);
double median(const std::vector<double>& x);

struct Interval {
  double estimate, lo, hi;
};
// 95 % (or `level`) percentile bootstrap interval of the mean.
Interval bootstrap_mean(const std::vector<double>& x, uint64_t seed, int resamples = 2000,
                        double level = 0.95);
// The mean per-item difference a - b over the same items (episodes, scenes),
// with its percentile bootstrap interval; a and b have the same size.
inline Interval paired_difference(const std::vector<double>& a, const std::vector<double>& b, uint64_t seed,
                                  int resamples) {
  std::vector<double> d(a.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = a[i] - b[i];
  return bootstrap_mean(d, seed, resamples);
}

}  // namespace teleintent::stats
