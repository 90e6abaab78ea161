#include "teleintent/assist/closed_loop.h"

#include "teleintent/sim/operator_style.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace teleintent::assist {

using sim::V2;

const std::vector<std::string>& predictor_names() {
  static const std::vector<std::string> n{"none", "baseline", "lstm", "blended", "oracle"};
  return n;
}

namespace {

// The config of episode `index` with its operator style applied, as the
// simulator applies it: the robot times its moves with this operator's model.
sim::PickPlaceConfig styled(const sim::PickPlaceConfig& cfg, uint64_t seed, int64_t index) {
  if (cfg.op.style == "default") return cfg;
  sim::PickPlaceConfig c = cfg;
  c.op = sim::apply_operator_style(cfg.op, sim::episode_operator_style(cfg.op, seed, index));
  return c;
}

class NoIntent : public IntentSource {
 public:
  void begin(const data::Scene&) override {}
  Intent step(const sim::AssistStep&) override { return {}; }
};

class Oracle : public IntentSource {
 public:
  void begin(const data::Scene& scene) override { K_ = scene.objects.size(); }
  Intent step(const sim::AssistStep& s) override {
    Intent i;
    i.p.assign(K_, 0.0);
    i.p[static_cast<size_t>(s.intended)] = 1.0;
    i.concentration = std::numeric_limits<double>::infinity();
    return i;
  }

 private:
  size_t K_ = 0;
};

class RuntimeIntent : public IntentSource {
 public:
  RuntimeIntent(runtime::TargetPredictor& p, PredictorOutput o) : p_(p), out_(o) {}
  void begin(const data::Scene& scene) override { p_.reset(scene); }
  Intent step(const sim::AssistStep& s) override {
    return intent_of(p_.step(runtime::episode_sample(*s.episode, s.k)), out_);
  }

 private:
  runtime::TargetPredictor& p_;
  PredictorOutput out_;
};

// The assistance of one episode: the predictor read every sample, the
// arbiter's command executed.
class SharedControl : public sim::Assistance {
 public:
  SharedControl(const sim::PickPlaceConfig& cfg, IntentSource& src, Arbitration a, const ArbitrationParams& p,
                uint64_t seed, int64_t index, bool trace)
      : arbiter_(styled(cfg, seed, index), a, p), src_(src), seed_(seed), index_(index), trace_(trace) {}
  void begin(const data::Scene& scene, double speed_factor) override {
    arbiter_.begin(scene, seed_, 7000003ull + static_cast<uint64_t>(index_), speed_factor);
    src_.begin(scene);
  }
  V2 execute(const sim::AssistStep& s) override {
    const Intent intent = src_.step(s);  // every sample, as at run time (carry included)
    const auto& c = arbiter_.step(intent, s.reaching, s.effector, s.operator_velocity, s.t, s.dt);
    if (s.reaching) {
      if (reach_t0_ < 0) reach_t0_ = s.t;
      alpha_sum_ += c.alpha, reach_steps_ += 1;
      if (onset_s < 0 && c.alpha >= 0.5) onset_s = s.t - reach_t0_, onset_right = c.object == s.intended;
    }
    if (trace_) points.push_back({s.t, c.alpha, s.effector, c.object});
    return c.u;
  }
  double mean_alpha() const { return reach_steps_ > 0 ? alpha_sum_ / reach_steps_ : 0.0; }
  std::vector<TracePoint> points;
  double onset_s = -1;  // Outcome::onset_s
  bool onset_right = false;

 private:
  CommandArbiter arbiter_;
  IntentSource& src_;
  uint64_t seed_;
  int64_t index_;
  bool trace_;
  double alpha_sum_ = 0, reach_steps_ = 0, reach_t0_ = -1;
};

}  // namespace

std::unique_ptr<IntentSource> make_no_intent() { return std::make_unique<NoIntent>(); }
std::unique_ptr<IntentSource> make_oracle() { return std::make_unique<Oracle>(); }
std::unique_ptr<IntentSource> make_runtime_intent(runtime::TargetPredictor& p, PredictorOutput o) {
  return std::make_unique<RuntimeIntent>(p, o);
}

Outcome run_assisted_episode(const sim::PickPlaceConfig& cfg, uint64_t seed, int64_t index, IntentSource& source,
                             Arbitration arbitration, const ArbitrationParams& params, bool trace) {
  SharedControl control(cfg, source, arbitration, params, seed, index, trace);
  const auto ep = sim::simulate_assisted_episode(cfg, seed, index, control);
  const auto& tr = ep.truth;
  Outcome o;
  o.index = index;
  o.style = ep.episode.operator_style.empty() ? cfg.op.style : ep.episode.operator_style;
  o.success = tr.placed_s > 0 && tr.grasped == ep.episode.target;
  o.collided = tr.collided;
  o.collided_in_reach = tr.collided_in_reach;
  o.wrong_object = tr.grasped >= 0 && tr.grasped != ep.episode.target;
  o.time_s = tr.placed_s > 0 ? tr.placed_s - ep.episode.time.front() : ep.episode.time.back() - ep.episode.time.front();
  o.path_m = tr.path_length_m;
  o.effort = tr.effort;
  o.mean_alpha = control.mean_alpha();
  o.onset_s = control.onset_s;
  o.onset_right = control.onset_right;
  o.trace = std::move(control.points);
  return o;
}

}  // namespace teleintent::assist
