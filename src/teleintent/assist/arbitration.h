// Arbitration of shared autonomy (docs/assist.md): the executed command is the
// linear blend u = (1 - a) u_operator + a u_robot (policy blending, Dragan &
// Srinivasa 2013), with the robot's share a from the predictor's confidence
// in the object it heads for:
//   ramp           a = a_max * clamp((p_top - p_lo) / (p_hi - p_lo), 0, 1)
//                  (Dragan & Srinivasa's confidence ramp);
//   entropy        a = a_max * clamp((h_hi - H / log K) / (h_hi - h_lo), 0, 1),
//                  H the entropy of the object probabilities;
//   concentration  a = a_max * clamp(log(c / c_lo) / log(c_hi / c_lo), 0, 1),
//                  c = alpha + beta of the Beta-LSTM's distribution over the
//                  object line: the uncertainty the thesis models and never
//                  uses (a predictor without a Beta has none: a = 0);
//   handover       a = 0 until the top probability has stayed at or above
//                  handover_p for handover_dwell_s on one object, then a
//                  ramps to handover_alpha over handover_ramp_s: the robot
//                  takes the reach over instead of blending in proportion
//                  (a middling share costs time even toward the right
//                  object, docs/assist.md "What the blend costs"). The
//                  operator takes it back by commanding, for veto_s, more
//                  than veto_speed m/s that the robot's command does not
//                  cover (the part beyond its projection on the robot's
//                  direction); that object is then refused for the rest of
//                  the reach. A change of the top object also hands back.
// The operator keeps the last word: a is scaled by (1 + cos theta) / 2,
// theta the angle between the two commands, so assistance that pulls against
// the operator fades and the operator's correction wins.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "teleintent/sim/trajectory.h"

namespace teleintent::assist {

struct ArbitrationParams {
  double alpha_max = 0.7;
  double p_lo = 0.4, p_hi = 0.9;    // ramp
  double h_lo = 0.2, h_hi = 0.8;    // entropy (normalised by log K)
  double c_lo = 5.0, c_hi = 60.0;   // concentration alpha + beta
  bool yield_to_operator = true;    // the (1 + cos) / 2 factor (not for handover)
  double handover_p = 0.8, handover_dwell_s = 0.2, handover_ramp_s = 0.1, handover_alpha = 1.0;
  double veto_speed = 0.3, veto_s = 0.2;  // m/s not covered by the robot's command, for s
  template <class V>
  void visit(V& v) {
    v("alpha_max", alpha_max, 0.0, 1.0, "largest share of the robot's command in the blend");
    v("p_lo", p_lo, 0.0, 1.0, "ramp: top probability at which assistance starts");
    v("p_hi", p_hi, 0.0, 1.0, "ramp: top probability at which it reaches alpha_max");
    v("h_lo", h_lo, 0.0, 1.0, "entropy: normalised entropy at or below which assistance is alpha_max");
    v("h_hi", h_hi, 0.0, 1.0, "entropy: normalised entropy at or above which there is none");
    v("c_lo", c_lo, 1e-3, 1e6, "concentration: alpha + beta at which assistance starts");
    v("c_hi", c_hi, 1e-3, 1e6, "concentration: alpha + beta at which it reaches alpha_max");
    v("yield_to_operator", yield_to_operator, "scale the robot's share by (1 + cos) / 2 of the angle between the commands");
    v("handover_p", handover_p, 0.0, 1.0, "handover: top probability at or above which the robot may take over");
    v("handover_dwell_s", handover_dwell_s, 0.0, 10.0, "handover: seconds the same object must stay at or above handover_p");
    v("handover_ramp_s", handover_ramp_s, 0.0, 10.0, "handover: seconds over which the robot's share rises to handover_alpha");
    v("handover_alpha", handover_alpha, 0.0, 1.0, "handover: the robot's share once it has taken over");
    v("veto_speed", veto_speed, 0.0, 10.0, "handover: operator command (m/s) beyond the robot's direction that takes the reach back");
    v("veto_s", veto_s, 0.0, 10.0, "handover: seconds it must last");
    v.require(p_hi > p_lo, "p_hi", "p_hi > p_lo");
    v.require(h_hi > h_lo, "h_hi", "h_hi > h_lo");
    v.require(c_hi > c_lo, "c_hi", "c_hi > c_lo");
  }
};

enum class Arbitration { kRamp, kEntropy, kConcentration, kHandover };
Arbitration parse_arbitration(const std::string& name);  // throws ConfigError
const char* arbitration_name(Arbitration a);
const std::vector<std::string>& arbitration_names();

// What a predictor says at one sample.
struct Intent {
  std::vector<double> p;     // object probabilities (empty: no prediction)
  double concentration = 0;  // alpha + beta of its Beta (0: it has none; infinity: certain)
};

// The robot's share a before the operator's veto (0 without a prediction;
// handover has state and takes its share from Handover below).
double confidence_alpha(Arbitration a, const ArbitrationParams& p, const Intent& intent);
// The share after it: (1 + cos) / 2 of the angle between the commands (1
// when either is zero).
double yield_factor(sim::V2 u_operator, sim::V2 u_robot);
// The executed command.
sim::V2 blend(sim::V2 u_operator, sim::V2 u_robot, double alpha);

// The part of the operator's command that the robot's does not cover: u_op
// minus its projection on the robot's direction where that projection is
// positive (all of u_op when the robot commands nothing).
double uncovered_speed(sim::V2 u_operator, sim::V2 u_robot);

// The handover arbitration's state over one reach (see the top of the file).
class Handover {
 public:
  explicit Handover(const ArbitrationParams& p) : p_(p) {}
  void reset();      // a new scene: nothing taken over, nothing refused
  void hand_back() { release(false); }  // back to the operator (no refusal)
  // The robot's share at this sample: `object` the top object (-1: none),
  // `p_top` its probability.
  double step(int64_t object, double p_top, sim::V2 u_operator, sim::V2 u_robot, double dt);
  int64_t owner() const { return owner_; }  // the object the robot has taken over for (-1: none)
  bool refused(int64_t object) const;

 private:
  void release(bool refuse);
  ArbitrationParams p_;
  int64_t candidate_ = -1, owner_ = -1;
  double held_s_ = 0, share_ = 0, vetoing_s_ = 0;
  std::vector<int64_t> refused_;
};

// A disc the gripper's centre must stay out of (an obstacle's radius plus the
// gripper's).
struct KeepOut {
  sim::V2 c;
  double r;
};
// The safety layer under the blend: where the step u dt would carry the
// gripper at p into a disc, the velocity's component toward that disc's
// centre is removed (it slides along the boundary instead). A command that
// stays out is returned unchanged.
sim::V2 keep_out(sim::V2 p, sim::V2 u, double dt, const std::vector<KeepOut>& discs);

}  // namespace teleintent::assist
