#include "teleintent/assist/policy.h"

#include <algorithm>
#include <cmath>

namespace teleintent::assist {

using sim::V2;

void ObjectPolicy::begin(const data::Scene& scene, uint64_t seed, uint64_t stream, double duration_factor) {
  scene_ = scene;
  factor_ = duration_factor;
  rng_ = Rng(seed, stream);
  target_ = -1;
  route_.clear();
}

void ObjectPolicy::plan(V2 p, int64_t k, double t) {
  const auto& op = cfg_.op;
  const double rg = cfg_.scene.gripper_radius;
  std::vector<sim::Circle> circles;
  for (const auto& ob : scene_.obstacles) circles.push_back({{ob.x, ob.y}, ob.radius + rg + op.via_margin_mean});
  for (size_t i = 0; i < scene_.objects.size(); ++i)
    if (static_cast<int64_t>(i) != k)
      circles.push_back({{scene_.objects[i].x, scene_.objects[i].y}, scene_.objects[i].radius + rg + op.via_margin_mean});
  const V2 goal{scene_.objects[k].x, scene_.objects[k].y};
  const auto via = sim::plan_via_points(p, goal, circles, op.via_offset_factor, op.via_side_beta, rng_);
  route_.assign(1, p);
  route_.insert(route_.end(), via.points.begin(), via.points.end());
  route_.push_back(goal);
  L_ = 0;
  for (size_t i = 1; i < route_.size(); ++i) L_ += (route_[i] - route_[i - 1]).norm();
  T_ = leg_duration(L_);
  t0_ = t;
  b1_ = 0;
  next_ = 1;
  target_ = k;
}

double ObjectPolicy::leg_duration(double length) const {
  const auto& op = cfg_.op;
  return std::clamp((op.duration_base_s + op.duration_per_m * length) * factor_, op.leg_duration_s[0],
                    op.leg_duration_s[1]);
}

void ObjectPolicy::take_over(V2 p, int64_t k, double t, V2 velocity, double t_reach, double travelled) {
  if (k < 0 || k >= static_cast<int64_t>(scene_.objects.size())) return;
  plan(p, k, t);
  if (L_ <= 1e-9) return;
  const double D = travelled + L_;
  const double T_full = leg_duration(D);
  T_ = std::max(t_reach + T_full - t, L_ * T_full / D);
  const V2 first = route_[1] - route_[0];
  const double speed = first.norm() > 1e-9 ? std::max(0.0, velocity.dot(first) / first.norm()) : 0.0;
  b1_ = std::min(2.5, speed * T_ / L_);
}

V2 ObjectPolicy::command(V2 p, int64_t k, double t) {
  if (k < 0 || k >= static_cast<int64_t>(scene_.objects.size())) return {};
  if (k != target_) plan(p, k, t);
  // Pure pursuit of the route: the next waypoint once within 2 cm of this one.
  while (next_ + 1 < route_.size() && (route_[next_] - p).norm() < 0.02) ++next_;
  const V2 d = route_[next_] - p;
  const double dist = d.norm();
  if (dist < 1e-6) return {};
  // Minimum-jerk speed over the route's duration; in its second half at
  // least a homing speed of at most the route's mean speed (the blend may
  // have held the gripper back), so that it still arrives.
  const double u = std::max(0.0, (t - t0_) / T_);
  const double mean = L_ / T_;
  // s(u) / L = b1 u + b3 u^3 + b4 u^4 + b5 u^5 with s'(0) = b1, s(1) = 1,
  // s'(1) = s''(1) = 0 (b1 = 0: the classic 10 u^3 - 15 u^4 + 6 u^5)
  const double b3 = 10 - 6 * b1_, b4 = -15 + 8 * b1_, b5 = 6 - 3 * b1_;
  const double minjerk =
      u < 1 ? std::max(0.0, mean * (b1_ + u * u * (3 * b3 + u * (4 * b4 + u * 5 * b5)))) : 0.0;
  const double speed = u < 0.5 ? minjerk : std::max(minjerk, std::min(mean, dist / 0.25));
  return d * (speed / dist);
}

}  // namespace teleintent::assist
