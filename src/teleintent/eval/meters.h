// Metrics as small value types (the meters of Flashlight's fl::meter): each
// accumulates per step, or per step within an episode, and reports its value.
// The target and grasp evaluations, and train's validation scores, compose
// them; a new metric is one more meter here, not a loop in an evaluation.
// Header-only: the meters are a few lines each and run in the scoring loops.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "teleintent/core/stats.h"

namespace teleintent::eval {

// The bin of a normalised time tau among `bins` equal bins of [0, 1]
// (tau = 1 falls in the last bin).
inline int tau_bin(double tau, int bins) {
  return std::clamp(static_cast<int>(std::floor(tau * bins)), 0, bins - 1);
}

// Normalised time of each of the first T steps, (t - t0) / (t_end - t0) with
// t_end = time[end], from the episode's clock (BRIEF §5): an episode with
// gaps in its samples (an import) bins its steps by time, not by index.
// All 0 for a zero span.
inline std::vector<double> normalised_time(const std::vector<double>& time, int64_t T, int64_t end) {
  std::vector<double> tau(static_cast<size_t>(T));
  const double span = time[static_cast<size_t>(end)] - time[0];
  for (size_t t = 0; t < tau.size(); ++t) tau[t] = span > 0 ? (time[t] - time[0]) / span : 0.0;
  return tau;
}

// Mean of the values added (e.g. the per-step NLL).
class AverageMeter {
 public:
  void add(double v) { sum_ += v, n_ += 1; }
  double value() const { return n_ > 0 ? sum_ / n_ : NAN; }
  double count() const { return n_; }

 private:
  double sum_ = 0, n_ = 0;
};

// Each episode's fraction of correct steps (the thesis's correct rate), and
// their mean over episodes with a percentile bootstrap interval.
class EpisodeRateMeter {
 public:
  void add(bool ok) { ok_ += ok, n_ += 1; }
  void end_episode() {
    rates_.push_back(n_ > 0 ? double(ok_) / n_ : NAN);
    ok_ = n_ = 0;
  }
  const std::vector<double>& rates() const { return rates_; }
  stats::Interval interval(uint64_t seed, int resamples) const { return stats::bootstrap_mean(rates_, seed, resamples); }

 private:
  int64_t ok_ = 0, n_ = 0;
  std::vector<double> rates_;
};

// Mean over episodes of the per-episode mean of a value in each tau bin (the
// curves of Figs. 4.1 and 4.4); an episode without a step in a bin is skipped
// there, and a bin no episode reaches is NaN.
class BinCurveMeter {
 public:
  explicit BinCurveMeter(int bins) : sum_(bins), n_(bins), ep_sum_(bins), ep_n_(bins) {}
  void add(int bin, double v) { ep_sum_[bin] += v, ep_n_[bin] += 1; }
  void end_episode() {
    for (size_t b = 0; b < sum_.size(); ++b) {
      if (ep_n_[b] > 0) sum_[b] += ep_sum_[b] / ep_n_[b], n_[b] += 1;
      ep_sum_[b] = ep_n_[b] = 0;
    }
  }
  std::vector<double> curve() const {
    std::vector<double> c(sum_.size());
    for (size_t b = 0; b < c.size(); ++b) c[b] = n_[b] > 0 ? sum_[b] / n_[b] : NAN;
    return c;
  }

 private:
  std::vector<double> sum_, n_, ep_sum_, ep_n_;
};

// Per step of a categorical prediction p[0..K): -log p(true), floored at 1e-12.
class NllMeter {
 public:
  void add(const double* p, int64_t target) { m_.add(-std::log(std::max(p[target], 1e-12))); }
  double value() const { return m_.value(); }

 private:
  AverageMeter m_;
};

// Per step: the Brier score sum_k (p_k - y_k)^2.
class BrierMeter {
 public:
  void add(const double* p, int K, int64_t target) {
    for (int k = 0; k < K; ++k) sum_ += std::pow(p[k] - (k == target), 2);
    n_ += 1;
  }
  double value() const { return n_ > 0 ? sum_ / n_ : NAN; }

 private:
  double sum_ = 0, n_ = 0;
};

// Reliability bins of the top probability: the expected calibration error
// and the reliability diagram.
class ReliabilityMeter {
 public:
  explicit ReliabilityMeter(int bins) : conf_(bins), acc_(bins), n_(bins) {}
  void add(double confidence, bool ok) {
    const int b = std::min(int(n_.size()) - 1, static_cast<int>(confidence * n_.size()));
    conf_[b] += confidence, acc_[b] += ok, n_[b] += 1, total_ += 1;
  }
  double ece() const {
    double e = 0;
    for (size_t c = 0; c < n_.size(); ++c)
      if (n_[c] > 0) e += n_[c] / total_ * std::abs(acc_[c] / n_[c] - conf_[c] / n_[c]);
    return e;
  }
  size_t bins() const { return n_.size(); }
  double confidence(size_t b) const { return n_[b] > 0 ? conf_[b] / n_[b] : NAN; }
  double accuracy(size_t b) const { return n_[b] > 0 ? acc_[b] / n_[b] : NAN; }

 private:
  std::vector<double> conf_, acc_, n_;
  double total_ = 0;
};

// Earliness: per episode, the normalised time of the first step after the
// last wrong one (0 = correct throughout, 1 = wrong at the last step), and
// whether the last step is correct.
class EarlinessMeter {
 public:
  void add(bool ok, double tau) {
    if (!ok) wrong_ = pending_ = true;
    else if (pending_) after_ = tau, pending_ = false;
    last_ok_ = ok;
  }
  void end_episode() {
    early_.push_back(!wrong_ ? 0.0 : pending_ ? 1.0 : after_);
    final_ok_ += last_ok_, episodes_ += 1;
    wrong_ = pending_ = false, last_ok_ = true;
  }
  double mean() const { return stats::mean(early_); }
  double median() const { return stats::median(early_); }
  double final_correct() const { return episodes_ > 0 ? final_ok_ / episodes_ : NAN; }

 private:
  bool wrong_ = false, pending_ = false, last_ok_ = true;
  double after_ = 0, final_ok_ = 0, episodes_ = 0;
  std::vector<double> early_;
};

// The mean per-episode difference a - b over the same episodes, with a
// percentile bootstrap interval over episodes (core/stats.h).
using stats::paired_difference;

}  // namespace teleintent::eval
