// In-memory form of HDF5 episode schema v1 (BRIEF §2). Arrays are flat,
// row-major, in the units and frames of the schema: metres, seconds, radians;
// hand/* in the sensor frame, effector/* and scene/* in the world frame.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace teleintent::data {

using Vec3 = std::array<float, 3>;

inline constexpr const char* kSchemaName = "teleintent.episodes";
inline constexpr int64_t kSchemaVersion = 1;  // major version this reader understands
inline constexpr int64_t kSchemaMinor = 0;

enum class Scenario { kPickPlace, kGrasp };
const char* scenario_name(Scenario s);
// Throws DataError (naming `where`) for an unknown name.
Scenario parse_scenario(const std::string& name, const std::string& where);

// Vertical cylinder: x, y, z_base, radius, height (one row of scene/objects).
struct Cylinder {
  float x = 0, y = 0, z_base = 0, radius = 0, height = 0;
};

struct Scene {
  std::vector<Cylinder> objects;    // K rows
  std::vector<Cylinder> obstacles;  // M rows, M may be 0
  Vec3 start{};                     // effector start
  Vec3 goal{};                      // place position
  bool has_line = false;            // pick_place only
  std::array<Vec3, 2> line{};       // the object line's two ends
};

// Datasets only the grasp scenario has.
struct GraspData {
  int64_t height = 0, width = 0;   // stored image size (H, W)
  std::vector<uint16_t> depth;     // (T, H, W) millimetres, 0 = no return
  std::vector<uint8_t> mask;       // (T, H, W) 1 = graspable-object pixel
  std::array<float, 9> K{};        // (3, 3) intrinsics of the stored image
  std::array<float, 16> T_world_cam{};
  std::vector<Vec3> hand_direction;  // optional (T, 3); empty when absent
  Vec3 contact_point{};              // world
  std::array<float, 2> contact_pixel{};
  Vec3 contact_palm_normal{};        // label/palm_normal
  int64_t segment = 0;               // 2*object + (0 top | 1 side)
  int64_t contact_step = 0;
  std::string grasp_type;            // "top" | "side"
  bool has_images = true;            // false when read without depth/mask
};

struct Episode {
  std::string name;
  int64_t target = 0;           // index into scene.objects: the object finally grasped
  std::string group;
  int64_t initial_target = -1;  // optional; -1 = absent (then equal to target)
  int64_t switch_step = -1;     // optional; -1 = no goal switch
  std::string operator_style;   // optional; the simulated operator's style (empty = not recorded)
  bool complete = true;

  std::vector<double> time;            // (T)
  std::vector<Vec3> hand_position;     // (T,3)
  std::vector<Vec3> hand_velocity;     // (T,3)
  std::vector<Vec3> hand_palm_normal;  // (T,3)
  std::vector<float> hand_yaw;         // (T)
  std::vector<float> hand_grab;        // (T) in [0, 1]
  std::vector<uint8_t> hand_tracked;   // (T) optional on disk; filled with 1 when absent
  std::vector<Vec3> effector_position; // (T,3)
  std::vector<float> effector_yaw;     // (T)
  Scene scene;

  // pick_place labels: stored when known, otherwise derived from hand/grab.
  int64_t grab_step = -1;     // first sample with grab >= 0.5 (-1: never)
  int64_t release_step = -1;  // first sample after grab_step with grab < 0.5 (-1: never)
  bool labels_stored = false;

  GraspData grasp;  // grasp scenario only

  int64_t num_samples() const { return static_cast<int64_t>(time.size()); }
  // End (exclusive) of the reach phase: start until grab >= 0.5.
  int64_t reach_end() const { return grab_step >= 0 ? grab_step : num_samples(); }
};

struct FileInfo {
  std::string schema = kSchemaName;
  int64_t version = kSchemaVersion;
  int64_t minor = kSchemaMinor;
  Scenario scenario = Scenario::kPickPlace;
  double rate_hz = 60.0;
  std::string generator;
};

struct Splits {
  std::vector<std::string> train, val, test;
  bool empty() const { return train.empty() && val.empty() && test.empty(); }
};

struct Dataset {
  FileInfo info;
  std::vector<Episode> episodes;
  Splits splits;
};

// Fills grab_step / release_step from hand/grab (threshold 0.5).
void derive_grab_labels(Episode& ep);

// Semantic checks of schema v1 on an episode whose array shapes are already
// consistent: finite values, strictly increasing time, target in [0, K),
// grab in [0, 1], tracked in {0, 1}, label ranges. Throws DataError whose
// message starts with `where` (e.g. "file.h5: episode 'ep_000001'").
void validate_episode(const Episode& ep, Scenario scenario, const std::string& where);
// A pinhole K and a rigid T_world_cam (also for cameras that come from
// elsewhere, e.g. predict's stdin); the error names `where` and the field.
void validate_grasp_camera(const GraspData& g, const std::string& where, const std::string& k_name = "'K'",
                           const std::string& t_name = "'T_world_cam'");
// Checks that arrays agree with num_samples (used by the writer before writing).
void validate_shapes(const Episode& ep, Scenario scenario, const std::string& where);
// "objects I and J stand at the same place ..." when two pick-and-place
// objects' centres are within 1 mm in x and y (no predictor could tell them
// apart: the goal posterior and the networks would split one intent between
// them), else "".
std::string coincident_objects(const std::vector<Cylinder>& objects);
// Split names must exist and be unique across splits.
void validate_splits(const Splits& s, const std::vector<std::string>& names, const std::string& where);

}  // namespace teleintent::data
