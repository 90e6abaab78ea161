// Point-of-grasp pipeline end to end through the CLI (simulate -> train
// autoencoder -> train LSTM-MDN -> eval) on a small configuration, and the
// grasp evaluation's tables, figures and error paths.
#include <catch2/catch.hpp>

#include "teleintent/core/json.h"
#include "teleintent/data/h5_store.h"

#include <cmath>
#include <sstream>

#include <regex>

#include "test_util.h"

using testutil::run_cli;
using testutil::TempDir;
namespace fs = std::filesystem;

namespace {
double json_number(const std::string& js, const std::string& key) {
  std::smatch m;
  const std::regex re("\"" + key + "\": (-?[0-9.eE+-]+)");
  REQUIRE(std::regex_search(js, m, re));
  return std::stod(m[1]);
}
}  // namespace

TEST_CASE("simulate, train both grasp models and evaluate them through the CLI", "[grasp_eval]") {
  TempDir t;
  const std::string runs = " --set runs_dir=" + (t / "runs");
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=4 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set run_folder=false --out " + (t / "g.h5")).status == 0);
  auto r = run_cli("train -q --config configs/models/autoencoder.yaml --set data.file=" + (t / "g.h5") + runs +
                   " --set train.epochs=2 --set train.batch_size=16 --set data.stride=7 --set model.c1=4 --set model.c2=8"
                   " --set model.c3=8 --set model.c4=8 --set model.feature=16 --set model.hidden=8");
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string ae = testutil::only_run(t / "runs", "autoencoder-");
  // a hand-only MDN (model.encoder: false) reads no encoder output: no features computed or cached,
  // neither in training nor in its evaluation (the mask method decodes the masks it needs itself)
  r = run_cli("train -q --config configs/models/lstm_mdn.yaml" + runs + " --set name=handonly --set train.epochs=1"
              " --set model.hand_hidden=8 --set model.dense=16 --set model.encoder=false --set model.mask_prior=false");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, !Catch::Contains("encoder features"));
  CHECK_FALSE(fs::exists(ae + "/feature_cache"));
  r = run_cli("eval --config configs/eval/grasp.yaml" + runs +
              " --set name=eval_handonly --set eval.mdn_run=latest:handonly --set eval.bootstrap=100 --set eval.plots=false");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, !Catch::Contains("encoder features"));
  CHECK_THAT(r.out, Catch::Contains("Network x encoder mask"));
  CHECK_FALSE(fs::exists(ae + "/feature_cache"));
  r = run_cli("train -q --config configs/models/lstm_mdn.yaml" + runs + " --set model.encoder=true --set train.epochs=3 --set model.hand_hidden=8"
              " --set model.dense=16 --set model.scene=latent --set model.mask_prior=false");  // the thesis's latent input
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains("computing encoder features"));
  // the features of the train and val splits are now cached beside the encoder
  REQUIRE(fs::is_directory(ae + "/feature_cache"));
  CHECK(std::distance(fs::directory_iterator(ae + "/feature_cache"), fs::directory_iterator{}) == 2);

  // frames of another size than the encoder's: one line naming the file, the episode and both sizes
  // (was a libtorch stack trace, exit 1), in evaluation and before a training's run folder
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set sim.camera.out=64 --set run_folder=false --out " + (t / "g64.h5")).status == 0);
  for (const char* cmd : {"eval --config configs/eval/grasp.yaml --set eval.plots=false --set eval.file=",
                          "train -q --config configs/models/lstm_mdn.yaml --set model.encoder=true --set name=small "
                          "--set data.file="}) {
    const auto small = run_cli(std::string(cmd) + (t / "g64.h5") + runs);
    INFO(cmd << small.err);
    CHECK(small.status == 3);
    CHECK_THAT(small.err, Catch::Contains((t / "g64.h5") + ": episode 'ep_000000': depth frames of 64x64, the autoencoder " + ae +
                                          " was trained on 100x100"));
    CHECK(std::count(small.err.begin(), small.err.end(), '\n') <= 3);
  }
  for (const auto& e : fs::directory_iterator(t / "runs")) {  // neither left a run folder
    CHECK(e.path().filename().string().rfind("small-", 0) != 0);
    CHECK(e.path().filename().string().rfind("eval_grasp-", 0) != 0);
  }
  r = run_cli("eval --config configs/eval/grasp.yaml" + runs + " --set eval.bootstrap=200");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err, Catch::Contains("from the cache"));  // train split reused for Table 4.5
  CHECK_THAT(r.out, Catch::Contains("Ray baseline"));
  CHECK_THAT(r.out, Catch::Contains("network - ray   all ") && Catch::Contains("the network's prediction: mixture mean)"));
  CHECK_THAT(r.out, Catch::Contains("palm cosine"));
  const std::string ev = testutil::only_run(t / "runs", "eval_grasp-");
  for (const char* f : {"REPORT.md", "results.json", "table_4_4_autoencoder.md", "table_4_5_lstm_mdn.csv",
                        "table_4_6_correct_rate.json", "table_palm_cosine.md", "fig_4_4_4_5_curves.csv",
                        "fig_4_3_reconstruction.png", "fig_4_4a_all_episode.png", "fig_4_4b_before_contact.png",
                        "fig_4_5_palm_cosine.png", "fig_4_6_mdn_example.png", "fig_4_7_density_sequence.png"}) {
    INFO(f);
    CHECK(fs::file_size(ev + "/" + f) > 100);
  }
  const std::string js = testutil::read_file(ev + "/results.json");
  CHECK(json_number(js, "episodes") == 8);  // 1 test scene x 4 objects x 2 grasp types
  for (const char* k : {"all", "before_contact"}) {
    const double v = json_number(js, k);
    CHECK(v >= 0.0);
    CHECK(v <= 1.0);
  }
  const double cosine = json_number(js, "palm_cosine");
  CHECK(cosine >= -1.0);
  CHECK(cosine <= 1.0);
  CHECK(json_number(js, "palm_angle_deg") == Approx(std::acos(cosine) * 180 / M_PI).margin(1e-3));
  const double current = json_number(js, "palm_cosine_current");
  CHECK(current >= -1.0);
  CHECK(current <= 1.0);
  CHECK_THAT(testutil::read_file(ev + "/table_palm_cosine.md"), Catch::Contains("| Current palm normal |"));
  // the paired difference over the same episodes is the difference of the two means
  const auto methods = js.substr(js.find("\"methods\""));
  const auto tail = js.substr(js.find("\"mean_minus_ray\""));
  const double mean_all = json_number(methods.substr(methods.find("mixture_mean")), "all");
  const double ray_all = json_number(methods.substr(methods.find("ray_baseline")), "all");
  CHECK(json_number(tail, "all") == Approx(mean_all - ray_all).margin(2e-6));
  // a network trained without the mask prior: its own prediction is the mixture mean
  CHECK_THAT(js, Catch::Contains("\"network\": \"mixture_mean\""));
  CHECK(json_number(js.substr(js.find("\"network_minus_ray\"")), "all") == Approx(mean_all - ray_all).margin(2e-6));
  // the encoder mask as a prior: a method of its own, paired against the mixture mean
  const double mask_all = json_number(methods.substr(methods.find("mask_posterior")), "all");
  CHECK(mask_all >= 0.0);
  CHECK(mask_all <= 1.0);
  CHECK(json_number(js.substr(js.find("\"mask_minus_mean\"")), "all") == Approx(mask_all - mean_all).margin(2e-6));
  // per-episode rates in episode order, for paired differences between two evaluations (scripts/paired_grasp.py)
  const auto doc = nlohmann::json::parse(js);
  REQUIRE(doc["episode_names"].size() == 8);
  CHECK(doc["bootstrap"]["resamples"].get<int>() == 200);
  for (const char* m : {"mixture_mean", "mask_posterior", "ray_baseline"}) {
    const auto& e = doc["methods"][m]["episode_all"];
    REQUIRE(e.size() == 8);
    double sum = 0;
    for (const auto& x : e) sum += x.get<double>();
    CHECK(sum / 8 == Approx(doc["methods"][m]["all"].get<double>()).margin(2e-6));
    CHECK(doc["methods"][m]["episode_before"].size() == 8);
  }
  CHECK_THAT(testutil::read_file(ev + "/table_paired_network_ray.md"), Catch::Contains("Network x encoder mask - network"));
  CHECK(fs::exists(ev + "/table_paired_network_ray.csv"));
  const std::string t46 = testutil::read_file(ev + "/table_4_6_correct_rate.csv");
  CHECK_THAT(t46, Catch::Contains("Network (mixture mean)"));
  CHECK_THAT(t46, Catch::Contains("Network (top component)"));
  CHECK_THAT(t46, Catch::Contains("Network x encoder mask"));
  CHECK_THAT(t46, Catch::Contains("58.1"));  // the thesis column
  // a network trained without the mask: no note that its mixture is not meant to be read alone
  CHECK_THAT(testutil::read_file(ev + "/table_4_6_correct_rate.md"), Catch::Contains("Network x encoder mask: the pixel") &&
                                                                          !Catch::Contains("model.mask_prior"));
  CHECK(t46.find("nan") == std::string::npos);
  CHECK_THAT(testutil::read_file(ev + "/table_4_5_lstm_mdn.md"), !Catch::Contains("model.mask_prior"));
  // an evaluation without plots or the mask method, named NAME: its run folder; a method's "all" rate in it
  const auto eval_without_mask = [&](const std::string& name, const std::string& extra) {
    const auto e = run_cli("eval --config configs/eval/grasp.yaml" + runs + " --set name=" + name +
                           " --set eval.bootstrap=200 --set eval.plots=false --set eval.mask_posterior=false" + extra);
    INFO(e.err);
    REQUIRE(e.status == 0);
    return testutil::only_run(t / "runs", name + "-");
  };
  const auto method_all = [&](const std::string& folder, const std::string& method) {
    const std::string text = testutil::read_file(folder + "/results.json");
    const auto m = text.substr(text.find("\"methods\""));
    return json_number(m.substr(m.find(method)), "all");
  };
  // without the mask method: the other methods' scores unchanged, no mask row, column or pair
  const std::string nm = eval_without_mask("nomask", "");
  const std::string js2 = testutil::read_file(nm + "/results.json");
  CHECK(method_all(nm, "mixture_mean") == mean_all);
  CHECK(method_all(nm, "ray_baseline") == ray_all);
  CHECK(js2.find("\"mask_posterior\"") == std::string::npos);
  CHECK_THAT(js2, Catch::Contains("\"mask_minus_mean\": null"));
  // scripts/paired_grasp.py pairs two evaluations of the same episodes: the same network twice differs by 0, and a
  // pair within one evaluation is its own paired row
  auto pg = testutil::run_program("/usr/bin/python3 scripts/paired_grasp.py '" + ev + "/results.json' mixture_mean '" + nm +
                                  "/results.json' mixture_mean");
  INFO(pg.err);
  REQUIRE(pg.status == 0);
  CHECK_THAT(pg.out, Catch::Contains("8 episodes") && Catch::Contains("all episode     +0.0 points [+0.0, +0.0]"));
  pg = testutil::run_program("/usr/bin/python3 scripts/paired_grasp.py '" + ev + "/results.json' mask_posterior '" + ev +
                             "/results.json' mixture_mean");
  REQUIRE(pg.status == 0);
  char want[64];
  std::snprintf(want, sizeof want, "all episode     %+.1f points", 100 * (mask_all - mean_all));
  CHECK_THAT(pg.out, Catch::Contains(want));
  pg = testutil::run_program("/usr/bin/python3 scripts/paired_grasp.py '" + ev + "/results.json' mixture_mean '" + nm +
                             "/results.json' mask_posterior");
  CHECK(pg.status == 1);
  CHECK_THAT(pg.err, Catch::Contains("no method 'mask_posterior'"));
  CHECK_THAT(testutil::read_file(nm + "/table_4_6_correct_rate.csv"), !Catch::Contains("encoder mask"));
  CHECK_THAT(testutil::read_file(nm + "/table_paired_network_ray.csv"), !Catch::Contains("encoder mask"));
  const std::string curves = testutil::read_file(nm + "/fig_4_4_4_5_curves.csv");
  CHECK_THAT(curves, Catch::Contains("ray_before"));
  CHECK_THAT(curves, !Catch::Contains("mask_"));
  // the curves bin steps by the clock (BRIEF §5), not by the sample index: the same episodes on a warped clock
  // (same start and end, sample i at sqrt(i / (T - 1)) of the span) the network scores the same and fills other bins
  {
    auto ds = teleintent::data::read_dataset(t / "g.h5", true);
    for (auto& e : ds.episodes) {
      const double t0 = e.time.front(), span = e.time.back() - t0;
      for (size_t i = 0; i < e.time.size(); ++i) e.time[i] = t0 + span * std::sqrt(double(i) / double(e.time.size() - 1));
    }
    teleintent::data::write_dataset(t / "warp.h5", ds);
  }
  const std::string wp = eval_without_mask("warp", " --set eval.file=" + (t / "warp.h5"));
  CHECK(method_all(wp, "mixture_mean") == mean_all);
  // the palm-cosine column (the network's alone: the ray baseline's speed gate reads the clock too) moves between bins
  const auto last_column = [](const std::string& csv) {
    std::string out;
    std::istringstream in(csv);
    for (std::string line; std::getline(in, line);) out += line.substr(line.rfind(',') + 1) + "\n";
    return out;
  };
  CHECK_THAT(last_column(curves), Catch::StartsWith("palm_cosine\n"));
  CHECK(last_column(testutil::read_file(wp + "/fig_4_4_4_5_curves.csv")) != last_column(curves));
  // a fixed example episode, and a wrong one
  r = run_cli("eval --config configs/eval/grasp.yaml" + runs + " --set eval.plots=false --set eval.split=val");
  CHECK(r.status == 0);
  r = run_cli("eval --config configs/eval/grasp.yaml" + runs + " --set eval.example_episode=nope");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("eval.example_episode"));
}

TEST_CASE("grasp eval rejects bad tasks, missing runs and pick_place files with one line", "[grasp_eval]") {
  TempDir t;
  auto r = run_cli("eval --config configs/eval/grasp.yaml --set runs_dir=" + (t / "none"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("lstm_mdn-*"));
  CHECK_FALSE(fs::exists(t / "none"));  // nothing written
  r = run_cli("eval --config configs/eval/grasp.yaml --set eval.task=grasp2");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("eval.task"));
  r = run_cli("eval --config configs/eval/grasp.yaml --set eval.mdn_run=" + (t / "missing"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("eval.mdn_run"));
  r = run_cli("eval --config configs/eval/grasp.yaml --set eval.bins=1");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("eval.bins"));
  r = run_cli("eval --config configs/eval/grasp.yaml --print-config");
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("mdn_run: \"latest\""));
}
