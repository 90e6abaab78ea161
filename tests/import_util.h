// Helpers of the import tests (CSV and rosbag): numbers and scenes as YAML,
// and the largest difference between two episodes' arrays.
#pragma once
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "test_util.h"

namespace testutil {

using namespace teleintent;

inline std::string num(double v) {
  std::ostringstream o;
  o.precision(10);
  o << v;
  return o.str();
}

inline std::string yaml_cyl(const std::vector<data::Cylinder>& cs) {
  std::string s = "[";
  for (size_t i = 0; i < cs.size(); ++i)
    s += std::string(i ? ", " : "") + "[" + num(cs[i].x) + ", " + num(cs[i].y) + ", " + num(cs[i].z_base) + ", " +
         num(cs[i].radius) + ", " + num(cs[i].height) + "]";
  return s + "]";
}
inline std::string yaml_v3(const data::Vec3& v) { return "[" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + "]"; }

// `episodes:` with every episode's scene, as the importers' scene_file reads it.
inline std::string scenes_yaml(const data::Dataset& ds) {
  std::ostringstream scenes;
  scenes << "episodes:\n";
  for (const auto& e : ds.episodes) {
    const auto& sc = e.scene;
    scenes << "  " << e.name << ":\n    objects: " << yaml_cyl(sc.objects) << "\n    obstacles: " << yaml_cyl(sc.obstacles)
           << "\n    start: " << yaml_v3(sc.start) << "\n    goal: " << yaml_v3(sc.goal) << "\n    line: ["
           << yaml_v3(sc.line[0]) << ", " << yaml_v3(sc.line[1]) << "]\n    target: " << e.target << "\n    group: " << e.group
           << "\n";
  }
  return scenes.str();
}

// `splits:` of the dataset, as the rosbag spec reads it.
inline std::string splits_yaml(const data::Dataset& ds) {
  std::string s = "splits:\n";
  for (const auto& [name, v] : {std::pair{"train", &ds.splits.train}, {"val", &ds.splits.val}, {"test", &ds.splits.test}}) {
    s += std::string("  ") + name + ": [";
    for (size_t i = 0; i < v->size(); ++i) s += (i ? ", " : "") + (*v)[i];
    s += "]\n";
  }
  return s;
}

// `camera:` with the pose T_world_cam (row-major 4x4).
inline std::string camera_yaml(const std::array<float, 16>& T) {
  std::string s = "camera:\n  T_world_cam: [";
  for (int i = 0; i < 16; ++i) s += (i ? ", " : "") + num(T[size_t(i)]);
  return s + "]\n";
}

inline double max_diff3(const std::vector<data::Vec3>& a, const std::vector<data::Vec3>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i)
    for (int j = 0; j < 3; ++j) m = std::max(m, double(std::abs(a[i][j] - b[i][j])));
  return m;
}
inline double max_diff1(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, double(std::abs(a[i] - b[i])));
  return m;
}

// An imported pick_place file is accepted by the whole target pipeline:
// inspect, tiny Beta-LSTM and blended MLP trainings into `runs_dir`, eval.
inline void check_target_pipeline(const std::string& file, const std::string& runs_dir) {
  const auto ins = run_cli("inspect " + file);
  INFO(ins.err);
  CHECK(ins.status == 0);
  CHECK_THAT(ins.out, Catch::Contains("valid"));
  train_tiny_target(file, runs_dir);
  const auto ev = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs_dir +
                          " --set eval.bootstrap=100 --set eval.plots=false");
  INFO(ev.err);
  CHECK(ev.status == 0);
}

// Largest differences an import round trip may show, per array.
struct RoundTripTolerance {
  double time, position, velocity, normal, yaw, grab;
};

// Checks that `b` (imported) is episode `a` (exported) within `tol`; returns
// a's untracked sample count (dropouts must have been exercised).
inline int64_t check_round_trip(const data::Episode& a, const data::Episode& b, const RoundTripTolerance& tol) {
  INFO(a.name);
  CHECK(b.name == a.name);
  CHECK(b.target == a.target);
  CHECK(b.group == a.group);
  REQUIRE(b.num_samples() == a.num_samples());
  double dt = 0, dyaw = 0;
  for (int64_t k = 0; k < a.num_samples(); ++k) {
    dt = std::max(dt, std::abs(b.time[size_t(k)] - a.time[size_t(k)]));
    dyaw = std::max(dyaw, std::abs(std::remainder(double(b.effector_yaw[size_t(k)]) - a.effector_yaw[size_t(k)], 2 * M_PI)));
  }
  CHECK(dt < tol.time);
  CHECK(max_diff3(a.hand_position, b.hand_position) < tol.position);
  CHECK(max_diff3(a.hand_velocity, b.hand_velocity) < tol.velocity);
  CHECK(max_diff3(a.hand_palm_normal, b.hand_palm_normal) < tol.normal);
  CHECK(max_diff3(a.effector_position, b.effector_position) < tol.position);
  CHECK(max_diff1(a.hand_yaw, b.hand_yaw) < tol.yaw);
  CHECK(max_diff1(a.hand_grab, b.hand_grab) < tol.grab);
  CHECK(dyaw < tol.yaw);
  CHECK(b.hand_tracked == a.hand_tracked);
  CHECK(b.grab_step == a.grab_step);
  CHECK(b.release_step == a.release_step);
  REQUIRE(b.scene.objects.size() == a.scene.objects.size());
  for (size_t k = 0; k < a.scene.objects.size(); ++k) {
    CHECK(std::abs(b.scene.objects[k].x - a.scene.objects[k].x) < 1e-6);
    CHECK(std::abs(b.scene.objects[k].y - a.scene.objects[k].y) < 1e-6);
  }
  int64_t untracked = 0;
  for (auto x : a.hand_tracked) untracked += x == 0;
  return untracked;
}

}  // namespace testutil
