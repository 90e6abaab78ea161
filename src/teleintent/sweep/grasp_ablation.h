// The reproduction's Table 4.6 ablation (what the scene encoder adds), built
// from two grasp evaluations' results.json (eval/grasp_eval.h): the hand-only
// LSTM-MDN's and the mask-prior LSTM-MDN's, scored on the same episodes.
#pragma once
#include <yaml-cpp/yaml.h>

#include "teleintent/core/table.h"

namespace teleintent::sweep {

// Rows: the ray baseline, the hand-only mixture mean, the hand-only mixture x
// the encoder mask, the mask-prior network (its mask_posterior method), and
// the mask-prior network minus each hand-only row, paired over the episodes
// with the mask-prior evaluation's bootstrap seed and resamples. DataError
// (one line) when either evaluation lacks the mask_posterior method, when the
// two scored different episodes (episode_names), or when an episode-rate list
// does not have one rate per episode.
tables::Table grasp_ablation_table(const YAML::Node& hand_only, const YAML::Node& mask_prior);

}  // namespace teleintent::sweep
