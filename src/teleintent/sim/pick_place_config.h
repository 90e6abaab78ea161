// Configuration of the simulated pick-and-place operator (scenario A,
// BRIEF §3). Every parameter is a config key; the doc string of each says
// where its default comes from. Ranges [a, b] are sampled uniformly per
// episode unless the doc says otherwise.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace teleintent::sim {

using Range = std::array<double, 2>;

struct SceneConfig {
  int num_objects = 3;
  Range line_distance{0.50, 0.60};
  Range line_center_x{-0.08, 0.08};
  Range line_angle_deg{-15, 15};
  Range object_spacing{0.18, 0.26};
  Range object_radius{0.025, 0.035};
  Range object_height{0.08, 0.14};
  int obstacles_min = 1;
  int obstacles_max = 2;
  double p_blocking = 0.6;
  Range obstacle_radius{0.025, 0.04};
  Range obstacle_progress{0.2, 0.45};
  Range obstacle_x{-0.22, 0.22};
  Range goal_x_abs{0.30, 0.40};
  Range goal_y{0.05, 0.25};
  double plane_height = 0.10;
  double gripper_radius = 0.03;

  template <class V>
  void visit(V& v) {
    v("num_objects", num_objects, 2, 8, "graspable objects on the line (thesis Fig. 3.2a: 3)");
    v.range("line_distance", line_distance, 0.1, 2.0, "m, distance of the object line's centre ahead of the start");
    v.range("line_center_x", line_center_x, -1.0, 1.0, "m, lateral offset of the line centre");
    v.range("line_angle_deg", line_angle_deg, -45, 45, "deg, rotation of the line about z");
    v.range("object_spacing", object_spacing, 0.05, 0.5, "m, centre distance of neighbouring objects");
    v.range("object_radius", object_radius, 0.005, 0.1, "m, cylinder radius");
    v.range("object_height", object_height, 0.01, 0.5, "m, cylinder height");
    v("obstacles_min", obstacles_min, 0, 4, "obstacles per scene, lower bound (BRIEF §3: 1-2)");
    v("obstacles_max", obstacles_max, 0, 4, "obstacles per scene, upper bound");
    v.require(obstacles_min <= obstacles_max, "obstacles_max", ">= obstacles_min");
    v("p_blocking", p_blocking, 0.0, 1.0, "probability that the first obstacle is placed on the straight path to the target");
    v.range("obstacle_radius", obstacle_radius, 0.005, 0.2, "m");
    v.range("obstacle_progress", obstacle_progress, 0.1, 0.9, "fraction of the way from start to the line where obstacles stand");
    v.range("obstacle_x", obstacle_x, -1.0, 1.0, "m, lateral position of free-standing obstacles");
    v.range("goal_x_abs", goal_x_abs, 0.0, 1.0, "m, |x| of the place goal (side chosen at random)");
    v.range("goal_y", goal_y, -1.0, 1.0, "m, y of the place goal");
    v("plane_height", plane_height, 0.0, 1.0, "m, fixed gripper height (thesis §3.1)");
    v("gripper_radius", gripper_radius, 0.0, 0.2, "m, gripper footprint for obstacle clearance");
  }
};

struct OperatorConfig {
  double duration_base_s = 0.2;
  double duration_per_m = 2.0;
  Range leg_duration_s{1.5, 4.0};
  double speed_factor_sigma = 0.25;
  double time_warp = 0.8;
  double gain = 2.0;
  double via_margin_mean = 0.03;
  double via_margin_sd = 0.01;
  double via_offset_factor = 1.1;
  double via_side_beta = 10.0;
  double replan_period_s = 0.15;
  double delay_s = 0.12;
  double noise_signal = 0.1;
  double noise_const_m = 0.001;
  double correction_threshold = 1.0;
  Range correction_duration_s{0.15, 0.25};
  int max_corrections = 3;
  double hesitation_prob = 0.2;
  Range hesitation_speed{0.1, 0.3};
  Range hesitation_duration_s{0.2, 0.6};
  double hesitation_window = 0.6;
  double switch_hazard = 0.15;
  double switch_window = 0.6;
  Range grab_duration_s{0.2, 0.4};
  Range release_duration_s{0.15, 0.3};
  Range end_hold_s{0.1, 0.3};
  double grab_noise = 0.02;
  Range hand_start_x{-0.08, 0.08};
  Range hand_start_z{-0.08, 0.08};
  Range hand_start_height{0.15, 0.30};
  double height_wander_m = 0.01;
  double yaw_sd_deg = 5.0;
  double yaw_follow = 0.3;
  // Operator styles (sim/operator_style.h) and the mechanisms only they switch on.
  std::string style = "default";
  std::vector<std::string> styles{"default", "cautious", "fast", "curved", "tremor", "delayed", "drift"};
  double pause_near_obstacle_m = 0.0;
  Range pause_speed{0.0, 0.15};
  Range pause_duration_s{0.3, 0.8};
  Range curve_offset_m{0.0, 0.0};
  double tremor_amp_m = 0.0;
  Range tremor_hz{5.0, 8.0};
  Range start_delay_s{0.0, 0.0};
  double height_drift_mps = 0.0;
  bool progress_tracking = false;

  template <class V>
  void visit(V& v) {
    v.choice("style", style, {"default", "cautious", "fast", "curved", "tremor", "delayed", "drift", "mixed"},
             "operator style applied on top of the keys below (docs/simulator.md, Operator styles); mixed = one of "
             "`styles` per episode");
    v.list("styles", styles, {"default", "cautious", "fast", "curved", "tremor", "delayed", "drift"},
           "styles that style 'mixed' draws from, uniformly per episode");
    v.require(style != "mixed" || !styles.empty(), "styles", "at least one style for style 'mixed'");
    v("duration_base_s", duration_base_s, 0.0, 10.0, "s, leg duration = (base + per_m * path length) * speed factor");
    v("duration_per_m", duration_per_m, 0.0, 50.0, "s/m, see duration_base_s");
    v.range("leg_duration_s", leg_duration_s, 0.1, 20.0, "s, clamp of a leg's duration (BRIEF §3: 1.5-4 s with a Leap-style sensor, Bachmann 2015)");
    v("speed_factor_sigma", speed_factor_sigma, 0.0, 2.0, "per-operator duration factor s ~ LogNormal(0, sigma) (BRIEF §3)");
    v("time_warp", time_warp, 0.3, 1.0, "exponent w of the human timing warp tau^w (peak near 0.39 T, Paulignan 1991); 1 = pure minimum jerk");
    v("gain", gain, 0.1, 20.0, "gripper velocity = gain * measured hand velocity");
    v("via_margin_mean", via_margin_mean, 0.0, 0.5, "m, clearance margin m ~ N(mean, sd) beyond r_obs + r_gripper (BRIEF §3)");
    v("via_margin_sd", via_margin_sd, 0.0, 0.5, "m");
    v("via_offset_factor", via_offset_factor, 1.0, 3.0, "via point distance from the obstacle centre, in clearances (the chord through it cuts inside)");
    v("via_side_beta", via_side_beta, 0.0, 1000.0, "1/m, softmax over path length choosing the detour side (BRIEF §3)");
    v("replan_period_s", replan_period_s, 0.01, 2.0, "s, re-planning interval from the observed state (BRIEF §3)");
    v("delay_s", delay_s, 0.0, 1.0, "s, visuomotor delay of the observed state");
    v("noise_signal", noise_signal, 0.0, 1.0, "signal-dependent motor noise on each re-planned command u (remaining displacement): u += k |u| eps (Harris & Wolpert 1998)");
    v("noise_const_m", noise_const_m, 0.0, 0.05, "m, constant motor noise added to each re-planned command");
    v("correction_threshold", correction_threshold, 0.0, 10.0, "corrective submovement when the endpoint misses by more than this * object radius (half the width, Meyer 1988)");
    v.range("correction_duration_s", correction_duration_s, 0.05, 2.0, "s, corrective submovement duration");
    v("max_corrections", max_corrections, 0, 10, "corrective submovements per leg at most");
    v("hesitation_prob", hesitation_prob, 0.0, 1.0, "probability of one hesitation per episode (BRIEF §3)");
    v.range("hesitation_speed", hesitation_speed, 0.0, 1.0, "speed factor while hesitating");
    v.range("hesitation_duration_s", hesitation_duration_s, 0.0, 5.0, "s");
    v("hesitation_window", hesitation_window, 0.0, 1.0, "hesitations start in the first fraction of the reach");
    v("switch_hazard", switch_hazard, 0.0, 10.0, "1/s, goal-switch hazard during the switch window (at most one switch)");
    v("switch_window", switch_window, 0.0, 1.0, "switches happen in the first fraction of the reach");
    v.range("grab_duration_s", grab_duration_s, 0.05, 5.0, "s, grab strength ramp 0 -> 1");
    v.range("release_duration_s", release_duration_s, 0.05, 5.0, "s, grab strength ramp 1 -> 0 at the goal");
    v.range("end_hold_s", end_hold_s, 0.0, 5.0, "s, the hand rests after the release, then the episode ends");
    v("grab_noise", grab_noise, 0.0, 0.5, "sd of the reported grab strength");
    v.range("hand_start_x", hand_start_x, -0.5, 0.5, "m, hand start x in the sensor frame (BRIEF §3: +-80 mm)");
    v.range("hand_start_z", hand_start_z, -0.5, 0.5, "m, hand start z in the sensor frame (+-80 mm)");
    v.range("hand_start_height", hand_start_height, 0.05, 0.6, "m, hand start height above the sensor (150-300 mm)");
    v("height_wander_m", height_wander_m, 0.0, 0.1, "m, amplitude of slow vertical hand drift");
    v("yaw_sd_deg", yaw_sd_deg, 0.0, 45.0, "deg, per-episode offset of the palm yaw");
    v("yaw_follow", yaw_follow, 0.0, 1.0, "fraction of the heading change the palm yaw follows");
    v("pause_near_obstacle_m", pause_near_obstacle_m, 0.0, 0.5,
      "m, pause once per obstacle when the gripper comes this close to its mean clearance circle (r_obs + r_gripper + via_margin_mean; 0 = never; style cautious)");
    v.range("pause_speed", pause_speed, 0.0, 1.0, "speed factor while pausing");
    v.range("pause_duration_s", pause_duration_s, 0.0, 5.0, "s");
    v.range("curve_offset_m", curve_offset_m, 0.0, 0.5,
            "m, sideways bow of each movement's first leg through an extra via point (0 = straight; style curved)");
    v("tremor_amp_m", tremor_amp_m, 0.0, 0.05, "m, amplitude of a sinusoidal hand tremor per axis (0 = none; style tremor)");
    v.range("tremor_hz", tremor_hz, 0.5, 30.0, "Hz, tremor frequency, drawn per episode");
    v.range("start_delay_s", start_delay_s, 0.0, 5.0, "s, reaction time before the reach starts (style delayed)");
    v("height_drift_mps", height_drift_mps, 0.0, 0.5, "m/s, bound of a linear hand height drift drawn per episode (style drift)");
    v("progress_tracking", progress_tracking,
      "re-plans re-time the rest of a leg from the observed progress when the gripper is ahead of the plan (time-to-go "
      "from the remaining distance, Hoff & Arbib 1993); false keeps the leg's end time (the training data)");
  }
};

struct SensorConfig {
  double bias_sd_m = 0.005;
  double noise_base_m = 0.0005;
  double noise_height_ref_m = 0.25;
  double noise_height_scale_m = 0.10;
  double velocity_noise_mps = 0.01;
  double angle_noise_deg = 2.0;
  double p_loss = 0.003;
  double mean_gap_frames = 4.0;
  double period_jitter_s = 0.002;

  template <class V>
  void visit(V& v) {
    v("bias_sd_m", bias_sd_m, 0.0, 0.1, "m, per-session position bias N(0, sd) (Weichert 2013)");
    v("noise_base_m", noise_base_m, 0.0, 0.05, "m, position noise sd near the sensor (Guna 2014)");
    v("noise_height_ref_m", noise_height_ref_m, 0.0, 1.0, "m, noise grows above this height");
    v("noise_height_scale_m", noise_height_scale_m, 0.001, 1.0, "m, sd = base * (1 + max(0, h - ref) / scale)");
    v("velocity_noise_mps", velocity_noise_mps, 0.0, 1.0, "m/s, sd of reported palm velocity (assumption: smoothed sensor velocity)");
    v("angle_noise_deg", angle_noise_deg, 0.0, 30.0, "deg, rotation noise of normals and yaw");
    v("p_loss", p_loss, 0.0, 0.5, "per-frame probability of losing tracking (Markov)");
    v("mean_gap_frames", mean_gap_frames, 1.0, 1000.0, "mean length of a tracking gap in frames");
    v("period_jitter_s", period_jitter_s, 0.0, 0.008, "s, sample period jitter (uniform +-)");
  }
};

struct SplitConfig {
  int test_per_group = 10;
  double val_fraction = 0.15;
  template <class V>
  void visit(V& v) {
    v("test_per_group", test_per_group, 0, 1000, "test episodes per trajectory group (thesis §4: 5 x 10)");
    v("val_fraction", val_fraction, 0.0, 0.9, "fraction of the non-test episodes held out for early stopping");
  }
};

struct PickPlaceConfig {
  int64_t episodes = 467;
  double rate_hz = 60.0;
  SceneConfig scene;
  OperatorConfig op;
  SensorConfig sensor;
  SplitConfig splits;

  template <class V>
  void visit(V& v) {
    v("episodes", episodes, 1, 10000000, "episodes to simulate (thesis §4: 467)");
    visit_scenes(v);
    v.section("splits", splits);
  }
  // The keys that make a scene and its operator, without the dataset's
  // size and splits: what a closed loop (assist) reads.
  template <class V>
  void visit_scenes(V& v) {
    v("rate_hz", rate_hz, 1.0, 1000.0, "Hz, sensor rate (Leap Motion precision mode: 60)");
    v.section("scene", scene);
    v.section("operator", op);
    v.section("sensor", sensor);
  }
};

// PickPlaceConfig as a closed loop's config section: the scene, operator and
// sensor keys only, so `sim.episodes` or `sim.splits.*` there is an unknown
// key (the loop's scene count is its own key) rather than one read and ignored.
struct ClosedLoopSimConfig : PickPlaceConfig {
  template <class V>
  void visit(V& v) {
    visit_scenes(v);
  }
};

}  // namespace teleintent::sim
