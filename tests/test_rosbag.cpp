// ROS 1 bag import (ros/bag_import.h) and the message decoder under it
// (ros/msg_decode.h). Bags are written here with rosbag_storage (no master):
// a simulated dataset as a Leap-style driver message (nested Hand[] with
// geometry_msgs fields, written through topic_tools::ShapeShifter from raw
// bytes, as a recorder stores an unknown type) plus a geometry_msgs/
// PoseStamped effector; imported back it equals the dataset, and inspect and
// train accept it. Also: the latest-at-or-before rule (no look-ahead),
// max_age drops, and every refusal names the bag / key and leaves no output.
#include <geometry_msgs/PoseStamped.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Float32.h>
#include <topic_tools/shape_shifter.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>

#include <unistd.h>

#include "import_util.h"
#include "ros_test_util.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/ros/bag_import.h"
#include "teleintent/ros/fields.h"
#include "teleintent/ros/msg_decode.h"
#include "test_util.h"

using namespace teleintent;
using testutil::max_diff3;
using testutil::run_cli;
using testutil::TempDir;
using testutil::write_file;
using namespace testutil::rosmsg;
namespace fs = std::filesystem;

namespace {

const std::string kSpec = std::string("rate_hz: 60\ngenerator: rosbag round trip\nlength: mm\n") + kLeapSpec;

// Episode e as a bag: the Leap message (mm) stamped at the sample time and
// received 3 ms later, a second (left) hand present, and the effector pose
// (mm, yaw as a quaternion) stamped at the same time.
void export_bag(const data::Episode& e, const std::string& path) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  for (int64_t t = 0; t < e.num_samples(); ++t) {
    const double stamp = 1700000000.0 + e.time[t];
    LeapHand h;
    for (int j = 0; j < 3; ++j) {
      h.position[j] = 1000.0 * e.hand_position[t][j];
      h.velocity[j] = 1000.0 * e.hand_velocity[t][j];
      h.normal[j] = e.hand_palm_normal[t][j];
    }
    h.grab = e.hand_grab[t], h.tracked = e.hand_tracked[t] != 0, h.yaw = e.hand_yaw[t];
    LeapHand other = h;
    other.position = {-1, -2, -3};
    write_raw(bag, "/leap/human", stamp + 0.003, leap_message(stamp, {h, other}));
    const auto& p = e.effector_position[t];
    bag.write("/gripper/pose", ::ros::Time(stamp + 0.001),
              pose(stamp, 1000.0 * p[0], 1000.0 * p[1], 1000.0 * p[2], e.effector_yaw[t]));
  }
}

}  // namespace

TEST_CASE("the message decoder reads nested, array and constant-bearing definitions", "[rosbag]") {
  const ros1::MsgSchema schema(kLeapType, kLeapDefinition);
  CHECK(ros1::has_header_stamp(schema));
  CHECK(schema.root().fields.size() == 3);  // header, device, hands (constants skipped)
  LeapHand a, b;
  a.position = {1.5, -2.25, 300};
  a.velocity = {4, 5, 6};
  a.grab = 0.25f;
  a.yaw = -0.5;
  b.position = {7, 8, 9};
  b.tracked = false;
  const auto msg = leap_message(12.75, {a, b});
  std::vector<double> out;
  ros1::FieldReader(schema, "header.stamp").read(msg.data(), msg.size(), out);
  REQUIRE(out.size() == 1);
  CHECK(out[0] == Approx(12.75).margin(1e-9));
  ros1::FieldReader p0(schema, "hands[0].palm_position");
  CHECK(p0.count() == 3);
  p0.read(msg.data(), msg.size(), out);
  CHECK(out == std::vector<double>{1.5, -2.25, 300});
  ros1::FieldReader(schema, "hands[1].palm_position").read(msg.data(), msg.size(), out);
  CHECK(out == std::vector<double>{7, 8, 9});
  ros1::FieldReader(schema, "hands[0].palm_velocity").read(msg.data(), msg.size(), out);
  CHECK(out == std::vector<double>{4, 5, 6});
  ros1::FieldReader(schema, "hands[0].grab_strength").read(msg.data(), msg.size(), out);
  CHECK(out == std::vector<double>{0.25});
  ros1::FieldReader(schema, "hands[1].is_tracked").read(msg.data(), msg.size(), out);
  CHECK(out == std::vector<double>{0});
  ros1::FieldReader(schema, "hands[1].yaw").read(msg.data(), msg.size(), out);
  CHECK(out == std::vector<double>{0});
  ros1::FieldReader(schema, "hands[1].finger_lengths").read(msg.data(), msg.size(), out);
  REQUIRE(out.size() == 2);
  CHECK(out[1] == Approx(0.08));
  // Errors name the type, the path and what exists.
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "hands[0].palm_pos"),
                    Catch::Contains("leapish_msgs/Hand has no field 'palm_pos'") && Catch::Contains("palm_position"));
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "hands[0].label"), Catch::Contains("not a number"));
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "device[0]"), Catch::Contains("not an array"));
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "hands[0]"), Catch::Contains("not a message of numbers only"));
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "hands[0].palm_velocity[3]"), Catch::Contains("index 3 past"));
  // An index past the message's array, and a truncated buffer.
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "hands[2].yaw").read(msg.data(), msg.size(), out),
                    Catch::Contains("has 2 elements, index 2"));
  CHECK_THROWS_WITH(ros1::FieldReader(schema, "hands[1].yaw").read(msg.data(), msg.size() - 4, out),
                    Catch::Contains("message too short"));
  CHECK_THROWS_WITH(ros1::MsgSchema("a/B", "Unknown thing\n"), Catch::Contains("does not carry"));
  // Nested fixed arrays whose product would wrap a position (2^24 x 2^24 bytes)
  // are refused with the definition; an element count from the data that
  // passes the end is "too short", not a read before the buffer.
  const std::string u1 = "================\nMSG: p/U1\nuint8[16777216] a\n";
  CHECK_THROWS_WITH(ros1::MsgSchema("p/R", "p/U2[] t\nfloat64 x\n================\nMSG: p/U2\np/U1[16777216] a\n" + u1),
                    Catch::Contains("message type p/U2: a fixed size of more than 2^32 bytes (field 'a'"));
  const ros1::MsgSchema big("p/R", "p/U1[] t\nfloat64 x\n" + u1);
  const std::vector<uint8_t> count_2_31{0, 0, 0, 0x80, 1, 2, 3, 4, 5, 6, 7, 8};
  CHECK_THROWS_WITH(ros1::FieldReader(big, "x").read(count_2_31.data(), count_2_31.size(), out),
                    Catch::Contains("message too short: a field of 36028797018963968 bytes at byte 4 runs past its 12"));
  // geometry_msgs from the compiled-in definition: a quaternion leaf gives 4 values.
  const ros1::MsgSchema ps("geometry_msgs/PoseStamped",
                          ::ros::message_traits::Definition<geometry_msgs::PoseStamped>::value());
  const auto p = pose(3.5, 1, 2, 3, 0.7);
  std::vector<uint8_t> buf(::ros::serialization::serializationLength(p));
  ::ros::serialization::OStream os(buf.data(), uint32_t(buf.size()));
  ::ros::serialization::serialize(os, p);
  ros1::FieldReader(ps, "pose.orientation").read(buf.data(), buf.size(), out);
  REQUIRE(out.size() == 4);
  CHECK(out[2] == Approx(std::sin(0.35)));
  ros1::FieldReader(ps, "pose.position.y").read(buf.data(), buf.size(), out);
  CHECK(out == std::vector<double>{2});
}

TEST_CASE("a bag export of a simulated dataset imports back to the same episodes", "[rosbag]") {
  TempDir t;
  const std::string src = t / "sim.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=12 --set sim.splits.test_per_group=1 --set run_folder=false --seed 5 --out " +
                  src).status == 0);
  const auto ds = data::read_dataset(src);
  std::string bags;
  for (const auto& e : ds.episodes) {
    export_bag(e, t / (e.name + ".bag"));
    bags += " " + (t / (e.name + ".bag"));
  }
  const std::string spec = kSpec + testutil::splits_yaml(ds);
  write_file(t / "spec.yaml", spec);
  write_file(t / "scenes.yaml", testutil::scenes_yaml(ds));
  const auto r = run_cli("import rosbag --spec " + (t / "spec.yaml") + bags + " --out " + (t / "back.h5"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("imported        " + std::to_string(ds.episodes.size()) + " episodes"));
  CHECK_THAT(r.out, Catch::Contains("dropped         0 of"));
  const auto back = data::read_dataset(t / "back.h5");
  CHECK(back.info.generator == "rosbag round trip");
  REQUIRE(back.episodes.size() == ds.episodes.size());
  int64_t untracked = 0;
  // times: ros::Time keeps nanoseconds of a 1.7e9 s stamp
  for (size_t i = 0; i < ds.episodes.size(); ++i)
    untracked += testutil::check_round_trip(ds.episodes[i], back.episodes[i], {2e-6, 1e-6, 1e-5, 1e-6, 1e-5, 1e-7});
  CHECK(untracked > 0);
  CHECK(back.splits.train == ds.splits.train);
  CHECK(back.splits.test == ds.splits.test);
  testutil::check_target_pipeline(t / "back.h5", t / "runs");  // inspect, train, eval
}

namespace {
// A 2 s hand-made bag: PoseStamped hand at 10 Hz (t = 0.0 .. 1.9), grab as
// std_msgs/Float32 (no header: its record time counts) at `grab_times`,
// effector at every sample time.
// `huge`: the effector's y from the eighth pose on is 1e300, finite in the message, beyond float32
void small_bag(const std::string& path, const std::vector<std::pair<double, float>>& grabs, bool huge = false) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  for (int i = 0; i < 20; ++i) {
    const double t = 50 + 0.1 * i;
    bag.write("/hand/pose", ::ros::Time(t), pose(t, 0.01 * i, 0.2, 0.0, 0));
    bag.write("/effector/pose", ::ros::Time(t), pose(t, 0.5, huge && i >= 7 ? 1e300 : 0.1 * i, 0.1, 0));
  }
  for (const auto& [t, g] : grabs) {
    std_msgs::Float32 m;
    m.data = g;
    bag.write("/hand/grab", ::ros::Time(50 + t), m);
  }
}
const char* kSmallSpec = R"(scene:
  objects: [[0.3, 0.1, 0, 0.03, 0.1], [0.3, 0.2, 0, 0.03, 0.1], [0.3, 0.3, 0, 0.03, 0.1]]
  start: [0, 0, 0.1]
  goal: [0.5, 0.5, 0]
  target: 2
)";
}  // namespace

TEST_CASE("bag samples take the latest message at or before them and drop stale ones", "[rosbag]") {
  TempDir t;
  write_file(t / "spec.yaml", std::string(kSmallSpec) + "max_age: 0.25\n");
  const auto spec = ros1::load_ros_spec(t / "spec.yaml");
  // grab 0 from 0.0 s, 1 stamped 0.55 s (after sample 0.5, so sample 0.5 keeps 0 and 0.6 takes 1),
  // then nothing after 1.0 s: samples past 1.0 + max_age 0.25 are dropped.
  small_bag(t / "ep.bag", {{0.0, 0.f}, {0.3, 0.f}, {0.55, 1.f}, {0.8, 1.f}, {1.0, 1.f}});
  std::vector<ros1::BagImportStats> st;
  const auto ds = ros1::import_rosbag(spec, {t / "ep.bag"}, &st);
  REQUIRE(ds.episodes.size() == 1);
  const auto& e = ds.episodes[0];
  CHECK(e.name == "ep");
  CHECK(e.target == 2);
  REQUIRE(e.num_samples() == 13);  // 0.0 .. 1.2
  CHECK(st[0].dropped_stale == 7);
  CHECK(st[0].stalest_field == "hand.grab");
  CHECK(e.time[0] == 0);
  CHECK(e.time[12] == Approx(1.2).margin(1e-6));
  CHECK(e.hand_grab[5] == 0.f);  // t = 0.5: the 0.55 s message is not seen yet
  CHECK(e.hand_grab[6] == 1.f);
  CHECK(e.grab_step == 6);
  CHECK(e.hand_position[3][0] == Approx(0.03f));
  CHECK(e.hand_palm_normal[0] == data::Vec3{0, -1, 0});  // no palm_normal topic: palm_axis
  CHECK(e.hand_velocity[3][0] == Approx(0.1f).margin(1e-4));  // central differences
  CHECK(e.effector_position[4][1] == Approx(0.4f));
  // A grab topic that starts late: the first samples are dropped.
  small_bag(t / "late.bag", {{0.45, 0.f}, {0.7, 0.f}, {0.95, 0.f}, {1.2, 0.f}, {1.45, 0.f}, {1.7, 0.f}});
  st.clear();
  const auto late = ros1::import_rosbag(spec, {t / "late.bag"}, &st);
  CHECK(late.episodes[0].num_samples() == 15);  // 0.5 .. 1.9
  CHECK(st[0].dropped_stale == 5);
}

TEST_CASE("bad bags and specs are refused with the file and key, and leave no output", "[rosbag]") {
  TempDir t;
  write_file(t / "spec.yaml", kSmallSpec);
  small_bag(t / "ep.bag", {{0.05, 0.f}, {0.15, 0.f}, {0.25, 0.f}, {1.05, 0.f}, {1.95, 0.f}});
  small_bag(t / "huge.bag", {{0.05, 0.f}, {0.15, 0.f}, {0.25, 0.f}, {1.05, 0.f}, {1.95, 0.f}}, true);
  write_file(t / "not.bag", "#ROSBAG V2.0\ngarbage that is not a bag record\n");
  write_file(t / "old.h5", "keep me");
  struct Case {
    std::string spec_extra, bag, message;
    int status;
  };
  const std::vector<Case> cases = {
      {"", t / "not.bag", "not.bag: not a readable ROS 1 bag", 3},
      {"hand: {grab: {topic: /hand/strength}}\n", t / "ep.bag", "no messages on topic '/hand/strength' (spec key hand.grab.topic", 3},
      {"hand: {grab: {topic: /hand/grab, field: value}}\n", t / "ep.bag",
       "spec key 'hand.grab.field': std_msgs/Float32: field path 'value': std_msgs/Float32 has no field 'value' (it has: data)", 3},
      {"hand: {position: {topic: /hand/pose, field: pose.position.x}}\n", t / "ep.bag",
       "spec key 'hand.position.field': 'pose.position.x' of geometry_msgs/PoseStamped is float64 (1 values); expected 3 numbers", 3},
      {"hand: {grab: {topic: /effector/pose, field: pose.position.y}}\n", t / "ep.bag",
       "expected a grab strength in [0, 1]", 3},
      {"hand: {tracked: {topic: /hand/grab}}\nmax_age: 0.01\n", t / "ep.bag", "0 usable samples of 20", 3},
      {"stamp: wall\n", t / "ep.bag", "key 'stamp'", 2},
      {"hand: {palm_axis: [0, 0.5, 0]}\n", t / "ep.bag", "key 'hand.palm_axis': expected a unit vector", 2},
      {"splits: {train: [nope]}\n", t / "ep.bag",
       "bad.yaml: spec key 'splits.train': 'nope' is not among the bags given", 2},
      {"splits: {train: [ep], test: [ep]}\n", t / "ep.bag", "bad.yaml: spec key 'splits.test': episode 'ep' is in more than one split", 2},
      {"hand: {tracked: {topic: /effector/pose, field: pose.position.y}}\n", t / "ep.bag",
       "hand.tracked is 0.", 3},
      {"hand: {pose: {}}\n", t / "ep.bag", "hand.pose", 2},
      // the keys read beside the config reader are listed among the expected ones
      {"ratehz: 5\n", t / "ep.bag",
       "unknown config key 'ratehz' (expected one of: camera, contact, depth, effector, episodes, frame_id, generator, hand, "
       "hand_frame, length, max_age, rate_hz, scenario, scene, scene_file, splits, stamp)", 2},
      // named at its sample (it was an Inf at the episode's start)
      {"", t / "huge.bag", "s: effector.position is not finite in the schema's float32 (NaN, Inf, or beyond 3.4e38", 3},
  };
  for (const auto& c : cases) {
    INFO(c.spec_extra);
    write_file(t / "bad.yaml", std::string(kSmallSpec) + c.spec_extra);
    const auto r = run_cli("import rosbag --spec " + (t / "bad.yaml") + " " + c.bag + " --out " + (t / "old.h5"));
    CHECK(r.status == c.status);
    CHECK_THAT(r.err, Catch::Contains(c.message));
    CHECK(testutil::read_file(t / "old.h5") == "keep me");
  }
  // The good spec works on the same bag.
  const auto ok = run_cli("import rosbag --spec " + (t / "spec.yaml") + " " + (t / "ep.bag") + " --out " + (t / "new.h5"));
  INFO(ok.err);
  CHECK(ok.status == 0);
  CHECK(fs::exists(t / "new.h5"));
}

TEST_CASE("a damaged bag that crashes librosbag is one error line naming it, among good bags", "[rosbag]") {
  // fixtures/bag/README.md: small.bag is small_bag() above with these grabs, spec.yaml is kSmallSpec
  TempDir t;
  const std::string spec = testutil::fixture("bag/spec.yaml"), good = testutil::fixture("bag/small.bag");
  const std::string clean = testutil::read_file(good);
  small_bag(t / "a.bag", {{0.05, 0.f}, {0.15, 0.f}, {0.25, 0.f}, {1.05, 0.f}, {1.95, 0.f}});
  CHECK(testutil::read_file(t / "a.bag") == clean);  // what the fixture says it is
  CHECK(testutil::read_file(spec) == kSmallSpec);
  fs::copy_file(good, t / "c.bag");
  // One byte of an index entry (README.md): librosbag_storage reads past its chunk and segfaults in
  // Bag::readHeaderFromBuffer.
  auto bytes = clean;
  REQUIRE(bytes.size() == 16559);
  bytes[12950] = '\xec';
  write_file(t / "b.bag", bytes);
  // the header's stamp field renamed 'stam\x89' in a message definition
  bytes = clean;
  REQUIRE(bytes.substr(15546, 5) == "stamp");
  bytes[15550] = '\x89';
  write_file(t / "d.bag", bytes);
  write_file(t / "old.h5", "keep me");
  const std::string args = "import rosbag --spec " + spec + " " + (t / "a.bag") + " " + (t / "b.bag") + " " + (t / "c.bag") +
                           " --out " + (t / "old.h5");
  const auto direct = run_cli(args, TELEINTENT_SOURCE_DIR, "TELEINTENT_DIRECT_READ=1");
  REQUIRE(direct.status == 128 + SIGSEGV);  // what the command did before the bags were read in a child
  auto r = run_cli(args);
  CHECK(r.status == 3);
  CHECK(r.err == "teleintent: error: " + (t / "b.bag") +
                     ": reading it killed the reader process (signal 11, Segmentation fault): a damaged or hostile file "
                     "that crashes the rosbag library\n");
  CHECK(testutil::read_file(t / "old.h5") == "keep me");
  r = run_cli("import rosbag --spec " + spec + " " + (t / "d.bag") + " --out " + (t / "old.h5"));
  CHECK(r.status == 3);
  CHECK(r.err == "teleintent: error: " + (t / "d.bag") +
                     ": topic '/effector/pose': its message definition has no usable header stamp (geometry_msgs/PoseStamped:"
                     " field path 'header.stamp': std_msgs/Header has no field 'stamp' (it has: seq, stam\\x89, frame_id))\n");
  // a record librosbag cannot parse: its console message stays off stderr, which has our one line
  bytes = clean;
  bytes[12279] = '\xf7';
  write_file(t / "e.bag", bytes);
  r = run_cli("import rosbag --spec " + spec + " " + (t / "e.bag") + " --out " + (t / "old.h5"));
  CHECK(r.status == 3);
  CHECK(r.err == "teleintent: error: " + (t / "e.bag") + ": damaged ROS 1 bag (Error parsing header)\n");
  CHECK(testutil::read_file(t / "old.h5") == "keep me");
  // a missing bag, or a folder, is a file that cannot be read (exit 4), as every data file, before any bag is read
  fs::create_directories(t / "f.bag");
  for (const auto& [bag, why] : {std::pair<std::string, std::string>{t / "nosuch.bag", "No such file or directory"},
                                 {t / "f.bag", "a folder, not a file"}}) {
    r = run_cli("import rosbag --spec " + spec + " " + bag + " --out " + (t / "old.h5"));
    CHECK(r.status == 4);
    CHECK(r.err == "teleintent: error: " + bag + ": cannot be read: " + why + "\n");
  }
  CHECK(testutil::read_file(t / "old.h5") == "keep me");
  // the good bags alone import, through the child, as they do in this process
  const std::string both = "import rosbag --spec " + spec + " " + (t / "a.bag") + " " + (t / "c.bag") + " --out ";
  REQUIRE(run_cli(both + (t / "iso.h5")).status == 0);
  REQUIRE(run_cli(both + (t / "dir.h5"), TELEINTENT_SOURCE_DIR, "TELEINTENT_DIRECT_READ=1").status == 0);
  CHECK(testutil::read_file(t / "iso.h5") == testutil::read_file(t / "dir.h5"));
  // an unreadable bag is a file problem (exit 4) through the child too; root reads a chmod 000 file, so
  // under root the command runs as nobody (as in tests/test_cli.cpp)
  fs::permissions(t.path, fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec);
  fs::permissions(t / "c.bag", fs::perms::none);
  const std::string as = ::getuid() == 0 ? "setpriv --reuid=65534 --regid=65534 --clear-groups " : "";
  r = testutil::run_program(as + "'" + std::string(TELEINTENT_CLI) + "' import rosbag --spec " + spec + " " + (t / "c.bag") +
                            " --out " + (t / "locked.h5"));
  CHECK(r.status == 4);
  CHECK(r.err == "teleintent: error: " + (t / "c.bag") + ": cannot be read: Permission denied\n");
}

TEST_CASE("the shipped rosbag spec example loads", "[rosbag]") {
  const auto spec = ros1::load_ros_spec(std::string(TELEINTENT_SOURCE_DIR) + "/configs/import/rosbag_pick_place.yaml");
  CHECK(spec.hand.position.topic == "/leap_motion/hand");
  CHECK(spec.scenes.scene.objects.size() == 3);
}

TEST_CASE("a live sample is tracked only when its hand.tracked flag is 1", "[rosbag]") {
  auto spec = ros1::load_ros_spec(std::string(TELEINTENT_SOURCE_DIR) + "/configs/import/rosbag_pick_place.yaml");
  std::array<ros1::FieldValue, ros1::kNumFields> latest{};
  for (auto& f : latest) f.time = 0, f.n = 3;
  CHECK(ros1::assemble(spec, latest, 0.0).tracked);  // no tracked topic: always tracked
  spec.hand.tracked = ros1::TopicField("/leap_motion/hand", "hands[0].tracked");
  for (const auto& [flag, tracked] : std::vector<std::pair<double, bool>>{{1, true}, {0, false}, {0.2, false}, {2, false}}) {
    INFO(flag);
    latest[ros1::kHandTracked].v[0] = flag;
    CHECK(ros1::assemble(spec, latest, 0.0).tracked == tracked);  // 0.2 counted as tracked before
  }
}

TEST_CASE("depth frames: the centred crop, the valid-minimum downsampling and the stored intrinsics", "[rosbag]") {
  ros1::DepthTopics d;
  d.crop = 4, d.image_size = 2;
  // 6 x 4 image (width 6): crop columns 1..4, rows 0..3; each stored pixel is the minimum of 2 x 2 valid values
  const std::vector<uint16_t> mm = {9, 1, 2, 3, 4, 9,   //
                                    9, 5, 0, 0, 6, 9,   //
                                    9, 0, 0, 7, 8, 9,   //
                                    9, 0, 0, 5, 9, 9};
  std::vector<uint8_t> bytes(mm.size() * 2);
  std::memcpy(bytes.data(), mm.data(), bytes.size());
  std::vector<uint16_t> out(4);
  CHECK(ros1::depth_to_stored("16UC1", false, 6, 4, 12, bytes.data(), bytes.size(), d, out.data()).empty());
  CHECK(out == std::vector<uint16_t>{1, 3, 0, 5});  // an all-invalid cell stays 0 (no return)
  std::vector<float> m(mm.begin(), mm.end());
  for (auto& x : m) x = x / 1000.f;
  m[1] = NAN;  // NaN is no return
  std::vector<uint8_t> fb(m.size() * 4);
  std::memcpy(fb.data(), m.data(), fb.size());
  CHECK(ros1::depth_to_stored("32FC1", false, 6, 4, 24, fb.data(), fb.size(), d, out.data()).empty());
  CHECK(out == std::vector<uint16_t>{2, 3, 0, 5});
  CHECK_THAT(ros1::depth_to_stored("rgb8", false, 6, 4, 18, bytes.data(), bytes.size(), d, out.data()),
             Catch::Contains("expected 16UC1"));
  CHECK_THAT(ros1::depth_to_stored("16UC1", false, 6, 4, 12, bytes.data(), 40, d, out.data()), Catch::Contains("short"));
  CHECK_THAT(ros1::depth_to_stored("16UC1", false, 3, 3, 6, bytes.data(), bytes.size(), d, out.data()),
             Catch::Contains("smaller than depth.crop"));
  CHECK_THAT(ros1::depth_to_stored("16UC1", true, 6, 4, 12, bytes.data(), bytes.size(), d, out.data()),
             Catch::Contains("big-endian"));
  // The simulated camera's stored K is the native pinhole's under the 360 crop and 100 px image.
  TempDir t;
  // (the default pose: the shipped config draws one per scene around it)
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=1 --set sim.splits.test_scenes=0 "
                  "--set sim.splits.val_scenes=0 --set run_folder=false --set sim.camera.orbit_azimuth_deg=0 "
                  "--set sim.camera.orbit_elevation_deg=0 --set sim.camera.orbit_distance=0 "
                  "--set sim.camera.look_at_jitter=0 --out " + (t / "g.h5")).status == 0);
  const auto ds = data::read_dataset(t / "g.h5", false);
  const double f = 640 / (2 * std::tan(1.047 / 2));
  const auto K = ros1::stored_intrinsics({f, 0, 320, 0, f, 240, 0, 0, 1}, 640, 480, ros1::DepthTopics{});
  for (int i = 0; i < 9; ++i) CHECK(K[size_t(i)] == Approx(ds.episodes[0].grasp.K[size_t(i)]).margin(1e-4));
  // The shipped grasp spec holds the simulator's default camera pose.
  const auto spec = ros1::load_ros_spec(std::string(TELEINTENT_SOURCE_DIR) + "/configs/import/rosbag_grasp.yaml");
  CHECK(spec.grasp());
  for (int i = 0; i < 16; ++i) CHECK(spec.T_world_cam[size_t(i)] == Approx(ds.episodes[0].grasp.T_world_cam[size_t(i)]).margin(1e-3));
}

namespace {
// A grasp episode as a bag: the hand (sensor frame, Leap-style), the gripper,
// and per sample the stored depth frame as a 16UC1 image with its camera info.
void export_grasp_bag(const data::Episode& e, const std::string& path) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  const auto& g = e.grasp;
  const size_t px = size_t(g.width * g.height);
  for (int64_t t = 0; t < e.num_samples(); ++t) {
    const double stamp = 200.0 + e.time[t];
    LeapHand h;
    for (int j = 0; j < 3; ++j)
      h.position[j] = e.hand_position[t][j], h.velocity[j] = e.hand_velocity[t][j], h.normal[j] = e.hand_palm_normal[t][j];
    h.grab = e.hand_grab[t], h.tracked = e.hand_tracked[t] != 0, h.yaw = e.hand_yaw[t];
    write_raw(bag, "/leap/human", stamp + 0.002, leap_message(stamp, {h}));
    const auto& p = e.effector_position[t];
    bag.write("/gripper/pose", ::ros::Time(stamp), pose(stamp, p[0], p[1], p[2], e.effector_yaw[t]));
    sensor_msgs::CameraInfo ci;
    ci.header.stamp = ::ros::Time(stamp);
    ci.width = uint32_t(g.width), ci.height = uint32_t(g.height);
    for (int i = 0; i < 9; ++i) ci.K[size_t(i)] = g.K[size_t(i)];
    bag.write("/camera/depth/camera_info", ::ros::Time(stamp + 0.001), ci);
    sensor_msgs::Image im;
    im.header.stamp = ::ros::Time(stamp - 0.004);  // the frame a little before the hand sample
    im.width = uint32_t(g.width), im.height = uint32_t(g.height);
    im.encoding = "16UC1";
    im.step = uint32_t(2 * g.width);
    im.data.resize(2 * px);
    std::memcpy(im.data.data(), g.depth.data() + size_t(t) * px, 2 * px);
    bag.write("/camera/depth/image_raw", ::ros::Time(stamp + 0.001), im);
  }
}
}  // namespace

TEST_CASE("a grasp recording in bags imports with its depth frames and derived grasp labels", "[rosbag]") {
  TempDir t;
  // one camera for the whole recording, as the spec has one camera.T_world_cam
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set run_folder=false --set sim.camera.orbit_azimuth_deg=0 "
                  "--set sim.camera.orbit_elevation_deg=0 --set sim.camera.orbit_distance=0 "
                  "--set sim.camera.look_at_jitter=0 --out " + (t / "g.h5")).status == 0);
  const auto ds = data::read_dataset(t / "g.h5");
  std::string bags;
  for (const auto& e : ds.episodes) {
    export_grasp_bag(e, t / (e.name + ".bag"));
    bags += " " + (t / (e.name + ".bag"));
  }
  const auto& T = ds.episodes[0].grasp.T_world_cam;
  std::string spec = std::string("scenario: grasp\ngenerator: grasp bags\n") + kLeapSpec +
                     // the simulated Leap: world = origin + (x, -z, y)_sensor, origin (0, 0.15, 0.05)
                     "hand_frame: {frame: sensor, rpy_deg: [-90, 0, 0], translation: [0, -0.05, 0.15]}\n"
                     "depth: {crop: 100, image_size: 100}\n" + testutil::camera_yaml(T) + testutil::splits_yaml(ds);
  write_file(t / "spec.yaml", spec);
  write_file(t / "scenes.yaml", testutil::scenes_yaml(ds));
  const auto r = run_cli("import rosbag --spec " + (t / "spec.yaml") + bags + " --out " + (t / "back.h5"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto back = data::read_dataset(t / "back.h5");
  CHECK(back.info.scenario == data::Scenario::kGrasp);
  CHECK(back.splits.test == ds.splits.test);
  REQUIRE(back.episodes.size() == ds.episodes.size());
  int same_segment = 0;
  std::vector<double> contact_err, step_err;
  int64_t mask_px = 0, mask_same = 0;
  for (size_t i = 0; i < ds.episodes.size(); ++i) {
    const auto &a = ds.episodes[i], &b = back.episodes[i];
    INFO(a.name);
    REQUIRE(b.num_samples() == a.num_samples());
    CHECK(b.grasp.depth == a.grasp.depth);  // each sample took the frame just before it
    CHECK(b.grasp.height == a.grasp.height);
    for (int k = 0; k < 9; ++k) CHECK(b.grasp.K[size_t(k)] == Approx(a.grasp.K[size_t(k)]).margin(1e-5));
    CHECK(max_diff3(a.hand_position, b.hand_position) < 1e-6);
    CHECK(b.hand_tracked == a.hand_tracked);
    same_segment += b.grasp.segment == a.grasp.segment;
    if (b.grasp.segment == a.grasp.segment) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += std::pow(b.grasp.contact_point[size_t(k)] - a.grasp.contact_point[size_t(k)], 2);
      contact_err.push_back(std::sqrt(d));
    }
    step_err.push_back(std::abs(double(b.grasp.contact_step - a.grasp.contact_step)));
    CHECK(b.target == b.grasp.segment / 2);
    CHECK(b.grasp.grasp_type == (b.grasp.segment % 2 ? "side" : "top"));
    for (size_t k = 0; k < a.grasp.mask.size(); ++k) mask_same += a.grasp.mask[k] == b.grasp.mask[k];
    mask_px += int64_t(a.grasp.mask.size());
  }
  std::sort(contact_err.begin(), contact_err.end());
  std::sort(step_err.begin(), step_err.end());
  const double seg_rate = double(same_segment) / double(ds.episodes.size());
  INFO("segment agreement " << seg_rate << ", median contact error " << contact_err[contact_err.size() / 2]
                            << " m, median contact-step difference " << step_err[step_err.size() / 2]
                            << ", mask agreement " << double(mask_same) / double(mask_px));
  // Labels derived from the noisy hand (5 mm sensor bias, 2 deg normals) against the simulator's truth.
  CHECK(seg_rate >= 0.9);
  CHECK(contact_err[contact_err.size() / 2] < 0.015);
  CHECK(step_err[step_err.size() / 2] <= 10);
  CHECK(double(mask_same) / double(mask_px) > 0.98);
  const auto ins = run_cli("inspect " + (t / "back.h5"));
  INFO(ins.err);
  CHECK(ins.status == 0);
  // train (autoencoder, LSTM-MDN) and eval accept it
  const std::string runs = " --set runs_dir=" + (t / "runs");
  testutil::train_tiny_grasp(t / "back.h5", t / "runs");
  const auto ev = run_cli("eval --config configs/eval/grasp.yaml" + runs + " --set eval.bootstrap=100 --set eval.plots=false");
  INFO(ev.err);
  CHECK(ev.status == 0);
  // A depth topic the bag lacks, and a spec without the camera pose: refused by name.
  std::string nodepth = spec;
  nodepth.replace(nodepth.find("depth: {crop"), 8, "depth: {image: /kinect/depth, ");
  write_file(t / "nodepth.yaml", nodepth);
  const auto bad = run_cli("import rosbag --spec " + (t / "nodepth.yaml") + bags + " --out " + (t / "bad.h5"));
  CHECK(bad.status == 3);
  CHECK_THAT(bad.err, Catch::Contains("no messages on topic '/kinect/depth' (spec key depth.image)"));
  CHECK_FALSE(fs::exists(t / "bad.h5"));
  write_file(t / "nopose.yaml", spec.substr(0, spec.find("camera:")));
  const auto nopose = run_cli("import rosbag --spec " + (t / "nopose.yaml") + bags + " --out " + (t / "bad.h5"));
  CHECK(nopose.status == 2);
  CHECK_THAT(nopose.err, Catch::Contains("key 'camera.T_world_cam': missing"));
  // a camera pose that is not rigid, or intrinsics without focal lengths, break the data contract: refused by key
  const size_t cam = spec.find("camera:"), after = spec.find('\n', spec.find("T_world_cam", cam)) + 1;
  std::array<float, 16> scaled = T;
  for (int i : {0, 5, 10}) scaled[size_t(i)] *= 2;
  write_file(t / "scaled.yaml", spec.substr(0, cam) + testutil::camera_yaml(scaled) + spec.substr(after));
  write_file(t / "zero_k.yaml", spec.substr(0, after) + "  K: [0, 0, 0, 0, 0, 0, 0, 0, 0]\n" + spec.substr(after));
  for (const auto& [file, message] : {std::pair<std::string, std::string>{t / "scaled.yaml", "key 'camera.T_world_cam': expected a rigid transform"},
                                      {t / "zero_k.yaml", "key 'camera.K': expected pinhole intrinsics"}}) {
    const auto r = run_cli("import rosbag --spec " + file + bags + " --out " + (t / "bad.h5"));
    INFO(r.err);
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains(file + ": " + message));
    CHECK_FALSE(fs::exists(t / "bad.h5"));
  }
}
