#include "teleintent/eval/dataset_summary.h"

#include <cmath>
#include <cstdio>
#include <unordered_map>
#include <unordered_set>

#include "teleintent/core/error.h"

namespace teleintent::eval {

std::vector<const data::Episode*> select(const data::Dataset& ds, const std::vector<std::string>& names) {
  std::vector<const data::Episode*> out;
  if (names.empty()) {
    for (const auto& e : ds.episodes) out.push_back(&e);
    return out;
  }
  std::unordered_set<std::string> want(names.begin(), names.end());
  for (const auto& e : ds.episodes)
    if (want.count(e.name)) out.push_back(&e);
  return out;
}

DatasetSummary summarize(const data::Dataset& ds, uint64_t seed) {
  DatasetSummary s;
  s.scenario = data::scenario_name(ds.info.scenario);
  s.rate_hz = ds.info.rate_hz;
  s.episodes = static_cast<int64_t>(ds.episodes.size());
  s.n_train = ds.splits.train.size();
  s.n_val = ds.splits.val.size();
  s.n_test = ds.splits.test.size();
  std::unordered_set<std::string> test(ds.splits.test.begin(), ds.splits.test.end());
  std::vector<double> durations, reach, peak, mean_speed;
  int64_t untracked = 0, gaps = 0;
  for (const auto& ep : ds.episodes) {
    const int64_t T = ep.num_samples();
    s.samples += T;
    s.groups[ep.group]++;
    if (test.count(ep.name)) s.test_groups[ep.group]++;
    if (ep.switch_step >= 0) s.goal_switches++;
    durations.push_back(ep.time.back() - ep.time.front());
    if (ep.grab_step > 0) reach.push_back(ep.time[ep.grab_step] - ep.time[0]);
    double pk = 0, dist = 0;
    for (int64_t t = 1; t < T; ++t) {
      const double dx = ep.effector_position[t][0] - ep.effector_position[t - 1][0];
      const double dy = ep.effector_position[t][1] - ep.effector_position[t - 1][1];
      const double d = std::hypot(dx, dy);
      dist += d;
      pk = std::max(pk, d / (ep.time[t] - ep.time[t - 1]));
    }
    peak.push_back(pk);
    if (T > 1) mean_speed.push_back(dist / (ep.time.back() - ep.time.front()));
    for (int64_t t = 0; t < T; ++t) {
      if (!ep.hand_tracked[t]) {
        ++untracked;
        if (t == 0 || ep.hand_tracked[t - 1]) ++gaps;
      }
    }
  }
  s.duration_mean = stats::mean(durations);
  s.duration_median = stats::median(durations);
  s.duration_min = stats::quantile(durations, 0.0);
  s.duration_max = stats::quantile(durations, 1.0);
  s.reach_median_s = stats::median(reach);
  s.peak_speed_median = stats::median(peak);
  s.mean_speed_median = stats::median(mean_speed);
  s.dropout_rate = s.samples ? double(untracked) / s.samples : 0.0;
  s.mean_gap_frames = gaps ? double(untracked) / gaps : 0.0;

  if (ds.info.scenario == data::Scenario::kPickPlace) {
    s.fit_split = ds.splits.train.empty() ? "all" : "train";
    s.score_split = ds.splits.test.empty() ? "all" : "test";
    try {
      s.beta = baselines::fit_beta(select(ds, ds.splits.train));
    } catch (const DataError& e) {  // the rest of the summary still holds
      s.no_baseline = std::string("not fitted on ") + s.fit_split + ": " + e.what();
      return s;
    }
    s.has_baseline = true;
    const auto rates = baselines::reach_correct_rates(select(ds, ds.splits.test), s.beta.beta);
    s.test_rate = stats::bootstrap_mean(rates, seed);
    const auto all = select(ds, {});
    const auto all_rates = baselines::reach_correct_rates(all, s.beta.beta);
    s.all_rate = stats::mean(all_rates);
    std::map<std::string, std::vector<double>> per;
    for (size_t i = 0; i < all.size(); ++i) per[all[i]->group].push_back(all_rates[i]);
    for (const auto& [g, v] : per) s.group_rates[g] = stats::mean(v);
  }
  return s;
}

std::string format_summary(const DatasetSummary& s) {
  std::string out;
  char buf[512];
  auto line = [&](const char* fmt, auto... args) {
    std::snprintf(buf, sizeof buf, fmt, args...);
    out += buf;
    out += '\n';
  };
  line("scenario        %s (%.0f Hz)", s.scenario.c_str(), s.rate_hz);
  line("episodes        %lld (train %lld, val %lld, test %lld)", (long long)s.episodes, (long long)s.n_train,
       (long long)s.n_val, (long long)s.n_test);
  line("samples         %lld", (long long)s.samples);
  std::string g;
  for (const auto& [k, v] : s.groups) {
    auto it = s.test_groups.find(k);
    g += k + " " + std::to_string(v) + (it != s.test_groups.end() ? " (test " + std::to_string(it->second) + ")" : "") + ", ";
  }
  if (!g.empty()) g.resize(g.size() - 2);
  line("groups          %s", g.c_str());
  line("duration s      mean %.2f, median %.2f, min %.2f, max %.2f", s.duration_mean, s.duration_median,
       s.duration_min, s.duration_max);
  if (s.reach_median_s > 0) line("reach s         median %.2f (start until grab >= 0.5)", s.reach_median_s);
  line("effector speed  median peak %.3f m/s, median mean %.3f m/s", s.peak_speed_median, s.mean_speed_median);
  line("dropouts        %.2f %% of samples, mean gap %.1f frames", 100 * s.dropout_rate, s.mean_gap_frames);
  line("goal switches   %lld", (long long)s.goal_switches);
  if (s.has_baseline) {
    line("baseline        goal posterior (Dragan & Srinivasa 2013), beta = %.3f /m fitted on %s (%lld steps, log-lik %.1f)",
         s.beta.beta, s.fit_split.c_str(), (long long)s.beta.steps, s.beta.log_likelihood);
    line("                reach-phase correct rate on %s: %.1f %% [95 %% CI %.1f, %.1f]; all episodes %.1f %%",
         s.score_split.c_str(), 100 * s.test_rate.estimate, 100 * s.test_rate.lo, 100 * s.test_rate.hi,
         100 * s.all_rate);
    std::string gr;
    for (const auto& [k, v] : s.group_rates) gr += k + " " + std::to_string(int(std::lround(100 * v))) + " %, ";
    if (!gr.empty()) gr.resize(gr.size() - 2);
    line("                per group (all episodes): %s", gr.c_str());
    line("calibration     %s (guard band %.0f-%.0f %%, thesis 72.7 %%)", s.in_band() ? "OK" : "OUTSIDE BAND",
         100 * kCalibrationLo, 100 * kCalibrationHi);
  } else if (!s.no_baseline.empty()) {
    line("baseline        %s", s.no_baseline.c_str());
  }
  return out;
}

}  // namespace teleintent::eval
