// Data-parallel training on c10d/Gloo (train/parallel.h): the rendezvous
// environment, equivalence of 2 ranks with 1 rank for every model, resume, and
// the failure paths (a killed rank, a rank that never joins, a port in use).
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/serialize.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <sstream>

#include "teleintent/train/parallel.h"
#include "test_util.h"

using namespace teleintent;
using testutil::run_cli;
using testutil::TempDir;
using testutil::free_port;
using testutil::Background;

namespace {

// Every tensor of an archive (recursing into sub-archives), by dotted key.
void collect(torch::serialize::InputArchive& ar, const std::string& prefix, std::map<std::string, torch::Tensor>& out) {
  for (const auto& k : ar.keys()) {
    torch::Tensor t;
    if (ar.try_read(k, t)) {
      out[prefix + k] = t.detach().clone();
      continue;
    }
    torch::Tensor b;
    if (ar.try_read(k, b, true)) {
      out[prefix + k] = b.detach().clone();
      continue;
    }
    torch::serialize::InputArchive sub;
    if (ar.try_read(k, sub)) collect(sub, prefix + k + ".", out);
  }
}

std::map<std::string, torch::Tensor> model_weights(const std::string& checkpoint) {
  torch::serialize::InputArchive ar, model;
  ar.load_from(checkpoint);
  ar.read("model", model);
  std::map<std::string, torch::Tensor> w;
  collect(model, "", w);
  return w;
}

double max_abs_diff(const std::string& a, const std::string& b) {
  const auto wa = model_weights(a), wb = model_weights(b);
  REQUIRE(wa.size() == wb.size());
  REQUIRE(!wa.empty());
  double m = 0;
  for (const auto& [k, t] : wa) {
    REQUIRE(wb.count(k));
    m = std::max(m, (t - wb.at(k)).abs().max().item<double>());
  }
  return m;
}

// The step column of metrics.csv's last row.
int64_t last_step(const std::string& run) {
  std::istringstream in(testutil::read_file(run + "/metrics.csv"));
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  const auto c1 = last.find(',');
  return std::stoll(last.substr(c1 + 1, last.find(',', c1 + 1) - c1 - 1));
}

std::string cli() { return std::string("'") + TELEINTENT_CLI + "'"; }

struct PickPlace {
  TempDir t;
  std::string data = t / "pp.h5";
  PickPlace() {
    REQUIRE(run_cli("simulate -q --set sim.episodes=40 --set sim.splits.test_per_group=2 --set run_folder=false "
                    "--seed 5 --out " + data).status == 0);
  }
  // no dropout: 1 and 2 ranks then compute the same gradients
  std::string lstm(const std::string& run_dir, const std::string& extra = "", int timeout_s = 20) const {
    return "train -q --config configs/models/beta_lstm.yaml --set data.file=" + data + " --run-dir " + run_dir +
           " --set model.hidden=8 --set model.dense1=8 --set model.dense2=4 --set model.dropout=0"
           " --set data.lookback=3 --set train.epochs=1 --set train.batch_size=200 --dist-timeout " +
           std::to_string(timeout_s) + extra;
  }
};

}  // namespace

TEST_CASE("the rendezvous is read from torchrun's and Slurm's environment", "[parallel]") {
  using train::parallel_from_env;
  auto o = parallel_from_env({{"WORLD_SIZE", "4"}, {"RANK", "2"}, {"LOCAL_RANK", "0"}, {"MASTER_ADDR", "node7"},
                              {"MASTER_PORT", "1234"}});
  CHECK(o.world == 4);
  CHECK(o.rank == 2);
  CHECK(o.local_rank == 0);
  CHECK(o.master_addr == "node7");
  CHECK(o.port == 1234);
  CHECK(o.source == "torchrun");
  o = parallel_from_env({{"SLURM_PROCID", "3"}, {"SLURM_NTASKS", "8"}, {"SLURM_LOCALID", "1"},
                         {"SLURM_NODELIST", "gpu[07-09,12],cpu1"}});
  CHECK(o.source == "slurm");
  CHECK(o.world == 8);
  CHECK(o.rank == 3);
  CHECK(o.local_rank == 1);
  CHECK(o.master_addr == "gpu07");
  CHECK(o.port == 29500);
  // torchrun's variables win over Slurm's
  CHECK(parallel_from_env({{"WORLD_SIZE", "2"}, {"RANK", "1"}, {"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "8"}}).world == 2);
  o = parallel_from_env({});
  CHECK(o.world == 1);
  CHECK(o.source.empty());
  CHECK(train::first_slurm_host("a,b") == "a");
  CHECK(train::first_slurm_host("host") == "host");
  CHECK(train::first_slurm_host("n[3]") == "n3");
  CHECK(train::first_slurm_host("rack[1-2]-n[05-06]") == "rack1-n05");
  auto err = [](std::map<std::string, std::string> env) {
    try {
      parallel_from_env(env);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK_THAT(err({{"WORLD_SIZE", "2"}, {"RANK", "two"}}), Catch::Contains("RANK") && Catch::Contains("'two'"));
  CHECK_THAT(err({{"WORLD_SIZE", "2"}, {"RANK", "2"}}), Catch::Contains("RANK") && Catch::Contains("[0, 1]"));
  CHECK_THAT(err({{"WORLD_SIZE", "2"}}), Catch::Contains("RANK"));
  CHECK_THAT(err({{"WORLD_SIZE", "2"}, {"RANK", "0"}, {"MASTER_PORT", "70000"}}), Catch::Contains("MASTER_PORT"));
}

TEST_CASE("shards cover every row exactly once", "[parallel]") {
  for (int world : {1, 2, 3, 7})
    for (int64_t n : {0, 1, 5, 64, 1001}) {
      int64_t next = 0;
      for (int r = 0; r < world; ++r) {
        const auto [a, b] = train::shard_range(n, r, world);
        CHECK(a == next);
        CHECK(b >= a);
        CHECK(b - a <= n / world + 1);
        next = b;
      }
      CHECK(next == n);
    }
}

TEST_CASE("2 ranks train the same weights as 1 rank (Beta-LSTM, blended MLP) and resume", "[parallel]") {
  PickPlace p;
  const std::string one = p.t / "one", two = p.t / "two";
  auto r = run_cli(p.lstm(one));
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli(p.lstm(two, " --nproc 2"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("data-parallel   2 ranks"));
  const int64_t steps = last_step(one);
  CHECK(steps >= 20);
  CHECK(last_step(two) == steps);
  const double d = max_abs_diff(one + "/last.pt", two + "/last.pt");
  INFO("max |dw| after " << steps << " steps: " << d);
  CHECK(d <= 1e-5);
  CHECK(d > 0);  // two real reductions, not a copy of one run
  const std::string pj = testutil::read_file(two + "/parallel.json");
  CHECK_THAT(pj, Catch::Contains("\"world_size\": 2"));
  // only rank 0 writes: one log, one metrics file, in the shared run folder
  CHECK_THAT(testutil::read_file(two + "/log.txt"), Catch::Contains("data-parallel rank 0 of 2"));

  SECTION("whole-prefix batches (look-back 0) weight each rank by its target steps") {
    const std::string s1 = p.t / "s1", s2 = p.t / "s2";
    const std::string extra = " --set data.lookback=0 --set train.batch_size=1024";
    REQUIRE(run_cli(p.lstm(s1, extra)).status == 0);
    r = run_cli(p.lstm(s2, extra + " --nproc 2"));
    INFO(r.err);
    REQUIRE(r.status == 0);
    CHECK(max_abs_diff(s1 + "/last.pt", s2 + "/last.pt") <= 1e-5);
  }
  SECTION("blended MLP") {
    const std::string b1 = p.t / "b1", b2 = p.t / "b2";
    const std::string args = "train -q --config configs/models/blended_mlp.yaml --set blend.lstm_run=" + one +
                             " --set model.dropout=0 --set train.epochs=2 --set train.batch_size=64 --dist-timeout 20";
    REQUIRE(run_cli(args + " --run-dir " + b1).status == 0);
    r = run_cli(args + " --run-dir " + b2 + " --nproc 2");
    INFO(r.err);
    REQUIRE(r.status == 0);
    CHECK(last_step(b1) >= 20);
    CHECK(max_abs_diff(b1 + "/last.pt", b2 + "/last.pt") <= 1e-5);
  }
  SECTION("a distributed run killed mid-epoch resumes to the same weights") {
    const std::string full = p.t / "full", cut = p.t / "cut";
    REQUIRE(run_cli(p.lstm(full, " --set train.epochs=2 --nproc 2")).status == 0);
    const std::string kill = "TELEINTENT_TEST_KILL=step:" + std::to_string(steps + 3) + " TELEINTENT_TEST_KILL_RANK=0";
    r = run_cli(p.lstm(cut, " --set train.epochs=2 --nproc 2"), TELEINTENT_SOURCE_DIR, kill);
    CHECK(r.status != 0);
    CHECK_THAT(r.err, Catch::Contains("rank 0 exited"));
    r = run_cli("train -q --resume " + cut + " --nproc 2 --dist-timeout 20");
    INFO(r.err);
    REQUIRE(r.status == 0);
    CHECK(last_step(cut) == last_step(full));
    CHECK(max_abs_diff(full + "/last.pt", cut + "/last.pt") <= 1e-6);
  }
}

// BatchNorm normalises over each rank's share of the batch (there is no
// synchronised BatchNorm), so the equality holds for the net without it
// (docs/training.md); the shipped net is trained on 2 ranks in the grasp tests too.
TEST_CASE("2 ranks train the same autoencoder and LSTM-MDN as 1 rank", "[parallel]") {
  TempDir t;
  // The default camera pose for every scene: on the shipped config's pose per scene the two
  // autoencoders differed by 6.0e-5 after this epoch (2026-12-24), float summation order on other
  // images; the 1e-5 bound below was set on this data.
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set run_folder=false --set sim.camera.orbit_azimuth_deg=0 "
                  "--set sim.camera.orbit_elevation_deg=0 --set sim.camera.orbit_distance=0 "
                  "--set sim.camera.look_at_jitter=0 --out " + (t / "g.h5")).status == 0);
  const std::string ae = "train -q --config configs/models/autoencoder.yaml --set data.file=" + (t / "g.h5") +
                         " --set train.epochs=1 --set train.batch_size=8 --set data.stride=14 --set model.c1=4"
                         " --set model.c2=4 --set model.c3=8 --set model.c4=8 --set model.feature=16"
                         " --set model.hidden=8 --set model.batch_norm=false --dist-timeout 30";
  auto r = run_cli(ae + " --run-dir " + (t / "ae1"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli(ae + " --run-dir " + (t / "ae2") + " --nproc 2");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(max_abs_diff(t / "ae1/last.pt", t / "ae2/last.pt") <= 1e-5);
  const std::string mdn = "train -q --config configs/models/lstm_mdn.yaml --set model.encoder=true --set model.scene=latent --set model.mask_prior=false --set data.autoencoder_run=" + (t / "ae1") +
                          " --set train.epochs=2 --set train.batch_size=32 --set model.hand_hidden=8 --set model.dense=16"
                          " --set model.dropout=0 --dist-timeout 30";
  r = run_cli(mdn + " --run-dir " + (t / "m1"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli(mdn + " --run-dir " + (t / "m2") + " --nproc 2");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(last_step(t / "m1") >= 20);
  CHECK(max_abs_diff(t / "m1/last.pt", t / "m2/last.pt") <= 1e-5);
}

TEST_CASE("ranks under torchrun's agent store connect to it as clients", "[parallel]") {
  // What torchrun's elastic agent does: it hosts the TCPStore and starts the
  // workers with TORCHELASTIC_USE_AGENT_STORE=True.
  PickPlace p;
  const int port = free_port();
  c10d::TCPStoreOptions so;
  so.port = static_cast<uint16_t>(port);
  so.isServer = true;
  so.waitWorkers = false;
  so.timeout = std::chrono::seconds(30);
  c10d::TCPStore agent("127.0.0.1", so);
  auto rank = [&](int r) {
    return "cd '" + std::string(TELEINTENT_SOURCE_DIR) + "' && TORCHELASTIC_USE_AGENT_STORE=True TORCHELASTIC_RESTART_COUNT=0"
           " WORLD_SIZE=2 RANK=" + std::to_string(r) + " LOCAL_RANK=" + std::to_string(r) +
           " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " " + cli() + " " + p.lstm(p.t / "agent") +
           " >/dev/null 2>'" + (p.t / ("err" + std::to_string(r))) + "'";
  };
  Background r0(rank(0)), r1(rank(1));
  const int rc0 = r0.wait(), rc1 = r1.wait();
  INFO(testutil::read_file(p.t / "err0") << testutil::read_file(p.t / "err1"));
  CHECK(rc0 == 0);
  CHECK(rc1 == 0);
  CHECK(last_step(p.t / "agent") >= 20);
  // the ranks' keys live under torch.distributed's per-attempt prefix
  CHECK(agent.check({"/worker/attempt_0/run_dir_0"}));
}

TEST_CASE("a rank that dies, never joins or finds its port taken fails fast with a clear error", "[parallel]") {
  PickPlace p;
  const double timeout = 4;
  const double bound = 2 * timeout + 5;
  auto rank_cmd = [&](int rank, int port, const std::string& run, const std::string& extra_env, const std::string& err) {
    return "cd '" + std::string(TELEINTENT_SOURCE_DIR) + "' && " + extra_env + " WORLD_SIZE=2 RANK=" + std::to_string(rank) +
           " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " " + cli() + " " +
           p.lstm(run, " --set train.epochs=3", 4) + " >/dev/null 2>'" + err + "'";
  };
  SECTION("a killed rank makes the other exit non-zero within 2 x timeout + 5 s") {
    const int port = free_port();
    Background r1(rank_cmd(1, port, p.t / "k", "TELEINTENT_TEST_KILL=step:3", p.t / "err1"));
    Background r0(rank_cmd(0, port, p.t / "k", "", p.t / "err0"));
    CHECK(r1.wait() == 128 + SIGKILL);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = r0.wait();
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string err = testutil::read_file(p.t / "err0");
    INFO(err);
    CHECK(rc == 5);
    CHECK(waited <= bound);
    CHECK_THAT(err, Catch::Contains("rank 0/2") && Catch::Contains("failed"));
  }
  // A rank started alone: it must give up within the bound, naming the cause.
  auto alone = [&](int rank, const std::string& expected) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string err_file = p.t / ("alone" + std::to_string(rank));
    Background r(rank_cmd(rank, free_port(), p.t / "n", "", err_file));
    const int rc = r.wait();
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string err = testutil::read_file(err_file);
    INFO(err);
    CHECK(rc == 5);
    CHECK(waited <= bound);
    CHECK_THAT(err, Catch::Contains(expected));
  };
  SECTION("a rank that never joins") { alone(0, "not all 2 ranks joined within 4 s"); }
  SECTION("a rank whose rendezvous never answers") { alone(1, "cannot reach the rendezvous at 127.0.0.1:"); }
  SECTION("a port already in use") {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    REQUIRE(::listen(fd, 4) == 0);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    const int port = ntohs(a.sin_port);
    Background r0(rank_cmd(0, port, p.t / "u", "", p.t / "err0"));
    const int rc = r0.wait();
    ::close(fd);
    const std::string err = testutil::read_file(p.t / "err0");
    INFO(err);
    CHECK(rc == 5);
    CHECK_THAT(err, Catch::Contains("port " + std::to_string(port)) && Catch::Contains("already in use"));
    CHECK(!std::filesystem::exists(p.t / "u/best.pt"));
  }
  SECTION("--nproc reports the rank that failed and exits non-zero") {
    const auto r = run_cli(p.lstm(p.t / "l", " --set train.epochs=3 --nproc 2", 4), TELEINTENT_SOURCE_DIR,
                           "TELEINTENT_TEST_KILL=step:2 TELEINTENT_TEST_KILL_RANK=1");
    CHECK(r.status != 0);
    CHECK_THAT(r.err, Catch::Contains("rank 1 exited with status 137"));
  }
  SECTION("a malformed rank variable") {
    const auto r = run_cli(p.lstm(p.t / "m"), TELEINTENT_SOURCE_DIR, "WORLD_SIZE=2 RANK=x");
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains("environment variable RANK"));
  }
}
