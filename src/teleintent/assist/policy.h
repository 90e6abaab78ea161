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
  // The route of the current plan (gripper position at planning, via points, object).
  const std::vector<sim::V2>& route() const { return route_; }

 private:
  void plan(sim::V2 p, int64_t k, double t);
  sim::PickPlaceConfig cfg_;
  data::Scene scene_;
  Rng rng_{0, 0};
  int64_t target_ = -1;
  std::vector<sim::V2> route_;
  size_t next_ = 1;  // index in route_ of the waypoint heading for
  double t0_ = 0, T_ = 1, L_ = 0;
  double factor_ = 1.0;
};

}  // namespace teleintent::assist
