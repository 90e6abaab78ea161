// The simulated pick-and-place operator (scenario A, BRIEF §3): a human-like
// operator teleoperates a planar gripper by hand velocity through a
// Leap-Motion-class sensor. One call simulates one episode from its own random
// stream (seed, index), so datasets do not depend on the thread count.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/sim/pick_place_config.h"
#include "teleintent/sim/trajectory.h"

namespace teleintent::sim {

inline constexpr const char* kGroups[] = {"direct", "detour_left", "detour_right", "two_obstacles", "goal_switch"};

// Ground truth that is not part of the stored file (tests, diagnostics).
struct PickPlaceTruth {
  std::vector<data::Vec3> hand_position;  // true hand position, sensor frame
  std::vector<data::Vec3> hand_normal;    // true palm normal, sensor frame
  data::Vec3 session_bias{};
  double speed_factor = 1.0;
  double reach_start_s = 0.0;        // the first reach leg starts here
  double reach_planned_s = 0.0;      // its planned duration T (plan time)
  double reach_path_length = 0.0;    // length of the planned via-point polyline
  double reach_end_s = 0.0;          // when the (final) reach movement incl. corrections ended
  bool hesitated = false;
  bool switched = false;
  int corrections = 0;               // corrective submovements (all phases)
  int via_points = 0;                // via points of the first reach plan
  int dropout_samples_in_reach = 0;
  // closed loop (an Assistance given): the outcome
  int64_t grasped = -1;        // object the gripper was at when the grab started (-1: none)
  double placed_s = -1.0;      // when the release ended at the goal (-1: never)
  double path_length_m = 0.0;  // executed gripper path, start to placement (or the episode's end)
  double effort = 0.0;         // integral of |operator command| dt (m), start to placement
  bool collided = false;       // the gripper's disc entered an obstacle
  bool collided_in_reach = false;  // ... during the reach (the phase assistance acts in)
};

// Closed-loop assistance (src/teleintent/assist, docs/assist.md): the robot
// executes an arbitration of the operator's command and an autonomous policy.
// With one, the operator's state estimate integrates the executed command
// (not an efference copy of its own), so it re-plans against assistance that
// pulls elsewhere, and it grabs as soon as it sees the gripper on its object.
struct AssistStep {
  const data::Episode* episode = nullptr;  // the rows so far; sample k is the last
  int64_t k = 0;
  double t = 0.0, dt = 0.0;  // sample time, step to the next sample
  V2 operator_velocity;      // the operator's command: measured hand velocity x gain (0 while untracked)
  V2 effector;               // executed gripper position (world xy)
  bool reaching = false;     // the operator is reaching for its object
  int64_t intended = 0;      // the operator's object now: only an oracle may read it
};
class Assistance {
 public:
  virtual ~Assistance() = default;
  // A new episode in `scene`, before its first sample, with the operator's
  // session speed factor (its legs last (base + per_m x length) x this).
  virtual void begin(const data::Scene& scene, double speed_factor) = 0;
  // The executed gripper velocity (world xy) for this sample.
  virtual V2 execute(const AssistStep& step) = 0;
};

struct PickPlaceEpisode {
  data::Episode episode;
  PickPlaceTruth truth;
};

PickPlaceEpisode simulate_pick_place_episode(const PickPlaceConfig& cfg, uint64_t seed, int64_t index);
// The same episode (scene, operator, sensor draws) in closed loop with `assist`.
PickPlaceEpisode simulate_assisted_episode(const PickPlaceConfig& cfg, uint64_t seed, int64_t index, Assistance& assist);

}  // namespace teleintent::sim
