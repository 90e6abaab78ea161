// The autonomous policy of shared autonomy (docs/assist.md): drives the
// gripper to an object along via points around the obstacles and the other
// objects (the simulator's detour planner, sim/trajectory.h), with a
// minimum-jerk speed profile over the route whose duration is the operator's
// own duration model (duration_base_s + duration_per_m * length, clamped to
// leg_duration_s, sim.operator.*), so it is no faster than the operator: what
// it adds is direction and decisiveness. It re-plans from where the gripper
// is whenever the object it is sent to changes.
#pragma once
#include <cstdint>
#include <utility>
#include <vector>

#include "teleintent/core/rng.h"
#include "teleintent/data/episode.h"
#include "teleintent/sim/pick_place_config.h"
#include "teleintent/sim/trajectory.h"

namespace teleintent::assist {

class ObjectPolicy {
 public:
  // `cfg` with the episode's operator style applied (its duration model is the robot's).
  explicit ObjectPolicy(sim::PickPlaceConfig cfg) : cfg_(std::move(cfg)) {}
  // A new scene; `stream` seeds the detour planner's side choices;
  // `duration_factor` is the operator's own factor of its duration model
  // (its session's speed factor: the robot is as fast as this operator).
  void begin(const data::Scene& scene, uint64_t seed, uint64_t stream, double duration_factor = 1.0);
  // The robot's velocity command (world xy) at gripper position p and time t
  // for object k; k < 0: none (zero).
  sim::V2 command(sim::V2 p, int64_t k, double t);
  // Takes over a movement under way: plans the route to object k from p and
  // drives it with the minimum-jerk profile that starts at the gripper's
  // speed along the route (`velocity`, world xy, m/s; at most 2.5 L / T so
  // that it cannot overshoot) and ends at rest after T = max(t_reach +
  // D(travelled + L) - t, L D(travelled + L) / (travelled + L)), D the
  // operator's duration model, L the route's length, `travelled` the path
  // since the reach began at `t_reach`: the robot arrives when the
  // operator's own model would have ended a reach begun then, and never at a
  // higher mean speed than that model's. A robot taking over mid-reach so
  // goes on at the pace of the movement instead of starting a leg from rest.
  void take_over(sim::V2 p, int64_t k, double t, sim::V2 velocity, double t_reach, double travelled);
  // The route of the current plan (gripper position at planning, via points, object).
  const std::vector<sim::V2>& route() const { return route_; }

 private:
  void plan(sim::V2 p, int64_t k, double t);
  // The operator's leg duration (sim/pick_place.cpp), its speed factor included.
  double leg_duration(double length) const;
  sim::PickPlaceConfig cfg_;
  data::Scene scene_;
  Rng rng_{0, 0};
  int64_t target_ = -1;
  std::vector<sim::V2> route_;
  size_t next_ = 1;  // index in route_ of the waypoint heading for
  double t0_ = 0, T_ = 1, L_ = 0;
  double b1_ = 0;  // the profile's initial speed, in units of L_ / T_ (0: from rest)
  double factor_ = 1.0;
};

}  // namespace teleintent::assist
