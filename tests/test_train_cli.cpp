// End to end through the CLI: simulate -> train LSTM -> train blended -> eval
// on a quick configuration; kill-and-resume at three points; the NaN guard.
#include <catch2/catch.hpp>
#include <fcntl.h>
#include <sys/file.h>
#include <torch/torch.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <set>

#include "teleintent/data/h5_store.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/runs/checkpoint.h"
#include "test_util.h"

using testutil::run_cli;
using testutil::TempDir;
namespace fs = std::filesystem;

namespace {

struct Quick {
  TempDir t;
  std::string data = t / "pp.h5";
  Quick() {
    const auto r = run_cli("simulate -q --set sim.episodes=40 --set sim.splits.test_per_group=2 --set run_folder=false "
                           "--seed 5 --out " + data);
    REQUIRE(r.status == 0);
  }
  std::string runs(const std::string& name) const { return t / name; }
  std::string lstm_args(const std::string& runs_dir) const {
    return "train -q --config configs/models/beta_lstm.yaml --set data.file=" + data + " --set runs_dir=" + runs_dir +
           " --set model.hidden=8 --set model.dense1=8 --set model.dense2=4 --set model.dropout=0.2"
           " --set data.lookback=3 --set train.epochs=3 --set train.batch_size=64";
  }
  // lstm_args without the shipped config's mirror images: the tests that count
  // steps per epoch (a kill at step 100, a NaN at epoch 2) keep their epochs
  std::string plain_lstm_args(const std::string& runs_dir) const {
    return lstm_args(runs_dir) + " --set data.mirror=false";
  }
};

std::vector<torch::Tensor> weights(const std::string& checkpoint) {
  teleintent::models::BetaLstm m(teleintent::models::BetaLstmOptions(7).hidden(8).dense1(8).dense2(4).dropout(0.2));
  torch::serialize::InputArchive ar, model;
  ar.load_from(checkpoint);
  ar.read("model", model);
  m->load(model);
  std::vector<torch::Tensor> w;
  for (const auto& p : m->parameters()) w.push_back(p.detach().clone());
  return w;
}

bool identical(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (!torch::equal(a[i], b[i])) return false;
  return true;
}

}  // namespace

TEST_CASE("train and eval refuse what they cannot honour, naming the key and the file it came from", "[train_cli]") {
  Quick q;
  const std::string runs = q.runs("runs");
  // an LSTM that holds out no blend split: a blender over it is refused before any run folder
  auto r = run_cli(q.lstm_args(runs) + " --set train.epochs=1 --set data.blend_fraction=0 --set name=noblend");
  REQUIRE(r.status == 0);
  const std::string noblend = testutil::only_run(runs, "noblend-");
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set blend.lstm_run=" + noblend);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'blend.lstm_run': " + noblend + " holds out no blend split"));
  for (const auto& e : fs::directory_iterator(runs)) CHECK(e.path().filename().string().rfind("blended_mlp-", 0) != 0);
  // a blend.file without the LSTM run's episodes names the key (a 12-episode file lacks ep_000012 and on)
  const std::string other = q.t / "other.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=12 --set sim.splits.test_per_group=1 --set run_folder=false --out " + other)
              .status == 0);
  REQUIRE(run_cli(q.lstm_args(runs) + " --set train.epochs=1 --set name=withblend").status == 0);
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set blend.lstm_run=" +
              testutil::only_run(runs, "withblend-") + " --set blend.file=" + other);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'blend.file': " + other + " has no episode 'ep_0000") &&
                        Catch::Contains("of the splits of the LSTM run"));
  // a bad value from the --config file names the file; from --set, as typed
  testutil::write_file(q.t / "ep0.yaml", "train:\n  epochs: 0\n");
  r = run_cli("train --config " + (q.t / "ep0.yaml"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("error: " + (q.t / "ep0.yaml") + ": config key 'train.epochs'"));
  r = run_cli("train --config " + (q.t / "ep0.yaml") + " --set train.epochs=-1");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("error: config key 'train.epochs'") && !Catch::Contains("ep0.yaml"));
  testutil::write_file(q.t / "bins0.yaml", "eval:\n  bins: 0\n");
  r = run_cli("eval --config " + (q.t / "bins0.yaml"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("error: " + (q.t / "bins0.yaml") + ": config key 'eval.bins'"));
  // run_folder: false is simulate's; the others refuse it rather than write one anyway
  for (const std::string& cmd : {q.lstm_args(runs), "eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs,
                                 "assist --config configs/assist/pick_place.yaml --set runs_dir=" + runs}) {
    INFO(cmd);
    r = run_cli(cmd + " --set run_folder=false");
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains("config key 'run_folder': false, but"));
  }
  // the LSTM-MDN's encoder run resolves like every run key: latest:NAME, and a missing folder named by its key
  r = run_cli("train -q --config configs/models/lstm_mdn.yaml --set runs_dir=" + runs + " --set data.autoencoder_run=latest:nosuch");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'data.autoencoder_run': 'latest:nosuch': no run folder"));
  r = run_cli("train -q --config configs/models/lstm_mdn.yaml --set data.autoencoder_run=" + (q.t / "nowhere"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'data.autoencoder_run': no such run folder"));
  r = run_cli("train -q --config configs/models/lstm_mdn.yaml --set data.autoencoder_run=" + q.data);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'data.autoencoder_run': '" + q.data + "' is a file, expected a run folder"));
}

TEST_CASE("quick end to end: train the LSTM and the blended model, evaluate", "[train_cli]") {
  Quick q;
  const std::string runs = q.runs("runs");
  auto r = run_cli(q.lstm_args(runs));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("best epoch"));
  const std::string lstm = testutil::only_run(runs, "beta_lstm-");
  for (const char* f : {"best.pt", "last.pt", "metrics.csv", "config.yaml", "command.txt", "git_commit.txt", "log.txt"})
    CHECK(fs::exists(lstm + "/" + f));
  CHECK_THAT(testutil::read_file(lstm + "/metrics.csv"), Catch::StartsWith("epoch,step,train_loss,val_loss"));
  // --threads 1 (the default) and the pools it sets, in the run's log
  CHECK_THAT(testutil::read_file(lstm + "/log.txt"), Catch::Contains("compute threads: torch intra-op 1, OpenBLAS 1"));
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs +
              " --set train.epochs=2 --set train.batch_size=256");
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("LSTM model") && Catch::Contains("Baseline method") && Catch::Contains("Blended model"));
  const std::string ev = testutil::only_run(runs, "eval_pick_place-");
  for (const char* f : {"REPORT.md", "results.json", "table_4_2_training.md", "table_4_3_correct_rate.csv",
                        "table_4_3_correct_rate.json", "table_calibration.md", "table_earliness.md",
                        "fig_4_1a_correct_rate.png", "fig_4_1b_target_probability.png", "fig_4_2_episode.png",
                        "fig_3_3_beta_density.png", "reliability.png", "fig_4_1a_correct_rate.gp", "fig_4_1.dat"})
    CHECK(fs::exists(ev + "/" + f));
  // paired differences over the same episodes, on stdout and as a table
  CHECK_THAT(r.out, Catch::Contains("Blended model - Baseline method") && Catch::Contains("(paired over episodes)"));
  CHECK_THAT(testutil::read_file(ev + "/table_paired_differences.md"),
             Catch::Contains("| Blended model - Baseline method |") && Catch::Contains("| LSTM model - Baseline method |"));
  const auto table = testutil::read_file(ev + "/table_4_3_correct_rate.md");
  CHECK_THAT(table, Catch::Contains("| Baseline method |") && Catch::Contains("72.7"));
  CHECK_THAT(testutil::read_file(ev + "/table_4_2_training.md"), Catch::Contains("| LSTM model | 3 |"));
  // any schema-v1 file can be scored, e.g. one written by h5py
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200" +
              " --set eval.file=" + testutil::fixture("h5/good/pp_vlen_float32.h5"));
  INFO(r.err);
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("episodes        1 "));
  // data at another sample rate than the training data's: scored, with a warning naming both rates
  const std::string slow = q.t / "pp30.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=20 --set sim.splits.test_per_group=1 --set sim.rate_hz=30 "
                  "--set run_folder=false --out " + slow).status == 0);
  for (const std::string& cmd : {"eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs +
                                     " --set eval.bootstrap=200 --set eval.plots=false --set name=eval_slow --set eval.file=" + slow,
                                 "predict --run " + testutil::only_run(runs, "blended_mlp-") + " --input " + slow}) {
    INFO(cmd);
    r = run_cli(cmd);
    CHECK(r.status == 0);
    CHECK_THAT(r.err, Catch::Contains(slow + " is sampled at 30 Hz, but " + lstm + " was trained on 60 Hz data"));
  }
  r = run_cli("predict --run " + testutil::only_run(runs, "blended_mlp-") + " --input " + q.data);
  CHECK(r.status == 0);
  CHECK(r.err.find("is sampled at") == std::string::npos);  // the same rate: no warning
  // eval.styles on a file that records no operator styles: one line naming the key
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200" +
              " --set 'eval.styles=[fast]' --set name=eval_styles");
  CHECK(r.status != 0);
  CHECK_THAT(r.err, Catch::Contains("no scored episode has an operator_style in eval.styles"));
  // a grasp file: the error names the file and its scenario, as the grasp evaluation's does
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200" +
              " --set eval.split=all --set eval.file=" + testutil::fixture("h5/good/grasp_small.h5"));
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains("error: " + testutil::fixture("h5/good/grasp_small.h5") +
                                    ": scenario is 'grasp', the target evaluation needs pick_place"));
  // an example episode that is not scored: one line naming the key; neither failure leaves its run folder
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200" +
              " --set eval.example_episode=ghost --set name=eval_ghost");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'eval.example_episode': 'ghost' is not among the scored episodes"));
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200" +
              " --set eval.example_episode=ghost --set eval.plots=false --set name=eval_ghost");  // named: checked, plots or not
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'eval.example_episode': 'ghost' is not among the scored episodes"));
  for (const auto& e : fs::directory_iterator(runs)) {
    INFO(e.path());
    CHECK(e.path().filename().string().rfind("eval_styles", 0) != 0);
    CHECK(e.path().filename().string().rfind("eval_ghost", 0) != 0);
  }
}

TEST_CASE("a second sequence kind, the Beta-GRU, trains, blends, evaluates and predicts through the CLI", "[train_cli]") {
  Quick q;
  const std::string runs = q.runs("runs");
  auto r = run_cli("train -q --config configs/models/beta_gru.yaml --set data.file=" + q.data + " --set runs_dir=" + runs +
                   " --set model.hidden=8 --set model.dense1=8 --set model.dense2=4 --set data.lookback=3"
                   " --set train.epochs=2 --set train.batch_size=64");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains("beta_gru on " + q.data));
  const std::string gru = testutil::only_run(runs, "beta_gru-");
  CHECK_THAT(testutil::read_file(gru + "/config.yaml"), Catch::Contains("kind: beta_gru"));
  CHECK_THAT(testutil::read_file(gru + "/scores.json"), Catch::Contains("\"val_correct_reach\": "));
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs +
              " --set blend.lstm_run=latest:beta_gru --set train.epochs=1");
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string blend = testutil::only_run(runs, "blended_mlp-");
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs +
              " --set eval.lstm_run=latest:beta_gru --set eval.bootstrap=100");
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string ev = testutil::only_run(runs, "eval_pick_place-");
  CHECK_THAT(testutil::read_file(ev + "/table_4_3_correct_rate.md"), Catch::Contains("| GRU model |"));
  CHECK_THAT(testutil::read_file(ev + "/table_4_2_training.md"), Catch::Contains("| GRU model | 2 |"));
  // predict: the default backend is libtorch for a GRU; fused is refused with one line
  const std::string first = teleintent::data::read_dataset(q.data, false).episodes[0].name;
  r = run_cli("predict --run " + blend + " --input " + q.data + " --episode " + first);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains("libtorch backend"));
  CHECK_THAT(r.out, Catch::StartsWith("{\"episode\": \"" + first + "\", \"step\": 0,"));
  CHECK_THAT(r.out, Catch::Contains("\"p_lstm\": [") && Catch::Contains("\"p_blended\": ["));
  r = run_cli("predict --backend fused --run " + blend + " --input " + q.data);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("a beta_gru run has no fused run-time path"));
  // a sequence run is not a predictor: one line naming the kinds predict takes
  r = run_cli("predict --run " + gru + " --input " + q.data);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("a beta_gru run; predict takes a blended_mlp run (target) or a lstm_mdn run (grasp)"));
}

TEST_CASE("--threads N reaches training's torch pool; compute_threads overrides it", "[train_cli]") {
  Quick q;
  // compute_threads.intra_op 0 (the built-in default) follows --threads
  auto r = run_cli(q.lstm_args(q.runs("a")) + " --set train.epochs=1 --threads 2 --set compute_threads.intra_op=0");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(testutil::read_file(testutil::only_run(q.runs("a"), "beta_lstm-") + "/log.txt"),
             Catch::Contains("compute threads: torch intra-op 2, OpenBLAS 1"));
  // the shipped Beta-LSTM config pins one torch thread (measured faster), whatever --threads says
  r = run_cli(q.lstm_args(q.runs("c")) + " --set train.epochs=1 --threads 2");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(testutil::read_file(testutil::only_run(q.runs("c"), "beta_lstm-") + "/log.txt"),
             Catch::Contains("compute threads: torch intra-op 1, OpenBLAS 1"));
  r = run_cli(q.lstm_args(q.runs("b")) + " --set train.epochs=1 --threads 2 --set compute_threads.intra_op=1"
              " --set compute_threads.blas=2");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(testutil::read_file(testutil::only_run(q.runs("b"), "beta_lstm-") + "/log.txt"),
             Catch::Contains("compute threads: torch intra-op 1, OpenBLAS 2"));
}

TEST_CASE("a stateful (lookback 0) LSTM trains on whole prefixes and evaluates", "[train_cli]") {
  Quick q;
  const std::string runs = q.runs("runs");
  auto r = run_cli(q.lstm_args(runs) + " --set data.lookback=0 --set train.epochs=2 --set model.loss=cell");
  INFO(r.err);
  REQUIRE(r.status == 0);
  REQUIRE(run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set train.epochs=1").status == 0);
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + runs + " --set eval.bootstrap=200 --set eval.plots=false");
  INFO(r.err);
  CHECK(r.status == 0);
}

TEST_CASE("data.mirror trains the LSTM on twice the windows, the mirror images added", "[train_cli]") {
  Quick q;
  // the rows column of metrics.csv: the training windows of epoch 1
  auto rows = [&](const std::string& runs) {
    const std::string csv = testutil::read_file(testutil::only_run(runs, "beta_lstm-") + "/metrics.csv");
    const auto line = csv.substr(csv.find('\n') + 1);
    return std::stoll(line.substr(line.rfind(',') + 1));
  };
  const std::string plain = q.runs("plain"), mirrored = q.runs("mirrored");
  auto r = run_cli(q.plain_lstm_args(plain) + " --set train.epochs=1");
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli(q.lstm_args(mirrored) + " --set train.epochs=1 --set data.mirror=true");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(testutil::read_file(testutil::only_run(mirrored, "beta_lstm-") + "/log.txt"),
             Catch::Contains("(+ their mirror images)"));
  CHECK(rows(mirrored) == 2 * rows(plain));
  CHECK(rows(plain) > 0);
  // the blended model and eval read a mirrored LSTM run like any other
  REQUIRE(run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + mirrored + " --set train.epochs=1").status == 0);
  r = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + mirrored + " --set eval.bootstrap=200 --set eval.plots=false");
  INFO(r.err);
  CHECK(r.status == 0);
  // a value that is not a boolean is refused, naming the key
  r = run_cli(q.lstm_args(q.runs("bad")) + " --set data.mirror=sometimes");
  CHECK(r.status != 0);
  CHECK_THAT(r.err, Catch::Contains("data.mirror"));
}

TEST_CASE("a run killed mid-epoch, before or after a checkpoint rename resumes to the same weights", "[train_cli]") {
  Quick q;
  REQUIRE(run_cli(q.plain_lstm_args(q.runs("ref"))).status == 0);
  const auto reference = weights(testutil::only_run(q.runs("ref"), "beta_lstm-") + "/last.pt");
  for (const char* kill : {"step:100", "before_rename:4", "after_rename:4"}) {
    INFO(kill);
    const std::string runs = q.runs(std::string("kill_") + std::string(kill).substr(0, 4) + std::to_string(std::strlen(kill)));
    const auto killed = run_cli(q.plain_lstm_args(runs), TELEINTENT_SOURCE_DIR, std::string("TELEINTENT_TEST_KILL=") + kill);
    CHECK(killed.status == 128 + 9);  // SIGKILL
    const std::string dir = testutil::only_run(runs, "beta_lstm-");
    const bool damage = std::string(kill) == "step:100";
    // the log holds every line up to the kill, and the resume appends to it
    const auto log_before = testutil::read_file(dir + "/log.txt");
    CHECK_THAT(log_before, Catch::Contains("epoch    1 step"));
    if (damage) testutil::write_file(dir + "/metrics.csv", "epoch,step,train_loss,val_loss,lr,seconds,improved\ngarbage\n");
    const auto resumed = run_cli("train -q --resume " + dir);
    INFO(resumed.err);
    REQUIRE(resumed.status == 0);
    CHECK(identical(weights(dir + "/last.pt"), reference));
    CHECK(!fs::exists(dir + "/.last.pt.tmp"));
    const auto log_after = testutil::read_file(dir + "/log.txt");
    CHECK(log_after.compare(0, log_before.size(), log_before) == 0);
    CHECK_THAT(log_after, Catch::Contains("resumed from"));
    if (damage) {  // kept and named, not replaced in silence
      CHECK_THAT(resumed.err, Catch::Contains(dir + "/metrics.csv: line 2 is not a row of epoch metrics") &&
                                  Catch::Contains("kept as metrics.csv.damaged"));
      CHECK_THAT(testutil::read_file(dir + "/metrics.csv.damaged"), Catch::Contains("garbage"));
    } else {  // an intact one is read without a word, also after a kill right after the checkpoint's rename
      CHECK_THAT(resumed.err, !Catch::Contains("metrics.csv"));
      const auto m = testutil::read_file(dir + "/metrics.csv");
      CHECK(std::count(m.begin(), m.end(), '\n') == 1 + 3);  // header and every epoch
    }
  }
}

namespace {
// Every record of `in` into `out`, nested archives (model, optimiser) included.
void copy_archive(torch::serialize::InputArchive& in, torch::serialize::OutputArchive& out,
                  const std::set<std::string>& skip = {}) {
  for (const auto& key : in.keys()) {
    if (skip.count(key)) continue;
    c10::IValue v;
    in.read(key, v);
    if (!v.isObject()) {
      out.write(key, v);
      continue;
    }
    torch::serialize::InputArchive nested;
    torch::serialize::OutputArchive copy;
    in.read(key, nested);
    copy_archive(nested, copy);
    out.write(key, copy);
  }
}

// The model tensors of a checkpoint, by name.
std::map<std::string, torch::Tensor> model_tensors(const std::string& checkpoint) {
  torch::serialize::InputArchive ar, model;
  ar.load_from(checkpoint);
  ar.read("model", model);
  std::map<std::string, torch::Tensor> w;
  for (const auto& key : model.keys()) {
    torch::Tensor t;
    if (model.try_read(key, t)) w[key] = t;
  }
  return w;
}

// Makes a stopped run look as saved by an earlier version: its config.yaml
// becomes `yaml`, and so does every checkpoint's stored config (and hash).
void rewrite_run_config(const std::string& dir, const std::string& yaml) {
  testutil::write_file(dir + "/config.yaml", yaml);
  int rewritten = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".pt") continue;
    torch::serialize::InputArchive in;
    in.load_from(e.path().string());
    teleintent::runs::save_checkpoint(e.path().string(), [&](torch::serialize::OutputArchive& out) {
      copy_archive(in, out, {"config", "config_hash", "checksum"});
      out.write("config", c10::IValue(yaml));
      out.write("config_hash", c10::IValue(teleintent::runs::config_hash(yaml)));
    });
    ++rewritten;
  }
  REQUIRE(rewritten >= 1);
}

// `dir` resumes, keeps its config.yaml word for word and ends at the weights of `reference`.
void check_resumes_to(const std::string& dir, const std::string& yaml,
                      const std::map<std::string, torch::Tensor>& reference) {
  const auto resumed = run_cli("train -q --resume " + dir);
  INFO(resumed.err);
  REQUIRE(resumed.status == 0);
  CHECK_THAT(testutil::read_file(dir + "/log.txt"), Catch::Contains("resumed from"));
  CHECK(testutil::read_file(dir + "/config.yaml") == yaml);  // kept word for word
  const auto w = model_tensors(dir + "/last.pt");
  REQUIRE(w.size() == reference.size());
  for (const auto& [key, t] : reference) {
    INFO(key);
    REQUIRE(w.count(key));
    CHECK(torch::equal(w.at(key), t));
  }
}
}  // namespace

TEST_CASE("a blended run saved before model.combine (model.residual: true) resumes to the same weights", "[train_cli]") {
  Quick q;
  REQUIRE(run_cli(q.lstm_args(q.runs("r"))).status == 0);
  const std::string blend = "train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + q.runs("r") +
                            " --set model.combine=residual --set train.epochs=3 --set train.batch_size=256";
  REQUIRE(run_cli(blend + " --set name=ref").status == 0);
  const auto reference = model_tensors(testutil::only_run(q.runs("r"), "ref-") + "/last.pt");
  const auto killed = run_cli(blend + " --set name=old", TELEINTENT_SOURCE_DIR, "TELEINTENT_TEST_KILL=after_rename:2");
  REQUIRE(killed.status == 128 + 9);
  const std::string dir = testutil::only_run(q.runs("r"), "old-");
  // written as before model.combine: config.yaml and every checkpoint's stored config say residual: true
  std::string yaml = testutil::read_file(dir + "/config.yaml");
  const auto at = yaml.find("  combine: residual");
  REQUIRE(at != std::string::npos);
  yaml.replace(at, yaml.find('\n', at) - at, "  residual: true");
  rewrite_run_config(dir, yaml);
  check_resumes_to(dir, yaml, reference);
  // and it loads as the residual blender it is
  CHECK(run_cli("predict --run " + dir + " --input " + q.data).status == 0);
}

TEST_CASE("an LSTM run saved before keys were added resumes to the same weights, its config.yaml kept", "[train_cli]") {
  Quick q;
  // as trained before the keys existed: without mirror images (the shipped config has them)
  REQUIRE(run_cli(q.plain_lstm_args(q.runs("ref"))).status == 0);
  const auto reference = model_tensors(testutil::only_run(q.runs("ref"), "beta_lstm-") + "/last.pt");
  const auto killed =
      run_cli(q.plain_lstm_args(q.runs("old")), TELEINTENT_SOURCE_DIR, "TELEINTENT_TEST_KILL=after_rename:2");
  REQUIRE(killed.status == 128 + 9);
  const std::string dir = testutil::only_run(q.runs("old"), "beta_lstm-");
  // written as before model.input_noise and data.mirror existed: neither line in config.yaml nor in the checkpoints
  std::string yaml = testutil::read_file(dir + "/config.yaml");
  for (const char* key : {"  input_noise: ", "  mirror: "}) {
    const auto at = yaml.find(key);
    REQUIRE(at != std::string::npos);
    yaml.erase(at, yaml.find('\n', at) + 1 - at);
  }
  rewrite_run_config(dir, yaml);
  // before: refused as "a checkpoint of another run", the re-resolved config had the new keys
  check_resumes_to(dir, yaml, reference);
  // and a blended model trains on it
  CHECK(run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + q.runs("old") + " --set train.epochs=1")
            .status == 0);
}

TEST_CASE("a run stopped before its last epoch is named with a warning where it is used; resumed, it is not", "[train_cli]") {
  Quick q;
  const auto killed = run_cli(q.lstm_args(q.runs("r")), TELEINTENT_SOURCE_DIR, "TELEINTENT_TEST_KILL=after_rename:2");
  REQUIRE(killed.status == 128 + 9);
  const std::string lstm = testutil::only_run(q.runs("r"), "beta_lstm-");
  const std::string blend = "train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + q.runs("r") +
                            " --set train.epochs=1 --set train.batch_size=256";
  // blend.lstm_run: latest finds it (it has a best.pt), and says what it is
  auto r = run_cli(blend);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains(lstm + ": its training stopped at epoch 1 of 3, before early stopping (interrupted?)") &&
                        Catch::Contains("`teleintent train --resume " + lstm + "` continues it"));
  // once, however many times the run is loaded
  CHECK(r.err.find("its training stopped") == r.err.rfind("its training stopped"));
  // and in the blended run's log, though it was said before that run's folder existed
  const std::string blended = testutil::only_run(q.runs("r"), "blended_mlp-");
  const auto log = testutil::read_file(blended + "/log.txt");
  CHECK_THAT(log, Catch::Contains("[warning] " + lstm + ": its training stopped at epoch 1 of 3") &&
                      Catch::Contains("run folder " + blended));
  CHECK(log.find("its training stopped") < log.find("run folder " + blended));
  {  // a folder that another process trains in (here: this one holds its lock) is refused, untouched
    const int fd = ::open((lstm + "/config.yaml").c_str(), O_RDONLY);
    REQUIRE(fd >= 0);
    REQUIRE(::flock(fd, LOCK_EX | LOCK_NB) == 0);
    const auto command_before = testutil::read_file(lstm + "/command.txt");
    const auto busy = run_cli("train -q --resume " + lstm);
    ::close(fd);
    CHECK(busy.status != 0);
    CHECK_THAT(busy.err, Catch::Contains(lstm + ": another teleintent process is training in this run folder"));
    CHECK(testutil::read_file(lstm + "/command.txt") == command_before);
  }
  // the resume itself is not warned about, and afterwards nothing is
  r = run_cli("train -q --resume " + lstm);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, !Catch::Contains("its training stopped"));
  r = run_cli(blend);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, !Catch::Contains("its training stopped"));
  // a run ended by early stopping is finished too
  r = run_cli(q.lstm_args(q.runs("early")) + " --set train.epochs=50 --set train.patience=1 --set train.lr=1");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("early stop"));
  r = run_cli(blend + " --set runs_dir=" + q.runs("early"));
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, !Catch::Contains("its training stopped"));
}

TEST_CASE("a NaN loss stops the run naming epoch and step and keeps the last good checkpoint", "[train_cli]") {
  Quick q;
  const std::string runs = q.runs("nan");
  const auto r = run_cli(q.plain_lstm_args(runs), TELEINTENT_SOURCE_DIR, "TELEINTENT_TEST_NAN_STEP=100");
  CHECK(r.status == 6);
  CHECK_THAT(r.err, Catch::Contains("non-finite loss") && Catch::Contains("epoch 2, step 100") &&
                        Catch::Contains("last.pt (epoch 1)"));
  const std::string dir = testutil::only_run(runs, "beta_lstm-");
  CHECK(fs::exists(dir + "/last.pt"));
  CHECK(weights(dir + "/last.pt").size() == 10);
}

TEST_CASE("bad training configs and arguments fail with one line", "[train_cli]") {
  Quick q;
  const std::string nowhere = " --set runs_dir=" + q.runs("nowhere");
  auto r = run_cli("train --set model.kind=transformer --set data.file=" + q.data + nowhere);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'model.kind'"));
  r = run_cli("train --config configs/models/beta_lstm.yaml --set model.loss=mse" + nowhere);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'model.loss': expected one of param|nll|cell, got 'mse'"));
  r = run_cli("train --config configs/models/beta_lstm.yaml --set data.file=/nonexistent.h5 --set runs_dir=" + q.runs("x"));
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains("/nonexistent.h5: no such file"));
  r = run_cli("train --resume " + q.t.path.string() + " --set train.epochs=3");
  CHECK(r.status == 2);
  r = run_cli("eval --config configs/eval/pick_place.yaml --set eval.lstm_run=/nonexistent/run" + nowhere);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("no such run folder"));
  r = run_cli("train --config configs/models/blended_mlp.yaml --set runs_dir=" + q.runs("empty"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("beta_lstm-*"));
  // a grasp file is refused by the Beta-LSTM
  r = run_cli("train --config configs/models/beta_lstm.yaml --set data.file=" + testutil::fixture("h5/good/grasp_small.h5") +
              " --set runs_dir=" + q.runs("g"));
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains("needs pick_place"));
  // values that each pass their own range but not together, and names that would leave runs_dir
  const std::string lstm = "train --config configs/models/beta_lstm.yaml --set data.file=" + q.data + nowhere;
  r = run_cli(lstm + " --set train.lr=1e-4 --set train.min_lr=1e-3");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'train.min_lr'") && Catch::Contains("at most train.lr"));
  r = run_cli(lstm + " --set 'data.features=[grab, grab]'");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'data.features'") && Catch::Contains("'grab' twice"));
  for (const char* bad : {"../../x", "a/b", "..", "'\"\"'"}) {  // the last: the empty string
    r = run_cli(lstm + " --set name=" + bad);
    INFO(bad);
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains("config key 'name'") && Catch::Contains("no path"));
  }
  // --run-dir into a folder of the user's that is not a run: refused, the user's file kept
  const std::string mine = q.runs("mine");
  fs::create_directories(mine);
  testutil::write_file(mine + "/metrics.csv", "my numbers\n");
  r = run_cli(lstm + " --run-dir " + mine);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--run-dir " + mine + ": expected a new or empty folder"));
  CHECK(testutil::read_file(mine + "/metrics.csv") == "my numbers\n");
  r = run_cli(lstm + " --run-dir " + mine + "/metrics.csv");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--run-dir " + mine + "/metrics.csv: expected a new or empty folder, not a file"));
  // a failed run into a new nested --run-dir leaves none of the folders it made, and keeps the user's
  // (a NaN at the first step: after the folder is made, before any checkpoint)
  r = run_cli(q.lstm_args(q.runs("nested")) + " --run-dir " + mine + "/q1/q2/run", TELEINTENT_SOURCE_DIR,
              "TELEINTENT_TEST_NAN_STEP=1");
  CHECK(r.status == 6);
  CHECK(!fs::exists(mine + "/q1"));
  CHECK(testutil::read_file(mine + "/metrics.csv") == "my numbers\n");
  // none of the failures above left a run folder
  for (const char* d : {"nowhere", "x", "empty", "g"}) CHECK((!fs::exists(q.runs(d)) || fs::is_empty(q.runs(d))));
}

TEST_CASE("a checkpoint copied from another run is refused by resume, eval and predict; an edited one too", "[train_cli]") {
  Quick q;
  REQUIRE(run_cli(q.lstm_args(q.runs("a"))).status == 0);
  REQUIRE(run_cli(q.lstm_args(q.runs("b")) + " --set train.lr=0.002").status == 0);  // same architecture, other config
  const std::string a = testutil::only_run(q.runs("a"), "beta_lstm-");
  const std::string b = testutil::only_run(q.runs("b"), "beta_lstm-");
  REQUIRE(run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + q.runs("b") +
                  " --set train.epochs=1 --set train.batch_size=256").status == 0);
  const std::string blend = testutil::only_run(q.runs("b"), "blended_mlp-");
  const std::string eval = "eval --config configs/eval/pick_place.yaml --set eval.bootstrap=100 --set eval.plots=false"
                           " --set runs_dir=" + q.runs("b") + " --set eval.lstm_run=" + b;
  auto r = run_cli(eval);
  INFO(r.err);
  REQUIRE(r.status == 0);
  // a sound run of another kind is a wrong folder in the config (exit 2), not a corrupt checkpoint
  const auto wrong = run_cli(eval + " --set eval.lstm_run=" + blend);
  CHECK(wrong.status == 2);
  CHECK_THAT(wrong.err, Catch::Contains(blend + ": a 'blended_mlp' run (its checkpoint's model), expected a"));
  {  // the LSTM folder the blend was trained on, replaced whole by another LSTM run (config and all):
     // the blender would read another model's outputs; refused wherever the blend is loaded
    const std::string kept = q.t / "b_kept";
    fs::rename(b, kept);
    fs::copy(a, b, fs::copy_options::recursive);
    for (const std::string& cmd : {"predict --run " + blend + " --input " + q.data, eval}) {
      INFO(cmd);
      const auto replaced = run_cli(cmd);
      CHECK(replaced.status == 3);
      CHECK_THAT(replaced.err, Catch::Contains(blend + ": trained on the LSTM checkpoint with payload checksum ") &&
                                   Catch::Contains(b + "/best.pt holds ") && Catch::Contains("replaced or retrained since"));
    }
    // and a resume of the blend, which would mix two LSTMs' outputs
    const auto mixed = run_cli("train -q --resume " + blend);
    CHECK(mixed.status == 2);
    CHECK_THAT(mixed.err, Catch::Contains("--resume " + blend + ": trained so far on the LSTM checkpoint with payload "
                                          "checksum ") && Catch::Contains("resuming would mix two LSTMs' outputs"));
    fs::remove_all(b);
    fs::rename(kept, b);
    CHECK(run_cli("predict --run " + blend + " --input " + q.data).status == 0);
    // the blend was trained with blend.lstm_run: latest; its config.yaml names the folder that resolved to,
    // so a newer LSTM run does not change what a resume continues on
    const std::string saved = testutil::read_file(blend + "/config.yaml");
    CHECK_THAT(saved, Catch::Contains("lstm_run: \"" + fs::absolute(b).lexically_normal().string() + "\""));
    REQUIRE(run_cli(q.lstm_args(q.runs("b")) + " --set train.lr=0.003").status == 0);
    const auto resumed = run_cli("train -q --resume " + blend);
    INFO(resumed.err);
    CHECK(resumed.status == 0);
    CHECK(testutil::read_file(blend + "/config.yaml") == saved);
  }
  for (const char* f : {"last.pt", "best.pt"}) {
    fs::copy_file(a + "/" + f, b + "/" + f, fs::copy_options::overwrite_existing);
    fs::remove(b + "/" + std::string(f).replace(std::string(f).find(".pt"), 3, ".prev.pt"));
  }
  {  // a run whose last checkpoint is gone is not trained again over its best.pt
    const std::string c = q.t / "no_last";
    fs::copy(a, c, fs::copy_options::recursive);
    fs::remove(c + "/last.pt");
    fs::remove(c + "/last.prev.pt");
    const auto best = testutil::read_file(c + "/best.pt");
    r = run_cli("train -q --resume " + c);
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains("holds best.pt or scores.json but no last.pt"));
    CHECK(testutil::read_file(c + "/best.pt") == best);
  }
  r = run_cli("train -q --resume " + b);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains(b + "/last.pt: a checkpoint of another run") && Catch::Contains("config hash"));
  r = run_cli(eval);
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains(b + "/best.pt: written by another config") &&
                        Catch::Contains("a checkpoint copied from another run"));
  // the blended run's own checkpoint, one weight edited and the archive rewritten with the old checksum
  {
    torch::serialize::InputArchive in;
    in.load_from(blend + "/best.pt");
    torch::serialize::OutputArchive out;
    for (const auto& key : in.keys()) {
      c10::IValue v;
      in.read(key, v);
      if (key != "model" && key != "optimizer" && key != "task") out.write(key, v);
    }
    torch::serialize::InputArchive model, optim, task;
    in.read("model", model);
    in.read("optimizer", optim);
    in.read("task", task);
    torch::serialize::OutputArchive model2, optim2, task2;
    for (const auto& key : model.keys()) {
      torch::Tensor t;
      if (!model.try_read(key, t)) continue;
      model2.write(key, key.find("weight") != std::string::npos ? t + 1e-3 : t);
    }
    for (auto* p : {&optim, &task}) {
      auto& dst = p == &optim ? optim2 : task2;
      for (const auto& key : p->keys()) {
        c10::IValue v;
        p->read(key, v);
        if (!v.isObject()) dst.write(key, v);
      }
    }
    out.write("model", model2);
    out.write("optimizer", optim2);
    out.write("task", task2);
    out.save_to(blend + "/best.pt");
    fs::remove(blend + "/best.prev.pt");
  }
  r = run_cli("predict --run " + blend + " --input " + q.data);
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains(blend + "/best.pt") && Catch::Contains("payload checksum") &&
                        Catch::Contains("a damaged or edited checkpoint"));
}

TEST_CASE("k-fold out-of-fold LSTM outputs feed the blended model", "[train_cli]") {
  Quick q;
  const std::string runs = q.runs("runs");
  auto r = run_cli(q.lstm_args(runs) + " --set data.blend_folds=2 --set train.epochs=1");
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string lstm = testutil::only_run(runs, "beta_lstm-");
  CHECK(fs::exists(lstm + "/oof_beta.pt"));
  CHECK(fs::exists(lstm + "/folds/fold_0/best.pt"));
  CHECK(fs::exists(lstm + "/folds/fold_1/best.pt"));
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set train.epochs=1");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains("using out-of-fold LSTM outputs"));
}

TEST_CASE("the autoencoder trains on a small grasp file through the CLI", "[train_cli]") {
  TempDir t;
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set run_folder=false --out " + (t / "g.h5")).status == 0);
  const auto r = run_cli("train -q --config configs/models/autoencoder.yaml --set data.file=" + (t / "g.h5") +
                         " --set runs_dir=" + (t / "runs") + " --set train.epochs=1 --set train.batch_size=16"
                         " --set data.stride=14 --set model.c1=4 --set model.c2=4 --set model.c3=8 --set model.c4=8"
                         " --set model.feature=16 --set model.hidden=8");
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string dir = testutil::only_run(t / "runs", "autoencoder-");
  CHECK(fs::exists(dir + "/best.pt"));
  CHECK_THAT(testutil::read_file(dir + "/metrics.csv"), Catch::Contains("\n1,"));
  // the LSTM-MDN trains on the frozen encoder of that run
  const auto m = run_cli("train -q --config configs/models/lstm_mdn.yaml --set model.encoder=true --set runs_dir=" + (t / "runs") +
                         " --set train.epochs=2 --set model.hand_hidden=8 --set model.dense=16");
  INFO(m.err);
  REQUIRE(m.status == 0);
  const std::string mdn = testutil::only_run(t / "runs", "lstm_mdn-");
  CHECK(fs::exists(mdn + "/best.pt"));
  CHECK_THAT(m.err + testutil::read_file(mdn + "/log.txt"), Catch::Contains("frozen encoder"));
  {  // the autoencoder folder replaced whole by another autoencoder run: the frozen encoder is not its encoder
    const std::string ae_args = "train -q --config configs/models/autoencoder.yaml --set data.file=" + (t / "g.h5") +
                                " --set train.epochs=1 --set train.batch_size=16 --set data.stride=14 --set model.c1=4"
                                " --set model.c2=4 --set model.c3=8 --set model.c4=8 --set model.feature=16 --set model.hidden=8";
    REQUIRE(run_cli(ae_args + " --set runs_dir=" + (t / "other") + " --seed 2").status == 0);
    const std::string other = testutil::only_run(t / "other", "autoencoder-");
    const std::string predict = "predict --run " + mdn + " --input " + (t / "g.h5");
    fs::rename(dir, t / "ae_kept");
    fs::copy(other, dir, fs::copy_options::recursive);
    auto p = run_cli(predict);
    CHECK(p.status == 3);
    CHECK_THAT(p.err, Catch::Contains(mdn + ": trained on the autoencoder checkpoint with payload checksum ") &&
                          Catch::Contains(dir + "/best.pt holds ") && Catch::Contains("replaced or retrained since"));
    fs::remove_all(dir);  // gone: named as such (was 'no loadable checkpoint (corrupt: ...)', exit 4)
    p = run_cli(predict);
    CHECK(p.status == 3);
    CHECK_THAT(p.err, Catch::Contains(mdn + ": its autoencoder run " + dir + " is gone"));
    // a resume while the encoder run is another model would mix two encoders in one run: refused when
    // the run is loaded
    fs::copy(other, dir, fs::copy_options::recursive);
    p = run_cli("train -q --resume " + mdn);
    CHECK(p.status == 3);
    CHECK_THAT(p.err, Catch::Contains(mdn + ": trained on the autoencoder checkpoint with payload checksum ") &&
                          Catch::Contains("replaced or retrained since"));
    fs::remove_all(dir);
    fs::rename(t / "ae_kept", dir);
    p = run_cli(predict);
    INFO(p.err);
    CHECK(p.status == 0);
    // the run saved the folder 'latest' resolved to: a newer autoencoder run does not change what a resume continues on
    CHECK_THAT(testutil::read_file(mdn + "/config.yaml"),
               Catch::Contains("autoencoder_run: \"" + fs::absolute(dir).lexically_normal().string() + "\""));
    REQUIRE(run_cli(ae_args + " --set runs_dir=" + (t / "runs") + " --seed 3").status == 0);
    p = run_cli("train -q --resume " + mdn);
    INFO(p.err);
    CHECK(p.status == 0);
  }
  // a pick_place file is refused
  const auto bad = run_cli("train --config configs/models/autoencoder.yaml --set data.file=" +
                           testutil::fixture("h5/good/pp_vlen_float32.h5") + " --set runs_dir=" + (t / "x"));
  CHECK(bad.status == 3);
  CHECK_THAT(bad.err, Catch::Contains("needs grasp"));
}
