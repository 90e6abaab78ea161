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
//                  uses (a predictor without a Beta has none: a = 0).
// The operator keeps the last word: a is scaled by (1 + cos theta) / 2,
// theta the angle between the two commands, so assistance that pulls against
// the operator fades and the operator's correction wins.
#pragma once
#include <string>
#include <vector>

#include "teleintent/sim/trajectory.h"

namespace teleintent::assist {

struct ArbitrationParams {
  double alpha_max = 0.7;
  double p_lo = 0.4, p_hi = 0.9;    // ramp
  double h_lo = 0.2, h_hi = 0.8;    // entropy (normalised by log K)
  double c_lo = 5.0, c_hi = 60.0;   // concentration alpha + beta
  bool yield_to_operator = true;    // the (1 + cos) / 2 factor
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
    v.require(p_hi > p_lo, "p_hi", "p_hi > p_lo");
    v.require(h_hi > h_lo, "h_hi", "h_hi > h_lo");
    v.require(c_hi > c_lo, "c_hi", "c_hi > c_lo");
  }
};

enum class Arbitration { kRamp, kEntropy, kConcentration };
Arbitration parse_arbitration(const std::string& name);  // throws ConfigError
const char* arbitration_name(Arbitration a);
const std::vector<std::string>& arbitration_names();

// What a predictor says at one sample.
struct Intent {
  std::vector<double> p;     // object probabilities (empty: no prediction)
  double concentration = 0;  // alpha + beta of its Beta (0: it has none; infinity: certain)
};

// The robot's share a before the operator's veto (0 without a prediction).
double confidence_alpha(Arbitration a, const ArbitrationParams& p, const Intent& intent);
// The share after it: (1 + cos) / 2 of the angle between the commands (1
// when either is zero).
double yield_factor(sim::V2 u_operator, sim::V2 u_robot);
// The executed command.
sim::V2 blend(sim::V2 u_operator, sim::V2 u_robot, double alpha);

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
