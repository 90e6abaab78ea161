// The command line as a user meets it: exit codes, one-line errors, outputs.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>

#include <unistd.h>

#include "teleintent/core/error.h"
#include "teleintent/data/h5_store.h"
#include "test_util.h"

using testutil::run_cli;
using testutil::TempDir;
namespace fs = std::filesystem;

namespace {
bool one_line(const std::string& s) { return !s.empty() && s.find('\n') == s.size() - 1; }
}  // namespace

TEST_CASE("a bad TELEINTENT_MALLOC exits 2 with one line; system and tuned run", "[cli]") {
  auto r = run_cli("--version", TELEINTENT_SOURCE_DIR, "TELEINTENT_MALLOC=fast");
  CHECK(r.status == 2);
  CHECK(one_line(r.err));
  CHECK(r.err == "teleintent: error: environment variable TELEINTENT_MALLOC='fast': expected tuned or system\n");
  CHECK(r.out.empty());
  for (const char* ok : {"TELEINTENT_MALLOC=system", "TELEINTENT_MALLOC=tuned"}) {
    INFO(ok);
    CHECK(run_cli("--version", TELEINTENT_SOURCE_DIR, ok).status == 0);
  }
}

TEST_CASE("help and version exit 0, and 4 when their output is lost", "[cli]") {
  auto r = run_cli("--help");
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("simulate") && Catch::Contains("inspect"));
  CHECK(run_cli("--version").status == 0);
  CHECK(run_cli("simulate --help").status == 0);
  // ... unless what they print is lost (CLI11 prints them itself)
  for (const char* printed : {"--help", "--version", "train --help"}) {
    INFO(printed);
    r = testutil::run_shell("{ '" + std::string(TELEINTENT_CLI) + "' " + printed + " > /dev/full; }");
    CHECK(r.status == 4);
    CHECK_THAT(r.err, Catch::Contains("standard output: write failed"));
  }
}

TEST_CASE("bad command lines exit 2 with one line", "[cli]") {
  for (const char* args : {"", "frobnicate", "simulate --threads 0", "simulate --no-such-flag", "inspect"}) {
    INFO(args);
    const auto r = run_cli(args);
    CHECK(r.status == 2);
    CHECK(one_line(r.err));
    CHECK_THAT(r.err, Catch::StartsWith("teleintent: error:"));
  }
  // each names what is wrong
  const std::vector<std::pair<std::string, std::string>> cases{
      {"frobnicate", "unknown command 'frobnicate' (expected one of: simulate, inspect, train"},
      {"import zzz", "unknown command 'zzz' (expected one of: "},
      {"simulate --seed 99999999999999999999999 --print-config", "seed"},
      {"train --dist-timeout nan", "--dist-timeout"},
      {"simulate --threads abc", "--threads: expected an integer in [1, 256], got 'abc'"},
      {"train --nproc 1.5", "--nproc: expected an integer in [1, 256], got '1.5'"},
      {"inspect tests/fixtures/h5/good/pp_vlen_float32.h5 --plot /tmp --plot-episodes 0",
       "--plot-episodes: expected an integer in [1, 1000], got '0'"},
      {"train --bucket-mb inf", "--bucket-mb"},
      {"train --run-dir ''", "--run-dir"},
      {"sweep --config configs/sweeps/lookback.yaml --collect --no-collect", "--collect excludes --no-collect"},
      {"reproduce --profile quick --config configs/reproduce/paper.yaml", "--profile excludes --config"},
      {"predict --run configs --input configs/sim/pick_place.yaml --assist-config configs/assist/pick_place.yaml",
       "--assist-config requires --assist"},
      {"predict --run configs --input configs/sim/pick_place.yaml --assist-output lstm", "--assist-output requires --assist"},
      {"bench --run configs --input configs/sim/pick_place.yaml --grasp-run configs", "--grasp-run requires --grasp-input"},
      {"reproduce --check ''", "--check: expected a value, got ''"},
      {"reproduce --check experiments/reproduce/paper --fresh", "--fresh excludes --check"},
      {"simulate --out ''", "--out: expected a value, got ''"},
      {"simulate --log-level ''", "--log-level: expected a value, got ''"},
      {"simulate --seed ''", "--seed: expected a value, got ''"},
      {"simulate --config ''", "--config: expected a value, got ''"},
      {"predict --run '' --input x", "--run: expected a value, got ''"},
      {"sweep --config ''", "--config: expected a value, got ''"},
      {"reproduce --profile ''", "--profile: expected a value, got ''"},
      {"predict --run configs --input x --backend ''", "--backend: expected a value, got ''"},
      {"import csv --spec '' a.csv", "--spec: expected a value, got ''"},
      {"inspect tests/fixtures/h5/good/pp_vlen_float32.h5 --plot-episodes 3", "--plot-episodes requires --plot"},
      {"inspect tests/fixtures/h5/good/pp_vlen_float32.h5 --seed -1", "--seed"},
      {"inspect ''", "file: expected a value, got ''"},
      {"predict --run configs --input ''", "--input: expected a value, got ''"},
      {"train --resume configs --run-dir /tmp/x", "--resume excludes --run-dir"},
  };
  for (const auto& [args, says] : cases) {
    INFO(args);
    const auto r = run_cli(args);
    CHECK(r.status == 2);
    CHECK(one_line(r.err));
    CHECK_THAT(r.err, Catch::Contains(says));
  }
  // a report folder to check that is a file, or is not there: a path that cannot be read as one (exit 4)
  for (const auto& [path, says] : {std::pair<std::string, std::string>{"configs/sim/pick_place.yaml", "not a folder"},
                                   {"experiments/nosuch", "no such folder"}}) {
    const auto r = run_cli("reproduce --check " + path);
    CHECK(r.status == 4);
    CHECK(r.err == "teleintent: error: --check " + path + ": " + says + ", expected a report folder\n");
  }
  // an --out under a file is refused before anything is simulated, naming the file in the way
  for (const std::string out : {"configs/sim/pick_place.yaml/x.h5", "configs/sim/pick_place.yaml/a/b/x.h5"}) {
    const auto r = run_cli("simulate --set run_folder=false --out " + out);
    CHECK(r.status == 4);
    CHECK(r.err == "teleintent: error: " + out + ": configs/sim/pick_place.yaml is a file, not a folder\n");
  }
}

TEST_CASE("simulate writes a file with an empty split and warns that train refuses it", "[cli]") {
  TempDir t;
  // 12 episodes, 10 test episodes per group of 5: all of them test
  auto r = run_cli("simulate -q --set sim.episodes=12 --set run_folder=false --out " + (t / "test_only.h5"));
  INFO(r.err);
  CHECK(r.status == 0);
  CHECK(fs::exists(t / "test_only.h5"));
  CHECK_THAT(r.err, Catch::Contains("an empty split (train 0, val 0, test 12): train refuses this file; eval and predict read it"));
  r = run_cli("simulate -q --set sim.episodes=12 --set sim.splits.test_per_group=0 --set run_folder=false --out " +
              (t / "no_test.h5"));
  CHECK(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains("test 0): train refuses this file, and eval has no test episodes to score"));
  r = run_cli("simulate -q --set sim.episodes=12 --set sim.splits.test_per_group=1 --set run_folder=false --out " +
              (t / "full.h5"));
  CHECK(r.status == 0);
  CHECK_THAT(r.err, !Catch::Contains("empty split"));
}

TEST_CASE("inputs that cannot be read say why, exit 4 (not 'not an HDF5 file' or 'cannot open')", "[cli]") {
  // Root reads a chmod 000 file, so as root (CI) the commands run as nobody (setpriv, util-linux).
  TempDir t;
  fs::permissions(t.path, fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec);
  const std::string h5 = t / "locked.h5", yaml = t / "locked.yaml", csv = t / "locked.csv", spec = t / "spec.yaml";
  fs::copy_file(testutil::fixture("h5/good/pp_vlen_float32.h5"), h5);
  testutil::write_file(yaml, "seed: 3\n");
  testutil::write_file(csv, "t,x\n0,1\n");
  testutil::write_file(spec, "scene: {objects: [[0.4, -0.1, 0, 0.03, 0.1], [0.4, 0.1, 0, 0.03, 0.1]], start: [0, 0, 0], goal: [0.2, 0.3, 0]}\n");
  fs::permissions(spec, fs::perms::owner_read | fs::perms::owner_write | fs::perms::others_read);
  for (const auto& f : {h5, yaml, csv}) fs::permissions(f, fs::perms::none);
  const std::string as = ::getuid() == 0 ? "setpriv --reuid=65534 --regid=65534 --clear-groups " : "";
  const std::vector<std::pair<std::string, std::string>> cases{
      {"inspect " + h5, h5 + ": cannot be read: Permission denied"},
      {"simulate --config " + yaml + " --print-config", yaml + ": cannot read config file: Permission denied"},
      {"import csv --spec " + spec + " " + csv + " --out " + (t / "out.h5"), csv + ": cannot be read: Permission denied"},
  };
  for (const auto& [args, says] : cases) {
    INFO(args);
    const auto r = testutil::run_program(as + "'" + std::string(TELEINTENT_CLI) + "' " + args);
    CHECK(r.status == 4);
    CHECK(one_line(r.err));
    CHECK_THAT(r.err, Catch::Contains(says));
  }
}

TEST_CASE("a trained run's checkpoint that cannot be read says why, exit 4", "[cli]") {
  // As above: root reads a chmod 000 file, so under root predict runs as nobody.
  TempDir t;
  fs::permissions(t.path, fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec);
  const std::string file = t / "pp.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=12 --set sim.splits.test_per_group=1 --set run_folder=false --seed 3 --out " +
                  file).status == 0);
  const std::string run = testutil::train_tiny_target(file, t / "runs");
  const std::string as = ::getuid() == 0 ? "setpriv --reuid=65534 --regid=65534 --clear-groups " : "";
  const std::string predict = as + "'" + std::string(TELEINTENT_CLI) + "' predict --run " + run + " --input " + file;
  REQUIRE(testutil::run_program(predict).status == 0);  // nobody can read the rest
  REQUIRE_FALSE(fs::exists(run + "/best.prev.pt"));
  fs::permissions(run + "/best.pt", fs::perms::none);
  const auto r = testutil::run_program(predict);
  CHECK(r.status == 4);
  CHECK(one_line(r.err));
  CHECK_THAT(r.err, Catch::Contains(run + "/best.pt: no loadable checkpoint (cannot be read: Permission denied, and no usable " +
                                    run + "/best.prev.pt)"));
}

TEST_CASE("bad config keys and values exit 2 naming the key", "[cli]") {
  TempDir t;
  auto r = run_cli("simulate --set sim.episodes=abc --out " + (t / "x.h5"));
  CHECK(r.status == 2);
  CHECK(r.err == "teleintent: error: config key 'sim.episodes': expected an integer in [1, 10000000], got 'abc'\n");
  r = run_cli("simulate --set sim.scene.gripper_radiuss=1 --out " + (t / "x.h5"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("unknown config key 'sim.scene.gripper_radiuss'"));
  testutil::write_file(t / "bad.yaml", "sim: {episodes: [1\n");
  r = run_cli("simulate --config " + (t / "bad.yaml"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains(t / "bad.yaml") && Catch::Contains("YAML syntax error"));
  // a binary file given as a config: the character yaml-cpp quotes is escaped, not printed raw
  const std::string binary = testutil::fixture("h5/good/pp_vlen_float32.h5");
  r = run_cli("simulate --config " + binary);
  CHECK(r.status == 2);
  CHECK(one_line(r.err));
  CHECK(std::all_of(r.err.begin(), r.err.end(), [](char c) { return c == '\n' || (c >= 0x20 && c < 0x7f); }));
  // a key written twice: yaml-cpp would keep the first silently
  testutil::write_file(t / "twice.yaml", "sim:\n  episodes: 5\n  scene: {gripper_radius: 0.02}\n  episodes: 50\n");
  r = run_cli("simulate --config " + (t / "twice.yaml") + " --out " + (t / "x.h5"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains(t / "twice.yaml") && Catch::Contains("key 'sim.episodes' given twice (again at line 4)"));
  // a camera looking at its own position has no optical axis: refused before simulating (the file got NaN poses)
  r = run_cli("simulate --config configs/sim/grasp.yaml --set 'sim.camera.position=[0.1, 0.2, 0.9]' "
              "--set 'sim.camera.look_at=[0.1, 0.2, 0.9]' --set run_folder=false --out " + (t / "x.h5"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'sim.camera.look_at': expected a point other than sim.camera.position"));
  CHECK(!fs::exists(t / "x.h5"));
}

TEST_CASE("the shipped config resolves and its printed form round-trips", "[cli]") {
  TempDir t;
  const auto r = run_cli("simulate --config configs/sim/pick_place.yaml --print-config");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("episodes: 467") && Catch::Contains("p_loss: 0.003"));
  testutil::write_file(t / "resolved.yaml", r.out);
  const auto again = run_cli("simulate --config " + (t / "resolved.yaml") + " --print-config");
  CHECK(again.status == 0);
  CHECK(again.out == r.out);
}

TEST_CASE("simulate writes a valid file, a run folder and keeps earlier outputs on failure", "[cli]") {
  TempDir t;
  const std::string out = t / "pp.h5";
  const std::string base = "simulate -q --set sim.episodes=25 --set sim.splits.test_per_group=2 --set runs_dir=" +
                           (t / "runs") + " --out " + out;
  auto r = run_cli(base + " --seed 3 --threads 2");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("episodes        25") && Catch::Contains("calibration"));
  const auto first = testutil::read_file(out);
  // run folder with provenance and a log
  std::vector<fs::path> runs;
  for (auto& e : fs::directory_iterator(t / "runs")) runs.push_back(e.path());
  REQUIRE(runs.size() == 1);
  for (const char* f : {"config.yaml", "command.txt", "git_commit.txt", "log.txt"}) CHECK(fs::exists(runs[0] / f));
  CHECK_THAT(testutil::read_file((runs[0] / "config.yaml").string()), Catch::Contains("seed: 3"));
  CHECK_THAT(testutil::read_file((runs[0] / "log.txt").string()), Catch::Contains("wrote"));
  // same seed, another thread count: same bytes
  r = run_cli(base + " --seed 3 --threads 1 --set run_folder=false");
  REQUIRE(r.status == 0);
  CHECK(testutil::read_file(out) == first);
  // a failing run leaves the earlier file untouched
  r = run_cli(base + " --seed 3 --set sim.rate_hz=-1");
  CHECK(r.status == 2);
  CHECK(testutil::read_file(out) == first);
  // one that fails after its run folder was made (the output is a folder) leaves no run folder
  fs::create_directories(t / "dir.h5");
  r = run_cli("simulate -q --set sim.episodes=5 --set runs_dir=" + (t / "runs") + " --out " + (t / "dir.h5"));
  CHECK(r.status == 4);
  CHECK(r.err.find("error:") == r.err.rfind("error:"));  // one error line (the others are the log's)
  CHECK(std::distance(fs::directory_iterator(t / "runs"), fs::directory_iterator{}) == 1);
  // an output that exists and is no regular file (a pipe, a device, a folder) is refused, not replaced
  REQUIRE(testutil::run_shell("mkfifo '" + (t / "fifo") + "'").status == 0);
  r = run_cli("simulate -q --set sim.episodes=2 --set run_folder=false --out " + (t / "fifo"));
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains(t / "fifo") && Catch::Contains("not a regular file"));
  CHECK(fs::is_fifo(t / "fifo"));
  CHECK_THROWS_WITH(teleintent::write_file_atomic(t / "fifo", "x"), Catch::Contains("refusing to replace it"));
  CHECK(fs::is_fifo(t / "fifo"));
  // results that cannot be written to standard output are an error, not a success
  r = testutil::run_shell("{ '" + std::string(TELEINTENT_CLI) + "' inspect " + out + " > /dev/full; }");
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains("standard output: write failed"));
  CHECK(run_cli("inspect " + out + " > /dev/null").status == 0);
  // a lost summary is an I/O failure before it is a calibration verdict (10 test episodes: 59.5 %, out of band)
  const std::string ten = t / "ten.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=10 --set run_folder=false --out " + ten).status == 0);
  CHECK(run_cli("inspect " + ten + " --check-calibration > /dev/null").status == 5);
  r = testutil::run_shell("{ '" + std::string(TELEINTENT_CLI) + "' inspect " + ten + " --check-calibration > /dev/full; }");
  CHECK(r.status == 4);
}

TEST_CASE("inspect validates, summarises and plots", "[cli]") {
  TempDir t;
  REQUIRE(run_cli("simulate -q --set sim.episodes=30 --set sim.splits.test_per_group=2 --set run_folder=false --out " +
                  (t / "pp.h5")).status == 0);
  const auto r = run_cli("inspect " + (t / "pp.h5") + " --plot " + (t / "plots") + " --plot-episodes 3");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains(": valid") && Catch::Contains("dropouts") && Catch::Contains("beta ="));
  int pngs = 0, scripts = 0;
  for (auto& e : fs::directory_iterator(t / "plots")) {
    pngs += e.path().extension() == ".png" && fs::file_size(e.path()) > 1000;
    scripts += e.path().extension() == ".gp";
  }
  CHECK(pngs == 3);
  CHECK(scripts == 3);
  // a failure on the last episode drawn (its data file blocked by a folder) removes what the call added
  std::vector<std::string> drawn_names;
  for (auto& e : fs::directory_iterator(t / "plots"))
    if (e.path().extension() == ".png") drawn_names.push_back(e.path().stem().string());
  std::sort(drawn_names.begin(), drawn_names.end());  // ep_NNNNNN in file order: the order they are drawn in
  fs::create_directories(t / ("plots_fail/" + drawn_names.back() + "_traj.dat"));
  const auto failed = run_cli("inspect " + (t / "pp.h5") + " --plot " + (t / "plots_fail") + " --plot-episodes 3");
  CHECK(failed.status == 4);
  CHECK(std::distance(fs::directory_iterator(t / "plots_fail"), fs::directory_iterator()) == 1);  // the blocking folder alone
  // test episodes first: one per group, then the other test episodes, before any other
  const auto test = teleintent::data::read_dataset(t / "pp.h5").splits.test;
  REQUIRE(test.size() >= 5);
  REQUIRE(run_cli("inspect " + (t / "pp.h5") + " --plot " + (t / "plots5") + " --plot-episodes " +
                  std::to_string(test.size())).status == 0);
  int drawn_test = 0, drawn = 0;
  for (auto& e : fs::directory_iterator(t / "plots5"))
    if (e.path().extension() == ".png") {
      ++drawn;
      const std::string stem = e.path().stem().string();
      drawn_test += std::find(test.begin(), test.end(), stem.substr(std::string("episode_").size())) != test.end();
    }
  CHECK(drawn == int(test.size()));
  CHECK(drawn_test == int(test.size()));
  // without gnuplot nothing is written, not its scripts and data alone
  const auto no_gnuplot = testutil::run_shell("PATH=/nonexistent '" + std::string(TELEINTENT_CLI) + "' inspect " + (t / "pp.h5") +
                                              " --plot " + (t / "plots_none"));
  CHECK(no_gnuplot.status == 4);
  CHECK_THAT(no_gnuplot.err, Catch::Contains("gnuplot not found"));
  CHECK(!fs::exists(t / "plots_none"));
  // a --plot that is a file: refused before the summary, not after it
  const auto not_folder = run_cli("inspect " + (t / "pp.h5") + " --plot " + (t / "pp.h5"));
  CHECK(not_folder.status == 4);
  CHECK(not_folder.out.empty());
  CHECK_THAT(not_folder.err, Catch::Contains((t / "pp.h5") + ": --plot expects a folder for the PNGs"));
  // h5py-written files are inspected too
  CHECK(run_cli("inspect " + testutil::fixture("h5/good/grasp_small.h5")).status == 0);
  // a grasp file has no baseline to check: --check-calibration says so instead of passing
  auto c = run_cli("inspect " + testutil::fixture("h5/good/grasp_small.h5") + " --check-calibration");
  CHECK(c.status == 3);
  CHECK_THAT(c.err, Catch::Contains("grasp_small.h5: --check-calibration: a grasp file has no goal-posterior baseline"));
  // episodes grabbed from their first sample leave no reach to fit the baseline on: the
  // summary still prints, without a baseline; --check-calibration fails naming the file
  auto ds = teleintent::data::read_dataset(t / "pp.h5", false);
  for (auto& e : ds.episodes) {
    std::fill(e.hand_grab.begin(), e.hand_grab.end(), 1.f);
    teleintent::data::derive_grab_labels(e);
  }
  teleintent::data::write_dataset(t / "grabbed.h5", ds);
  c = run_cli("inspect " + (t / "grabbed.h5"));
  INFO(c.err);
  CHECK(c.status == 0);
  CHECK_THAT(c.out, Catch::Contains("baseline        not fitted on train: no reach-phase steps"));
  c = run_cli("inspect " + (t / "grabbed.h5") + " --check-calibration");
  CHECK(c.status == 3);
  CHECK_THAT(c.err, Catch::Contains((t / "grabbed.h5") + ": --check-calibration: the baseline was not fitted on train"));
  CHECK(run_cli("inspect " + testutil::fixture("h5/good/pp_fixed_float64_extra.h5")).status == 0);
}

TEST_CASE("every command reads an HDF5 file in a child: a crash of the reader is one error line", "[cli]") {
  TempDir t;
  const std::string good = testutil::fixture("h5/good/pp_vlen_float32.h5");
  auto r = run_cli("inspect " + good);
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains(": valid (schema teleintent.episodes"));
  CHECK(run_cli("inspect --isolated " + good).status == 0);  // the old flag is still accepted
  // the test hook makes the child die of SIGSEGV before reading, as libhdf5 does on some damaged files
  for (const std::string& args :
       {"inspect " + good, "train -q --config configs/models/beta_lstm.yaml --set data.file=" + good + " --set runs_dir=" +
                               (t / "runs")}) {
    INFO(args);
    r = run_cli(args, TELEINTENT_SOURCE_DIR, "TELEINTENT_TEST_CRASH_READ=1");
    CHECK(r.status == 3);
    CHECK_THAT(r.err, Catch::Contains(good + ": reading it killed the reader process (signal 11") &&
                          Catch::Contains("crashes the HDF5 library"));
    CHECK(r.out.empty());
  }
  CHECK(!fs::exists(t / "runs"));  // train stopped before its run folder
  // real damaged files (fixtures/h5/damaged/README.md): a libhdf5 segfault, and an endless loop in libhdf5
  const std::string crash = testutil::fixture("h5/damaged/crash_vlen.h5"), hang = testutil::fixture("h5/damaged/hang_vlen.h5");
  r = run_cli("inspect " + crash);
  CHECK(r.status == 3);
  CHECK(one_line(r.err));
  CHECK_THAT(r.err, Catch::Contains(crash + ": reading it killed the reader process (signal 11"));
  r = run_cli("train -q --config configs/models/beta_lstm.yaml --set data.file=" + hang + " --set runs_dir=" + (t / "runs"),
              TELEINTENT_SOURCE_DIR, "TELEINTENT_READ_STALL_S=2");
  CHECK(r.status == 3);
  CHECK(one_line(r.err));
  CHECK_THAT(r.err, Catch::Contains(hang + ": reading it sent the HDF5 library into an endless loop (no progress for 2 s"));
  CHECK(!fs::exists(t / "runs"));
  for (const char* env : {"TELEINTENT_READ_STALL_S=0", "TELEINTENT_READ_STALL_S=abc", "TELEINTENT_DIRECT_READ=yes"}) {
    INFO(env);
    r = run_cli("inspect " + good, TELEINTENT_SOURCE_DIR, env);
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains(std::string("environment variable ") + std::string(env).substr(0, std::string(env).find('='))));
  }
  // a schema error comes back from the child as the same one-line error and exit status as a direct read
  const std::string bad = testutil::fixture("h5/bad/nan_value.h5");
  const auto direct = run_cli("inspect " + bad, TELEINTENT_SOURCE_DIR, "TELEINTENT_DIRECT_READ=1");
  r = run_cli("inspect " + bad);
  CHECK(r.status == 3);
  CHECK(r.status == direct.status);
  CHECK(r.err == direct.err);
  CHECK(run_cli("inspect /nonexistent.h5").status == 4);
}

TEST_CASE("episode names never reach a shell or break a plot script", "[cli]") {
  TempDir t;
  REQUIRE(run_cli("simulate -q --set sim.episodes=30 --set sim.splits.test_per_group=2 --set run_folder=false --out " +
                  (t / "pp.h5")).status == 0);
  auto ds = teleintent::data::read_dataset(t / "pp.h5", false);
  const std::vector<std::string> names{"z'; touch PWNED; echo '", "a\nsystem('touch PWNED2')\n#"};
  for (size_t i = 0; i < names.size(); ++i) {
    for (auto* v : {&ds.splits.train, &ds.splits.val, &ds.splits.test})
      for (auto& n : *v)
        if (n == ds.episodes[i].name) n = names[i];
    ds.episodes[i].name = names[i];
  }
  teleintent::data::write_dataset(t / "hostile.h5", ds);
  const auto r = run_cli("inspect " + (t / "hostile.h5") + " --plot " + (t / "plots") + " --plot-episodes 2", t.path.string());
  INFO(r.err);
  REQUIRE(r.status == 0);
  int pngs = 0;
  for (auto& e : fs::recursive_directory_iterator(t.path)) {
    CHECK(e.path().filename().string().find("PWNED") == std::string::npos);
    pngs += e.path().extension() == ".png" && fs::file_size(e.path()) > 1000;
  }
  CHECK(pngs == 2);
  CHECK_FALSE(fs::exists(fs::path(TELEINTENT_SOURCE_DIR) / "PWNED"));
}

TEST_CASE("simulate and inspect the grasp scenario with depth frames", "[cli]") {
  TempDir t;
  auto r = run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                   "--set sim.splits.val_scenes=1 --set run_folder=false --out " + (t / "g.h5"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("scenario        grasp") && Catch::Contains("episodes        24"));
  r = run_cli("inspect " + (t / "g.h5") + " --plot " + (t / "plots") + " --plot-episodes 2");
  REQUIRE(r.status == 0);
  int frames = 0;
  for (auto& e : fs::directory_iterator(t / "plots")) frames += e.path().filename().string().rfind("frames_", 0) == 0;
  CHECK(frames == 2);
}

TEST_CASE("inspect rejects broken files with exit 3 and one line", "[cli]") {
  for (const char* f : {"empty.h5", "truncated.h5", "nan_value.h5", "newer_major.h5", "grasp_bad_segment.h5"}) {
    const auto r = run_cli("inspect " + testutil::fixture(std::string("h5/bad/") + f));
    INFO(f << ": " << r.err);
    CHECK(r.status == 3);
    CHECK(one_line(r.err));
    CHECK_THAT(r.err, Catch::Contains(f));
  }
  const auto missing = run_cli("inspect /nonexistent/file.h5");
  CHECK(missing.status == 4);
  CHECK(one_line(missing.err));
}

TEST_CASE("the documented default config is the one the binary resolves", "[cli]") {
  // docs/reference/simulate-defaults.yaml is `teleintent simulate --print-config`;
  // regenerate it when a default changes.
  const auto r = run_cli("simulate --print-config");
  REQUIRE(r.status == 0);
  CHECK(r.out == testutil::read_file(std::string(TELEINTENT_SOURCE_DIR) + "/docs/reference/simulate-defaults.yaml"));
  const auto g = run_cli("simulate --set sim.scenario=grasp --print-config");
  REQUIRE(g.status == 0);
  CHECK(g.out == testutil::read_file(std::string(TELEINTENT_SOURCE_DIR) + "/docs/reference/simulate-grasp-defaults.yaml"));
}

namespace {
// `simulate --out DIR/keep.h5` over an existing "precious" file, interrupted by
// `env` (a test signal or a file-size limit); afterwards the file must be the
// old one and the only file in DIR.
testutil::CliResult simulate_over_existing(const TempDir& t, int episodes, const std::string& env) {
  testutil::write_file(t / "keep.h5", "precious");
  return run_cli("simulate --config configs/sim/pick_place.yaml --set sim.episodes=" + std::to_string(episodes) +
                     " --set sim.splits.test_per_group=1 --set run_folder=false -q --out " + (t / "keep.h5"),
                 TELEINTENT_SOURCE_DIR, env);
}
void check_old_file_alone(const TempDir& t) {
  CHECK(testutil::read_file(t / "keep.h5") == "precious");
  size_t files = 0;
  for (auto& e : std::filesystem::directory_iterator(t.path)) {
    ++files;
    CHECK(e.path().filename() == "keep.h5");
  }
  CHECK(files == 1);
}
}  // namespace

TEST_CASE("SIGTERM while a file is written leaves the old file and no temporary, exit 143", "[cli]") {
  TempDir t;
  const auto r = simulate_over_existing(t, 10, "TELEINTENT_TEST_SIGNAL=h5_write");
  CHECK(r.status == 143);
  check_old_file_alone(t);
}

TEST_CASE("a write that runs out of space fails with one line, keeps the old file and leaves no temporary", "[cli]") {
  TempDir t;
  // ulimit -f: the file-size limit stands in for a full disk (EFBIG instead of ENOSPC), as CI can run it
  const auto r = simulate_over_existing(t, 40, "ulimit -f 200 &&");
  CHECK(r.status != 0);
  CHECK(r.status < 128);  // an error, not a crash or a signal
  INFO(r.err);
  CHECK_THAT(r.err, Catch::Contains(t / "keep.h5"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') <= 2);
  check_old_file_alone(t);
}
