#include "teleintent/baselines/goal_posterior.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "teleintent/core/error.h"

namespace teleintent::baselines {

namespace {
double dist(Point2 a, Point2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

// Normalises log-weights in place into probabilities `p` (log-sum-exp).
void softmax(const std::vector<double>& logw, std::vector<double>& p) {
  const double m = *std::max_element(logw.begin(), logw.end());
  double s = 0;
  p.resize(logw.size());
  for (size_t i = 0; i < logw.size(); ++i) s += (p[i] = std::exp(logw[i] - m));
  for (double& x : p) x /= s;
}
}  // namespace

GoalPosterior::GoalPosterior(std::vector<Point2> goals, double beta, const GoalPosteriorConfig& cfg,
                             std::vector<double> log_prior)
    : goals_(std::move(goals)), beta_(beta), cfg_(cfg), log_prior_(std::move(log_prior)) {
  if (goals_.empty()) throw Error("GoalPosterior: needs at least one goal");
  if (log_prior_.empty()) log_prior_.assign(goals_.size(), -std::log(double(goals_.size())));
  if (log_prior_.size() != goals_.size()) throw Error("GoalPosterior: prior size differs from the goal count");
  log_p_ = log_prior_;
  softmax(log_p_, post_);
}

void GoalPosterior::reset(Point2 start) {
  log_p_ = log_prior_;
  last_ = start;
  started_ = true;
  normalise();
}

const std::vector<double>& GoalPosterior::update(Point2 x) {
  if (!started_) {
    reset(x);
    return post_;
  }
  const double c = dist(last_, x);  // goal-independent path cost of this step
  for (size_t g = 0; g < goals_.size(); ++g) {
    if (cfg_.discount < 1.0) log_p_[g] = log_prior_[g] + cfg_.discount * (log_p_[g] - log_prior_[g]);
    log_p_[g] -= beta_ * (c + dist(x, goals_[g]) - dist(last_, goals_[g]));
  }
  last_ = x;
  normalise();
  return post_;
}

void GoalPosterior::normalise() {
  // Keep the accumulated log-weights bounded (the shared -beta*c_t terms grow);
  // subtracting a constant from every goal does not change the posterior.
  const double m = *std::max_element(log_p_.begin(), log_p_.end());
  double shift = m - *std::max_element(log_prior_.begin(), log_prior_.end());
  for (double& l : log_p_) l -= shift;
  softmax(log_p_, post_);
  if (cfg_.clip > 0.0) {
    const size_t top = argmax();
    if (post_[top] > cfg_.clip && post_.size() > 1) {
      const double rest = 1.0 - post_[top];
      const double scale = rest > 0 ? (1.0 - cfg_.clip) / rest : 0.0;
      for (size_t g = 0; g < post_.size(); ++g)
        post_[g] = g == top ? cfg_.clip : (rest > 0 ? post_[g] * scale : (1.0 - cfg_.clip) / (post_.size() - 1));
    }
  }
}

size_t GoalPosterior::argmax() const {
  return static_cast<size_t>(std::max_element(post_.begin(), post_.end()) - post_.begin());
}

std::vector<double> posterior_batch(const std::vector<Point2>& goals, const std::vector<Point2>& path, double beta) {
  const size_t K = goals.size();
  std::vector<double> out(path.size() * K), logw(K), p;
  if (path.empty()) return out;
  const Point2 S = path[0];
  for (size_t t = 0; t < path.size(); ++t) {
    for (size_t g = 0; g < K; ++g)
      logw[g] = -beta * (dist(path[t], goals[g]) - dist(S, goals[g])) - std::log(double(K));
    softmax(logw, p);
    std::copy(p.begin(), p.end(), out.begin() + t * K);
  }
  return out;
}

std::vector<Point2> episode_goals(const data::Episode& ep) {
  std::vector<Point2> g;
  for (const auto& o : ep.scene.objects) g.push_back({o.x, o.y});
  return g;
}

std::vector<Point2> episode_path(const data::Episode& ep) {
  std::vector<Point2> p;
  p.reserve(ep.effector_position.size());
  for (const auto& e : ep.effector_position) p.push_back({e[0], e[1]});
  return p;
}

BetaFit fit_beta(const std::vector<const data::Episode*>& episodes, double beta_max) {
  // Per step: c_g = |U - g| - |S - g|; log P(true) = -beta c_true - logsumexp(-beta c).
  // d/dbeta = -c_true + E_p[c];  d2/dbeta2 = -Var_p[c] <= 0 (concave).
  struct Step {
    std::vector<double> c;
    size_t truth;
  };
  std::vector<Step> steps;
  for (const auto* ep : episodes) {
    const auto goals = episode_goals(*ep);
    const auto path = episode_path(*ep);
    const int64_t end = ep->reach_end();
    for (int64_t t = 1; t < end; ++t) {
      Step s{std::vector<double>(goals.size()), static_cast<size_t>(ep->target)};
      for (size_t g = 0; g < goals.size(); ++g) s.c[g] = dist(path[t], goals[g]) - dist(path[0], goals[g]);
      steps.push_back(std::move(s));
    }
  }
  BetaFit fit;
  fit.steps = static_cast<int64_t>(steps.size());
  if (steps.empty())
    throw DataError("no reach-phase steps to fit the goal-posterior baseline's beta on (in every episode the grab "
                    "reaches 0.5 at the first or second sample)");
  auto eval = [&](double beta, double& ll, double& d1, double& d2) {
    ll = d1 = d2 = 0;
    std::vector<double> logw, p;
    for (const auto& s : steps) {
      logw.resize(s.c.size());
      for (size_t g = 0; g < s.c.size(); ++g) logw[g] = -beta * s.c[g];
      softmax(logw, p);
      double m1 = 0, m2 = 0;
      for (size_t g = 0; g < s.c.size(); ++g) {
        m1 += p[g] * s.c[g];
        m2 += p[g] * s.c[g] * s.c[g];
      }
      ll += std::log(std::max(p[s.truth], 1e-300));
      d1 += -s.c[s.truth] + m1;
      d2 += -(m2 - m1 * m1);
    }
  };
  // Bracket the root of the derivative on [0, beta_max], then Newton with bisection fallback.
  double lo = 0.0, hi = beta_max, beta = 10.0, ll, d1, d2;
  eval(lo, ll, d1, d2);
  if (d1 <= 0) {  // likelihood decreasing from 0: the uniform posterior is best
    fit.beta = 0.0;
    fit.log_likelihood = ll;
    return fit;
  }
  eval(hi, ll, d1, d2);
  if (d1 >= 0) {
    fit.beta = hi;
    fit.log_likelihood = ll;
    return fit;
  }
  for (int it = 0; it < 100; ++it) {
    eval(beta, ll, d1, d2);
    fit.iterations = it + 1;
    if (d1 > 0) lo = beta;
    else hi = beta;
    double next = d2 < 0 ? beta - d1 / d2 : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (std::abs(next - beta) < 1e-9 * std::max(1.0, beta) || hi - lo < 1e-9) {
      beta = next;
      break;
    }
    beta = next;
  }
  eval(beta, ll, d1, d2);
  fit.beta = beta;
  fit.log_likelihood = ll;
  return fit;
}

std::vector<double> reach_correct_rates(const std::vector<const data::Episode*>& episodes, double beta,
                                        const GoalPosteriorConfig& cfg) {
  std::vector<double> rates;
  for (const auto* ep : episodes) {
    GoalPosterior gp(episode_goals(*ep), beta, cfg);
    const auto path = episode_path(*ep);
    const int64_t end = std::max<int64_t>(1, ep->reach_end());
    int64_t correct = 0;
    gp.reset(path[0]);
    for (int64_t t = 0; t < end; ++t) {
      if (t > 0) gp.update(path[t]);
      correct += static_cast<int64_t>(gp.argmax()) == ep->target;
    }
    rates.push_back(double(correct) / end);
  }
  return rates;
}

}  // namespace teleintent::baselines
