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
};

struct PickPlaceEpisode {
  data::Episode episode;
  PickPlaceTruth truth;
};

PickPlaceEpisode simulate_pick_place_episode(const PickPlaceConfig& cfg, uint64_t seed, int64_t index);

}  // namespace teleintent::sim
