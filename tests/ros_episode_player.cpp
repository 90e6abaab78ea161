// Test driver of the node integration test (test_ros_node.cpp): plays one
// stored episode into the node's topics in lock-step - the gripper pose
// (and for a grasp file the camera info and the 16UC1 depth frame), then the
// Leap-style hand message (one sample), then waits for the node's answer on
// /teleintent/target (grasp: /teleintent/grasp) - and writes every answer
// as a JSON line. After the episode it sends one more hand sample without a
// gripper pose (older than max_age by then), whose answer must come back
// flagged stale.
// With --assist it also records /teleintent/cmd_assist (geometry_msgs/Twist)
// and writes each answer's command as "u": [linear.x, linear.y]; with
// --on-object it records /teleintent/grasp_on_object and writes
// "on_object": [u, v] (null while NaN), "on_object_segment" and "on_object_world".
//   ros_episode_player INPUT.h5 EPISODE OUT.jsonl [--assist] [--on-object]   (ROS_MASTER_URI from the environment)
#include <geometry_msgs/Twist.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Float32MultiArray.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <cmath>
#include <map>

#include <cstdio>
#include <cstring>
#include <fstream>

#include "ros_test_util.h"
#include "teleintent/data/h5_store.h"

using namespace testutil::rosmsg;

int main(int argc, char** argv) {
  ::ros::init(argc, argv, "teleintent_player", ::ros::init_options::AnonymousName);
  bool assist = false, on_object = false;
  for (int i = 4; i < argc; ++i) {
    assist |= std::strcmp(argv[i], "--assist") == 0;
    on_object |= std::strcmp(argv[i], "--on-object") == 0;
  }
  if (argc < 4 || argc - 4 != int(assist) + int(on_object))
    return std::fprintf(stderr, "usage: ros_episode_player INPUT.h5 EPISODE OUT.jsonl [--assist] [--on-object]\n"), 2;
  const auto ds = teleintent::data::read_dataset(argv[1]);
  const teleintent::data::Episode* ep = nullptr;
  for (const auto& e : ds.episodes)
    if (e.name == argv[2]) ep = &e;
  if (!ep) return std::fprintf(stderr, "no episode %s\n", argv[2]), 2;

  const bool grasp = ds.info.scenario == teleintent::data::Scenario::kGrasp;
  ::ros::NodeHandle nh;
  std::vector<std_msgs::Float32MultiArray> answers;
  auto sub = nh.subscribe<std_msgs::Float32MultiArray>(
      grasp ? "/teleintent/grasp" : "/teleintent/target", 1000,
      [&](const std_msgs::Float32MultiArray::ConstPtr& m) { answers.push_back(*m); });
  // RViz markers: how many arrays carried each namespace, and the last array
  std::map<std::string, int> ns_arrays;
  size_t marker_arrays = 0;
  int max_ellipses = 0;
  visualization_msgs::MarkerArray last_markers;
  auto markers = nh.subscribe<visualization_msgs::MarkerArray>(
      "/teleintent/markers", 1000, [&](const visualization_msgs::MarkerArray::ConstPtr& m) {
        std::map<std::string, int> seen;
        int ellipses = 0;
        for (const auto& x : m->markers) {
          seen[x.ns] = 1;
          ellipses += x.ns == "grasp_mixture" && x.action == visualization_msgs::Marker::ADD;
        }
        max_ellipses = std::max(max_ellipses, ellipses);
        for (const auto& [ns, one] : seen) ns_arrays[ns] += one;
        ++marker_arrays;
        last_markers = *m;
      });
  std::vector<geometry_msgs::Twist> commands;
  ::ros::Subscriber cmd;
  if (assist)
    cmd = nh.subscribe<geometry_msgs::Twist>("/teleintent/cmd_assist", 1000,
                                             [&](const geometry_msgs::Twist::ConstPtr& m) { commands.push_back(*m); });
  std::vector<std_msgs::Float32MultiArray> points;  // [sample, time, stale, u, v, segment, x, y, z]
  ::ros::Subscriber point_sub;
  if (on_object)
    point_sub = nh.subscribe<std_msgs::Float32MultiArray>(
        "/teleintent/grasp_on_object", 1000, [&](const std_msgs::Float32MultiArray::ConstPtr& m) { points.push_back(*m); });
  auto gripper = nh.advertise<geometry_msgs::PoseStamped>("/gripper/pose", 1000);
  ::ros::Publisher image, info;
  if (grasp) {
    image = nh.advertise<sensor_msgs::Image>("/camera/depth/image_raw", 1000);
    info = nh.advertise<sensor_msgs::CameraInfo>("/camera/depth/camera_info", 10);
  }
  topic_tools::ShapeShifter shape = leap_shape(leap_message(0, {LeapHand{}}));
  auto hand = shape.advertise(nh, "/leap/human", 1000);

  auto wait_for = [&](auto cond, double seconds) {
    const auto until = ::ros::WallTime::now() + ::ros::WallDuration(seconds);
    while (!cond() && ::ros::ok() && ::ros::WallTime::now() < until) {
      ::ros::spinOnce();
      ::ros::WallDuration(0.0005).sleep();
    }
    return cond();
  };
  if (!wait_for([&] { return hand.getNumSubscribers() > 0 && gripper.getNumSubscribers() > 0 && sub.getNumPublishers() > 0 && markers.getNumPublishers() > 0 &&
                             (!grasp || (image.getNumSubscribers() > 0 && info.getNumSubscribers() > 0)) &&
                             (!assist || cmd.getNumPublishers() > 0) && (!on_object || point_sub.getNumPublishers() > 0); },
                60))
    return std::fprintf(stderr, "the node did not connect within 60 s\n"), 3;

  const double t0 = 1000.0;  // stamps: t0 + episode time
  auto send_hand = [&](int64_t t, double stamp) {
    LeapHand h;
    for (int j = 0; j < 3; ++j) {
      h.position[j] = ep->hand_position[t][j];
      h.velocity[j] = ep->hand_velocity[t][j];
      h.normal[j] = ep->hand_palm_normal[t][j];
    }
    h.grab = ep->hand_grab[t], h.tracked = ep->hand_tracked[t] != 0, h.yaw = ep->hand_yaw[t];
    hand.publish(leap_shape(leap_message(stamp, {h})));
  };
  for (int64_t t = 0; t < ep->num_samples(); ++t) {
    const double stamp = t0 + ep->time[t];
    const auto& p = ep->effector_position[t];
    gripper.publish(pose(stamp, p[0], p[1], p[2], ep->effector_yaw[t]));
    if (grasp) {
      // the stored frame as the native image: the spec's crop and image_size are its size (an identity)
      const auto& g = ep->grasp;
      sensor_msgs::CameraInfo ci;
      ci.header.stamp = ::ros::Time(stamp);
      ci.width = uint32_t(g.width), ci.height = uint32_t(g.height);
      for (int i = 0; i < 9; ++i) ci.K[size_t(i)] = g.K[size_t(i)];
      info.publish(ci);
      sensor_msgs::Image im;
      im.header.stamp = ::ros::Time(stamp);
      im.width = uint32_t(g.width), im.height = uint32_t(g.height);
      im.encoding = "16UC1";
      im.step = uint32_t(2 * g.width);
      const size_t px = size_t(g.width * g.height);
      im.data.resize(2 * px);
      std::memcpy(im.data.data(), g.depth.data() + size_t(t) * px, 2 * px);
      image.publish(im);
    }
    send_hand(t, stamp);
    const size_t want = size_t(t + 1);
    if (!wait_for([&] { return answers.size() >= want; }, 20))
      return std::fprintf(stderr, "no answer to sample %lld within 20 s\n", (long long)t), 4;
  }
  // One more hand sample 1 s after the last gripper pose: stale (max_age 0.1 s).
  send_hand(ep->num_samples() - 1, t0 + ep->time.back() + 1.0);
  if (!wait_for([&] { return answers.size() > size_t(ep->num_samples()); }, 20))
    return std::fprintf(stderr, "no answer to the stale sample\n"), 4;

  wait_for([&] { return marker_arrays >= answers.size(); }, 10);
  if (assist && !wait_for([&] { return commands.size() >= answers.size(); }, 10))
    return std::fprintf(stderr, "%zu commands on /teleintent/cmd_assist for %zu answers\n", commands.size(), answers.size()), 4;
  if (on_object && !wait_for([&] { return points.size() >= answers.size(); }, 10))
    return std::fprintf(stderr, "%zu points on /teleintent/grasp_on_object for %zu answers\n", points.size(), answers.size()), 4;
  std::ofstream out(argv[3]);
  out.precision(9);  // float32 values as sent
  for (size_t i = 0; i < answers.size(); ++i) {
    const auto& a = answers[i];
    if (grasp) {
      // header [sample, time, stale, reason, latency_ms, mean_u, mean_v, top_u, top_v, palm xyz, segment]
      const int off = int(a.layout.data_offset), M = int(a.layout.dim.at(0).size);
      out << "{\"sample\": " << a.data[0] << ", \"time\": " << a.data[1] << ", \"stale\": " << a.data[2]
          << ", \"reason\": " << a.data[3] << ", \"latency_ms\": " << a.data[4] << ", \"mean\": [" << a.data[5] << ", "
          << a.data[6] << "], \"top\": [" << a.data[7] << ", " << a.data[8] << "], \"palm\": [" << a.data[9] << ", "
          << a.data[10] << ", " << a.data[11] << "], \"segment\": " << a.data[12] << ", \"weights\": [";
      for (int k = 0; k < M; ++k) out << (k ? ", " : "") << a.data[size_t(off + 5 * k)];
      out << "]";
      if (on_object) {
        const auto& q = points[i].data;
        out << ", \"on_object_sample\": " << q.at(0) << ", \"on_object_stale\": " << q.at(2) << ", \"on_object\": ";
        if (std::isnan(q.at(3))) out << "null";
        else out << "[" << q[3] << ", " << q[4] << "]";
        out << ", \"on_object_segment\": " << q.at(5) << ", \"on_object_world\": [" << q.at(6) << ", " << q.at(7) << ", "
            << q.at(8) << "]";
      }
      out << "}\n";
      continue;
    }
    const int off = int(a.layout.data_offset), K = int(a.layout.dim.at(1).size);
    out << "{\"sample\": " << a.data[0] << ", \"time\": " << a.data[1] << ", \"stale\": " << a.data[2]
        << ", \"reason\": " << a.data[3] << ", \"latency_ms\": " << a.data[4] << ", \"alpha\": " << a.data[5]
        << ", \"beta\": " << a.data[6] << ", \"choice\": " << a.data[7];
    const char* names[3] = {"p_lstm", "p_baseline", "p_blended"};
    for (int m = 0; m < 3; ++m) {
      out << ", \"" << names[m] << "\": [";
      for (int k = 0; k < K; ++k) out << (k ? ", " : "") << a.data[size_t(off + m * K + k)];
      out << "]";
    }
    if (assist) out << ", \"u\": [" << commands[i].linear.x << ", " << commands[i].linear.y << "]";
    out << "}\n";
  }
  // the marker summary: arrays per namespace, and the last array's objects, curve, ellipses and text
  out << "{\"markers\": " << marker_arrays;
  for (const auto& [ns, n] : ns_arrays) out << ", \"arrays_" << ns << "\": " << n;
  out << ", \"objects_r\": [";
  int objects = 0, beta_points = 0;
  std::string status;
  for (const auto& m : last_markers.markers) {
    if (m.ns == "objects") out << (objects++ ? ", " : "") << m.color.r;
    if (m.ns == "beta_density") beta_points = int(m.points.size());
    if (m.ns == "status") status = m.text;
  }
  out << "], \"beta_points\": " << beta_points << ", \"max_ellipses\": " << max_ellipses << ", \"status\": \"" << status
      << "\"}\n";
  return 0;
}
