// Pieces every recording importer's spec shares (import csv, import rosbag):
// the scene blocks (`scene`, per-episode `episodes` overrides, a side
// `scene_file`), the frame of the hand data, and the derived fields (central-
// difference velocity) that fill what a recording lacks.
#pragma once
#include <yaml-cpp/yaml.h>

#include <array>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::data {

// Frame of recorded hand positions and directions, and the sensor's pose:
// translation and rpy_deg give world -> sensor, p_sensor = R p_world + t,
// R = Rz Ry Rx. frame: world data are mapped into the sensor frame; with
// frame: sensor the data stay as they are and the pose serves world-frame
// outputs (grasp labels from a bag, the ROS node's markers).
struct HandFrameSpec {
  std::string frame = "sensor";
  std::array<double, 3> translation{0, 0, 0};
  std::array<double, 3> rpy_deg{0, 0, 0};
  template <class V>
  void visit(V& v) {
    v.choice("frame", frame, {"sensor", "world"},
             "frame of the hand data: sensor (stored as is) or world (mapped into the sensor frame)");
    v.vec3("translation", translation, -100, 100, "world -> sensor: p_sensor = R p_world + translation (metres)");
    v.vec3("rpy_deg", rpy_deg, -360, 360, "world -> sensor rotation R = Rz(yaw) Ry(pitch) Rx(roll), degrees");
  }
  // Maps a position (translate) or a direction (no translation) into the sensor frame.
  Vec3 to_sensor(const std::array<double, 3>& v, bool translate) const;
  // Sensor-frame data -> world, p_world = R^T (p_sensor - t) (directions: no t).
  std::array<double, 3> to_world(const Vec3& v, bool translate) const;
};

// Row-major R = Rz(yaw) Ry(pitch) Rx(roll) of angles in degrees.
std::array<double, 9> rotation_rpy_deg(const std::array<double, 3>& rpy_deg);

// The scene of each episode: a default `scene` and per-episode overrides.
struct SceneSpec {
  Scene scene;
  bool has_scene = false;
  int64_t target = 0;
  std::string group = "recorded";
  struct EpisodeOverride {
    std::string name;
    std::string origin;  // the spec or scene file that gave it
    bool has_scene = false, has_target = false, has_group = false;
    Scene scene;
    int64_t target = 0;
    std::string group;
  };
  std::vector<EpisodeOverride> episodes;

  // Reads `scene` / `episodes` from the spec root, then from `scene_file`
  // (relative to the spec) when given; ConfigError naming file and key, also
  // when no episode could get a scene.
  void load(const YAML::Node& root, const std::string& spec_path, const std::string& scene_file);
  // Fills e.scene, e.target, e.group from the override named e.name, else the
  // default; DataError starting with `where` when there is none.
  void assign(Episode& e, const std::string& where) const;
  // The override named `name` (the last one given), nullptr when none.
  const EpisodeOverride* override_of(const std::string& name) const;
  // ConfigError for an override whose episode is not among `names`.
  void check_used(const std::vector<std::string>& names, const std::string& command) const;
};

// hand_velocity by central differences of hand_position over time (one-sided
// at the ends), as a Leap driver reports it.
void fill_central_velocity(Episode& e);

}  // namespace teleintent::data
