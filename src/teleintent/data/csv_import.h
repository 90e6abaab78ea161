// Import of per-sample CSV logs into HDF5 episode schema v1 (pick_place):
// a column-mapping spec (YAML) names the CSV columns of each schema field, the
// units and the frame of the hand columns, and gives the scene. Every row is
// validated; errors name the file, the line and the column.
//
// One episode per file (named after the file), or one file with an episode
// column. Optional columns: velocity (else central differences), palm normal
// (else (0, -1, 0): palm down in the Leap frame), yaw, tracked, effector yaw,
// target, group, split. On rows whose tracked column is 0, empty or NaN hand
// fields repeat the previous row's values, as the schema stores dropouts.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/data/import_spec.h"

namespace teleintent::data {

struct CsvColumns {
  std::string time = "time";
  std::vector<std::string> hand_position{"hand_x", "hand_y", "hand_z"};
  std::vector<std::string> hand_velocity;     // empty: central differences of the position
  std::vector<std::string> hand_palm_normal;  // empty: (0, -1, 0)
  std::string hand_yaw;                       // empty: 0
  std::string hand_grab = "grab";
  std::string hand_tracked;  // empty: every row tracked
  std::vector<std::string> effector_position{"effector_x", "effector_y", "effector_z"};
  std::string effector_yaw;  // empty: 0
  std::string episode;       // empty: one episode per file, named after the file
  std::string target;        // empty: scene.target (or the episode's entry in `episodes`)
  std::string group;         // empty: scene.group
  std::string split;         // empty: no splits; else train | val | test per row
  template <class V>
  void visit(V& v) {
    v("time", time, "time column (seconds from any origin; shifted to start at 0)");
    v.list("hand_position", hand_position, {}, "hand position columns x, y, z");
    v.list("hand_velocity", hand_velocity, {}, "hand velocity columns x, y, z ([] = central differences)");
    v.list("hand_palm_normal", hand_palm_normal, {}, "palm normal columns x, y, z ([] = (0, -1, 0))");
    v("hand_yaw", hand_yaw, "palm yaw column ('' = 0)");
    v("hand_grab", hand_grab, "grab strength column, in [0, 1]");
    v("hand_tracked", hand_tracked, "tracking column, 0 or 1 ('' = always tracked)");
    v.list("effector_position", effector_position, {}, "effector position columns x, y, z (world frame)");
    v("effector_yaw", effector_yaw, "effector yaw column ('' = 0)");
    v("episode", episode, "episode-name column ('' = one episode per file, named after the file)");
    v("target", target, "target-object index column, constant per episode ('' = scene.target)");
    v("group", group, "group column ('' = scene.group)");
    v("split", split, "split column: train | val | test ('' = no splits)");
  }
};

struct CsvUnits {
  std::string time = "s", length = "m", angle = "rad";
  template <class V>
  void visit(V& v) {
    v.choice("time", time, {"s", "ms", "us", "ns"}, "unit of the time column");
    v.choice("length", length, {"m", "cm", "mm"}, "unit of positions (velocities: this unit per second)");
    v.choice("angle", angle, {"rad", "deg"}, "unit of the yaw columns");
  }
};

using CsvHandFrame = HandFrameSpec;

struct CsvImportSpec {
  double rate_hz = 60;
  std::string generator = "teleintent import csv";
  std::string delimiter = ",";
  CsvColumns columns;
  CsvUnits units;
  CsvHandFrame hand;
  std::string scene_file;  // optional YAML with `scene` and/or `episodes` (overrides the spec's)
  SceneSpec scenes;  // parsed by hand (matrices): `scene`, `episodes`, scene_file

  template <class V>
  void visit(V& v) {
    v("rate_hz", rate_hz, 1e-3, 1e6, "nominal sample rate of the recording");
    v("generator", generator, "written to the file's generator attribute");
    v("delimiter", delimiter, "field delimiter, one character (',' ';' '\\t' ' ')");
    v.section("columns", columns);
    v.section("units", units);
    v.section("hand", hand);
    v("scene_file", scene_file, "YAML file with 'scene' and/or 'episodes' (paths relative to the spec)");
    v.read_elsewhere("scene");     // SceneSpec::load
    v.read_elsewhere("episodes");
  }
};

// Reads and checks a spec (ConfigError naming the spec file and the key).
CsvImportSpec load_csv_spec(const std::string& path);

// Imports the CSV files; the result passes validate_episode / validate_splits.
// Throws DataError naming file, line and column.
Dataset import_csv(const CsvImportSpec& spec, const std::vector<std::string>& files);

}  // namespace teleintent::data
