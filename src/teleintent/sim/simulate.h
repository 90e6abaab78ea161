// Dataset generation: episodes in parallel (each from its own random stream),
// splits by episode with the stratified test set (BRIEF §3, §5).
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/core/parallel.h"
#include "teleintent/sim/grasp.h"
#include "teleintent/sim/pick_place.h"

namespace teleintent {
class Progress;
}

namespace teleintent::sim {

struct PickPlaceDataset {
  data::Dataset dataset;
  std::vector<PickPlaceTruth> truth;  // parallel to dataset.episodes
};

// `threads` workers; the result is identical for any thread count.
PickPlaceDataset simulate_pick_place(const PickPlaceConfig& cfg, uint64_t seed, int threads,
                                     Progress* progress = nullptr);

// Test: `per_group` episodes of each group in `groups` (fewer when a group is
// short); val: `val_fraction` of the rest; train: the remainder. Episodes are
// never split. Deterministic for a seed.
data::Splits make_stratified_splits(const std::vector<data::Episode>& eps, const std::vector<std::string>& groups,
                                    int per_group, double val_fraction, uint64_t seed);

// Grasp scenario (B): episodes in parallel, splits by scene (test: all
// episodes of `test_scenes` scenes = 5 per object and grasp type).
data::Dataset simulate_grasp(const GraspConfig& cfg, uint64_t seed, int threads, Progress* progress = nullptr);

}  // namespace teleintent::sim
