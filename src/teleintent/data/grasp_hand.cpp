#include "teleintent/data/grasp_hand.h"

#include <algorithm>

#include "teleintent/core/error.h"

namespace teleintent::data {

namespace {

// R^T w for T_world_cam = [R t] row-major (camera -> world): a world vector in the camera frame.
std::array<double, 3> world_to_camera(const std::array<float, 16>& T, const double w[3]) {
  std::array<double, 3> c{};
  for (int i = 0; i < 3; ++i) c[size_t(i)] = T[i] * w[0] + T[4 + i] * w[1] + T[8 + i] * w[2];
  return c;
}

}  // namespace

std::array<double, 3> sensor_dir_to_world(const Vec3& v) { return {v[0], -double(v[2]), v[1]}; }

GraspHandSet grasp_hand_set(const std::string& name, const std::string& key) {
  if (name == "relative") return GraspHandSet::kRelative;
  if (name == "camera") return GraspHandSet::kCamera;
  if (name == "camera_frame") return GraspHandSet::kCameraFrame;
  throw ConfigError("config key '" + key + "': expected one of relative|camera|camera_frame, got '" + name + "'");
}

int grasp_hand_dim(GraspHandSet set) {
  switch (set) {
    case GraspHandSet::kRelative: return 9;
    case GraspHandSet::kCamera: return 11;
    case GraspHandSet::kCameraFrame: return 14;
  }
  return 0;
}

bool grasp_hand_needs_camera(GraspHandSet set) { return set != GraspHandSet::kRelative; }

GraspCamera grasp_camera(const Episode& ep) { return {ep.grasp.K, ep.grasp.T_world_cam, ep.grasp.width, ep.grasp.height}; }

std::vector<float> table_plane_depth(const GraspCamera& cam) {
  const auto& K = cam.K;  // row-major [fx s cx; 0 fy cy; 0 0 1]
  const auto& T = cam.T_world_cam;
  std::vector<float> out(static_cast<size_t>(cam.width * cam.height), 0.0f);
  for (int64_t i = 0; i < cam.height; ++i)
    for (int64_t j = 0; j < cam.width; ++j) {
      // camera ray with z = 1 through the pixel centre, so its length parameter is the optical depth
      const double y = (i + 0.5 - K[5]) / K[4];
      const double x = (j + 0.5 - K[2] - K[1] * y) / K[0];
      const double dz = T[8] * x + T[9] * y + T[10];  // world z of the ray direction
      const double t = dz < 0 ? -T[11] / dz : -1.0;    // camera height T[11] above the table
      if (t > 0) out[static_cast<size_t>(i * cam.width + j)] = static_cast<float>(t);
    }
  return out;
}

void grasp_hand_row(GraspHandSet set, const GraspHandSample& s, const Vec3& origin, const GraspCamera& cam, float* out) {
  const auto &v = s.velocity, &p = s.position, &n = s.palm_normal;
  if (set == GraspHandSet::kRelative) {
    const float row[9] = {v[0], v[1], v[2], p[0] - origin[0], p[1] - origin[1], p[2] - origin[2], n[0], n[1], n[2]};
    std::copy_n(row, 9, out);
    return;
  }
  // camera frame: c = R^T (w - t), T_world_cam = [R t] row-major (camera -> world)
  const auto& T = cam.T_world_cam;
  const double d[3] = {s.effector[0] - T[3], s.effector[1] - T[7], s.effector[2] - T[11]};
  const auto c = world_to_camera(T, d);
  // a hand at or behind the image plane projects as if 5 cm in front of it
  const double z = std::max(c[2], 0.05);
  const auto& K = cam.K;
  const double u = (K[0] * c[0] + K[1] * c[1]) / z + K[2], w = K[4] * c[1] / z + K[5];
  float vel[3] = {v[0], v[1], v[2]}, nrm[3] = {n[0], n[1], n[2]};
  if (set == GraspHandSet::kCameraFrame) {
    // sensor -> world -> camera
    const auto vw = sensor_dir_to_world(v), nw = sensor_dir_to_world(n);
    const auto vc = world_to_camera(T, vw.data()), nc = world_to_camera(T, nw.data());
    for (int i = 0; i < 3; ++i) vel[i] = float(vc[size_t(i)]), nrm[i] = float(nc[size_t(i)]);
  }
  const float row[11] = {vel[0],        vel[1],        vel[2],        nrm[0],
                         nrm[1],        nrm[2],        float(c[0]),   float(c[1]),
                         float(c[2]),   float(u / double(cam.width)), float(w / double(cam.height))};
  std::copy_n(row, 11, out);
  // world z in the camera frame: R^T (0, 0, 1), the third row of R
  if (set == GraspHandSet::kCameraFrame) out[11] = T[8], out[12] = T[9], out[13] = T[10];
}

std::array<float, 3> grasp_palm_label(GraspHandSet set, const GraspCamera& cam, const Vec3& w) {
  if (set != GraspHandSet::kCameraFrame) return {w[0], w[1], w[2]};
  const double wd[3] = {w[0], w[1], w[2]};
  const auto c = world_to_camera(cam.T_world_cam, wd);
  return {float(c[0]), float(c[1]), float(c[2])};
}

std::array<double, 3> grasp_palm_to_world(GraspHandSet set, const GraspCamera& cam, const std::array<double, 3>& p) {
  if (set != GraspHandSet::kCameraFrame) return p;
  const auto& T = cam.T_world_cam;  // R p
  std::array<double, 3> w{};
  for (int i = 0; i < 3; ++i) w[i] = T[4 * i] * p[0] + T[4 * i + 1] * p[1] + T[4 * i + 2] * p[2];
  return w;
}

}  // namespace teleintent::data
