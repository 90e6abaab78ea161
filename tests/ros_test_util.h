// ROS 1 message helpers of the ROS tests: a Leap-style driver message
// (leapish_msgs/Human, never compiled into teleintent) serialized by hand and
// written or published through topic_tools::ShapeShifter, and PoseStamped.
#pragma once
#include <geometry_msgs/PoseStamped.h>
#include <rosbag/bag.h>
#include <topic_tools/shape_shifter.h>

#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

namespace testutil::rosmsg {

inline const char* kLeapType = "leapish_msgs/Human";
inline const char* kLeapDefinition = R"(# A Leap-style driver message: every tracked hand of one frame
Header header
uint8 LEFT=0
uint8 RIGHT=1  # a constant, skipped
string device
Hand[] hands
================================================================================
MSG: std_msgs/Header
uint32 seq
time stamp
string frame_id
================================================================================
MSG: leapish_msgs/Hand
string label
int32 id
geometry_msgs/Point palm_position
float64[3] palm_velocity
geometry_msgs/Vector3 palm_normal
float32[] finger_lengths
float32 grab_strength
bool is_tracked
float64 yaw
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
)";

// Topic-spec lines mapping every hand field to hands[0] of /leap/human and the
// effector to the /gripper/pose PoseStamped, scenes from scenes.yaml.
inline const char* kLeapSpec = R"(hand:
  position: {topic: /leap/human, field: "hands[0].palm_position"}
  velocity: {topic: /leap/human, field: "hands[0].palm_velocity"}
  palm_normal: {topic: /leap/human, field: "hands[0].palm_normal"}
  yaw: {topic: /leap/human, field: "hands[0].yaw"}
  grab: {topic: /leap/human, field: "hands[0].grab_strength"}
  tracked: {topic: /leap/human, field: "hands[0].is_tracked"}
effector:
  position: {topic: /gripper/pose, field: pose.position}
  yaw: {topic: /gripper/pose, field: pose.orientation}
scene_file: scenes.yaml
)";

// Little-endian ROS 1 serialization, by hand (the test plays a driver whose
// message headers teleintent was never built with).
struct Bytes {
  std::vector<uint8_t> b;
  template <class T>
  void put(T v) {
    const size_t n = b.size();
    b.resize(n + sizeof(T));
    std::memcpy(b.data() + n, &v, sizeof(T));
  }
  void str(const std::string& s) {
    put<uint32_t>(uint32_t(s.size()));
    b.insert(b.end(), s.begin(), s.end());
  }
  void stamp(double t) {
    const ::ros::Time r(t);
    put<uint32_t>(r.sec), put<uint32_t>(r.nsec);
  }
};

struct LeapHand {
  std::array<double, 3> position{}, velocity{}, normal{};
  float grab = 0;
  bool tracked = true;
  double yaw = 0;
};

inline std::vector<uint8_t> leap_message(double stamp, const std::vector<LeapHand>& hands) {
  Bytes m;
  m.put<uint32_t>(7), m.stamp(stamp), m.str("leap");
  m.str("leap_motion_0");
  m.put<uint32_t>(uint32_t(hands.size()));
  for (size_t i = 0; i < hands.size(); ++i) {
    const auto& h = hands[i];
    m.str(i == 0 ? "right" : "left"), m.put<int32_t>(int32_t(40 + i));
    for (double x : h.position) m.put<double>(x);
    for (double x : h.velocity) m.put<double>(x);
    for (double x : h.normal) m.put<double>(x);
    m.put<uint32_t>(2), m.put<float>(0.07f), m.put<float>(0.08f);  // a variable array before the wanted fields
    m.put<float>(h.grab), m.put<uint8_t>(h.tracked ? 1 : 0), m.put<double>(h.yaw);
  }
  return m.b;
}

inline topic_tools::ShapeShifter leap_shape(const std::vector<uint8_t>& bytes);
inline void write_raw(rosbag::Bag& bag, const std::string& topic, double receipt, const std::vector<uint8_t>& bytes) {
  bag.write(topic, ::ros::Time(receipt), leap_shape(bytes));
}

inline geometry_msgs::PoseStamped pose(double stamp, double x, double y, double z, double yaw) {
  geometry_msgs::PoseStamped p;
  p.header.stamp = ::ros::Time(stamp);
  p.header.frame_id = "world";
  p.pose.position.x = x, p.pose.position.y = y, p.pose.position.z = z;
  p.pose.orientation.z = std::sin(yaw / 2), p.pose.orientation.w = std::cos(yaw / 2);
  return p;
}

// A ShapeShifter holding `bytes` as a leapish_msgs/Human.
inline topic_tools::ShapeShifter leap_shape(const std::vector<uint8_t>& bytes) {
  topic_tools::ShapeShifter ss;
  ss.morph("0123456789abcdef0123456789abcdef", kLeapType, kLeapDefinition, "");
  ::ros::serialization::IStream in(const_cast<uint8_t*>(bytes.data()), uint32_t(bytes.size()));
  ss.read(in);
  return ss;
}

}  // namespace testutil::rosmsg
