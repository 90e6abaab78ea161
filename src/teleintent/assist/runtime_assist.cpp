#include "teleintent/assist/runtime_assist.h"

#include <spdlog/spdlog.h>

#include <cmath>

#include "teleintent/assist/assist_run.h"
#include "teleintent/core/config.h"
#include "teleintent/core/error.h"

namespace teleintent::assist {

RuntimeAssist::RuntimeAssist(const sim::PickPlaceConfig& sim, Arbitration a, const ArbitrationParams& p,
                             PredictorOutput o)
    : arbiter_(sim, a, p), output_(o), arbitration_(a), gain_(sim.op.gain), default_dt_(1.0 / sim.rate_hz) {}

void RuntimeAssist::reset(const data::Scene& scene) {
  arbiter_.begin(scene, 0, 7000003ull);
  reaching_ = true;
  have_prev_ = false;
}

const AssistCommand& RuntimeAssist::step(const runtime::TargetPrediction& prediction, const runtime::HandSample& s,
                                         const sim::V2* command) {
  const bool tracked = s.tracked && std::isfinite(s.velocity[0]) && std::isfinite(s.velocity[2]);
  sim::V2 u_op{};
  if (command)
    u_op = *command;
  else if (tracked)
    u_op = sim::V2{s.velocity[0], 0.0 - s.velocity[2]} * gain_;  // 0 - v: no -0 in the output
  if (tracked && std::isfinite(s.grab) && s.grab >= 0.5f) reaching_ = false;  // grasped: the reach is over
  const double dt = have_prev_ && s.time > t_prev_ ? s.time - t_prev_ : default_dt_;
  if (!have_prev_ || s.time > t_prev_) t_prev_ = s.time, have_prev_ = true;
  const sim::V2 effector{s.effector[0], s.effector[1]};
  const bool located = std::isfinite(effector.x) && std::isfinite(effector.y);
  return arbiter_.step(intent_of(prediction, output_), reaching_ && located, located ? effector : sim::V2{}, u_op,
                       s.time, dt);
}

const AssistCommand& RuntimeAssist::missing(const runtime::TargetPrediction& prediction, double time) {
  runtime::HandSample s;
  s.time = time;
  s.tracked = false;
  s.effector = {NAN, NAN, NAN};  // the message carries no effector either
  return step(prediction, s);
}

std::unique_ptr<RuntimeAssist> make_runtime_assist(const std::string& arbitration, const std::string& output,
                                                   const std::string& config_file) {
  const YAML::Node root = config_file.empty() ? YAML::Node(YAML::NodeType::Map) : config::load_file(config_file);
  AssistRunConfig cfg;
  try {
    cfg = config::resolve<AssistRunConfig>(root);
  } catch (const ConfigError& e) {
    throw ConfigError(config_file + ": " + e.what());
  }
  // the file may be the `assist` command's own YAML: say which of its keys run time leaves unused
  std::string unused;
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key == "assist" && kv.second.IsMap()) {
      for (const auto& a : kv.second)
        if (a.first.as<std::string>() != "arbitration") unused += (unused.empty() ? "" : ", ") + key + "." + a.first.as<std::string>();
    } else if (key != "sim") {
      unused += (unused.empty() ? "" : ", ") + key;
    }
  }
  if (!unused.empty())
    spdlog::warn("{}: run time uses assist.arbitration.* and sim.* only; not used here: {}", config_file, unused);
  return std::make_unique<RuntimeAssist>(cfg.sim, parse_arbitration(arbitration), cfg.assist.arbitration,
                                         parse_predictor_output(output));
}

}  // namespace teleintent::assist
