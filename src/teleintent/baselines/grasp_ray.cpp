#include "teleintent/baselines/grasp_ray.h"

#include <cmath>
#include <limits>

namespace teleintent::baselines {

RayHit ray_cylinders(const std::array<double, 3>& o, const std::array<double, 3>& d,
                     const std::vector<data::Cylinder>& objects) {
  RayHit best;
  double best_t = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < objects.size(); ++k) {
    const auto& c = objects[k];
    const double top = c.z_base + c.height, r2 = double(c.radius) * c.radius;
    if (d[2] != 0) {  // top cap
      const double t = (top - o[2]) / d[2];
      const double x = o[0] + t * d[0] - c.x, y = o[1] + t * d[1] - c.y;
      if (t > 1e-9 && x * x + y * y <= r2 && t < best_t) best_t = t, best = {static_cast<int>(2 * k), t};
    }
    const double ox = o[0] - c.x, oy = o[1] - c.y;
    const double a = d[0] * d[0] + d[1] * d[1], b = 2 * (ox * d[0] + oy * d[1]), cc = ox * ox + oy * oy - r2;
    const double disc = b * b - 4 * a * cc;
    if (a > 0 && disc >= 0) {  // side (the nearer intersection in front of the origin)
      for (double t : {(-b - std::sqrt(disc)) / (2 * a), (-b + std::sqrt(disc)) / (2 * a)}) {
        const double z = o[2] + t * d[2];
        if (t > 1e-9 && z >= c.z_base && z <= top) {
          if (t < best_t) best_t = t, best = {static_cast<int>(2 * k + 1), t};
          break;
        }
      }
    }
  }
  return best;
}

std::vector<int> ray_baseline(const data::Episode& ep, const RayBaselineConfig& cfg) {
  const int64_t T = ep.num_samples();
  std::vector<int> pred(T, -1);
  int current = -1;
  for (int64_t t = 0; t < T; ++t) {
    const int64_t s = std::max<int64_t>(0, t - cfg.window);
    const double dt = ep.time[t] - ep.time[s];
    if (t > 0 && dt > 0) {
      const auto& a = ep.effector_position[s];
      const auto& b = ep.effector_position[t];
      const std::array<double, 3> v{(b[0] - a[0]) / dt, (b[1] - a[1]) / dt, (b[2] - a[2]) / dt};
      const double speed = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (speed >= cfg.min_speed) {
        const RayHit h = ray_cylinders({b[0], b[1], b[2]}, v, ep.scene.objects);
        if (h.segment >= 0) current = h.segment;
      }
    }
    pred[t] = current;
  }
  return pred;
}

int segment_from_pixel(const data::Episode& ep, double u, double v) {
  const auto& K = ep.grasp.K;
  const auto& T = ep.grasp.T_world_cam;
  const double dc[3] = {(u - K[2]) / K[0], (v - K[5]) / K[4], 1.0};
  const std::array<double, 3> d{T[0] * dc[0] + T[1] * dc[1] + T[2] * dc[2], T[4] * dc[0] + T[5] * dc[1] + T[6] * dc[2],
                                T[8] * dc[0] + T[9] * dc[1] + T[10] * dc[2]};
  return ray_cylinders({T[3], T[7], T[11]}, d, ep.scene.objects).segment;
}

}  // namespace teleintent::baselines
