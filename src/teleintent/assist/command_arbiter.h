// One step of shared autonomy, the same in the closed-loop simulation and at
// run time (docs/assist.md): the predictor's object probabilities choose the
// object the policy heads for, the arbitration gives the robot's share, the
// operator's veto scales it, the blend and the keep-out layer give the
// executed command. closed_loop.cpp drives it from the simulator;
// RuntimeAssist drives it from live samples (`predict --assist`, the ROS
// node's <ns>/cmd_assist).
#pragma once
#include <cstdint>
#include <vector>

#include "teleintent/assist/arbitration.h"
#include "teleintent/assist/policy.h"
#include "teleintent/runtime/target_predictor.h"

namespace teleintent::assist {

// Which of the run-time target predictor's outputs drives the policy.
enum class PredictorOutput { kBaseline, kLstm, kBlended };
PredictorOutput parse_predictor_output(const std::string& name);  // baseline | lstm | blended; ConfigError otherwise
const char* predictor_output_name(PredictorOutput o);

// The Intent of one prediction: no probabilities before the first accepted
// sample; the Beta-LSTM's alpha + beta as the concentration of the learned
// outputs (the baseline has none).
Intent intent_of(const runtime::TargetPrediction& r, PredictorOutput output);

struct AssistCommand {
  int64_t object = -1;   // the object the robot heads for (-1: none)
  double alpha = 0;      // the robot's share, after the operator's veto
  sim::V2 u_operator, u_robot, u;  // world xy velocities (m/s); u is executed
};

class CommandArbiter {
 public:
  // `cfg`: the operator whose duration model times the policy, the gripper radius.
  CommandArbiter(const sim::PickPlaceConfig& cfg, Arbitration a, const ArbitrationParams& p);
  // A new scene; `stream` seeds the detour planner's side choices;
  // `duration_factor`: the operator's speed factor (ObjectPolicy::begin).
  void begin(const data::Scene& scene, uint64_t seed, uint64_t stream, double duration_factor = 1.0);
  // The command for this sample. Without a prediction or outside the reach
  // the operator's command passes unchanged (and unfiltered).
  const AssistCommand& step(const Intent& intent, bool reaching, sim::V2 effector, sim::V2 u_operator, double t,
                            double dt);
  const AssistCommand& last() const { return cmd_; }
  const ObjectPolicy& policy() const { return policy_; }

 private:
  ObjectPolicy policy_;
  Arbitration arb_;
  ArbitrationParams params_;
  Handover handover_;
  bool engaged_ = false;  // the robot has had a share (handover: taken over) in this reach
  sim::V2 last_u_;        // the last executed command
  double t_reach_ = -1;   // when the reach began (-1: not yet)
  double travelled_ = 0;  // executed path since then (m)
  double gripper_radius_;
  std::vector<KeepOut> discs_;
  AssistCommand cmd_;
};

}  // namespace teleintent::assist
