// `inspect --plot DIR`: per-episode figures (trajectory with objects,
// obstacles, start and goal; effector speed profile), each as PNG with its
// data files and gnuplot script beside it.
#pragma once
#include <string>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::eval {

// Picks up to `n` episodes, one per group first (test split preferred), and
// draws DIR/episode_<name>.png (grasp files: also DIR/frames_<name>.png with
// depth frames, the object mask and the contact label). Returns the PNG paths.
std::vector<std::string> plot_episodes(const data::Dataset& ds, const std::string& dir, int n);

}  // namespace teleintent::eval
