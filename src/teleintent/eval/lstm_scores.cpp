#include "teleintent/eval/lstm_scores.h"

#include "teleintent/core/json.h"

#include <algorithm>

#include "teleintent/dist/beta.h"
#include "teleintent/core/table.h"
#include "teleintent/eval/meters.h"

namespace teleintent::eval {

using namespace teleintent::tables;

LstmScores score_beta_lstm(runs::BetaSeqRun& run, const data::Dataset& ds, const std::vector<std::string>& names,
                           uint64_t seed) {
  const auto prep = runs::prepare_episodes(runs::pick(ds, names), run.cfg.data.features, run.norm, run.cfg.data.C,
                                            run.cfg.data.k_max);
  const auto tracks = runs::predict_beta(run, prep);
  EpisodeRateMeter all, reach;
  for (size_t i = 0; i < prep.size(); ++i) {
    const auto& e = prep[i];
    const int64_t R = std::max<int64_t>(1, e.reach_end);
    for (int64_t t = 0; t < e.T; ++t) {
      const auto p = dist::cell_probabilities(tracks[i].alpha[t], tracks[i].beta[t], e.u);
      const bool ok = std::max_element(p.begin(), p.end()) - p.begin() == e.target;
      all.add(ok);
      if (t < R) reach.add(ok);
    }
    all.end_episode(), reach.end_episode();
  }
  LstmScores s;
  s.episodes = static_cast<int64_t>(prep.size());
  s.all = all.interval(seed, 2000);
  s.reach = reach.interval(seed, 2000);
  return s;
}

std::string scores_json(const LstmScores& s, const std::string& split, const runs::TrainState& state, double train_seconds) {
  const json::Json j = {{"split", split},
                        {"episodes", s.episodes},
                        {split + "_correct_all", json::number(s.all.estimate)},
                        {split + "_correct_all_lo", json::number(s.all.lo)},
                        {split + "_correct_all_hi", json::number(s.all.hi)},
                        {split + "_correct_reach", json::number(s.reach.estimate)},
                        {split + "_correct_reach_lo", json::number(s.reach.lo)},
                        {split + "_correct_reach_hi", json::number(s.reach.hi)},
                        {"best_val_loss", json::number(state.best_val)},
                        {"best_epoch", state.best_epoch},
                        {"epochs", state.epoch},
                        {"train_seconds", json::number(train_seconds, 2)}};
  return json::text(j);
}

}  // namespace teleintent::eval
