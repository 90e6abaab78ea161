// The teleintent_ros node (docs/ros.md): subscribes to the spec's hand and
// effector topics (any message type: ros/msg_decode.h reads the configured
// field paths), runs the run-time target predictor once per hand.position
// message, and publishes
//   <ns>/target   std_msgs/Float32MultiArray: data_offset header values
//                 [sample, time, stale, reason, latency_ms, alpha, beta,
//                 choice], then (model 3) x (object K) probabilities: the
//                 Beta-LSTM, the goal-posterior baseline and the blended MLP;
//   <ns>/markers  visualization_msgs/MarkerArray for RViz: the objects
//                 coloured by blended probability, the Beta density along
//                 the object line, the palm-normal arrow, a stale label.
// Companion fields take their latest message at or before the sample time;
// with sync_wait > 0 a sample waits up to that long for every companion to
// reach its time (then the import and the node see the same values). A
// sample whose companion is missing or older than max_age is published as
// the held prediction flagged stale (reason "missing"); an untracked or NaN
// sample is flagged by the predictor. Latency is from the receipt of the
// hand message to the publish call.
#pragma once
#include <memory>
#include <string>

#include "teleintent/ros/topic_spec.h"
#include "teleintent/runtime/target_predictor.h"

namespace teleintent::ros1 {

struct NodeOptions {
  std::string run_dir;   // blended_mlp run
  std::string spec;      // topic spec (configs/import/rosbag_pick_place.yaml)
  std::string ns = "/teleintent";
  double sync_wait = 0;  // s
  runtime::Backend backend = runtime::Backend::kFused;
  std::string stats;     // JSON written at shutdown ('' = none)
  int queue = 100;
};

// Runs until ROS shuts down (Ctrl-C, rosnode kill); returns the exit status.
// ros::init must have been called.
int run_node(const NodeOptions& o);

// Marker-array helpers, exposed for tests: the Beta density on [0, 1] at `n`
// points and the probability -> colour map (blue 0 -> red 1).
std::array<float, 3> probability_colour(double p);

}  // namespace teleintent::ros1
