// Goal-posterior baseline (Dragan & Srinivasa 2013), exactly as BRIEF §4:
//   log P(g | xi_{S->U}) = -beta * (C(xi_{S->U}) + C*(U->g) - C*(S->g)) + log P(g),
// normalised with log-sum-exp. With a goal-independent path cost and C* the
// Euclidean distance it is softmax_g(-beta * (|U - g| - |S - g|) + log P(g)).
// beta depends on the distance unit (metres here) and is fitted on the
// training split by maximum likelihood of the true goal.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::baselines {

struct Point2 {
  double x = 0, y = 0;
};

struct GoalPosteriorConfig {
  double beta = 0.0;      // 0 = fit on the training split
  double clip = 0.0;      // 0 = off; else the top goal's probability is capped at this (peers: 0.99)
  double discount = 1.0;  // 1 = off; else the log-evidence decays by this factor per step
  template <class V>
  void visit(V& v) {
    v("beta", beta, 0.0, 1e6, "rationality in 1/m; 0 = fit by maximum likelihood on the train split");
    v("clip", clip, 0.0, 1.0, "cap of the top goal's probability (0 = off; peers use 0.99)");
    v("discount", discount, 0.0, 1.0, "per-step decay of the accumulated evidence (1 = off)");
    v.require(clip == 0.0 || clip > 0.5, "clip", "0 (off) or a cap in (0.5, 1]");
  }
};

// Incremental form: one update per effector sample,
//   log p_g -= beta * (c_t + V_g(x_{t+1}) - V_g(x_t)),  c_t = |x_{t+1} - x_t|,
// which telescopes to the batch formula when clip and discount are off.
class GoalPosterior {
 public:
  GoalPosterior(std::vector<Point2> goals, double beta, const GoalPosteriorConfig& cfg = {},
                std::vector<double> log_prior = {});
  // Starts a new trajectory at `start` (S).
  void reset(Point2 start);
  // Adds the next effector position and returns the posterior over goals.
  const std::vector<double>& update(Point2 x);
  const std::vector<double>& posterior() const { return post_; }
  size_t argmax() const;

 private:
  void normalise();
  std::vector<Point2> goals_;
  double beta_;
  GoalPosteriorConfig cfg_;
  std::vector<double> log_prior_, log_p_, post_;
  Point2 last_{};
  bool started_ = false;
};

// Batch formula at every sample of `path` (S = path[0]): (T, K) row-major.
std::vector<double> posterior_batch(const std::vector<Point2>& goals, const std::vector<Point2>& path, double beta);

// Goals, effector path and prior of a pick_place episode (objects' xy, effector xy).
std::vector<Point2> episode_goals(const data::Episode& ep);
std::vector<Point2> episode_path(const data::Episode& ep);

struct BetaFit {
  double beta = 0.0;
  double log_likelihood = 0.0;  // sum over fitted steps of log P(true goal | prefix)
  int64_t steps = 0;
  int iterations = 0;
};

// Maximum-likelihood beta over the reach phase (start until grab >= 0.5) of the
// given episodes. The log-likelihood is concave in beta; solved by safeguarded
// Newton iterations on its derivative.
BetaFit fit_beta(const std::vector<const data::Episode*>& episodes, double beta_max = 1e4);

// Per-episode fraction of reach-phase steps whose argmax posterior is the true target.
std::vector<double> reach_correct_rates(const std::vector<const data::Episode*>& episodes, double beta,
                                        const GoalPosteriorConfig& cfg = {});

}  // namespace teleintent::baselines
