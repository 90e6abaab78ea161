// The teleintent_ros node end to end: roscore on 127.0.0.1 (a free port,
// from python3-roslaunch), the node on a tiny trained run, and
// ros_episode_player playing one episode into its topics. Every published
// prediction must equal `teleintent predict` on the same episode, the extra
// sample without a fresh gripper pose must come back flagged stale, and the
// node's stats file must hold the latency percentiles.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>
#include <tuple>

#include "import_util.h"
#include "ros_test_util.h"
#include "teleintent/data/h5_store.h"
#include "test_util.h"

using namespace teleintent;
using testutil::Background;
using testutil::free_port;
using testutil::run_cli;
using testutil::TempDir;
namespace fs = std::filesystem;

namespace {

// The numbers of `key` in a JSON line: a scalar or a flat list.
std::vector<double> json_numbers(const std::string& line, const std::string& key) {
  const auto at = line.find("\"" + key + "\": ");
  if (at == std::string::npos) return {};
  size_t i = at + key.size() + 4;
  std::vector<double> v;
  const bool list = line[i] == '[';
  if (list) ++i;
  while (true) {
    if (line.compare(i, 4, "true") == 0) return {1};
    if (line.compare(i, 5, "false") == 0) return {0};
    char* end = nullptr;
    v.push_back(std::strtod(line.c_str() + i, &end));
    i = size_t(end - line.c_str());
    if (!list || line[i] != ',') break;
    i += 2;
  }
  return v;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);)
    if (!l.empty() && l[0] == '{') out.push_back(l);
  return out;
}

bool port_open(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(uint16_t(port));
  const bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

}  // namespace

// roscore on a free port, teleintent_ros on `run` with `spec`, and the
// player on `episode` of `file`; returns the node's answers (JSON lines) and
// the node's stats file.
struct Session {
  std::vector<std::string> answers;
  std::string markers;  // the player's marker summary line
  std::string stats;
};
Session run_session(const TempDir& t, const std::string& run, const std::string& spec, const std::string& file,
                    const std::string& episode, const std::string& node_args = "") {
  const int port = free_port();
  const std::string env = "ROS_MASTER_URI=http://127.0.0.1:" + std::to_string(port) +
                          " ROS_IP=127.0.0.1 ROS_HOME=" + (t / "ros") + " ROS_LOG_DIR=" + (t / "ros/log") + " ";
  Background master("exec env " + env + "roscore -p " + std::to_string(port) + " > " + (t / "roscore.log") + " 2>&1");
  testutil::StopOnExit stop_master{master};
  for (int i = 0; i < 300 && !port_open(port); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  REQUIRE(port_open(port));
  const std::string bin = fs::path(TELEINTENT_CLI).parent_path().string();
  Background node("exec env " + env + "'" + bin + "/teleintent_ros' --run " + run + " --spec " + spec +
                  " --sync-wait 5 --stats " + (t / "stats.json") + node_args + " > " + (t / "node.log") + " 2>&1");
  testutil::StopOnExit stop_node{node};
  std::string player_args;  // what the player must record besides the predictions
  for (const char* flag : {" --assist", " --on-object"})
    if (node_args.find(flag) != std::string::npos) player_args += flag;
  const std::string player = "env " + env + "'" + TELEINTENT_ROS_PLAYER + "' " + file + " " + episode + " " +
                             (t / "answers.jsonl") + player_args + " > " + (t / "player.log") + " 2>&1";
  const int played = std::system(player.c_str());
  node.signal(SIGINT);
  const int node_status = node.wait();
  INFO(testutil::read_file(t / "node.log"));
  INFO(testutil::read_file(t / "player.log"));
  REQUIRE(played == 0);
  CHECK(node_status == 0);
  Session out;
  out.answers = lines_of(testutil::read_file(t / "answers.jsonl"));
  REQUIRE(!out.answers.empty());
  REQUIRE(out.answers.back().rfind("{\"markers\"", 0) == 0);
  out.markers = out.answers.back();
  out.answers.pop_back();
  out.stats = testutil::read_file(t / "stats.json");
  return out;
}

// An episode with a tracking dropout (so stale answers are compared too).
const data::Episode& with_dropout(const data::Dataset& ds) {
  const data::Episode* ep = &ds.episodes[0];
  for (const auto& e : ds.episodes)
    for (auto x : e.hand_tracked)
      if (!x) ep = &e;
  return *ep;
}

// The node on `ep` (its scene as the spec's default scene) and `predict` on
// the same episode: the answers (one per sample, plus the stale probe) and
// predict's lines.
struct Replay {
  Session node;
  std::vector<std::string> expected;
};
// `args` go to both (e.g. " --assist ramp").
Replay replay_vs_predict(const TempDir& t, const std::string& run, const std::string& file, const data::Episode& ep,
                         const std::string& spec, const std::string& args = "") {
  testutil::write_file(t / "spec.yaml", spec);
  data::Dataset one;
  one.episodes.push_back(ep);
  std::string scenes = testutil::scenes_yaml(one);
  scenes = "scene:" + scenes.substr(scenes.find('\n', scenes.find(ep.name)));
  testutil::write_file(t / "scenes.yaml", scenes);
  Replay r;
  r.node = run_session(t, run, t / "spec.yaml", file, ep.name, args);
  const auto pr = run_cli("predict --run " + run + " --input " + file + " --episode " + ep.name + args);
  INFO(pr.err);
  REQUIRE(pr.status == 0);
  r.expected = lines_of(pr.out);
  REQUIRE(r.expected.size() == size_t(ep.num_samples()));
  REQUIRE(r.node.answers.size() == r.expected.size() + 1);
  return r;
}

// Compares the bookkeeping of answer i with predict's line: the sample
// number, and the stale flag (returned, to count the compared stale steps).
bool check_step(const std::string& answer, const std::string& expected, size_t i) {
  REQUIRE(json_numbers(answer, "sample")[0] == double(i));
  const bool stale = json_numbers(answer, "stale")[0] != 0;
  CHECK(double(stale) == json_numbers(expected, "stale")[0]);
  return stale;
}

TEST_CASE("the ROS node publishes what predict computes, and flags a stale sample", "[ros_node]") {
  TempDir t;
  const std::string file = t / "pp.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=30 --set sim.splits.test_per_group=1 --set run_folder=false --seed 11 --out " +
                  file).status == 0);
  const std::string run = testutil::train_tiny_target(file, t / "runs");
  const auto ds = data::read_dataset(file);
  const data::Episode* ep = &with_dropout(ds);

  // Bad runs and specs fail at once with exit 2 and one line, before any ROS connection
  // (the master URI points at a closed port: roscpp would wait for it forever).
  {
    const std::string bin = fs::path(TELEINTENT_CLI).parent_path().string() + "/teleintent_ros";
    testutil::write_file(t / "two.yaml", "scene:\n  objects: [[0.3, 0.1, 0, 0.03, 0.1], [0.3, 0.3, 0, 0.03, 0.1]]\n"
                                         "  start: [0, 0, 0.1]\n  goal: [0.5, 0.5, 0]\n");
    testutil::write_file(t / "badkey.yaml", "hand: {pose: {topic: /x}}\nscene:\n  objects: [[0.3, 0.1, 0, 0.03, 0.1], "
                                            "[0.3, 0.3, 0, 0.03, 0.1]]\n  start: [0, 0, 0.1]\n  goal: [0.5, 0.5, 0]\n");
    const std::vector<std::pair<std::string, std::string>> bad = {
        {"--run " + (t / "runs") + " --spec " + (t / "two.yaml"), "expected a blended_mlp (target) or lstm_mdn (grasp) run"},
        {"--run " + run + " --spec " + (t / "two.yaml"), "key 'scene.objects': 2 objects, the model"},
        {"--run " + run + " --spec " + (t / "badkey.yaml"), "hand.pose"},
        {"--run " + run + " --spec " + (t / "two.yaml") + " --sync-wait -1", "--sync-wait"},
        {"--run " + run + " --spec " + (t / "two.yaml") + " --on-object", "--on-object: the on-object point needs an lstm_mdn"},
    };
    for (const auto& [args, message] : bad) {
      const std::string cmd = "env ROS_MASTER_URI=http://127.0.0.1:" + std::to_string(free_port()) + " ROS_HOME=" +
                              (t / "ros") + " timeout 60 '" + bin + "' " + args + " > " + (t / "bad.log") + " 2>&1";
      const int st = std::system(cmd.c_str());
      INFO(args << "\n" << testutil::read_file(t / "bad.log"));
      CHECK(WEXITSTATUS(st) == 2);
      CHECK_THAT(testutil::read_file(t / "bad.log"), Catch::Contains(message));
    }
  }

  const auto rep = replay_vs_predict(t, run, file, *ep, std::string("max_age: 0.1\n") + testutil::rosmsg::kLeapSpec);
  const auto& session = rep.node;
  const auto& answers = session.answers;
  const auto& expected = rep.expected;
  double dp = 0, dab = 0;
  int stale = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    INFO("step " << i << ": node " << answers[i] << "\npredict " << expected[i]);
    stale += check_step(answers[i], expected[i], i);
    CHECK(json_numbers(answers[i], "choice")[0] == json_numbers(expected[i], "choice")[0]);
    for (const char* k : {"p_lstm", "p_baseline", "p_blended"}) {
      const auto a = json_numbers(answers[i], k), b = json_numbers(expected[i], k);
      REQUIRE(a.size() == b.size());
      for (size_t j = 0; j < a.size(); ++j) dp = std::max(dp, std::abs(a[j] - b[j]));
    }
    for (const char* k : {"alpha", "beta"}) {
      const double a = json_numbers(answers[i], k)[0], b = json_numbers(expected[i], k)[0];
      dab = std::max(dab, std::abs(a - b) / std::max(1.0, std::abs(b)));
    }
  }
  CHECK(dp < 1e-5);   // float32 on the wire
  CHECK(dab < 1e-5);
  CHECK(stale > 0);   // the dropout samples were compared
  // The sample without a fresh gripper pose: the held prediction, flagged stale (reason 5 = missing).
  CHECK(json_numbers(answers.back(), "stale")[0] == 1);
  CHECK(json_numbers(answers.back(), "reason")[0] == 5);
  // RViz markers: one array per answer; objects coloured by the (held) blended probabilities
  INFO(session.markers);
  const double arrays = json_numbers(session.markers, "markers")[0];
  CHECK(arrays == double(answers.size()));
  CHECK(json_numbers(session.markers, "arrays_objects")[0] == arrays);
  CHECK(json_numbers(session.markers, "arrays_beta_density")[0] == arrays);
  CHECK(json_numbers(session.markers, "arrays_palm_normal")[0] == arrays - stale - 1);  // no arrow for a held prediction
  CHECK(json_numbers(session.markers, "beta_points")[0] == 60);
  const auto red = json_numbers(session.markers, "objects_r"), held = json_numbers(answers.back(), "p_blended");
  REQUIRE(red.size() == held.size());
  for (size_t k = 0; k < red.size(); ++k) CHECK(red[k] == Approx(held[k]).margin(1e-6));
  CHECK_THAT(session.markers, Catch::Contains("\"status\": \"stale: missing\""));
  const auto& stats = session.stats;
  std::printf("teleintent_ros stats over %zu samples (receipt -> publish): %s", answers.size(), stats.c_str());
  INFO(stats);
  CHECK(json_numbers(stats, "samples")[0] == double(answers.size()));
  const auto p50 = json_numbers(stats, "p50");
  REQUIRE(p50.size() == 1);
  CHECK(p50[0] > 0);
  CHECK(p50[0] < 2e6);

  // Shared autonomy at run time: the node's geometry_msgs/Twist on
  // /teleintent/cmd_assist is the command `predict --assist` prints.
  const auto ar = replay_vs_predict(t, run, file, *ep, std::string("max_age: 0.1\n") + testutil::rosmsg::kLeapSpec,
                                    " --assist ramp");
  double du = 0, moved = 0;
  for (size_t i = 0; i < ar.expected.size(); ++i) {
    const auto a = json_numbers(ar.node.answers[i], "u");
    const auto at = ar.expected[i].find("\"u\": ");
    REQUIRE(at != std::string::npos);
    const auto b = json_numbers(ar.expected[i].substr(at), "u");
    REQUIRE(a.size() == 2);
    REQUIRE(b.size() == 2);
    for (int j = 0; j < 2; ++j) du = std::max(du, std::abs(a[size_t(j)] - b[size_t(j)]));
    moved = std::max(moved, std::hypot(b[0], b[1]));
  }
  CHECK(du < 1e-5);
  CHECK(moved > 0.05);  // the commands compared are not all zero
  // the stale probe has no fresh gripper pose: no command
  const auto last = json_numbers(ar.node.answers.back(), "u");
  REQUIRE(last.size() == 2);
  CHECK(last[0] == 0);
  CHECK(last[1] == 0);
}

// With --on-object (node and predict): the node's <ns>/grasp_on_object point
// of every answer against predict's "on_object" and "on_object_segment".
void check_on_object(const std::vector<std::string>& answers, const std::vector<std::string>& expected) {
  double du = 0;
  int points = 0, lifted = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    INFO("step " << i << ": node " << answers[i] << "\npredict " << expected[i]);
    CHECK(json_numbers(answers[i], "on_object_sample")[0] == double(i));
    CHECK(json_numbers(answers[i], "on_object_stale")[0] == json_numbers(answers[i], "stale")[0]);
    const bool none = answers[i].find("\"on_object\": null") != std::string::npos;
    REQUIRE(none == (expected[i].find("\"on_object\": null") != std::string::npos));
    REQUIRE(expected[i].find("\"on_object\"") != std::string::npos);
    const double segment = json_numbers(answers[i], "on_object_segment")[0];
    CHECK(segment == json_numbers(expected[i], "on_object_segment")[0]);
    if (none) continue;
    ++points;
    const auto a = json_numbers(answers[i], "on_object"), b = json_numbers(expected[i], "on_object");
    REQUIRE(a.size() == 2);
    for (int j = 0; j < 2; ++j) du = std::max(du, std::abs(a[j] - b[j]));
    // a point on an object lifts to a finite world point
    const auto w = json_numbers(answers[i], "on_object_world");
    REQUIRE(w.size() == 3);
    if (segment >= 0) {
      CHECK((std::isfinite(w[0]) && std::isfinite(w[1]) && std::isfinite(w[2])));
      ++lifted;
    }
  }
  CHECK(du < 2e-3);  // pixels; predict prints 3 decimals
  CHECK(points > int(expected.size()) / 2);
  CHECK(lifted > 0);
}

TEST_CASE("the ROS node's grasp predictions (depth frames and camera info on topics) match predict", "[ros_node]") {
  TempDir t;
  const std::string file = t / "g.h5";
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set run_folder=false --out " + file).status == 0);
  const std::string run = testutil::train_tiny_grasp(file, t / "runs");
  const auto ds = data::read_dataset(file, false);
  const data::Episode* ep = &with_dropout(ds);
  const auto rep = replay_vs_predict(t, run, file, *ep,
                                     std::string("scenario: grasp\nmax_age: 0.1\n") + testutil::rosmsg::kLeapSpec +
                                         "depth: {crop: " + std::to_string(ep->grasp.width) + ", image_size: " +
                                         std::to_string(ep->grasp.width) + "}\n" + testutil::camera_yaml(ep->grasp.T_world_cam),
                                     " --on-object");
  const auto& session = rep.node;
  const auto& answers = session.answers;
  const auto& expected = rep.expected;
  double dmean = 0, dpalm = 0, dw = 0;
  int stale = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    INFO("step " << i << ": node " << answers[i] << "\npredict " << expected[i]);
    stale += check_step(answers[i], expected[i], i);
    CHECK(json_numbers(answers[i], "segment")[0] == json_numbers(expected[i], "segment")[0]);
    for (const char* k : {"mean", "top"}) {
      const auto a = json_numbers(answers[i], k), b = json_numbers(expected[i], k);
      REQUIRE(a.size() == 2);
      for (int j = 0; j < 2; ++j) dmean = std::max(dmean, std::abs(a[j] - b[j]));
    }
    const auto a = json_numbers(answers[i], "palm"), b = json_numbers(expected[i], "palm");
    for (int j = 0; j < 3; ++j) dpalm = std::max(dpalm, std::abs(a[j] - b[j]));
    const auto wa = json_numbers(answers[i], "weights"), wb = json_numbers(expected[i], "weights");
    REQUIRE(wa.size() == wb.size());
    for (size_t j = 0; j < wa.size(); ++j) dw = std::max(dw, std::abs(wa[j] - wb[j]));
  }
  CHECK(dmean < 2e-3);  // pixels; predict prints 3 decimals
  CHECK(dpalm < 2e-6);
  CHECK(dw < 2e-6);
  check_on_object(answers, expected);
  CHECK(stale > 0);
  CHECK(json_numbers(answers.back(), "stale")[0] == 1);
  CHECK(json_numbers(answers.back(), "reason")[0] == 5);
  INFO(session.markers);
  const double arrays = json_numbers(session.markers, "markers")[0];
  CHECK(arrays == double(answers.size()));
  CHECK(json_numbers(session.markers, "arrays_grasp_mixture")[0] == arrays);
  CHECK(json_numbers(session.markers, "arrays_grasp_on_object")[0] == arrays);  // --on-object: a sphere or its DELETE
  // components are drawn where they lift onto an object or a valid depth (the tiny model's may fall off the image)
  CHECK(json_numbers(session.markers, "max_ellipses")[0] >= 1);
  CHECK(json_numbers(session.markers, "max_ellipses")[0] <= double(json_numbers(answers.back(), "weights").size()));
  CHECK(json_numbers(session.markers, "arrays_palm_normal")[0] == arrays - stale - 1);
  CHECK_THAT(session.markers, Catch::Contains("\"status\": \"stale: missing\""));
  std::printf("teleintent_ros grasp stats over %zu samples (receipt -> publish): %s", answers.size(), session.stats.c_str());
  CHECK(json_numbers(session.stats, "samples")[0] == double(answers.size()));
}

TEST_CASE("teleintent_ros refuses bad arguments with one line before it waits for the ROS master", "[ros_node]") {
  TempDir t;
  const std::string bin = fs::path(TELEINTENT_CLI).parent_path().string() + "/teleintent_ros";
  // no master listens there: a node that got past its checks would wait until `timeout` ends it (124)
  const std::string base = "ROS_MASTER_URI=http://127.0.0.1:" + std::to_string(free_port()) + " ROS_HOME=" + (t / "ros") +
                           " timeout 20 '" + bin + "' --run configs --spec configs/import/rosbag_pick_place.yaml ";
  fs::create_directories(t / "folder");
  const std::vector<std::tuple<std::string, int, std::string>> cases = {
      {"--sync-wait nan", 2, "--sync-wait: expected a number in [0, 60], got 'nan'"},
      {"--ns ''", 2, "--ns: expected a value"},
      {"--ns 'bad name'", 2, "--ns 'bad name': expected a ROS namespace"},
      {"--stats ''", 2, "--stats: expected a value"},
      {"--stats " + (t / "folder"), 4, (t / "folder") + ": exists and is not a regular file"},
      {"--stats " + (t / "none/stats.json"), 4, "does not exist or is not writable"},
      {"--assist-config configs/assist/zoo.yaml", 2, "--assist-config requires --assist"},
      {"--assist-output lstm", 2, "--assist-output requires --assist"},
      {"--queue 0", 2, "--queue"},
      {"--queue abc", 2, "--queue: expected an integer in [1, 100000], got 'abc'"},
  };
  for (const auto& [args, status, message] : cases) {
    INFO(args);
    const auto r = testutil::run_program("env " + base + args);
    CHECK(r.status == status);
    CHECK_THAT(r.err, Catch::Contains("teleintent_ros: error: ") && Catch::Contains(message));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
}
