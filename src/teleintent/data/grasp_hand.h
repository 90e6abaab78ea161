// Per-sample hand inputs of the LSTM-MDN (thesis §3.3.2), one definition for
// training (runs/mdn_run.cpp) and the run-time grasp predictor
// (runtime/grasp_predictor.cpp). Named sets (docs/grasp.md):
//   relative  9  velocity, position minus the episode's first sample, palm
//                normal (sensor frame): the thesis's inputs. They cannot tell
//                where the hand is when its start varies (BRIEF §3: +-8 cm, 15-30
//                cm high), and in scenario B the grasp pixel depends on exactly
//                that.
//   camera   11  velocity and palm normal (sensor frame), the hand (effector,
//                world) in the camera frame (m) and its projection into the
//                stored image (u / width, v / height: the units of the MDN's
//                target), through camera/K and camera/T_world_cam.
//   camera_frame 14  the camera set with the velocity and palm normal in the
//                camera frame too (sensor -> world by BRIEF §2's Leap
//                convention: y up, z toward the operator, who faces world +y,
//                so world = (x, -z, y); then world -> camera), plus the world's
//                up direction in the camera frame (which way a top grasp
//                comes from). The palm head of such a run predicts the palm
//                normal in the camera frame too (grasp_palm_to_world). Nothing
//                in it depends on where the camera stands, so a run can meet
//                a camera pose it was not trained on (docs/grasp.md). Default.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::data {

enum class GraspHandSet { kRelative, kCamera, kCameraFrame };

// "relative" | "camera" | "camera_frame"; anything else throws ConfigError naming `key`.
GraspHandSet grasp_hand_set(const std::string& name, const std::string& key = "data.hand_features");
int grasp_hand_dim(GraspHandSet set);
// Whether the set needs the camera (K, T_world_cam, image size).
bool grasp_hand_needs_camera(GraspHandSet set);

struct GraspCamera {
  std::array<float, 9> K{};
  std::array<float, 16> T_world_cam{};
  int64_t width = 0, height = 0;
};
GraspCamera grasp_camera(const Episode& ep);

// Depth (m, along the optical axis) at which each stored pixel's centre ray
// meets the table plane z = 0 of the world frame, row-major height x width;
// 0 where the ray does not reach it (parallel to it or pointing away).
std::vector<float> table_plane_depth(const GraspCamera& cam);

struct GraspHandSample {
  Vec3 velocity{}, position{}, palm_normal{};  // sensor frame
  std::array<double, 3> effector{};            // world
};

// A direction measured by the hand sensor (x right, y up, z toward the
// operator; BRIEF §2's Leap axes) as a world direction (z up, the operator
// at -y): (x, -z, y).
std::array<double, 3> sensor_dir_to_world(const Vec3& v);

// Writes grasp_hand_dim(set) floats to `out`; `origin` is the episode's first
// sensor position (relative set), `cam` the camera (camera set).
void grasp_hand_row(GraspHandSet set, const GraspHandSample& s, const Vec3& origin, const GraspCamera& cam, float* out);

// The palm head's frame: the camera frame for camera_frame runs, else the
// world. Label (world) -> the head's frame, and a prediction back to the world.
std::array<float, 3> grasp_palm_label(GraspHandSet set, const GraspCamera& cam, const Vec3& world);
std::array<double, 3> grasp_palm_to_world(GraspHandSet set, const GraspCamera& cam, const std::array<double, 3>& p);

}  // namespace teleintent::data
