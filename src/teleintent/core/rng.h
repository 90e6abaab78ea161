// Random streams. One seed drives all randomness; every independent unit of
// work (an episode, a split draw) gets its own stream derived from
// (seed, stream id), so results do not depend on the thread count.
//
// Hand-written on purpose: std::normal_distribution and friends are
// implementation-defined, so the same seed would give different datasets on
// another standard library. These are fully specified (xoshiro256**, seeded
// by SplitMix64; Marsaglia polar method for normals).
#pragma once
#include <cmath>
#include <cstdint>

namespace teleintent {

class Rng {
 public:
  Rng(uint64_t seed, uint64_t stream = 0);
  uint64_t next_u64();
  // Uniform in [0, 1).
  double uniform() { return (next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [lo, hi] (inclusive).
  int64_t uniform_int(int64_t lo, int64_t hi);
  double normal();
  double normal(double mean, double sd) { return mean + sd * normal(); }
  double lognormal(double mu, double sigma) { return std::exp(mu + sigma * normal()); }
  double exponential(double rate) { return -std::log1p(-uniform()) / rate; }
  bool bernoulli(double p) { return uniform() < p; }

 private:
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace teleintent
