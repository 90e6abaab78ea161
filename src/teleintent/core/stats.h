// Small statistics helpers used by inspect and eval: summaries and
// percentile bootstrap intervals over episodes (deterministic for a seed).
#pragma once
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

}  // namespace teleintent::stats
