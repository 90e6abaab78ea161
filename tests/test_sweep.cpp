// Sweeps: points as worker processes, shards + collect, failed points, resume.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <sys/wait.h>

#include "teleintent/core/error.h"
#include "teleintent/core/signals.h"
#include "teleintent/sweep/sweep.h"
#include "test_util.h"

using testutil::run_cli;
using testutil::TempDir;
namespace fs = std::filesystem;

namespace {
struct SweepFixture {
  TempDir t;
  std::string data = t / "pp.h5";
  SweepFixture() {
    REQUIRE(run_cli("simulate -q --set sim.episodes=30 --set sim.splits.test_per_group=1 --set run_folder=false --seed 2 --out " + data).status == 0);
  }
  std::string write_sweep(const std::string& name, const std::string& axes) {
    const std::string f = t / (name + ".yaml");
    testutil::write_file(f, "name: " + name + "\nbase: configs/models/beta_lstm.yaml\nout: " + (t / name) +
                                "\nset:\n  data.file: " + data +
                                "\n  train: {epochs: 2, batch_size: 128}\n  model: {hidden: 6, dense1: 6, dense2: 4}\n"
                                "axes:\n" + axes + "metrics: [val_correct_reach]\n");
    return f;
  }
};
}  // namespace

TEST_CASE("a sweep expands grid axes and explicit points", "[sweep]") {
  TempDir t;
  testutil::write_file(t / "s.yaml", "base: configs/models/beta_lstm.yaml\nset: {train.epochs: 3}\n"
                                     "axes:\n  - {key: data.lookback, values: [3, 7]}\n  - {key: model.loss, values: [nll, cell]}\n"
                                     "points:\n  - {label: A, set: {data.axes: xy}}\n  - {label: B}\n");
  const auto s = teleintent::sweep::load(t / "s.yaml", {});
  REQUIRE(s.points.size() == 8);
  CHECK(s.points[0].label == "A, lookback=3, loss=nll");
  CHECK(s.points[0].overrides == std::vector<std::string>{"train.epochs=3", "data.axes=xy", "data.lookback=3", "model.loss=nll"});
  CHECK(s.points[7].label == "B, lookback=7, loss=cell");
  CHECK(s.points[3].dir() == "points/p003-A__lookback_7__loss_cell");
  testutil::write_file(t / "bad.yaml", "base: configs/models/beta_lstm.yaml\naxis: []\n");
  CHECK_THROWS_WITH(teleintent::sweep::load(t / "bad.yaml", {}), Catch::StartsWith(t / "bad.yaml" + ": sweep key 'axis': unknown key"));
  // a bad key from --set is named as typed, not blamed on the file
  CHECK_THROWS_WITH(teleintent::sweep::load(t / "s.yaml", {"sett.train.epochs=1"}), Catch::StartsWith("sweep key 'sett': unknown key"));
  testutil::write_file(t / "nobase.yaml", "axes:\n  - {key: a, values: [1]}\n");
  CHECK_THROWS_WITH(teleintent::sweep::load(t / "nobase.yaml", {}), Catch::Contains("sweep key 'base'"));
  CHECK_THROWS_WITH(teleintent::sweep::parse_shard("3/2"), Catch::Contains("--shard"));
  // labels: one per value, no two points alike; metrics: the scores.json rates
  const auto refused = [&](const std::string& body, const std::string& message) {
    testutil::write_file(t / "r.yaml", "base: configs/models/beta_lstm.yaml\n" + body);
    INFO(body);
    CHECK_THROWS_WITH(teleintent::sweep::load(t / "r.yaml", {}), Catch::Contains(message));
  };
  refused("axes:\n  - {key: data.lookback, values: [3, 7], labels: [a]}\n",
          "sweep key 'axes[0].labels': expected one label per value (2)");
  refused("axes:\n  - {key: data.lookback, values: [3, 7], labels: [a, a]}\n", "point label 'a' given twice (points 0 and 1)");
  refused("points:\n  - {label: A}\n  - {label: A, set: {data.lookback: 3}}\n", "sweep key 'points': point label 'A' given twice");
  refused("axes:\n  - {key: data.lookback, values: [3]}\nmetrics: [zzz]\n",
          "sweep key 'metrics': expected val_correct_all or val_correct_reach (scores.json rates), got 'zzz'");
  // keys that would be ignored, labels that are not text, a key set twice for one point, references
  refused("points:\n  - {label: A, sett: {data.lookback: 3}}\n", "sweep key 'points[0].sett': unknown key (expected label, set)");
  refused("axes:\n  - {key: data.lookback, values: [3], label: [x]}\n",
          "sweep key 'axes[0].label': unknown key (expected key, values, labels)");
  refused("axes:\n  - {key: [a, b], values: [3]}\n", "sweep key 'axes[0].key': expected a dotted config key");
  refused("axes:\n  - {key: data.lookback, values: [3], labels: [[x]]}\n", "sweep key 'axes[0].labels[0]': expected a label");
  refused("points:\n  - {label: {a: 1}}\n", "sweep key 'points[0].label': expected a label");
  refused("axes:\n  - {key: data.lookback, values: [3]}\n  - {key: data.lookback, values: [7]}\n",
          "point 'lookback=3, lookback=7' sets 'data.lookback' twice");
  refused("points:\n  - {label: A, set: {data.lookback: 3}}\naxes:\n  - {key: data.lookback, values: [7]}\n",
          "sets 'data.lookback' twice (by the point and an axis, or by two axes)");
  refused("axes:\n  - {key: data.lookback, values: [3]}\nreference: {lookback=3: high}\n",
          "sweep key 'reference.lookback=3': expected a number (the published value), got 'high'");
  refused("axes:\n  - {key: data.lookback, values: [3]}\nreference: {B: 80}\n", "sweep key 'reference.B': no point has this label");
  testutil::write_file(t / "ok.yaml", "base: configs/models/beta_lstm.yaml\nset: {data.lookback: 5}\n"
                                      "axes:\n  - {key: data.lookback, values: [3]}\nreference: {lookback=3: 80.5}\n");
  CHECK(teleintent::sweep::load(t / "ok.yaml", {}).points[0].overrides ==
        std::vector<std::string>{"data.lookback=5", "data.lookback=3"});  // the common set is a default an axis overrides
  // a name that is a path, or an out folder that would spread the sweep over the working folder or /
  for (const char* name : {"\"\"", "../up", "a/b", ".."})
    refused(std::string("name: ") + name + "\n", "sweep key 'name': expected a name of letters, digits");
  for (const char* out : {"\"\"", ".", "./", "/", "a/.."})
    refused(std::string("out: ") + out + "\n", "sweep key 'out': expected a folder for the sweep (not empty, '.' or '/')");
  CHECK(teleintent::sweep::usable_out_folder("experiments/sweeps/x"));
  CHECK(teleintent::sweep::usable_out_folder("/tmp/x"));
}

TEST_CASE("a bad key or value of any point is one error before anything is written", "[sweep]") {
  TempDir t;
  for (const auto& [axis, says] : std::vector<std::pair<std::string, std::string>>{
           {"{key: data.zzz, values: [1]}", "point 0 (zzz=1): "},
           {"{key: data.lookback, values: [3, -5]}", "point 1 (lookback=-5): "}}) {
    testutil::write_file(t / "s.yaml", "base: configs/models/beta_lstm.yaml\nout: " + (t / "out") + "\naxes:\n  - " + axis + "\n");
    const auto r = run_cli("sweep --config " + (t / "s.yaml"));
    INFO(r.err);
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::StartsWith("teleintent: error: " + (t / "s.yaml") + ": " + says));
    CHECK_FALSE(fs::exists(t / "out"));
  }
  // a bad value in the base config, not in the point's settings, names the base
  std::string base = testutil::read_file(std::string(TELEINTENT_SOURCE_DIR) + "/configs/models/beta_lstm.yaml");
  base.replace(base.find("  hidden: "), 10, "  hidden: -5 #");
  testutil::write_file(t / "base.yaml", base);
  testutil::write_file(t / "c.yaml", "base: " + (t / "base.yaml") + "\nout: " + (t / "out") +
                                         "\naxes:\n  - {key: data.lookback, values: [2]}\n");
  auto rb = run_cli("sweep --config " + (t / "c.yaml"));
  CHECK(rb.status == 2);
  CHECK_THAT(rb.err, Catch::Contains((t / "c.yaml") + ": point 0 (lookback=2): base " + (t / "base.yaml") +
                                     ": config key 'model.hidden': expected an integer in [1, 4096], got '-5'"));
  CHECK_FALSE(fs::exists(t / "out"));
  // a base of another model kind writes no scores.json: every point would train, then read as failed
  testutil::write_file(t / "b.yaml", "base: configs/models/blended_mlp.yaml\nout: " + (t / "out") +
                                         "\naxes:\n  - {key: train.epochs, values: [1]}\n");
  const auto r = run_cli("sweep --config " + (t / "b.yaml"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains((t / "b.yaml") + ": point 0 (epochs=1): a blended_mlp config; a sweep trains"));
  CHECK_FALSE(fs::exists(t / "out"));
}

TEST_CASE("sweep workers run in parallel; a failed point is reported and does not stop the others", "[sweep]") {
  SweepFixture f;
  // (a bad key or value fails before any point runs, test above; a missing data file only in its point)
  const auto file = f.write_sweep("losses", "  - {key: model.loss, values: [param, cell]}\n"
                                            "  - {key: data.file, values: [" + f.data + ", " + (f.t / "gone.h5") +
                                            "], labels: [here, gone]}\n");
  const auto r = run_cli("sweep --config " + file + " --jobs 2");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("2 sweep point(s) failed"));
  const auto md = testutil::read_file(f.t / "losses/results.md");
  CHECK_THAT(md, Catch::Contains("loss=param, here") && Catch::Contains("loss=cell, gone") && Catch::Contains("| done |") &&
                     Catch::Contains("| missing |"));
  CHECK(fs::exists(f.t / "losses/results.csv"));
  CHECK(fs::exists(f.t / "losses/results.json"));
  CHECK_THAT(testutil::read_file(f.t / "losses/points/p003-loss_cell__gone.log"), Catch::Contains(f.t / "gone.h5"));
}

TEST_CASE("shards run disjoint points and collect merges them", "[sweep]") {
  SweepFixture f;
  const auto file = f.write_sweep("sharded", "  - {key: data.lookback, values: [2, 4]}\n");
  // --collect before anything ran: no sweep there (it was a failure to create the table's temporary file)
  auto r = run_cli("sweep --config " + file + " --collect");
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains((f.t / "sharded") + ": no sweep here (no points/ folder)"));
  REQUIRE(run_cli("sweep --config " + file + " --shard 0/2 --no-collect").status == 0);
  CHECK(fs::exists(f.t / "sharded/points/p000-lookback_2/scores.json"));
  CHECK(!fs::exists(f.t / "sharded/points/p001-lookback_4"));
  // a file where a point's folder goes is refused before any point starts (it was deleted)
  testutil::write_file(f.t / "sharded/points/p001-lookback_4", "mine");
  r = run_cli("sweep --config " + file + " --shard 1/2 --no-collect");
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains((f.t / "sharded/points/p001-lookback_4") + ": exists and is not a folder"));
  CHECK(testutil::read_file(f.t / "sharded/points/p001-lookback_4") == "mine");
  fs::remove(f.t / "sharded/points/p001-lookback_4");
  REQUIRE(run_cli("sweep --config " + file + " --shard 1/2 --no-collect").status == 0);
  r = run_cli("sweep --config " + file + " --collect");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("2 of 2 points done"));
  // a damaged rate is named, left out of the table and makes the exit status 3 (it showed 1700 %)
  const std::string scores = f.t / "sharded/points/p001-lookback_4/scores.json";
  std::string js = testutil::read_file(scores);
  const size_t at = js.find("\"val_correct_reach\": ") + 21;
  js.replace(at, js.find_first_of(",}", at) - at, "17");
  testutil::write_file(scores, js);
  r = run_cli("sweep --config " + file + " --collect");
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains(scores + ": val_correct_reach: expected a rate in [0, 1] or null, got 17"));
  CHECK_THAT(r.out, Catch::Contains("1 of 2 points done"));
  const std::string table = testutil::read_file(f.t / "sharded/results.md");
  CHECK_THAT(table, Catch::Contains("damaged scores.json") && !Catch::Contains("1700"));
  // one that is not JSON at all is listed the same way; the table is rewritten, not left as it was
  testutil::write_file(scores, "{\"val_correct_reach\": \"abc\"");
  r = run_cli("sweep --config " + file + " --collect");
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains(scores + ": not a JSON object"));
  CHECK_THAT(testutil::read_file(f.t / "sharded/results.md"), Catch::Contains("damaged scores.json (not a JSON object)"));
}

TEST_CASE("an interrupted sweep resumes: finished points are skipped, killed ones continue", "[sweep]") {
  SweepFixture f;
  const auto file = f.write_sweep("resumable", "  - {key: data.lookback, values: [2, 4]}\n");
  // every worker is killed right after its first checkpoint
  auto r = run_cli("sweep --config " + file + " --jobs 2", TELEINTENT_SOURCE_DIR, "TELEINTENT_TEST_KILL=after_rename:2");
  CHECK(r.status == 1);
  CHECK(fs::exists(f.t / "resumable/points/p000-lookback_2/last.pt"));
  CHECK(!fs::exists(f.t / "resumable/points/p000-lookback_2/scores.json"));
  r = run_cli("sweep --config " + file + " --jobs 2");
  REQUIRE(r.status == 0);
  CHECK_THAT(testutil::read_file(f.t / "resumable/points/p000-lookback_2/log.txt"), Catch::Contains("resumed from"));
  r = run_cli("sweep --config " + file);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("skipped (done)"));
}

TEST_CASE("a point that ran with other settings is run again, not reused or resumed", "[sweep]") {
  SweepFixture f;
  const auto file = f.write_sweep("changed", "  - {key: data.lookback, values: [2]}\n");
  const std::string point = f.t / "changed/points/p000-lookback_2";
  auto epochs_run = [&] {  // metrics.csv: a header and one row per epoch
    const auto m = testutil::read_file(point + "/metrics.csv");
    return std::count(m.begin(), m.end(), '\n') - 1;
  };
  REQUIRE(run_cli("sweep --config " + file).status == 0);
  CHECK(epochs_run() == 2);
  const auto settings = testutil::read_file(point + ".settings");
  CHECK_THAT(settings, Catch::Contains("base configs/models/beta_lstm.yaml ") && Catch::Contains("set train.epochs=2\n") &&
                           Catch::Contains("set data.lookback=2\n"));
  auto r = run_cli("sweep --config " + file);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("skipped (done)"));
  // other settings: --collect does not count the old point, and with no point done it refuses to replace
  // the table of the settings that ran; the sweep runs it again
  const auto table = testutil::read_file(f.t / "changed/results.md");
  r = run_cli("sweep --config " + file + " --set set.train.epochs=1 --collect");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("no point of these settings is done (1 points; 1 ran with other settings") &&
                        Catch::Contains("results.* left as they were"));
  CHECK(testutil::read_file(f.t / "changed/results.md") == table);
  // other axes: no point of these has a folder; refused the same way
  r = run_cli("sweep --config " + file + " --set 'axes=[{key: data.lookback, values: [5]}]' --collect");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("none has a folder in points/: the sweep ran other points"));
  CHECK(testutil::read_file(f.t / "changed/results.md") == table);
  r = run_cli("sweep --config " + file + " --set set.train.epochs=1");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out + r.err, Catch::Contains("its base config or overrides changed since it ran; running it again"));
  CHECK(epochs_run() == 1);
  CHECK_THAT(testutil::read_file(point + ".settings"), Catch::Contains("set train.epochs=1\n"));
  CHECK_THAT(testutil::read_file(f.t / "changed/results.md"), Catch::Contains("| done |"));
  // a folder without a record (a sweep from before the records) is not trusted either
  fs::remove(point + ".settings");
  r = run_cli("sweep --config " + file + " --set set.train.epochs=1");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out + r.err, Catch::Contains("no record of the settings it ran with"));
  CHECK(fs::exists(point + ".settings"));
}

TEST_CASE("a worker whose log cannot be opened is named, not blamed on the binary", "[sweep]") {
  TempDir t;
  const std::string folder = t / "a_folder.log";
  fs::create_directories(folder);
  try {
    teleintent::sweep::spawn_process("/bin/echo", {"never"}, folder, true);
    FAIL("spawned with a folder as its log");
  } catch (const teleintent::IoError& e) {
    CHECK_THAT(e.what(), Catch::StartsWith(folder + ": cannot open a worker's log for writing: Is a directory"));
  }
  // a log that opens gets the worker's stdout and stderr, appended
  const std::string log = t / "ok.log";
  testutil::write_file(log, "before\n");
  const pid_t pid = teleintent::sweep::spawn_process("/bin/sh", {"-c", "echo out; echo err >&2"}, log, false);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  teleintent::unregister_child(pid);
  CHECK(WIFEXITED(status));
  CHECK(testutil::read_file(log) == "before\nout\nerr\n");
}
