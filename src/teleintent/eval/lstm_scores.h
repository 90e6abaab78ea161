// Per-step correct rate of a Beta-LSTM on a set of episodes (the argmax of
// its object probabilities), over all steps (reach and carry) and over the
// reach only, each the mean of per-episode rates with a 95 % bootstrap
// interval. Table 4.1's "validation result" is not defined in the thesis;
// both are reported (BRIEF §5). `train` writes them to RUN/scores.json.
#pragma once
#include <string>
#include <vector>

#include "teleintent/core/stats.h"
#include "teleintent/data/episode.h"
#include "teleintent/runs/beta_seq_run.h"

namespace teleintent::eval {

struct LstmScores {
  stats::Interval all{}, reach{};
  int64_t episodes = 0;
};

LstmScores score_beta_lstm(runs::BetaSeqRun& run, const data::Dataset& ds, const std::vector<std::string>& names,
                           uint64_t seed);
// {"val_correct_all": ..., "val_correct_all_lo": ..., ...} plus the training
// state (best validation loss and epoch, epochs run) and its wall time.
std::string scores_json(const LstmScores& s, const std::string& split, const runs::TrainState& state, double train_seconds);

}  // namespace teleintent::eval
