#include "teleintent/ros/topic_spec.h"

#include <yaml-cpp/yaml.h>

#include <cmath>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"

namespace teleintent::ros1 {

std::vector<RosSpec::Named> RosSpec::fields() const {
  std::vector<Named> all = {{"hand.position", &hand.position}, {"hand.velocity", &hand.velocity},
                            {"hand.palm_normal", &hand.palm_normal}, {"hand.yaw", &hand.yaw},
                            {"hand.grab", &hand.grab}, {"hand.tracked", &hand.tracked},
                            {"effector.position", &effector.position}, {"effector.yaw", &effector.yaw}};
  std::vector<Named> out;
  for (const auto& n : all)
    if (!n.field->empty()) out.push_back(n);
  return out;
}

RosSpec load_ros_spec(const std::string& path) {
  YAML::Node root = config::load_file(path);
  RosSpec spec;
  try {
    YAML::Node rest = YAML::Clone(root);
    for (const char* k : {"scene", "episodes", "splits"}) rest.remove(k);
    spec = config::resolve<RosSpec>(rest);
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
  auto fail = [&](const std::string& key, const std::string& what) { throw ConfigError(path + ": key '" + key + "': " + what); };
  if (spec.hand.position.empty()) fail("hand.position.topic", "expected a topic (the hand position is required)");
  if (spec.hand.grab.empty()) fail("hand.grab.topic", "expected a topic (the grab strength is required)");
  if (spec.effector.position.empty()) fail("effector.position.topic", "expected a topic (the effector position is required)");
  const double n = std::hypot(spec.hand.palm_axis[0], spec.hand.palm_axis[1], spec.hand.palm_axis[2]);
  if (std::abs(n - 1) > 1e-3) fail("hand.palm_axis", "expected a unit vector");

  if (const YAML::Node s = root["splits"]) {
    if (!s.IsMap()) fail("splits", "expected a mapping train/val/test -> lists of episode names");
    for (const auto& kv : s) {
      const std::string k = kv.first.as<std::string>();
      auto* dst = k == "train" ? &spec.splits.train : k == "val" ? &spec.splits.val : k == "test" ? &spec.splits.test : nullptr;
      if (!dst) fail("splits." + k, "unknown (expected train, val, test)");
      if (!kv.second.IsSequence()) fail("splits." + k, "expected a list of episode names (bag file stems)");
      for (const auto& x : kv.second) dst->push_back(x.as<std::string>());
    }
  }
  spec.scenes.load(root, path, spec.scene_file);
  return spec;
}

}  // namespace teleintent::ros1
