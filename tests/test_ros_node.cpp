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

#include "import_util.h"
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

TEST_CASE("the ROS node publishes what predict computes, and flags a stale sample", "[ros_node]") {
  TempDir t;
  const std::string file = t / "pp.h5", runs = t / "runs";
  REQUIRE(run_cli("simulate -q --set sim.episodes=30 --set sim.splits.test_per_group=1 --set run_folder=false --seed 11 --out " +
                  file).status == 0);
  auto r = run_cli("train -q --config configs/models/beta_lstm.yaml --set data.file=" + file + " --set runs_dir=" + runs +
                   " --set train.epochs=1 --set model.hidden=8 --set model.dense1=8 --set model.dense2=4 --set data.lookback=3");
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set train.epochs=1");
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string run = testutil::only_run(runs, "blended_mlp-");
  const auto ds = data::read_dataset(file);
  // an episode with a tracking dropout, so stale answers are compared too
  const data::Episode* ep = &ds.episodes[0];
  for (const auto& e : ds.episodes)
    for (auto x : e.hand_tracked)
      if (!x) ep = &e;
  testutil::write_file(t / "spec.yaml", std::string(R"(max_age: 0.1
hand:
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
)"));
  // the node's default scene is this episode's
  data::Dataset one;
  one.episodes.push_back(*ep);
  std::string scenes = testutil::scenes_yaml(one);
  scenes = "scene:" + scenes.substr(scenes.find('\n', scenes.find(ep->name)));
  testutil::write_file(t / "scenes.yaml", scenes);

  const int port = free_port();
  const std::string env = "ROS_MASTER_URI=http://127.0.0.1:" + std::to_string(port) +
                          " ROS_IP=127.0.0.1 ROS_HOME=" + (t / "ros") + " ROS_LOG_DIR=" + (t / "ros/log") + " ";
  Background master("exec env " + env + "roscore -p " + std::to_string(port) + " > " + (t / "roscore.log") + " 2>&1");
  struct Stop {
    const Background& b;
    ~Stop() {
      b.signal(SIGINT);
      b.wait();
    }
  } stop_master{master};
  for (int i = 0; i < 300 && !port_open(port); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  REQUIRE(port_open(port));
  const std::string bin = fs::path(TELEINTENT_CLI).parent_path().string();
  Background node("exec env " + env + "'" + bin + "/teleintent_ros' --run " + run + " --spec " + (t / "spec.yaml") +
                  " --sync-wait 2 --stats " + (t / "stats.json") + " > " + (t / "node.log") + " 2>&1");
  const std::string player = "env " + env + "'" + TELEINTENT_ROS_PLAYER + "' " + file + " " + ep->name + " " +
                             (t / "answers.jsonl") + " > " + (t / "player.log") + " 2>&1";
  const int played = std::system(player.c_str());
  node.signal(SIGINT);
  const int node_status = node.wait();
  INFO(testutil::read_file(t / "node.log"));
  INFO(testutil::read_file(t / "player.log"));
  REQUIRE(played == 0);
  CHECK(node_status == 0);

  const auto answers = lines_of(testutil::read_file(t / "answers.jsonl"));
  const auto pr = run_cli("predict --run " + run + " --input " + file + " --episode " + ep->name);
  INFO(pr.err);
  REQUIRE(pr.status == 0);
  const auto expected = lines_of(pr.out);
  REQUIRE(expected.size() == size_t(ep->num_samples()));
  REQUIRE(answers.size() == expected.size() + 1);
  double dp = 0, dab = 0;
  int stale = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    INFO("step " << i << ": node " << answers[i] << "\npredict " << expected[i]);
    REQUIRE(json_numbers(answers[i], "sample")[0] == double(i));
    CHECK(json_numbers(answers[i], "stale")[0] == json_numbers(expected[i], "stale")[0]);
    stale += json_numbers(answers[i], "stale")[0] != 0;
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
  const auto stats = testutil::read_file(t / "stats.json");
  std::printf("teleintent_ros stats over %zu samples (receipt -> publish): %s", answers.size(), stats.c_str());
  INFO(stats);
  CHECK(json_numbers(stats, "samples")[0] == double(answers.size()));
  const auto p50 = json_numbers(stats, "p50");
  REQUIRE(p50.size() == 1);
  CHECK(p50[0] > 0);
  CHECK(p50[0] < 2e6);
}
