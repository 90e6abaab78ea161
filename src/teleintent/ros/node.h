// The teleintent_ros node (docs/ros.md). It subscribes to the spec's hand and
// effector topics (any message type: ros/msg_decode.h reads the configured
// field paths) and runs one run-time predictor per hand.position message:
//  - a blended_mlp run: the target predictor. Publishes <ns>/target
//    (std_msgs/Float32MultiArray): data_offset header values [sample, time,
//    stale, reason, latency_ms, alpha, beta, choice], then (model 3) x
//    (object K) probabilities: Beta-LSTM, goal-posterior baseline, blended MLP.
//  - an lstm_mdn run (scenario: grasp, plus the depth image and camera info
//    topics): the grasp predictor. Publishes <ns>/grasp: header [sample,
//    time, stale, reason, latency_ms, mean_u, mean_v, top_u, top_v, palm_x,
//    palm_y, palm_z, segment], then (component M) x (weight, mu_u, mu_v,
//    sd_u, sd_v) in stored-image pixels. With `on_object` also
//    <ns>/grasp_on_object (std_msgs/Float32MultiArray: [sample, time, stale,
//    u, v, segment, x, y, z]): the pixel where the mixture density times the
//    autoencoder's decoded object mask is largest (GraspPredictor::
//    set_on_object, the evaluation's "network x encoder mask"), its segment
//    and its world point on the objects (NaN where it has none).
// With `assist` set (target runs), also <ns>/cmd_assist
// (geometry_msgs/Twist: linear.x, linear.y the executed command of shared
// autonomy, world m/s; docs/assist.md "At run time") and <ns>/assist
// (std_msgs/Float32MultiArray: [sample, time, object, alpha, u_operator x, y,
// u_robot x, y, u x, y]) per sample.
// Both publish <ns>/markers (visualization_msgs/MarkerArray) for RViz: the
// objects coloured by probability, the Beta density along the object line
// or the grasp mixture as ellipses on the objects, the palm-normal arrow and
// a status label.
//
// Companion fields (and depth frames) take their latest message at or before
// the sample time; with sync_wait > 0 a sample waits up to that long for
// every companion to reach its time, so the node sees what the importer
// sees. A sample whose companion is missing or older than max_age is
// published as the held prediction flagged stale (reason 5, missing); an
// untracked or NaN sample is flagged by the predictor. Latency runs from
// roscpp's receipt of the hand message to the publish call.
#pragma once
#include <array>
#include <string>

#include "teleintent/runtime/target_predictor.h"

namespace teleintent::ros1 {

struct NodeOptions {
  std::string run_dir;   // blended_mlp (target) or lstm_mdn (grasp) run
  std::string spec;      // topic spec (configs/import/rosbag_pick_place.yaml, rosbag_grasp.yaml)
  std::string ns = "/teleintent";
  double sync_wait = 0;  // s
  runtime::Backend backend = runtime::Backend::kFused;
  std::string stats;     // JSON written at shutdown ('' = none)
  int queue = 100;
  std::string assist;                    // arbitration: ramp | entropy | concentration ('' = none)
  std::string assist_output = "blended"; // baseline | lstm | blended
  std::string assist_config;             // YAML in the assist command's format ('' = its defaults)
  bool on_object = false;                // grasp runs: also publish <ns>/grasp_on_object
};

// Runs until ROS shuts down (Ctrl-C, rosnode kill); returns the exit status.
// ros::init must have been called.
int run_node(const NodeOptions& o);

// Probability -> marker colour (blue 0 -> red 1).
std::array<float, 3> probability_colour(double p);

}  // namespace teleintent::ros1
