#include "teleintent/assist/command_arbiter.h"

#include <algorithm>

#include "teleintent/core/error.h"

namespace teleintent::assist {

PredictorOutput parse_predictor_output(const std::string& name) {
  if (name == "baseline") return PredictorOutput::kBaseline;
  if (name == "lstm") return PredictorOutput::kLstm;
  if (name == "blended") return PredictorOutput::kBlended;
  throw ConfigError("predictor output '" + name + "': expected one of baseline|lstm|blended");
}

const char* predictor_output_name(PredictorOutput o) {
  return o == PredictorOutput::kBaseline ? "baseline" : o == PredictorOutput::kLstm ? "lstm" : "blended";
}

Intent intent_of(const runtime::TargetPrediction& r, PredictorOutput output) {
  Intent i;
  if (r.steps == 0) return i;  // nothing accepted yet
  const auto& src = output == PredictorOutput::kBaseline ? r.baseline_p
                    : output == PredictorOutput::kLstm   ? r.lstm_p
                                                         : r.blended_p;
  i.p.assign(src.begin(), src.begin() + r.K);
  if (output != PredictorOutput::kBaseline) i.concentration = r.alpha + r.beta;  // the Beta-LSTM's, which the blend reads
  return i;
}

CommandArbiter::CommandArbiter(const sim::PickPlaceConfig& cfg, Arbitration a, const ArbitrationParams& p)
    : policy_(cfg), arb_(a), params_(p), gripper_radius_(cfg.scene.gripper_radius) {}

void CommandArbiter::begin(const data::Scene& scene, uint64_t seed, uint64_t stream, double duration_factor) {
  policy_.begin(scene, seed, stream, duration_factor);
  discs_.clear();
  for (const auto& ob : scene.obstacles) discs_.push_back({{ob.x, ob.y}, ob.radius + gripper_radius_});
  cmd_ = {};
}

const AssistCommand& CommandArbiter::step(const Intent& intent, bool reaching, sim::V2 effector, sim::V2 u_operator,
                                          double t, double dt) {
  cmd_ = {};
  cmd_.u_operator = u_operator;
  if (reaching && !intent.p.empty()) {
    cmd_.object = std::max_element(intent.p.begin(), intent.p.end()) - intent.p.begin();
    cmd_.u_robot = policy_.command(effector, cmd_.object, t);
    cmd_.alpha = confidence_alpha(arb_, params_, intent);
    if (params_.yield_to_operator) cmd_.alpha *= yield_factor(u_operator, cmd_.u_robot);
  }
  const sim::V2 u = blend(u_operator, cmd_.u_robot, cmd_.alpha);
  cmd_.u = cmd_.alpha > 0 ? keep_out(effector, u, dt, discs_) : u;  // the operator alone is not filtered
  return cmd_;
}

}  // namespace teleintent::assist
