#include "teleintent/sim/operator_style.h"

#include <algorithm>

#include "teleintent/core/error.h"
#include "teleintent/core/rng.h"

namespace teleintent::sim {

const std::vector<std::string>& operator_styles() {
  static const std::vector<std::string> s{"default", "cautious", "fast", "curved", "tremor", "delayed", "drift"};
  return s;
}

namespace {

// Slow and cautious (Fitts 1954: slower movements are more accurate): longer
// legs, wider obstacle clearance, more hesitations, and a pause when the
// gripper comes near an obstacle.
void cautious(OperatorConfig& o) {
  o.duration_base_s *= 1.5;
  o.duration_per_m *= 1.6;
  o.leg_duration_s = {2.5, 6.0};
  o.via_margin_mean = 0.06;
  o.hesitation_prob = 0.5;
  o.noise_signal = 0.07;
  o.pause_near_obstacle_m = 0.05;
  o.pause_speed = {0.0, 0.15};
  o.pause_duration_s = {0.3, 0.8};
}

// Fast and direct: short legs that hug the obstacles, few hesitations, and the
// larger signal-dependent noise of faster movements (Harris & Wolpert 1998).
void fast(OperatorConfig& o) {
  o.duration_base_s *= 0.5;
  o.duration_per_m *= 0.55;
  o.leg_duration_s = {0.8, 2.5};
  o.via_margin_mean = 0.02;
  o.via_margin_sd = 0.005;
  o.hesitation_prob = 0.05;
  o.noise_signal = 0.15;
}

// Curved, not minimum-jerk: the hand follows a point that bows sideways on a
// smooth detour (an extra via point beside the first leg), with an earlier
// speed peak.
void curved(OperatorConfig& o) {
  o.curve_offset_m = {0.04, 0.10};
  o.time_warp = 0.7;
}

// Higher tremor: a 5-8 Hz oscillation of 3 mm (essential tremor, 4-12 Hz,
// Elble 2003) and larger constant motor noise.
void tremor(OperatorConfig& o) {
  o.tremor_amp_m = 0.003;
  o.tremor_hz = {5.0, 8.0};
  o.noise_const_m = 0.003;
}

// Longer reaction and visuomotor delay: 0.3-0.8 s before the reach starts
// (choice reaction times), 250 ms feedback delay, slower re-planning.
void delayed(OperatorConfig& o) {
  o.start_delay_s = {0.3, 0.8};
  o.delay_s = 0.25;
  o.replan_period_s = 0.25;
  o.correction_duration_s = {0.25, 0.4};
}

// Another hand start and height drift: +-15 cm in x and z, 10-40 cm high, a
// larger slow wander and a linear height drift.
void drift(OperatorConfig& o) {
  o.hand_start_x = {-0.15, 0.15};
  o.hand_start_z = {-0.15, 0.15};
  o.hand_start_height = {0.10, 0.40};
  o.height_wander_m = 0.04;
  o.height_drift_mps = 0.02;
}

}  // namespace

OperatorConfig apply_operator_style(const OperatorConfig& base, const std::string& style) {
  OperatorConfig o = base;
  o.style = style;
  if (style == "default") return o;
  if (style == "cautious") cautious(o);
  else if (style == "fast") fast(o);
  else if (style == "curved") curved(o);
  else if (style == "tremor") tremor(o);
  else if (style == "delayed") delayed(o);
  else if (style == "drift") drift(o);
  else throw ConfigError("sim.operator.style: expected one operator style (default, cautious, fast, curved, tremor, delayed, drift), got '" + style + "'");
  return o;
}

std::string episode_operator_style(const OperatorConfig& op, uint64_t seed, int64_t index) {
  if (op.style != "mixed") return op.style;
  if (op.styles.empty()) throw ConfigError("sim.operator.styles: expected at least one style for style 'mixed'");
  // A stream of its own (far from the episodes' 1000003 + index), so the
  // episode's own draws are exactly those of the chosen style.
  Rng rng(seed, (1ull << 40) + static_cast<uint64_t>(index));
  return op.styles[rng.uniform_int(0, static_cast<int64_t>(op.styles.size()) - 1)];
}

}  // namespace teleintent::sim
