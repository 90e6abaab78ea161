#include <catch2/catch.hpp>

#include <cmath>

#include "teleintent/baselines/goal_posterior.h"
#include "teleintent/core/rng.h"
#include "teleintent/eval/dataset_summary.h"
#include "teleintent/sim/simulate.h"

using namespace teleintent;
using namespace teleintent::baselines;

namespace {
std::vector<Point2> random_path(Rng& r, int n) {
  std::vector<Point2> p{{0, 0}};
  for (int i = 1; i < n; ++i) p.push_back({p.back().x + r.normal(0.0, 0.01), p.back().y + std::abs(r.normal(0.01, 0.01))});
  return p;
}
const std::vector<Point2> kGoals{{-0.2, 0.55}, {0.0, 0.55}, {0.2, 0.55}};
}  // namespace

TEST_CASE("the incremental update telescopes to the batch formula", "[baseline]") {
  Rng r(4);
  for (double beta : {0.0, 1.0, 16.0, 80.0}) {
    const auto path = random_path(r, 120);
    const auto batch = posterior_batch(kGoals, path, beta);
    GoalPosterior gp(kGoals, beta);
    gp.reset(path[0]);
    for (size_t t = 0; t < path.size(); ++t) {
      const auto& p = t == 0 ? gp.posterior() : gp.update(path[t]);
      double sum = 0;
      for (size_t g = 0; g < kGoals.size(); ++g) {
        CHECK(p[g] == Approx(batch[t * 3 + g]).margin(1e-12));
        sum += p[g];
      }
      CHECK(sum == Approx(1.0).margin(1e-12));
    }
  }
}

TEST_CASE("the posterior matches the closed form softmax(-beta(|U-g| - |S-g|))", "[baseline]") {
  const std::vector<Point2> path{{0, 0}, {0.1, 0.3}};
  const auto p = posterior_batch(kGoals, path, 10.0);
  double w[3], s = 0;
  for (int g = 0; g < 3; ++g) {
    const double c = std::hypot(0.1 - kGoals[g].x, 0.3 - kGoals[g].y) - std::hypot(kGoals[g].x, kGoals[g].y);
    s += (w[g] = std::exp(-10.0 * c));
  }
  for (int g = 0; g < 3; ++g) CHECK(p[3 + g] == Approx(w[g] / s).margin(1e-12));
  CHECK(p[0] == Approx(1.0 / 3));  // at S every goal is equally likely
  CHECK(p[5] > p[3]);              // moving right favours the right goal
}

TEST_CASE("clip caps the top goal and discount forgets old evidence", "[baseline]") {
  Rng r(8);
  const auto path = random_path(r, 200);
  GoalPosteriorConfig clip;
  clip.clip = 0.99;
  GoalPosterior a(kGoals, 200.0, clip), plain(kGoals, 200.0);
  a.reset(path[0]);
  plain.reset(path[0]);
  double top_plain = 0;
  for (size_t t = 1; t < path.size(); ++t) {
    const auto& p = a.update(path[t]);
    CHECK(*std::max_element(p.begin(), p.end()) <= 0.99 + 1e-12);
    CHECK(p[0] + p[1] + p[2] == Approx(1.0));
    const auto& q = plain.update(path[t]);
    top_plain = std::max(top_plain, *std::max_element(q.begin(), q.end()));
  }
  CHECK(top_plain > 0.99);
  GoalPosteriorConfig disc;
  disc.discount = 0.5;
  GoalPosterior d(kGoals, 50.0, disc);
  d.reset({0, 0});
  for (int i = 0; i < 40; ++i) d.update({0.2, 0.01 * i});  // evidence then standing still
  for (int i = 0; i < 40; ++i) d.update({0.2, 0.4});
  const auto p = d.posterior();
  CHECK(p[0] + p[1] + p[2] == Approx(1.0));
  CHECK(p[2] == Approx(1.0 / 3).margin(1e-6));  // standing still adds nothing; old evidence decayed away
}

TEST_CASE("beta is the maximum-likelihood value on the training episodes", "[baseline]") {
  sim::PickPlaceConfig cfg;
  cfg.episodes = 60;
  cfg.splits.test_per_group = 0;
  const auto d = sim::simulate_pick_place(cfg, 2, 2);
  std::vector<const data::Episode*> eps;
  for (const auto& e : d.dataset.episodes) eps.push_back(&e);
  const auto fit = fit_beta(eps);
  CHECK(fit.beta > 1.0);
  CHECK(fit.beta < 200.0);
  CHECK(fit.steps > 1000);
  // The fitted beta beats its neighbours.
  auto ll = [&](double b) {
    double s = 0;
    for (const auto* ep : eps) {
      const auto path = episode_path(*ep);
      const auto p = posterior_batch(episode_goals(*ep), path, b);
      for (int64_t t = 1; t < ep->reach_end(); ++t) s += std::log(p[t * 3 + ep->target]);
    }
    return s;
  };
  CHECK(fit.log_likelihood == Approx(ll(fit.beta)).epsilon(1e-9));
  CHECK(ll(fit.beta) > ll(fit.beta * 1.05));
  CHECK(ll(fit.beta) > ll(fit.beta * 0.95));
}

TEST_CASE("calibration guard: the default simulator scores 65-80 % reach-phase correct rate", "[baseline]") {
  const auto d = sim::simulate_pick_place(sim::PickPlaceConfig{}, 1, 2);
  const auto s = eval::summarize(d.dataset, 1);
  INFO("beta " << s.beta.beta << " test rate " << s.test_rate.estimate << " all " << s.all_rate);
  CHECK(s.score_split == "test");
  CHECK(s.test_rate.estimate >= 0.65);
  CHECK(s.test_rate.estimate <= 0.80);
  CHECK(s.all_rate >= 0.65);
  CHECK(s.all_rate <= 0.80);
  CHECK(s.in_band());
}
