#include "teleintent/data/episode.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <unordered_set>

#include "teleintent/core/error.h"

namespace teleintent::data {

const char* scenario_name(Scenario s) { return s == Scenario::kGrasp ? "grasp" : "pick_place"; }

Scenario parse_scenario(const std::string& name, const std::string& where) {
  if (name == "pick_place") return Scenario::kPickPlace;
  if (name == "grasp") return Scenario::kGrasp;
  throw DataError(where + ": attribute 'scenario': expected pick_place or grasp, got '" + name + "'");
}

void derive_grab_labels(Episode& ep) {
  ep.grab_step = ep.release_step = -1;
  const int64_t T = ep.num_samples();
  for (int64_t t = 0; t < T; ++t) {
    if (ep.hand_grab[t] >= 0.5f) {
      ep.grab_step = t;
      break;
    }
  }
  if (ep.grab_step < 0) return;
  for (int64_t t = ep.grab_step + 1; t < T; ++t) {
    if (ep.hand_grab[t] < 0.5f) {
      ep.release_step = t;
      break;
    }
  }
}

namespace {
// A value as %.9g: std::to_string prints -1e-9 as "-0.000000" and 1e300 with 300 digits.
std::string number_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}
[[noreturn]] void fail(const std::string& where, const std::string& path, const std::string& msg) {
  throw DataError(where + ": dataset '" + path + "': " + msg);
}
// Coordinates, velocities, angles: finite and |v| <= 1e6, the bound of the
// stdin protocol (runtime/stdin_protocol.cpp) and of times here. 1e6 m (or
// rad) is beyond any scene; a finite 1e30 would pass a finiteness check and
// then overflow squares and sums downstream.
constexpr double kMaxMagnitude = 1e6;
template <class T>
void check_finite(const std::string& where, const std::string& path, const T* p, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i])) fail(where, path, "non-finite value (NaN or Inf) at element " + std::to_string(i));
    if (std::abs(double(p[i])) > kMaxMagnitude)
      fail(where, path, "value " + number_text(double(p[i])) + " at element " + std::to_string(i) +
                            ": expected |v| <= 1e6");
  }
}
void check_finite3(const std::string& where, const std::string& path, const std::vector<Vec3>& v) {
  check_finite(where, path, v.empty() ? nullptr : v[0].data(), v.size() * 3);
}
void check_len(const std::string& where, const std::string& path, size_t n, int64_t T) {
  if (static_cast<int64_t>(n) != T)
    fail(where, path, "length " + std::to_string(n) + " disagrees with num_samples " + std::to_string(T));
}
void check_cylinders(const std::string& where, const std::string& path, const std::vector<Cylinder>& c) {
  for (size_t i = 0; i < c.size(); ++i) {
    const float* p = &c[i].x;
    check_finite(where, path, p, 5);
    if (!(c[i].radius > 0 && c[i].radius <= 100))
      fail(where, path, "row " + std::to_string(i) + ": radius " + number_text(c[i].radius) + ", expected (0, 100] m");
    if (!(c[i].height >= 0 && c[i].height <= 100))
      fail(where, path, "row " + std::to_string(i) + ": height " + number_text(c[i].height) + ", expected [0, 100] m");
  }
}
}  // namespace

void validate_shapes(const Episode& ep, Scenario scenario, const std::string& where) {
  const int64_t T = ep.num_samples();
  if (T < 1) fail(where, "time", "an episode needs at least one sample");
  check_len(where, "hand/position", ep.hand_position.size(), T);
  check_len(where, "hand/velocity", ep.hand_velocity.size(), T);
  check_len(where, "hand/palm_normal", ep.hand_palm_normal.size(), T);
  check_len(where, "hand/yaw", ep.hand_yaw.size(), T);
  check_len(where, "hand/grab", ep.hand_grab.size(), T);
  check_len(where, "hand/tracked", ep.hand_tracked.size(), T);
  check_len(where, "effector/position", ep.effector_position.size(), T);
  check_len(where, "effector/yaw", ep.effector_yaw.size(), T);
  if (scenario == Scenario::kGrasp) {
    const auto& g = ep.grasp;
    const size_t px = static_cast<size_t>(g.height * g.width);
    if (g.height <= 0 || g.width <= 0) fail(where, "depth", "image size must be positive");
    if (g.has_images && g.depth.size() != px * T) fail(where, "depth", "expected T*H*W elements");
    if (g.has_images && g.mask.size() != px * T) fail(where, "mask", "expected T*H*W elements");
    if (!g.hand_direction.empty()) check_len(where, "hand/direction", g.hand_direction.size(), T);
  }
}

// K a pinhole intrinsics matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with
// fx, fy > 0; T_world_cam a rigid transform (orthonormal rotation, det +1,
// last row 0 0 0 1).
void validate_grasp_camera(const GraspData& g, const std::string& where, const std::string& k_name,
                           const std::string& t_name) {
  const auto& K = g.K;
  if (!(K[0] > 0 && K[4] > 0) || K[3] != 0 || K[6] != 0 || K[7] != 0 || std::abs(K[8] - 1) > 1e-6)
    throw DataError(where + ": " + k_name + ": expected pinhole intrinsics [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0");
  const auto& T = g.T_world_cam;
  double worst = std::abs(T[12]) + std::abs(T[13]) + std::abs(T[14]) + std::abs(T[15] - 1);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double dot = 0;
      for (int k = 0; k < 3; ++k) dot += double(T[4 * k + i]) * T[4 * k + j];  // columns i, j of R
      worst = std::max(worst, std::abs(dot - (i == j)));
    }
  const double det = T[0] * (T[5] * T[10] - T[6] * T[9]) - T[1] * (T[4] * T[10] - T[6] * T[8]) +
                     T[2] * (T[4] * T[9] - T[5] * T[8]);
  if (!(worst <= 1e-3) || !(det > 0))
    throw DataError(where + ": " + t_name +
                    ": expected a rigid transform (orthonormal rotation with det +1, last row 0 0 0 1)");
}

namespace {

// A grasp episode's camera and labels beyond finiteness: K a pinhole
// intrinsics matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0;
// T_world_cam a rigid transform (orthonormal rotation, det +1, last row
// 0 0 0 1); the contact pixel inside the image (1 px margin); the palm normal
// a unit vector.
void check_grasp_geometry(const GraspData& g, const std::string& where) {
  validate_grasp_camera(g, where, "dataset 'camera/K'", "dataset 'camera/T_world_cam'");
  const auto& px = g.contact_pixel;
  if (px[0] < -1 || px[0] > g.width + 1 || px[1] < -1 || px[1] > g.height + 1)
    fail(where, "label/contact_pixel", "(" + std::to_string(px[0]) + ", " + std::to_string(px[1]) + ") outside the " +
                                           std::to_string(g.width) + "x" + std::to_string(g.height) + " image");
  const auto& n = g.contact_palm_normal;
  if (std::abs(std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]) - 1) > 0.01)
    fail(where, "label/palm_normal", "expected a unit vector");
}

}  // namespace

std::string coincident_objects(const std::vector<Cylinder>& objects) {
  for (size_t i = 0; i < objects.size(); ++i)
    for (size_t j = i + 1; j < objects.size(); ++j)
      if (std::hypot(objects[i].x - objects[j].x, objects[i].y - objects[j].y) < 1e-3)
        return "objects " + std::to_string(i) + " and " + std::to_string(j) +
               " stand at the same place (centres within 1 mm in x, y): no predictor can tell them apart";
  return "";
}

void validate_episode(const Episode& ep, Scenario scenario, const std::string& where) {
  validate_shapes(ep, scenario, where);
  const int64_t T = ep.num_samples();
  if (!ep.complete) throw DataError(where + ": episode is incomplete (complete=0): it was not fully written");
  for (size_t i = 0; i < ep.time.size(); ++i)  // the bound below, in its own words
    if (!std::isfinite(ep.time[i])) fail(where, "time", "non-finite value (NaN or Inf) at element " + std::to_string(i));
  // seconds from the episode start (BRIEF §2): 1e6 s is 11 days; 1e300 would pass the
  // ordering check and then print 300-digit times in --realtime
  for (int64_t t = 0; t < T; ++t)
    if (std::abs(ep.time[t]) > 1e6)
      fail(where, "time", "expected seconds from the episode start (|t| <= 1e6), got " + number_text(ep.time[t]) +
                              " at sample " + std::to_string(t));
  for (int64_t t = 1; t < T; ++t)
    if (!(ep.time[t] > ep.time[t - 1]))
      fail(where, "time", "time not strictly increasing at sample " + std::to_string(t));
  check_finite3(where, "hand/position", ep.hand_position);
  check_finite3(where, "hand/velocity", ep.hand_velocity);
  check_finite3(where, "hand/palm_normal", ep.hand_palm_normal);
  check_finite(where, "hand/yaw", ep.hand_yaw.data(), ep.hand_yaw.size());
  check_finite(where, "hand/grab", ep.hand_grab.data(), ep.hand_grab.size());
  for (int64_t t = 0; t < T; ++t)
    if (ep.hand_grab[t] < 0.f || ep.hand_grab[t] > 1.f)
      fail(where, "hand/grab", "value " + number_text(ep.hand_grab[t]) + " at sample " + std::to_string(t) +
                                   " outside [0,1]");
  for (int64_t t = 0; t < T; ++t)
    if (ep.hand_tracked[t] > 1)
      fail(where, "hand/tracked", "value " + std::to_string(int(ep.hand_tracked[t])) + " at sample " +
                                      std::to_string(t) + " is not 0 or 1");
  check_finite3(where, "effector/position", ep.effector_position);
  check_finite(where, "effector/yaw", ep.effector_yaw.data(), ep.effector_yaw.size());
  check_cylinders(where, "scene/objects", ep.scene.objects);
  check_cylinders(where, "scene/obstacles", ep.scene.obstacles);
  check_finite(where, "scene/start", ep.scene.start.data(), 3);
  check_finite(where, "scene/goal", ep.scene.goal.data(), 3);
  const int64_t K = static_cast<int64_t>(ep.scene.objects.size());
  if (K < 1) fail(where, "scene/objects", "needs at least one object");
  if (ep.target < 0 || ep.target >= K)
    throw DataError(where + ": attribute 'target': target " + std::to_string(ep.target) + " outside [0," +
                    std::to_string(K) + ")");
  if (ep.initial_target != -1 && (ep.initial_target < 0 || ep.initial_target >= K))
    throw DataError(where + ": attribute 'initial_target': " + std::to_string(ep.initial_target) +
                    " outside [0," + std::to_string(K) + ")");
  if (ep.switch_step < -1 || ep.switch_step >= T)
    throw DataError(where + ": attribute 'switch_step': " + std::to_string(ep.switch_step) + " outside [-1," +
                    std::to_string(T) + ")");
  if (scenario == Scenario::kPickPlace) {
    if (!ep.scene.has_line) fail(where, "scene/line", "missing dataset (required for pick_place)");
    if (const auto same = coincident_objects(ep.scene.objects); !same.empty()) fail(where, "scene/objects", same);
    check_finite(where, "scene/line", ep.scene.line[0].data(), 6);
    const auto& a = ep.scene.line[0];
    const auto& b = ep.scene.line[1];
    if (a[0] == b[0] && a[1] == b[1]) fail(where, "scene/line", "the two ends coincide in xy");
    if (ep.grab_step < -1 || ep.grab_step >= T) fail(where, "label/grab_step", "outside [-1, T)");
    if (ep.release_step < -1 || ep.release_step >= T) fail(where, "label/release_step", "outside [-1, T)");
  } else {
    const auto& g = ep.grasp;
    check_finite(where, "camera/K", g.K.data(), 9);
    check_finite(where, "camera/T_world_cam", g.T_world_cam.data(), 16);
    check_finite3(where, "hand/direction", g.hand_direction);
    check_finite(where, "label/contact_point", g.contact_point.data(), 3);
    check_finite(where, "label/contact_pixel", g.contact_pixel.data(), 2);
    check_finite(where, "label/palm_normal", g.contact_palm_normal.data(), 3);
    check_grasp_geometry(g, where);
    if (g.segment < 0 || g.segment >= 2 * K)
      fail(where, "label/segment", "segment " + std::to_string(g.segment) + " outside [0," + std::to_string(2 * K) + ")");
    if (g.contact_step < 0 || g.contact_step >= T)
      fail(where, "label/contact_step", "contact step " + std::to_string(g.contact_step) + " outside [0," +
                                            std::to_string(T) + ")");
    if (g.grasp_type != "top" && g.grasp_type != "side")
      throw DataError(where + ": attribute 'grasp_type': expected top or side, got '" + g.grasp_type + "'");
    for (uint8_t m : g.mask)
      if (m > 1) fail(where, "mask", "values must be 0 or 1");
  }
}

void validate_splits(const Splits& s, const std::vector<std::string>& names, const std::string& where) {
  std::unordered_set<std::string> known(names.begin(), names.end());
  std::set<std::string> seen;
  auto check = [&](const std::vector<std::string>& v, const char* split) {
    for (const auto& n : v) {
      if (!known.count(n))
        throw DataError(where + ": dataset 'splits/" + split + "': names unknown episode '" + n + "'");
      if (!seen.insert(n).second)
        throw DataError(where + ": dataset 'splits/" + split + "': episode '" + n + "' is in more than one split");
    }
  };
  check(s.train, "train");
  check(s.val, "val");
  check(s.test, "test");
}

}  // namespace teleintent::data
