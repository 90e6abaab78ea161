// Operator styles of the simulated pick-and-place operator (issue 15: an
// operator zoo). A style is a named change of the resolved operator config
// (sim.operator.*): durations scale, other keys are replaced, and the style
// mechanisms that the default operator leaves off (pauses near obstacles, a
// curved detour, tremor, a reaction time, height drift) are switched on.
// docs/simulator.md lists every change and its source.
//
// `default` changes nothing, so configs/sim/pick_place.yaml keeps producing
// the same episodes. `mixed` draws one of `sim.operator.styles` per episode
// from a stream of its own (seed, index), so the draws of the episode itself
// are those of the chosen style and the thread count does not matter.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "teleintent/sim/pick_place_config.h"

namespace teleintent::sim {

// Every named style but `mixed`, in documentation order.
const std::vector<std::string>& operator_styles();

// `base` with the style's changes applied (throws ConfigError for an unknown
// style or for `mixed`, which is not one operator).
OperatorConfig apply_operator_style(const OperatorConfig& base, const std::string& style);

// The style episode `index` is simulated with: sim.operator.style itself, or
// for `mixed` one of sim.operator.styles drawn uniformly for this episode.
std::string episode_operator_style(const OperatorConfig& op, uint64_t seed, int64_t index);

}  // namespace teleintent::sim
