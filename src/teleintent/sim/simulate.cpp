#include "teleintent/sim/simulate.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <map>
#include <mutex>
#include <thread>

#include "teleintent/core/progress.h"
#include "teleintent/core/rng.h"
#include "teleintent/core/run_dir.h"

namespace teleintent::sim {

PickPlaceDataset simulate_pick_place(const PickPlaceConfig& cfg, uint64_t seed, int threads, Progress* progress) {
  PickPlaceDataset out;
  std::vector<PickPlaceEpisode> eps(cfg.episodes);
  parallel_for(cfg.episodes, threads, [&](int64_t i) {
    eps[i] = simulate_pick_place_episode(cfg, seed, i);
    if (progress) progress->add(1);
  });
  auto& ds = out.dataset;
  ds.info.scenario = data::Scenario::kPickPlace;
  ds.info.rate_hz = cfg.rate_hz;
  ds.info.generator = version_string() + " simulate pick_place seed=" + std::to_string(seed);
  ds.episodes.reserve(eps.size());
  out.truth.reserve(eps.size());
  for (auto& e : eps) {
    ds.episodes.push_back(std::move(e.episode));
    out.truth.push_back(std::move(e.truth));
  }
  std::vector<std::string> groups(std::begin(kGroups), std::end(kGroups));
  ds.splits = make_stratified_splits(ds.episodes, groups, cfg.splits.test_per_group, cfg.splits.val_fraction, seed);
  return out;
}

data::Dataset simulate_grasp(const GraspConfig& cfg, uint64_t seed, int threads, Progress* progress) {
  const DepthCamera cam(cfg.camera);
  const int64_t n = cfg.episodes();
  data::Dataset ds;
  ds.info.scenario = data::Scenario::kGrasp;
  ds.info.rate_hz = cfg.rate_hz;
  ds.info.generator = version_string() + " simulate grasp seed=" + std::to_string(seed);
  ds.episodes.resize(n);
  parallel_for(n, threads, [&](int64_t i) {
    ds.episodes[i] = simulate_grasp_episode(cfg, cam, seed, i);
    if (progress) progress->add(1);
  });
  // Splits by scene: a scene's episodes never straddle splits. Scenes are
  // shuffled, then dealt to test, val and train round-robin over their
  // stratum (the (object, grasp type) pair of a scene's first episode), so a
  // test set of one-episode scenes is as balanced as the thesis's.
  const int64_t per_scene = cfg.per_scene();
  const int64_t pairs = 2 * cfg.scene.num_objects;
  std::vector<int64_t> scenes(cfg.scenes);
  for (int64_t i = 0; i < cfg.scenes; ++i) scenes[i] = i;
  Rng rng(seed, 0x5A1175ull + 1);
  for (int64_t i = cfg.scenes; i > 1; --i) std::swap(scenes[i - 1], scenes[rng.uniform_int(0, i - 1)]);
  std::map<int64_t, std::vector<int64_t>> strata;
  for (int64_t s : scenes) strata[(s * per_scene) % pairs].push_back(s);
  std::vector<int64_t> dealt;
  for (size_t round = 0; dealt.size() < scenes.size(); ++round)
    for (const auto& [stratum, members] : strata)
      if (round < members.size()) dealt.push_back(members[round]);
  std::vector<int> role(cfg.scenes, 0);  // 0 train, 1 val, 2 test
  for (int64_t i = 0; i < cfg.scenes; ++i)
    role[dealt[i]] = i < cfg.splits.test_scenes ? 2 : i < cfg.splits.test_scenes + cfg.splits.val_scenes ? 1 : 0;
  for (int64_t i = 0; i < n; ++i) {
    auto& dst = role[i / per_scene] == 2 ? ds.splits.test : role[i / per_scene] == 1 ? ds.splits.val : ds.splits.train;
    dst.push_back(ds.episodes[i].name);
  }
  return ds;
}

data::Splits make_stratified_splits(const std::vector<data::Episode>& eps, const std::vector<std::string>& groups,
                                    int per_group, double val_fraction, uint64_t seed) {
  Rng rng(seed, 0x5A1175ull);
  std::map<std::string, std::vector<size_t>> by_group;
  for (size_t i = 0; i < eps.size(); ++i) by_group[eps[i].group].push_back(i);
  std::vector<bool> is_test(eps.size(), false);
  for (const auto& g : groups) {
    auto& v = by_group[g];
    // Fisher-Yates with our own generator (std::shuffle is implementation-defined).
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[rng.uniform_int(0, static_cast<int64_t>(i) - 1)]);
    for (size_t i = 0; i < v.size() && i < static_cast<size_t>(per_group); ++i) is_test[v[i]] = true;
  }
  std::vector<size_t> rest;
  for (size_t i = 0; i < eps.size(); ++i)
    if (!is_test[i]) rest.push_back(i);
  for (size_t i = rest.size(); i > 1; --i) std::swap(rest[i - 1], rest[rng.uniform_int(0, static_cast<int64_t>(i) - 1)]);
  const size_t n_val = static_cast<size_t>(std::round(val_fraction * rest.size()));
  std::vector<bool> is_val(eps.size(), false);
  for (size_t i = 0; i < n_val; ++i) is_val[rest[i]] = true;
  data::Splits s;
  for (size_t i = 0; i < eps.size(); ++i) {
    if (is_test[i]) s.test.push_back(eps[i].name);
    else if (is_val[i]) s.val.push_back(eps[i].name);
    else s.train.push_back(eps[i].name);
  }
  return s;
}

}  // namespace teleintent::sim
