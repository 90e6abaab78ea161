#include "teleintent/ros/topic_spec.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstring>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"

namespace teleintent::ros1 {

namespace {

template <size_t N>
std::array<float, N> matrix(const YAML::Node& n, const std::string& where, const std::string& key, const char* what) {
  std::vector<double> flat;
  auto bad = [&] {
    throw ConfigError(where + ": key '" + key + "': expected " + what + " (" + std::to_string(N) +
                      " finite numbers, flat or as rows)");
  };
  if (!n.IsSequence()) bad();
  auto add = [&](const YAML::Node& x) {
    double v = 0;
    if (!x.IsScalar() || !YAML::convert<double>::decode(x, v) || !std::isfinite(v)) bad();
    flat.push_back(v);
  };
  for (const auto& row : n) {
    if (row.IsSequence())
      for (const auto& x : row) add(x);
    else
      add(row);
  }
  if (flat.size() != N) bad();
  std::array<float, N> out{};
  for (size_t i = 0; i < N; ++i) out[i] = float(flat[i]);
  return out;
}

}  // namespace

std::vector<RosSpec::Named> RosSpec::fields() const {
  std::vector<Named> all = {{"hand.position", &hand.position}, {"hand.velocity", &hand.velocity},
                            {"hand.palm_normal", &hand.palm_normal}, {"hand.yaw", &hand.yaw},
                            {"hand.grab", &hand.grab}, {"hand.tracked", &hand.tracked},
                            {"effector.position", &effector.position}, {"effector.yaw", &effector.yaw}};
  std::vector<Named> out;
  for (const auto& n : all)
    if (!n.field->empty()) out.push_back(n);
  return out;
}

RosSpec load_ros_spec(const std::string& path) {
  YAML::Node root = config::load_file(path);
  RosSpec spec;
  try {
    spec = config::resolve<RosSpec>(root);  // scene, episodes, splits, camera: read_elsewhere, loaded below
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
  auto fail = [&](const std::string& key, const std::string& what) { throw ConfigError(path + ": key '" + key + "': " + what); };
  if (spec.hand.position.empty()) fail("hand.position.topic", "expected a topic (the hand position is required)");
  if (spec.hand.grab.empty()) fail("hand.grab.topic", "expected a topic (the grab strength is required)");
  if (spec.effector.position.empty()) fail("effector.position.topic", "expected a topic (the effector position is required)");
  const double n = std::hypot(spec.hand.palm_axis[0], spec.hand.palm_axis[1], spec.hand.palm_axis[2]);
  if (std::abs(n - 1) > 1e-3) fail("hand.palm_axis", "expected a unit vector");

  if (const YAML::Node cam = root["camera"]) {
    if (!cam.IsMap()) fail("camera", "expected a mapping with K and/or T_world_cam");
    for (const auto& kv : cam) {
      const std::string k = kv.first.as<std::string>();
      if (k == "K") {
        spec.K = matrix<9>(kv.second, path, "camera.K", "the 3x3 intrinsics of the native image");
        spec.has_camera_K = true;
      } else if (k == "T_world_cam") {
        spec.T_world_cam = matrix<16>(kv.second, path, "camera.T_world_cam", "the 4x4 camera-to-world pose");
        spec.has_camera_pose = true;
      } else {
        fail("camera." + k, "unknown (expected K, T_world_cam)");
      }
    }
    // the data contract's camera: a pinhole K (fx, fy > 0) and a rigid pose; the absent one stands in as valid
    data::GraspData g;
    g.K = spec.has_camera_K ? spec.K : std::array<float, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1};
    g.T_world_cam = spec.has_camera_pose ? spec.T_world_cam : std::array<float, 16>{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    try {
      data::validate_grasp_camera(g, path, "key 'camera.K'", "key 'camera.T_world_cam'");
    } catch (const DataError& e) {
      throw ConfigError(e.what());
    }
  }
  if (spec.grasp()) {
    if (spec.depth.image.empty()) fail("depth.image", "expected a topic (the grasp scenario needs depth images)");
    if (!spec.has_camera_pose) fail("camera.T_world_cam", "missing (the grasp scenario needs the camera pose)");
    if (spec.depth.camera_info.empty() && !spec.has_camera_K)
      fail("camera.K", "missing (give depth.camera_info or camera.K)");
    if (spec.depth.image_size > spec.depth.crop)
      fail("depth.image_size", "expected at most depth.crop (" + std::to_string(spec.depth.crop) + ")");
  }
  if (const YAML::Node s = root["splits"]) {
    if (!s.IsMap()) fail("splits", "expected a mapping train/val/test -> lists of episode names");
    for (const auto& kv : s) {
      const std::string k = kv.first.as<std::string>();
      auto* dst = k == "train" ? &spec.splits.train : k == "val" ? &spec.splits.val : k == "test" ? &spec.splits.test : nullptr;
      if (!dst) fail("splits." + k, "unknown (expected train, val, test)");
      if (!kv.second.IsSequence()) fail("splits." + k, "expected a list of episode names (bag file stems)");
      for (const auto& x : kv.second) dst->push_back(x.as<std::string>());
    }
  }
  spec.scenes.load(root, path, spec.scene_file);
  return spec;
}

std::array<float, 9> stored_intrinsics(const std::array<double, 9>& K, int width, int height, const DepthTopics& d) {
  // continuous pixel coordinates: u_stored = (u_native - x0) / s, as the simulated camera stores them
  const double s = double(d.crop) / d.image_size;
  const double x0 = 0.5 * (width - d.crop), y0 = 0.5 * (height - d.crop);
  return {float(K[0] / s), float(K[1] / s), float((K[2] - x0) / s), 0.f, float(K[4] / s), float((K[5] - y0) / s),
          0.f, 0.f, 1.f};
}

std::string depth_to_stored(const std::string& encoding, bool bigendian, int width, int height, size_t step,
                            const uint8_t* data, size_t size, const DepthTopics& d, uint16_t* out) {
  const bool mm = encoding == "16UC1" || encoding == "mono16";
  if (!mm && encoding != "32FC1")
    return "encoding '" + encoding + "', expected 16UC1 (millimetres) or 32FC1 (metres)";
  if (bigendian) return "big-endian image data is not supported";
  if (width < d.crop || height < d.crop)
    return std::to_string(width) + "x" + std::to_string(height) + " image is smaller than depth.crop " +
           std::to_string(d.crop);
  const size_t bpp = mm ? 2 : 4;
  if (step < size_t(width) * bpp || size < step * size_t(height))
    return "image buffer of " + std::to_string(size) + " bytes is short for " + std::to_string(width) + "x" +
           std::to_string(height) + " " + encoding;
  const int x0 = (width - d.crop) / 2, y0 = (height - d.crop) / 2, N = d.image_size;
  // Hand-written: a valid-minimum downsampling is not an OpenCV resize mode (INTER_AREA averages).
  for (int i = 0; i < N; ++i) {
    const int r0 = y0 + int(int64_t(i) * d.crop / N), r1 = y0 + int(int64_t(i + 1) * d.crop / N);
    for (int j = 0; j < N; ++j) {
      const int c0 = x0 + int(int64_t(j) * d.crop / N), c1 = x0 + int(int64_t(j + 1) * d.crop / N);
      uint32_t best = 0;
      for (int r = r0; r < r1; ++r) {
        const uint8_t* row = data + size_t(r) * step;
        for (int c = c0; c < c1; ++c) {
          uint32_t v = 0;
          if (mm) {
            uint16_t x;
            std::memcpy(&x, row + size_t(c) * 2, 2);
            v = x;
          } else {
            float x;
            std::memcpy(&x, row + size_t(c) * 4, 4);
            v = std::isfinite(x) && x > 0 ? uint32_t(std::lround(std::min(x, 65.535f) * 1000)) : 0;
          }
          if (v > 0 && (best == 0 || v < best)) best = v;
        }
      }
      out[size_t(i) * size_t(N) + size_t(j)] = uint16_t(best);
    }
  }
  return "";
}

}  // namespace teleintent::ros1
