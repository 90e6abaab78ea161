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
// Scene-aware (beyond the thesis; pick_place scenes with an object line, in
// the line's frame: u along it from line[0] (0) to line[1] (1), v across it
// (left of line[0] -> line[1] positive), both in line lengths, so that a
// shifted, rotated or scaled scene gives the same values):
//   effector_line           2  the effector's (u, v)
//   effector_velocity_line  2  its (du/dt, dv/dt) by backward differences (0 at the first sample)
//   objects_line           3K  per object in line order: (u_k - u, v_k - v, distance), line lengths
// The thesis sets: 7 = grab + hand_velocity + hand_position_rel (xyz);
// 13 = those + object_positions (K = 3).
#pragma once
#include <array>
#include <cstdint>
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
            "object_positions", "palm_normal", "effector_line", "effector_velocity_line", "objects_line"},
           "input features in order (thesis: grab, hand_velocity, hand_position_rel = 7 with xyz)");
    v.require(!names.empty(), "features", "at least one feature");
    for (size_t i = 0; i < names.size(); ++i)
      for (size_t j = 0; j < i; ++j) v.require(names[i] != names[j], "features", "each feature once ('" + names[i] + "' twice)");
    v.choice("axes", axes, {"xy", "xyz"}, "hand axes: xy = the sensor's horizontal plane (x, z), xyz = all");
  }
  int dim(int num_objects) const;
  std::vector<std::string> columns(int num_objects) const;
};

// One sample's fields, as a stored episode or the run-time predictor has them.
struct FeatureSample {
  double time = 0;
  float grab = 0, yaw = 0;
  Vec3 velocity{}, position{}, palm_normal{};
  bool tracked = true;
  std::array<double, 3> effector{};
};

// The one per-sample feature mapping of training, evaluation and the run-time
// predictor: compiled once from a spec, reset per episode, one row per sample
// (no allocation). It keeps the episode's first hand position and the previous
// effector sample.
class FeatureExtractor {
 public:
  enum class Kind {
    kGrab, kHandVelocity, kHandPositionAbs, kHandPositionRel, kHandYaw, kTracked, kObjectPositions, kPalmNormal,
    kEffectorLine, kEffectorVelocityLine, kObjectsLine
  };
  FeatureExtractor(const FeatureSpec& spec, int num_objects);  // ConfigError on an unknown name
  int dim() const { return dim_; }
  bool uses(Kind k) const;
  // Throws DataError when the scene lacks what the features need (objects, the line).
  void reset(const Scene& scene);
  void row(const FeatureSample& s, float* out);

 private:
  std::vector<Kind> kinds_;
  bool xy_ = false;
  int K_ = 0, dim_ = 0;
  Scene scene_;
  std::vector<double> obj_u_, obj_v_;  // the objects' (u, v) in line order, at reset
  double ax_ = 0, ay_ = 0, dx_ = 1, dy_ = 0, len2_ = 1;
  int64_t n_ = 0;
  Vec3 origin_{};
  double prev_t_ = 0, prev_u_ = 0, prev_v_ = 0;
  void line_uv(double x, double y, double& u, double& v) const;
};

// Appends the T x F feature rows of `ep` (row-major float) to `out`.
void extract_features(const Episode& ep, const FeatureSpec& spec, std::vector<float>& out);
// Sample t of a stored episode.
FeatureSample episode_feature_sample(const Episode& ep, int64_t t);

// Per-feature standardisation, fitted on training samples only and saved with the model.
struct Normalizer {
  std::vector<float> mean, stdev;
  void fit(const std::vector<const std::vector<float>*>& rows, int dim);
  void apply(float* rows, size_t n_rows) const;
  int dim() const { return static_cast<int>(mean.size()); }
};

}  // namespace teleintent::data
