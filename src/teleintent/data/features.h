// Feature registry: named per-sample input features computed from a stored
// episode (thesis §3.2.1, Table 4.1). Hand features are in the sensor frame;
// `axes: xy` keeps the two horizontal axes of the sensor (x and z: the plane
// the hand moves in, the thesis's "XY-plane"), `axes: xyz` all three.
//   grab               1   grab strength
//   hand_velocity      A   reported palm velocity
//   hand_position_abs  A   palm position as reported (absolute)
//   hand_position_rel  A   palm position minus the episode's first sample
//   hand_yaw           1   palm yaw
//   tracked            1   1 when the sensor tracked the hand
//   object_positions  2K   the K objects' world x, y
//   palm_normal        3   palm normal (sensor frame)
// The thesis sets: 7 = grab + hand_velocity + hand_position_rel (xyz);
// 13 = those + object_positions (K = 3).
#pragma once
#include <string>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::data {

struct FeatureSpec {
  std::vector<std::string> names{"grab", "hand_velocity", "hand_position_rel"};
  std::string axes = "xyz";

  template <class V>
  void visit(V& v) {
    v.list("features", names,
           {"grab", "hand_velocity", "hand_position_abs", "hand_position_rel", "hand_yaw", "tracked",
            "object_positions", "palm_normal"},
           "input features in order (thesis: grab, hand_velocity, hand_position_rel = 7 with xyz)");
    v.require(!names.empty(), "features", "at least one feature");
    v.choice("axes", axes, {"xy", "xyz"}, "hand axes: xy = the sensor's horizontal plane (x, z), xyz = all");
  }
  int dim(int num_objects) const;
  std::vector<std::string> columns(int num_objects) const;
};

// Appends the T x F feature rows of `ep` (row-major float) to `out`.
void extract_features(const Episode& ep, const FeatureSpec& spec, std::vector<float>& out);

// Per-feature standardisation, fitted on training samples only and saved with the model.
struct Normalizer {
  std::vector<float> mean, stdev;
  void fit(const std::vector<const std::vector<float>*>& rows, int dim);
  void apply(float* rows, size_t n_rows) const;
  int dim() const { return static_cast<int>(mean.size()); }
};

}  // namespace teleintent::data
