// Shared autonomy at run time (docs/assist.md, "At run time"): after the
// run-time target predictor's step for a sample, the command the robot
// executes, by the same CommandArbiter as the closed-loop simulation.
// `predict --assist` prints it per sample; the ROS node publishes it as a
// geometry_msgs/Twist on <ns>/cmd_assist.
//
// The operator's command is the hand's velocity through the simulator's
// teleoperation mapping (world x = gain * v_x, world y = -gain * v_z, sensor
// frame; sim.operator.gain), 0 while the hand is untracked, unless the caller
// passes the command its teleoperation stack computed. Assistance acts during
// the reach: from the scene until the hand's grab first reaches 0.5 (the
// grasp), then the operator's command passes alone until the next scene or
// reset. A sample without a finite effector position gets no assistance.
#pragma once
#include <cstdint>
#include <memory>
#include <string>

#include "teleintent/assist/command_arbiter.h"

namespace teleintent::assist {

class RuntimeAssist {
 public:
  RuntimeAssist(const sim::PickPlaceConfig& sim, Arbitration a, const ArbitrationParams& p, PredictorOutput o);
  void reset(const data::Scene& scene);
  // `command`: the operator's command (world xy, m/s), or nullptr for the
  // hand velocity through the mapping above.
  const AssistCommand& step(const runtime::TargetPrediction& prediction, const runtime::HandSample& s,
                            const sim::V2* command = nullptr);
  // A sample that did not arrive at `time`: the operator's command is 0.
  const AssistCommand& missing(const runtime::TargetPrediction& prediction, double time);
  bool reaching() const { return reaching_; }
  PredictorOutput output() const { return output_; }
  Arbitration arbitration() const { return arbitration_; }

 private:
  CommandArbiter arbiter_;
  PredictorOutput output_;
  Arbitration arbitration_;
  double gain_, default_dt_;
  bool reaching_ = true;
  double t_prev_ = 0;
  bool have_prev_ = false;
};

// From the CLI's --assist ARBITRATION, --assist-output and --assist-config
// (YAML in the `assist` command's format: its assist.arbitration.* and sim.*;
// '' = the built-in values). ConfigError on a bad name, key or value.
std::unique_ptr<RuntimeAssist> make_runtime_assist(const std::string& arbitration, const std::string& output,
                                                   const std::string& config_file);

}  // namespace teleintent::assist
