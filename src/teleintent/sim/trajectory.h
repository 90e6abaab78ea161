// Trajectory primitives of the simulated operator (BRIEF §3):
//  - the general quintic (non-zero boundary velocity and acceleration), the
//    minimum-jerk solution between two states (Flash & Hogan 1985);
//  - a Leg: a quintic in a warped phase s = (tau/T)^w, so that a reach from
//    rest peaks early like human reaches (w = 0.8: peak near 0.39 T,
//    peak/mean ~ 1.80), which can be re-planned from an observed state at any
//    time without changing the profile when nothing went wrong;
//  - via-point planning around circular obstacles, choosing the side by a
//    softmax over path length.
#pragma once
#include <array>
#include <cmath>
#include <vector>

#include "teleintent/core/rng.h"

namespace teleintent::sim {

struct V2 {
  double x = 0, y = 0;
  V2 operator+(V2 o) const { return {x + o.x, y + o.y}; }
  V2 operator-(V2 o) const { return {x - o.x, y - o.y}; }
  V2 operator*(double k) const { return {x * k, y * k}; }
  V2 operator/(double k) const { return {x / k, y / k}; }
  double dot(V2 o) const { return x * o.x + y * o.y; }
  double norm() const { return std::hypot(x, y); }
};

// Quintic on u in [0, 1] with position, first and second derivative given at both ends.
struct Quintic2 {
  std::array<V2, 6> c{};
  static Quintic2 fit(V2 p0, V2 d0, V2 dd0, V2 p1, V2 d1, V2 dd1);
  V2 pos(double u) const;
  V2 vel(double u) const;
  V2 acc(double u) const;
};

struct MotionState {
  V2 p, v, a;  // world-plane position, velocity, acceleration (time derivatives)
};

class Leg {
 public:
  // From state `from` (time derivatives) to p1 arriving with velocity v1, in T
  // seconds of plan time, with warp exponent w. A warped leg (w < 1) must start
  // at rest; otherwise w is forced to 1.
  Leg(const MotionState& from, V2 p1, V2 v1, double T, double w);
  // State after `tau` seconds of plan time; `rate` is the plan clock's speed
  // (1 normally, < 1 while hesitating).
  MotionState at(double tau, double rate = 1.0) const;
  // Re-plans the rest of the leg from position p (same phase derivatives,
  // same end): with p equal to the planned position nothing changes.
  void replan(double tau, V2 p);
  double duration() const { return T_; }
  V2 end() const { return p1_; }
  V2 end_velocity() const { return v1_; }
  double warp() const { return w_; }

 private:
  double phase(double tau) const;
  double T_, w_, s_a_ = 0.0;
  V2 p1_, v1_, d1_;  // end position, end velocity, end phase derivative
  Quintic2 q_;
};

struct Circle {
  V2 c;
  double r;  // clearance radius
};

double segment_distance(V2 a, V2 b, V2 p);

struct ViaPlan {
  std::vector<V2> points;  // via points between a and b (excluding both)
  int first_side = 0;      // +1: first detour passes on the left of a->b, -1 right, 0 none
};

// Via points so that the polyline a -> ... -> b avoids every circle. Each
// blocking circle gets a via point at offset_factor * r beside its centre
// (further out if that spot is inside another circle); the side is drawn with
// P(left) = sigmoid(beta * (L_right - L_left)).
ViaPlan plan_via_points(V2 a, V2 b, const std::vector<Circle>& circles, double offset_factor, double beta,
                        Rng& rng, int max_vias = 8);

}  // namespace teleintent::sim
