// `teleintent import rosbag`: ROS 1 bags (one episode per bag, named after
// the file) into HDF5 episode schema v1, mapped by a ros/topic_spec.h spec.
// The reference field's messages are the samples; every other field takes
// its latest message at or before the sample time, and samples whose latest
// message on a field is older than max_age (or missing) are dropped.
#pragma once
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/ros/topic_spec.h"

namespace teleintent::ros1 {

struct BagImportStats {
  std::string episode;
  int64_t reference_messages = 0;  // on the reference topic
  int64_t samples = 0;             // kept
  int64_t dropped_stale = 0;       // some field had no message within max_age
  int64_t dropped_duplicate = 0;   // same time as the previous reference message
  std::string stalest_field;       // the field that dropped the most samples
};

// Throws DataError naming the bag (and topic / message) for an unreadable bag,
// a missing topic, a field path or type the messages do not have, or values
// the schema rejects; the result passes validate_episode / validate_splits.
data::Dataset import_rosbag(const RosSpec& spec, const std::vector<std::string>& bags,
                            std::vector<BagImportStats>* stats = nullptr);

}  // namespace teleintent::ros1
