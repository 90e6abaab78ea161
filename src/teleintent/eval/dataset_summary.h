// What `inspect` (and `simulate`) print about an episode file: sizes, groups,
// durations, speed and dropout statistics, and the calibration guard of
// BRIEF §3: the goal-posterior baseline, beta fitted on the train split,
// scored over the reach phase of the test split.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "teleintent/baselines/goal_posterior.h"
#include "teleintent/core/stats.h"
#include "teleintent/data/episode.h"

namespace teleintent::eval {

inline constexpr double kCalibrationLo = 0.65, kCalibrationHi = 0.80;

struct DatasetSummary {
  std::string scenario;
  int64_t episodes = 0, samples = 0;
  double rate_hz = 0;
  int64_t n_train = 0, n_val = 0, n_test = 0;
  std::map<std::string, int64_t> groups, test_groups;
  double duration_mean = 0, duration_median = 0, duration_min = 0, duration_max = 0;
  double reach_median_s = 0;
  double peak_speed_median = 0, mean_speed_median = 0;  // effector, m/s
  double dropout_rate = 0, mean_gap_frames = 0;
  int64_t goal_switches = 0;
  // baseline (pick_place only)
  bool has_baseline = false;
  std::string no_baseline;  // pick_place without a baseline: why it could not be fitted
  baselines::BetaFit beta;
  std::string fit_split, score_split;
  stats::Interval test_rate{};   // reach-phase correct rate on score_split, 95 % bootstrap
  double all_rate = 0;           // over every episode, for reference
  std::map<std::string, double> group_rates;  // all episodes, per trajectory group
  bool in_band() const { return test_rate.estimate >= kCalibrationLo && test_rate.estimate <= kCalibrationHi; }
};

DatasetSummary summarize(const data::Dataset& ds, uint64_t seed = 1);
std::string format_summary(const DatasetSummary& s);

// Episodes of `names` (in file order); all episodes when `names` is empty.
std::vector<const data::Episode*> select(const data::Dataset& ds, const std::vector<std::string>& names);

}  // namespace teleintent::eval
