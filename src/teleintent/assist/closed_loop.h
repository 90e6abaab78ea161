// The closed loop of shared autonomy in scenario A (docs/assist.md): the
// simulated operator (sim/pick_place.h, simulate_assisted_episode) drives,
// a predictor reads the same samples through the run-time API, the policy
// heads for the predicted object and the arbitration blends the two commands.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "teleintent/assist/command_arbiter.h"
#include "teleintent/runtime/target_predictor.h"
#include "teleintent/sim/pick_place.h"

namespace teleintent::assist {

// What drives the robot: the operator's object as a predictor sees it, sample by sample.
class IntentSource {
 public:
  virtual ~IntentSource() = default;
  virtual void begin(const data::Scene& scene) = 0;
  virtual Intent step(const sim::AssistStep& s) = 0;
};

// No prediction: no assistance.
std::unique_ptr<IntentSource> make_no_intent();
// The operator's object (it knows goal switches too), with certainty.
std::unique_ptr<IntentSource> make_oracle();
// One output of a run-time target predictor (runtime/target_predictor.h),
// fed each sample as a robot would feed it.
std::unique_ptr<IntentSource> make_runtime_intent(runtime::TargetPredictor& predictor, PredictorOutput output);

// The predictors of `assist.predictors`, in report order.
const std::vector<std::string>& predictor_names();

// One sample of an assisted episode (the trace of the figures).
struct TracePoint {
  double t = 0, alpha = 0;
  sim::V2 effector;
  int64_t predicted = -1;
};

// The outcome of one assisted episode (definitions in docs/assist.md).
struct Outcome {
  int64_t index = 0;
  std::string style;
  bool success = false;        // the operator's object grasped and placed at the goal in time
  bool collided = false;       // the gripper's disc entered an obstacle
  bool collided_in_reach = false;  // ... during the reach (where the robot has a share)
  bool wrong_object = false;   // the grab started on another object
  double time_s = 0;           // start to placement (the episode's end when never placed)
  double path_m = 0;           // executed gripper path until then
  double effort = 0;           // integral of |operator command| dt (m)
  double mean_alpha = 0;       // mean robot share over the reach
  double onset_s = -1;         // reach time when the robot's share first reached 0.5 (-1: never)
  bool onset_right = false;    // the robot's object then was the operator's
  std::vector<TracePoint> trace;  // filled when asked for
};

// Episode `index` of (cfg, seed) in closed loop with `source` and `arbitration`.
Outcome run_assisted_episode(const sim::PickPlaceConfig& cfg, uint64_t seed, int64_t index, IntentSource& source,
                             Arbitration arbitration, const ArbitrationParams& params, bool trace = false);

}  // namespace teleintent::assist
