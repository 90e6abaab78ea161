// Which ROS topics and message fields carry the hand and the effector: one
// spec (YAML) read by both `teleintent import rosbag` and the `teleintent_ros`
// node, so a bag and a live stack map the same way.
//
// Grasp recordings (`scenario: grasp`) add a depth image topic and the
// camera; their labels are derived from the hand at contact.
//
// Every field is a topic plus a field path into its messages
// (ros/msg_decode.h), so geometry_msgs, std_msgs and Leap-style driver
// messages all work. The samples are hand.position's messages; every other
// field takes its latest message at or before the sample time (no
// look-ahead), and a sample whose latest message on some field is older than
// `max_age` (or that has none) is dropped on import and flagged stale by the
// node.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/data/import_spec.h"

namespace teleintent::ros1 {

struct TopicField {
  std::string topic, field;
  TopicField() = default;
  TopicField(std::string t, std::string f) : topic(std::move(t)), field(std::move(f)) {}
  bool empty() const { return topic.empty(); }
  template <class V>
  void visit(V& v) {
    v("topic", topic, "topic ('' = not recorded)");
    v("field", field, "field path in its messages, e.g. pose.position, hands[0].palm_normal, data ('' = the message)");
  }
};

struct HandTopics {
  TopicField position{"/hand/pose", "pose.position"};
  TopicField velocity;     // '' : central differences on import, backward differences in the node
  TopicField palm_normal;  // '' : palm_axis; a quaternion field rotates palm_axis
  std::array<double, 3> palm_axis{0, -1, 0};
  TopicField yaw;          // '' : 0; a quaternion field gives its yaw about z
  TopicField grab{"/hand/grab", "data"};
  TopicField tracked;      // '' : tracked
  template <class V>
  void visit(V& v) {
    v.section("position", position);
    v.section("velocity", velocity);
    v.section("palm_normal", palm_normal);
    v.vec3("palm_axis", palm_axis, -1, 1, "palm normal in the hand's own frame (for a quaternion palm_normal field)");
    v.section("yaw", yaw);
    v.section("grab", grab);
    v.section("tracked", tracked);
  }
};

struct EffectorTopics {
  TopicField position{"/effector/pose", "pose.position"};
  TopicField yaw;  // '' : 0; a quaternion field gives its yaw about z
  template <class V>
  void visit(V& v) {
    v.section("position", position);
    v.section("yaw", yaw);
  }
};

// Grasp scenario: sensor_msgs/Image depth (16UC1 millimetres or 32FC1 metres)
// and its CameraInfo. The centred square crop of side `crop` is brought to
// `image_size` x `image_size` pixels by the minimum over the valid (non-zero)
// pixels of each cell (BRIEF §3: averaging would invent depths).
struct DepthTopics {
  std::string image = "/camera/depth/image_raw";
  std::string camera_info = "/camera/depth/camera_info";
  int crop = 360;
  int image_size = 100;
  template <class V>
  void visit(V& v) {
    v("image", image, "depth image topic (sensor_msgs/Image, 16UC1 mm or 32FC1 m)");
    v("camera_info", camera_info, "sensor_msgs/CameraInfo topic of the intrinsics ('' = camera.K of the spec)");
    v("crop", crop, 1, 100000, "side of the centred square crop (native pixels; thesis: 360)");
    v("image_size", image_size, 4, 1024, "stored image side after the valid-minimum downsampling (thesis: 100)");
  }
};

// How the grasp labels of a recording are derived: contact is the first
// sample whose grab reaches `grab_threshold`; the palm ray (hand position
// along the palm normal, world frame) hits the contact point and segment.
struct ContactSpec {
  double grab_threshold = 0.9;
  template <class V>
  void visit(V& v) {
    v("grab_threshold", grab_threshold, 0.01, 1.0, "contact = first sample with grab >= this (grasp scenario)");
  }
};

struct RosSpec {
  std::string scenario = "pick_place";
  double rate_hz = 60;
  std::string generator = "teleintent import rosbag";
  std::string stamp = "header";
  double max_age = 0.1;
  std::string length = "m";
  data::HandFrameSpec hand_frame;
  HandTopics hand;
  EffectorTopics effector;
  DepthTopics depth;
  ContactSpec contact;
  std::string scene_file;
  std::string frame_id = "world";  // the node's marker frame

  // Parsed by hand (matrices and lists).
  data::SceneSpec scenes;
  data::Splits splits;
  bool has_camera_pose = false;
  std::array<float, 16> T_world_cam{};  // camera.T_world_cam, row-major
  bool has_camera_K = false;
  std::array<float, 9> K{};             // camera.K of the native image (when there is no camera_info topic)

  template <class V>
  void visit(V& v) {
    v.choice("scenario", scenario, {"pick_place", "grasp"}, "pick_place (target intent) or grasp (depth images, grasp labels)");
    v("rate_hz", rate_hz, 1e-3, 1e6, "nominal sample rate of the hand.position topic");
    v("generator", generator, "written to the file's generator attribute");
    v.choice("stamp", stamp, {"header", "receipt"},
             "message time: header.stamp (messages without a header use receipt) or receipt (bag record / arrival time)");
    v("max_age", max_age, 0, 1e6, "seconds: a sample whose latest message on a field is older is dropped (stale)");
    v.choice("length", length, {"m", "cm", "mm"}, "unit of positions (velocities: this unit per second)");
    v.section("hand_frame", hand_frame);
    v.section("hand", hand);
    v.section("effector", effector);
    v.section("depth", depth);
    v.section("contact", contact);
    v("scene_file", scene_file, "YAML file with 'scene' and/or 'episodes' (paths relative to the spec)");
    v("frame_id", frame_id, "frame of the node's RViz markers (the world frame of the scene)");
    for (const char* k : {"scene", "episodes", "splits", "camera"}) v.read_elsewhere(k);  // load_ros_spec
  }

  // The configured fields, named as in the spec ("hand.position", ...).
  struct Named {
    std::string name;
    const TopicField* field;
  };
  std::vector<Named> fields() const;
  bool grasp() const { return scenario == "grasp"; }
  double length_scale() const { return length == "m" ? 1 : length == "cm" ? 1e-2 : 1e-3; }
};

// Reads and checks a spec (ConfigError naming the file and the key). Besides
// the visited keys: scene, episodes (as import csv's), splits and camera
// {K, T_world_cam} (grasp: the camera pose is required).
RosSpec load_ros_spec(const std::string& path);

// Native intrinsics -> those of the stored image (crop offset, then scale).
std::array<float, 9> stored_intrinsics(const std::array<double, 9>& K_native, int width, int height, const DepthTopics& d);

// One native depth image -> the stored image (image_size^2 millimetres,
// 0 = no return). Returns an error text ('' = fine): unsupported encoding,
// big-endian data, a crop larger than the image, a short buffer.
std::string depth_to_stored(const std::string& encoding, bool bigendian, int width, int height, size_t step,
                            const uint8_t* data, size_t size, const DepthTopics& d, uint16_t* out);

}  // namespace teleintent::ros1
