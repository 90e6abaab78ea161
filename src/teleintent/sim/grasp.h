// The simulated grasping operator (scenario B, BRIEF §3): a 6-DoF hand
// skeleton reaching one of 4 cylinders (placed off any line) for a top or a
// side grasp, seen by a Leap-class sensor and a depth camera.
//   top:  contact on the top face (+-5 mm), palm normal ~ -z, the last 5 cm vertical;
//   side: contact at height U(0.3, 0.7) H facing the approach (+-10 deg), palm
//         normal horizontal toward the axis, the last 5 cm horizontal.
// The palm orientation converges by 0.75 T, grab strength ramps 0 -> 1 from
// 0.75 T to contact, the hand holds 0.2-0.5 s, then the episode ends.
// Scene s (of `scenes`) is shared by its `episodes_per_scene` episodes
// (default all 4 x 2 object and grasp-type pairs, the thesis's settings).
#pragma once
#include <cstdint>

#include "teleintent/data/episode.h"
#include "teleintent/sim/depth_camera.h"
#include "teleintent/sim/pick_place_config.h"

namespace teleintent::sim {

struct GraspSceneConfig {
  int num_objects = 4;
  Range object_x{-0.2, 0.2};
  Range object_y{0.45, 0.70};
  Range object_radius{0.025, 0.04};
  Range object_height{0.08, 0.16};
  double min_gap = 0.07;
  template <class V>
  void visit(V& v) {
    v("num_objects", num_objects, 1, 8, "graspable cylinders (thesis §4.2: 4)");
    v.range("object_x", object_x, -1, 1, "m, object x");
    v.range("object_y", object_y, -1, 2, "m, object y");
    v.range("object_radius", object_radius, 0.005, 0.2, "m");
    v.range("object_height", object_height, 0.01, 0.5, "m");
    v("min_gap", min_gap, 0.0, 0.5, "m, free space between neighbouring cylinders (room for the hand)");
  }
};

struct GraspOperatorConfig {
  double duration_base_s = 0.4;
  double duration_per_m = 2.5;
  Range leg_duration_s{0.8, 2.0};
  double speed_factor_sigma = 0.25;
  double time_warp = 0.8;
  double replan_period_s = 0.15;
  double noise_signal = 0.1;
  double noise_const_m = 0.001;
  double approach_m = 0.05;
  Range approach_duration_s{0.3, 0.6};
  double top_contact_sd_m = 0.005;
  Range side_height{0.3, 0.7};
  double side_angle_deg = 10.0;
  double palm_offset_m = 0.02;
  double converge = 0.75;
  Range hold_s{0.2, 0.5};
  double grab_noise = 0.02;
  Range hand_start_x{-0.08, 0.08};
  Range hand_start_z{-0.08, 0.08};
  Range hand_start_height{0.15, 0.30};
  std::array<double, 3> sensor_origin{0.0, 0.15, 0.05};
  template <class V>
  void visit(V& v) {
    v("duration_base_s", duration_base_s, 0.0, 10.0, "s, reach duration = (base + per_m * path length) * speed factor");
    v("duration_per_m", duration_per_m, 0.0, 50.0, "s/m");
    v.range("leg_duration_s", leg_duration_s, 0.1, 20.0, "s, clamp of the reach leg's duration (BRIEF §3, B: 0.8-2 s)");
    v("speed_factor_sigma", speed_factor_sigma, 0.0, 2.0, "per-operator duration factor ~ LogNormal(0, sigma)");
    v("time_warp", time_warp, 0.3, 1.0, "human timing warp tau^w (Paulignan 1991)");
    v("replan_period_s", replan_period_s, 0.01, 2.0, "s, re-planning interval");
    v("noise_signal", noise_signal, 0.0, 1.0, "signal-dependent motor noise k |u| (Harris & Wolpert 1998)");
    v("noise_const_m", noise_const_m, 0.0, 0.05, "m, constant motor noise per re-plan");
    v("approach_m", approach_m, 0.0, 0.3, "m, the final straight approach (top: vertical, side: horizontal)");
    v.range("approach_duration_s", approach_duration_s, 0.05, 5.0,
            "s, duration of the final approach (times the speed factor): the slow, guided end of a grasp");
    v("top_contact_sd_m", top_contact_sd_m, 0.0, 0.05, "m, top contact scatter on the cap (BRIEF: +-5 mm)");
    v.range("side_height", side_height, 0.0, 1.0, "side contact height as a fraction of the object height");
    v("side_angle_deg", side_angle_deg, 0.0, 90.0, "deg, side contact direction scatter about the approach");
    v("palm_offset_m", palm_offset_m, 0.0, 0.2, "m, palm centre distance from the contact point along the normal");
    v("converge", converge, 0.05, 1.0, "fraction of the reach by which the palm orientation has converged");
    v.range("hold_s", hold_s, 0.0, 5.0, "s, the hand holds after contact, then the episode ends");
    v("grab_noise", grab_noise, 0.0, 0.5, "sd of the reported grab strength");
    v.range("hand_start_x", hand_start_x, -0.5, 0.5, "m, hand start x in the sensor frame (+-80 mm)");
    v.range("hand_start_z", hand_start_z, -0.5, 0.5, "m, hand start z in the sensor frame (+-80 mm)");
    v.range("hand_start_height", hand_start_height, 0.05, 0.6, "m, hand start height above the sensor");
    v.vec3("sensor_origin", sensor_origin, -5, 5, "world position of the sensor origin (world = origin + (x, -z, y)_sensor)");
  }
};

struct GraspSplitConfig {
  int test_scenes = 5;
  int val_scenes = 8;
  template <class V>
  void visit(V& v) {
    v("test_scenes", test_scenes, 0, 10000, "scenes whose 8 episodes form the test set (5 -> 5 per object and grasp type, thesis: 40)");
    v("val_scenes", val_scenes, 0, 10000, "scenes held out for early stopping");
  }
};

struct GraspConfig {
  int64_t scenes = 60;
  int episodes_per_scene = 0;  // 0 = 2 x num_objects (every object, top and side)
  double rate_hz = 60.0;
  GraspSceneConfig scene;
  GraspOperatorConfig op;
  SensorConfig sensor;
  CameraConfig camera;
  GraspSplitConfig splits;
  template <class V>
  void visit(V& v) {
    v("scenes", scenes, 1, 100000, "scene settings, each giving objects x 2 episodes (thesis §4: 60 -> 480, 467 effective)");
    v("episodes_per_scene", episodes_per_scene, 0, 16,
      "episodes per scene setting, cycling through (object, top | side); 0 = all 2 x num_objects (the thesis)");
    v("rate_hz", rate_hz, 1.0, 1000.0, "Hz, sensor and camera rate");
    v.section("scene", scene);
    v.section("operator", op);
    v.section("sensor", sensor);
    v.section("camera", camera);
    v.section("splits", splits);
    v.require(splits.test_scenes + splits.val_scenes < scenes, "splits", "fewer test + val scenes than scenes");
    v.require(episodes_per_scene <= 2 * scene.num_objects, "episodes_per_scene",
              "at most 2 x scene.num_objects (each object once per grasp type)");
  }
  int per_scene() const { return episodes_per_scene > 0 ? episodes_per_scene : 2 * scene.num_objects; }
  int64_t episodes() const { return scenes * per_scene(); }
};

// Episode `index`: scene index / per_scene(), object (index / 2) % K and
// grasp type index % 2 (0 top, 1 side): with fewer episodes per scene than
// 2K the pairs cycle over consecutive scenes, so every pair stays equally
// frequent.
data::Episode simulate_grasp_episode(const GraspConfig& cfg, const DepthCamera& cam, uint64_t seed, int64_t index);

}  // namespace teleintent::sim
