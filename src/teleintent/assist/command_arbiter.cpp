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
    : policy_(cfg), arb_(a), params_(p), handover_(p), gripper_radius_(cfg.scene.gripper_radius) {}

void CommandArbiter::begin(const data::Scene& scene, uint64_t seed, uint64_t stream, double duration_factor) {
  policy_.begin(scene, seed, stream, duration_factor);
  handover_.reset();
  engaged_ = false;
  last_u_ = {};
  t_reach_ = -1;
  travelled_ = 0;
  discs_.clear();
  for (const auto& ob : scene.obstacles) discs_.push_back({{ob.x, ob.y}, ob.radius + gripper_radius_});
  cmd_ = {};
}

const AssistCommand& CommandArbiter::step(const Intent& intent, bool reaching, sim::V2 effector, sim::V2 u_operator,
                                          double t, double dt) {
  cmd_ = {};
  cmd_.u_operator = u_operator;
  if (reaching && t_reach_ < 0) t_reach_ = t;
  if (reaching && !intent.p.empty()) {
    cmd_.object = std::max_element(intent.p.begin(), intent.p.end()) - intent.p.begin();
    cmd_.u_robot = policy_.command(effector, cmd_.object, t);
    if (arb_ == Arbitration::kHandover) {
      const bool had = handover_.owner() >= 0;
      cmd_.alpha = handover_.step(cmd_.object, intent.p[static_cast<size_t>(cmd_.object)], u_operator, cmd_.u_robot, dt);
      if (!had && handover_.owner() >= 0) {  // taken over: go on at the pace of the movement under way
        policy_.take_over(effector, cmd_.object, t, last_u_, t_reach_, travelled_);
        cmd_.u_robot = policy_.command(effector, cmd_.object, t);
        engaged_ = true;
      }
    } else {
      cmd_.alpha = confidence_alpha(arb_, params_, intent);
      if (params_.yield_to_operator) cmd_.alpha *= yield_factor(u_operator, cmd_.u_robot);
      engaged_ = engaged_ || cmd_.alpha > 0;
    }
  } else {
    handover_.hand_back();  // no prediction, the reach over or the effector lost: the operator's (refusals kept)
  }
  const sim::V2 u = blend(u_operator, cmd_.u_robot, cmd_.alpha);
  // The operator alone is not filtered until the robot first has a share in
  // the reach; from then on the rest of the reach is, whatever the share (the
  // operator takes back a gripper the robot drove, after a veto or a blend
  // whose share fell to 0 near an obstacle).
  const bool filter = cmd_.alpha > 0 || (engaged_ && reaching);
  cmd_.u = filter ? keep_out(effector, u, dt, discs_) : u;
  last_u_ = cmd_.u;
  if (reaching) travelled_ += cmd_.u.norm() * dt;
  return cmd_;
}

}  // namespace teleintent::assist
