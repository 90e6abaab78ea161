// `teleintent reproduce`: a tiny profile through every stage, the report, its
// manifest and --check, resumption, the error paths, the stages' inputs and
// the scheduler that runs one-core stages side by side.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <csignal>
#include <map>
#include <regex>

#include "teleintent/sim/operator_style.h"
#include "teleintent/sweep/grasp_ablation.h"
#include "teleintent/sweep/reproduce.h"
#include "teleintent/sweep/stage_scheduler.h"
#include "test_util.h"

using testutil::run_cli;
using testutil::TempDir;
namespace fs = std::filesystem;

namespace {
// Every stage shrunk to seconds: 60 pick_place episodes, 3 grasp scenes, 1-2 epochs of tiny nets.
std::string tiny_profile(const std::string& out) {
  return "name: tiny\n"
         "description: test profile\n"
         "out: " + out + "\n"
         "threads: 2\n"
         "jobs: 2\n"
         "shortened: [\"everything\"]\n"
         "transfer_styles: [tremor]\n"
         "reference_lstm: " + out + "_reference.json\n"
         "stages:\n"
         "  simulate_pick_place: {set: {sim.episodes: 60, sim.splits.test_per_group: 2}}\n"
         "  simulate_grasp: {set: {sim.scenes: 3, sim.splits.test_scenes: 1, sim.splits.val_scenes: 1}}\n"
         "  train_beta_lstm: {set: {train.epochs: 2, model.hidden: 8, model.dense1: 8, model.dense2: 4}}\n"
         "  train_blended_mlp: {set: {train.epochs: 2}}\n"
         "  eval_target: {set: {eval.bootstrap: 200}}\n"
         "  train_autoencoder: {set: {train.epochs: 1, train.batch_size: 16, data.stride: 14, model.c1: 4, model.c2: 4,"
         " model.c3: 8, model.c4: 8, model.feature: 16, model.hidden: 8}}\n"
         "  train_lstm_mdn: {set: {train.epochs: 2, model.hand_hidden: 8, model.dense: 16}}\n"
         "  eval_grasp: {set: {eval.bootstrap: 200}}\n"
         "  sweep_feature_selection: {set: {set.train.epochs: 1, set.model.hidden: 8, set.model.dense1: 8, set.model.dense2: 4}}\n"
         "  simulate_zoo: {set: {sim.episodes: 60, sim.splits.test_per_group: 2}}\n"
         "  transfer_train_beta_lstm: {set: {train.patience: 3}}\n"
         "  assist: {set: {assist.episodes: 14, assist.arbitrations: [ramp]}}\n";
}
// The CLI's summary line of a stage (one line per stage: its name, padded, first).
std::string stage_line(const std::string& out, const std::string& stage) {
  const std::string text = "\n" + out;
  const auto p = text.find("\n" + stage + " ");
  REQUIRE(p != std::string::npos);
  return text.substr(p + 1, text.find('\n', p + 1) - p - 1);
}
}  // namespace

TEST_CASE("reproduce runs every stage into one checked report and resumes", "[reproduce]") {
  TempDir t;
  const std::string out = t / "rep";
  testutil::write_file(t / "tiny.yaml", tiny_profile(out));
  // what scripts/reference_beta_lstm.py writes, with made-up rates
  testutil::write_file(out + "_reference.json",
                       "{\"train_file\": \"a.h5\", \"score_file\": \"b.h5\", \"test\": {\"episodes\": 10, \"correct_rate\": 0.5},"
                       " \"per_style\": {\"tremor\": {\"episodes\": 7, \"correct_rate\": 0.25}}}\n");
  auto r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  for (const char* stage : {"simulate_pick_place", "train_autoencoder", "eval_grasp", "sweep_feature_selection"})
    CHECK_THAT(r.out, Catch::Contains(stage));
  const std::string md = testutil::read_file(out + "/REPORT.md");
  for (const char* s : {"## Stages", "## Claims of the thesis", "Table 4.1", "Table 4.3", "Table 4.6", "Peak RSS",
                        "figures/fig_4_6_mdn_example.png", "everything", "Machine:", "Correct rate per operator style",
                        "Transfer to an operator style never seen", "| tremor |", "transfer_eval_tremor",
                        "Beta-LSTM recipe ablation", "| no blender hold-out |", "| thesis 7 features |",
                        "Shipped Beta-LSTM against a plain PyTorch reference", "| default test split | 10 |",
                        "| zoo: tremor | 7 |", "Shipped configs, trained on the operator zoo", "| zoo (seed 4): tremor |",
                        "Shared autonomy in closed loop", "Assistance per operator style", "figures/fig_time_saved.png",
                        "| LSTM-MDN trained with the encoder mask as prior (shipped) |", "| LSTM-MDN, hand only x encoder mask |",
                        "| difference: trained with the mask prior - hand only |",
                        "| difference: trained with the mask prior - hand only x encoder mask |", "eval_lstm_mdn_hand_only-"})
    CHECK_THAT(md, Catch::Contains(s));
  // the hand-only ablation stage takes the profile's train_lstm_mdn settings
  CHECK_THAT(md, Catch::Contains("--set name=lstm_mdn_hand_only --set model.encoder=false --set model.mask_prior=false "
                                 "--set train.epochs=2"));
  CHECK_THAT(md, Catch::Contains("--set name=beta_lstm_shipped --set data.file=" + out + "/data/pick_place_zoo.h5"));
  CHECK_THAT(testutil::read_file(out + "/tables/table_reference_lstm.csv"), Catch::Contains(",25.0,"));
  // the profile's transfer_styles picks the transfer stages: only tremor's ran
  CHECK(fs::exists(out + "/stages/transfer_train_blended_mlp_tremor.json"));
  CHECK_FALSE(fs::exists(out + "/stages/transfer_eval_curved.json"));
  CHECK_THAT(md, Catch::Contains("sim.operator.styles=[default, cautious, fast, curved, delayed, drift]"));
  // a profile setting of every transfer stage of a kind (transfer_train_beta_lstm) reaches tremor's
  CHECK_THAT(md, Catch::Contains("--set name=beta_lstm_without_tremor") && Catch::Contains("train.patience=3"));
  // one-core stages ran on one thread, two at a time; a two-core stage ran alone
  CHECK_THAT(md, Catch::Contains("--config configs/models/beta_lstm.yaml --threads 1"));
  CHECK_THAT(md, Catch::Contains("--config configs/models/autoencoder.yaml --threads 2"));
  CHECK_THAT(md, Catch::Contains("stages (`--threads 1`) up to 2 side by side"));
  {
    struct Span {
      std::string stage;
      double start, end;
      bool two_core;
    };
    std::vector<Span> spans;
    const std::regex row(R"(\| (\w+) \| `([^`]*)` \| ([0-9.]+) \| ([0-9.]+) \|)");
    for (auto it = std::sregex_iterator(md.begin(), md.end(), row); it != std::sregex_iterator(); ++it) {
      const double start = std::stod((*it)[3]);
      const std::string cmd = (*it)[2];
      spans.push_back({(*it)[1], start, start + std::stod((*it)[4]), cmd.find("--threads 1") == std::string::npos});
    }
    REQUIRE(spans.size() == teleintent::sweep::profile_stages(teleintent::sweep::load_profile(t / "tiny.yaml", {})).size());
    // a two-core stage shares its time with none (0.2 s: the table's rounding of starts and walls)
    auto overlap = [](const Span& a, const Span& b) { return a.start < b.end - 0.2 && b.start < a.end - 0.2; };
    for (size_t i = 0; i < spans.size(); ++i)
      for (size_t j = i + 1; j < spans.size(); ++j)
        if (spans[i].two_core || spans[j].two_core) {
          INFO(spans[i].stage << " and " << spans[j].stage);
          CHECK_FALSE(overlap(spans[i], spans[j]));
        }
    // the two simulations that read nothing start together, before either is waited for
    auto span = [&](const std::string& name) {
      return *std::find_if(spans.begin(), spans.end(), [&](const Span& x) { return x.stage == name; });
    };
    CHECK(span("simulate_zoo").start < span("simulate_pick_place").end);
    CHECK(span("simulate_pick_place").start < span("simulate_zoo").end);
  }
  CHECK(fs::file_size(out + "/figures/fig_4_1a_correct_rate.png") > 1000);
  CHECK(fs::exists(out + "/tables/table_4_1_feature_selection.csv"));
  r = run_cli("reproduce --check " + out);
  INFO(r.err);
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("check passed"));

  // a second run skips every stage and rewrites the report, with the first run's span as its wall time
  const auto wall_line = [](const std::string& text) {
    const auto at = text.find("- Wall time of all stages: ");
    return at == std::string::npos ? std::string() : text.substr(at, text.find(" min from", at) - at);
  };
  REQUIRE(!wall_line(md).empty());
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("skipped (done before)"));
  CHECK(r.out.find(" done\n") == std::string::npos);
  CHECK(wall_line(testutil::read_file(out + "/REPORT.md")) == wall_line(md));

  // a stage without a record runs again, and so does every stage that reads its outputs (directly or
  // through another); the others, later in the list or not, stay skipped
  const auto run_folders = [&] {  // the report's evaluation run folders: target, zoo, grasp, mask prior
    const std::string md = testutil::read_file(out + "/REPORT.md");
    std::vector<std::string> v;
    const std::regex folder(R"(`[^`]*/runs/(eval_[a-z_]+-[0-9-]+)`)");
    const auto from = md.find("Evaluation run folders:");
    for (auto it = std::sregex_iterator(md.begin() + static_cast<long>(from), md.end(), folder); it != std::sregex_iterator();
         ++it)
      v.push_back((*it)[1]);
    return v;
  };
  const auto folders_before = run_folders();
  REQUIRE(folders_before.size() == 4);
  fs::remove(out + "/stages/train_lstm_mdn.json");
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  {
    const auto line = [&](const std::string& stage) { return stage_line(r.out, stage); };
    CHECK_THAT(line("train_lstm_mdn"), Catch::EndsWith("done"));
    CHECK_THAT(line("eval_grasp"), Catch::EndsWith("done"));
    for (const char* skipped : {"simulate_grasp", "train_autoencoder", "train_lstm_mdn_hand_only", "eval_grasp_hand_only",
                                "sweep_feature_selection", "simulate_zoo", "assist"}) {
      INFO(skipped);
      CHECK_THAT(line(skipped), Catch::Contains("skipped"));
    }
  }
  // the rewritten report names the new grasp evaluation, and the other evaluations as before
  const auto folders_after = run_folders();
  REQUIRE(folders_after.size() == 4);
  CHECK(folders_after[0] == folders_before[0]);
  CHECK(folders_after[1] == folders_before[1]);
  CHECK(folders_after[2] != folders_before[2]);
  CHECK(folders_after[3] == folders_before[3]);
  CHECK(fs::exists(out + "/stages/train_lstm_mdn.json"));
  r = run_cli("reproduce --check " + out);
  CHECK(r.status == 0);

  // a stage whose record stays but whose output is gone runs again, with what reads it: the records
  // name each stage's data file, sweep folder or run folder; here the LSTM-MDN's run folders go
  const auto record_outputs = [&](const std::string& stage) {
    std::vector<std::string> v;
    for (const auto& o : YAML::LoadFile(out + "/stages/" + stage + ".json")["outputs"]) v.push_back(o.as<std::string>());
    return v;
  };
  CHECK(record_outputs("simulate_zoo") == std::vector<std::string>{out + "/data/pick_place_zoo.h5"});
  CHECK(record_outputs("sweep_recipe") == std::vector<std::string>{out + "/sweeps/recipe"});
  {
    const auto mdn = record_outputs("train_lstm_mdn");
    REQUIRE(mdn.size() == 1);
    CHECK_THAT(mdn[0], Catch::StartsWith(out + "/runs/lstm_mdn-"));
    CHECK_THAT(record_outputs("assist")[0], Catch::StartsWith(out + "/runs/assist_zoo-"));
    for (const auto& e : fs::directory_iterator(out + "/runs"))
      if (e.path().filename().string().rfind("lstm_mdn-", 0) == 0 ||
          e.path().filename().string().rfind("eval_lstm_mdn_hand_only-", 0) == 0)
        fs::remove_all(e.path());
    // a record from before outputs were kept (no key): the stage's run name is looked for instead
    const std::string rec = out + "/stages/eval_grasp_hand_only.json";
    auto y = nlohmann::json::parse(testutil::read_file(rec));
    y.erase("outputs");
    testutil::write_file(rec, y.dump(2));
    // damaged records run their stage again: YAML's .nan is no JSON, and outputs outside the reproduction
    const std::string target = out + "/stages/eval_target.json", zoo = out + "/stages/eval_target_zoo.json";
    std::string text = testutil::read_file(target);
    const size_t at = text.find("\"seconds\": ") + 11;
    testutil::write_file(target, text.replace(at, text.find_first_of(",\n", at) - at, ".nan"));
    auto z = nlohmann::json::parse(testutil::read_file(zoo));
    z["outputs"] = {(t / "elsewhere")};
    fs::create_directories(t / "elsewhere/x");
    testutil::write_file(zoo, z.dump(2));
  }
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.err + r.out, Catch::Contains("stage train_lstm_mdn: its output is gone (" + out + "/runs/lstm_mdn-"));
  CHECK_THAT(r.err + r.out, Catch::Contains("stage eval_target: its record " + out + "/stages/eval_target.json is damaged "
                                            "(not a JSON object); run again"));
  CHECK_THAT(r.err + r.out, Catch::Contains("eval_target_zoo.json is damaged ('outputs' names a path outside " + out + ")"));
  CHECK_THAT(stage_line(r.out, "eval_target"), Catch::EndsWith("done"));
  CHECK_THAT(stage_line(r.out, "eval_target_zoo"), Catch::EndsWith("done"));
  {
    const auto line = [&](const std::string& stage) { return stage_line(r.out, stage); };
    CHECK_THAT(line("train_lstm_mdn"), Catch::EndsWith("done"));
    CHECK_THAT(line("eval_grasp"), Catch::EndsWith("done"));
    CHECK_THAT(line("eval_grasp_hand_only"), Catch::EndsWith("done"));
    for (const char* skipped : {"simulate_grasp", "train_autoencoder", "train_lstm_mdn_hand_only", "simulate_zoo", "assist"}) {
      INFO(skipped);
      CHECK_THAT(line(skipped), Catch::Contains("skipped"));
    }
  }
  CHECK(run_folders()[2] != folders_after[2]);
  CHECK(run_folders()[3] != folders_after[3]);
  CHECK(record_outputs("eval_grasp_hand_only").size() == 1);

  // --check fails on a NaN cell and on a missing file, naming them
  const std::string csv = out + "/tables/table_4_6_correct_rate.csv";
  std::string text = testutil::read_file(csv);
  const auto comma = text.find(',', text.find('\n') + 1);
  REQUIRE(comma != std::string::npos);
  testutil::write_file(csv, text.substr(0, comma + 1) + "nan" + text.substr(text.find(',', comma + 1)));
  fs::remove(out + "/figures/fig_4_3_reconstruction.png");
  r = run_cli("reproduce --check " + out);
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("table_4_6_correct_rate.csv: line 2, column 2: NaN cell"));
  CHECK_THAT(r.err, Catch::Contains("fig_4_3_reconstruction.png: missing"));
  r = run_cli("reproduce --check " + (t / "nowhere"));
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains("--check " + (t / "nowhere") + ": no such folder, expected a report folder"));
  fs::create_directories(t / "empty");  // a folder, but no report
  r = run_cli("reproduce --check " + (t / "empty"));
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("manifest.json: missing (not a reproduce report folder?)"));
  // a result file the report reads that does not parse: one line naming it (was a raw yaml-cpp message, exit 1)
  const std::string results = out + "/runs/" + run_folders()[0] + "/results.json";
  const std::string good_results = testutil::read_file(results);
  testutil::write_file(results, "{\"methods\": [unclosed\n");
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains(results + ": not a JSON result file"));
  // one that parses but lacks a key the report reads: one line naming file and key
  testutil::write_file(results, "{\"methods\": {}}\n");
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains("error: " + results + ": no 'episodes' (a result file of another version, or edited"));
  // one whose number is text: the report is written, and its own check fails naming the NaN cell
  auto full = nlohmann::json::parse(good_results);
  full["methods"]["lstm"]["correct_rate"] = "high";
  testutil::write_file(results, full.dump());
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains("error: " + out + "/") && Catch::Contains("NaN"));
  testutil::write_file(results, good_results);
  // an eval table the report copies, removed after its stage finished: one line naming it
  std::string newest_eval;
  for (const auto& e : fs::directory_iterator(out + "/runs"))
    if (e.path().filename().string().rfind("eval_pick_place-", 0) == 0) newest_eval = std::max(newest_eval, e.path().string());
  REQUIRE(!newest_eval.empty());
  fs::remove(newest_eval + "/table_4_3_correct_rate.md");
  r = run_cli("reproduce --config " + (t / "tiny.yaml"));
  CHECK(r.status == 3);
  CHECK_THAT(r.err, Catch::Contains(newest_eval + "/table_4_3_correct_rate.md: missing or not a file (a stage's output"));
}

TEST_CASE("--check refuses a manifest that is not one, entries that are not files and JSON beyond double", "[reproduce]") {
  TempDir t;
  testutil::write_file(t / "manifest.json", "\"garbage\"\n");
  CHECK(teleintent::sweep::check_report(t.path.string()) ==
        std::vector<std::string>{t / "manifest.json" + ": no 'files' list"});
  testutil::write_file(t / "manifest.json", "{\"files\": [\"a.json\", \"tables\", \"b.csv\"]}\n");
  testutil::write_file(t / "a.json", "{\"x\": 1e999}\n");
  fs::create_directories(t / "tables");
  testutil::write_file(t / "b.csv", "a,b\n1,2\n");
  const auto problems = teleintent::sweep::check_report(t.path.string());
  REQUIRE(problems.size() == 2);
  CHECK_THAT(problems[0], Catch::StartsWith(t / "a.json" + ": not valid JSON") && Catch::Contains("number overflow"));
  CHECK(problems[1] == t / "tables" + ": not a file");
  // a NaN inside a cell counts, not only a cell that is one; words that contain the letters do not
  testutil::write_file(t / "manifest.json", "{\"files\": [\"c.md\"]}\n");
  testutil::write_file(t / "c.md", "| claim | value |\n|---|---|\n| rate | nan vs 62.8 % |\n| finance | banana, info |\n");
  CHECK(teleintent::sweep::check_report(t.path.string()) == std::vector<std::string>{t / "c.md" + ": line 3, column 2: NaN cell"});
  // the manifest itself is strict JSON (YAML would take a YAML list), and its entries stay inside the folder
  testutil::write_file(t / "manifest.json", "files: [c.md]\n");
  const auto yaml = teleintent::sweep::check_report(t.path.string());
  REQUIRE(yaml.size() == 1);
  CHECK_THAT(yaml[0], Catch::StartsWith(t / "manifest.json" + ": not valid JSON: parse error at line 1") &&
                          !Catch::Contains("json.exception"));
  testutil::write_file(t / "manifest.json", "{\"files\": [\"../../etc/hostname\", \"/etc/hostname\", 3, \"a.json\"]}\n");
  const auto outside = teleintent::sweep::check_report(t.path.string());
  REQUIRE(outside.size() == 4);
  CHECK(outside[0] == t / "manifest.json" + ": entry \"../../etc/hostname\" is not a path inside " + t.path.string());
  CHECK(outside[1] == t / "manifest.json" + ": entry \"/etc/hostname\" is not a path inside " + t.path.string());
  CHECK(outside[2] == t / "manifest.json" + ": entry 3 is not a path inside " + t.path.string());
  CHECK_THAT(outside[3], Catch::StartsWith(t / "a.json" + ": not valid JSON: number overflow"));
}

TEST_CASE("reproduce reports bad profiles and a failing stage with one line", "[reproduce]") {
  TempDir t;
  // one bad profile each: exit 2 and what the one error line must say
  const std::vector<std::pair<std::string, std::vector<std::string>>> bad_profiles = {
      {"name: x\nepochs: 3\n", {"key 'epochs': unknown key"}},
      {"stages:\n  train_everything: {set: {a: 1}}\n", {"stages.train_everything': unknown stage"}},
      {"threads: zero\n", {"key 'threads': expected an integer"}},
      {"transfer_styles: [default, sleepy]\n", {"key 'transfer_styles': expected operator styles", "got 'sleepy'"}},
      {"side_by_side: sometimes\n", {"key 'side_by_side': expected true or false, got 'sometimes'"}},
      {"threads: 0x10\n", {"key 'threads': expected an integer in [1, 256], got '0x10'"}},
      {"shortened: [[a]]\n", {"key 'shortened': expected a list of sentences"}},
      {"transfer_styles: [fast, fast]\n", {"key 'transfer_styles': style 'fast' given twice"}},
      {"stages:\n  assist: {set: {runs_dir: /tmp/elsewhere}}\n", {"key 'stages.assist.set.runs_dir': set by reproduce"}},
      // a stage's settings are resolved with its command's config before the first stage runs
      {"stages:\n  eval_target: {set: {eval.bootstrap: 5}}\n",
       {"bad_profile.yaml: stage eval_target (configs/eval/pick_place.yaml with the profile's settings): ",
        "'eval.bootstrap'", "got '5'"}},
      {"stages:\n  eval_grasp: {set: {eval.bootstrap: 5}}\n", {"stage eval_grasp (configs/eval/grasp.yaml", "got '5'"}},
      {"stages:\n  transfer_train_beta_lstm: {set: {model.hiden: 8}}\n",
       {"stage transfer_train_beta_lstm_default (configs/models/beta_lstm.yaml", "model.hiden"}},
      {"stages:\n  sweep_recipe: {set: {set.train.epochs: 0}}\n", {"stage sweep_recipe (configs/sweeps/recipe.yaml", "train.epochs"}},
      {"stages:\n  simulate_grasp: {set: {sim.scene.num_objects: 99}}\n", {"stage simulate_grasp (configs/sim/grasp.yaml", "sim.scene.num_objects"}},
      {"stages:\n  assist: {set: {assist.episodes: 0}}\n", {"stage assist (configs/assist/zoo.yaml", "assist.episodes"}},
      {"transfer_styles: [tremor]\nstages:\n  transfer_train_beta_lstm_curved: {set: {train.epochs: 2}}\n",
       {"key 'stages.transfer_train_beta_lstm_curved': a stage that does not run: style 'curved' is not in transfer_styles"}},
  };
  testutil::CliResult r;
  for (const auto& [body, messages] : bad_profiles) {
    INFO(body);
    testutil::write_file(t / "bad_profile.yaml", body);
    r = run_cli("reproduce --config " + (t / "bad_profile.yaml"));
    CHECK(r.status == 2);
    for (const auto& m : messages) CHECK_THAT(r.err, Catch::Contains(m));
    CHECK(!fs::exists("experiments/reproduce/bad_profile"));  // nothing ran, nothing written
  }
  // --dry-run: the shipped profiles' settings resolve; every stage's command is listed; nothing is written
  for (const auto& [profile, count] : {std::pair<std::string, int>{"quick", 20}, {"paper", 48}}) {
    INFO(profile);
    r = run_cli("reproduce --profile " + profile + " --dry-run --out " + (t / "dry"));
    CHECK(r.status == 0);
    CHECK_THAT(r.out, Catch::Contains("settings ok     " + std::to_string(count) + " stages of configs/reproduce/" + profile +
                                      ".yaml into " + (t / "dry") + " (nothing ran)"));
    CHECK_THAT(r.out, Catch::Contains("\ntrain_beta_lstm          teleintent train --config configs/models/beta_lstm.yaml"));
    CHECK(!fs::exists(t / "dry"));
  }
  testutil::write_file(t / "bad_profile.yaml", "stages:\n  assist: {set: {assist.episodes: 0}}\n");
  r = run_cli("reproduce --dry-run --config " + (t / "bad_profile.yaml"));
  CHECK(r.status == 2);
  CHECK(r.out.empty());
  r = run_cli("reproduce --profile huge");
  CHECK(r.status != 0);
  // an out folder of "", "." or "/" would put stages/, runs/ and data/ (and --fresh's removals) in the
  // working folder or the root; a name that is a path would leave experiments/reproduce
  for (const char* bad : {"out: \"\"", "out: .", "out: /", "name: ../x", "name: \"\""}) {
    INFO(bad);
    testutil::write_file(t / "bad_out.yaml", std::string(bad) + "\n");
    r = run_cli("reproduce --fresh --config " + (t / "bad_out.yaml"));
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains("bad_out.yaml: key '" + std::string(bad).substr(0, 3)));
    CHECK_THAT(r.err, Catch::Contains("expected a"));
  }
  testutil::write_file(t / "a_file", "x");
  r = run_cli("reproduce --profile quick --out " + (t / "a_file"));
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains((t / "a_file") + ": cannot make the folder"));
  CHECK(testutil::read_file(t / "a_file") == "x");
  r = run_cli("reproduce --profile quick --dry-run --out " + (t / "a_file"));  // the dry run refuses it too
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains((t / "a_file") + ": cannot make the folder (a file is in the way: " + (t / "a_file") + ")"));
  r = run_cli("reproduce --profile quick --dry-run --out " + (t / "a_file/x"));
  CHECK(r.status == 4);
  CHECK_THAT(r.err, Catch::Contains((t / "a_file/x") + ": cannot make the folder (a file is in the way: " + (t / "a_file") + ")"));
  // a bad --set is named as typed, not blamed on the profile file
  r = run_cli("reproduce --profile quick --dry-run --set bogus=1");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("error: key 'bogus': unknown key") && !Catch::Contains("quick.yaml"));
  r = run_cli("reproduce --profile quick --dry-run --set stages.train_beta_lstm.set.train.epochs=-3");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("error: stage train_beta_lstm (configs/models/beta_lstm.yaml with --set "
                                    "stages.train_beta_lstm.set.train.epochs=-3): config key 'train.epochs'") &&
                        !Catch::Contains("quick.yaml"));
  // a --set of all transfer stages of a kind is named too (the paper profile sets that kind)
  r = run_cli("reproduce --profile paper --dry-run --set stages.transfer_train_beta_lstm.set.train.patience=-1");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("with --set stages.transfer_train_beta_lstm.set.train.patience=-1): config key "
                                    "'train.patience'") &&
                        !Catch::Contains("paper.yaml"));
  r = run_cli("reproduce --profile quick --out ./");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--out ./: expected a folder for the reproduction (not empty, '.' or '/')"));
  // a stage that fails stops the run, names itself and its log, and leaves no report; its data
  // file is blocked by a folder (a bad setting would be refused before any stage runs)
  const std::string out = t / "rep";
  fs::create_directories(out + "/data/pick_place.h5");
  testutil::write_file(t / "failing.yaml", "out: " + out + "\n");
  r = run_cli("reproduce --config " + (t / "failing.yaml"));
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("stage simulate_pick_place failed"));
  CHECK_THAT(r.err, Catch::Contains("pick_place.h5: exists and is not a regular file"));
  CHECK_THAT(r.err, Catch::Contains("logs/simulate_pick_place.log"));
  CHECK_FALSE(fs::exists(out + "/REPORT.md"));
  CHECK_FALSE(fs::exists(out + "/stages/simulate_pick_place.json"));
  // the one-core stage that started beside it (the zoo's simulation) is stopped and named, unless it
  // finished first (a loaded machine can delay the failing process that long); then its record stays
  if (fs::exists(out + "/stages/simulate_zoo.json"))
    CHECK(r.err.find("stopped beside it") == std::string::npos);
  else
    CHECK_THAT(r.err, Catch::Contains("; stopped beside it: simulate_zoo; rerun to resume"));
  // one stage at a time: nothing started beside it
  testutil::write_file(t / "failing_alone.yaml", "out: " + out + "\nside_by_side: false\n");
  r = run_cli("reproduce --config " + (t / "failing_alone.yaml"));
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("stage simulate_pick_place failed"));
  CHECK(r.err.find("stopped beside it") == std::string::npos);
}

TEST_CASE("every stage waits for the stages whose data files and runs it reads", "[reproduce]") {
  using teleintent::sweep::stages;
  const auto& all = stages();
  std::map<std::string, size_t> index, file_from, run_from;
  auto value = [](const std::string& kv) { return kv.substr(kv.find('=') + 1); };
  for (size_t i = 0; i < all.size(); ++i) {
    index[all[i].name] = i;
    bool named = false;
    for (const auto& kv : all[i].set) {
      if (kv.rfind("out={out}/data/", 0) == 0) file_from[value(kv)] = i;
      if (kv.rfind("name=", 0) == 0) run_from[value(kv)] = i, named = true;
    }
    if (all[i].command == "train" && !named) run_from[YAML::LoadFile(all[i].config)["name"].as<std::string>()] = i;
  }
  // what a base config reads by default: `latest` of the model its key names
  const std::map<std::string, std::string> latest_of{{"lstm_run", "beta_lstm"}, {"blended_run", "blended_mlp"},
                                                     {"autoencoder_run", "autoencoder"}, {"mdn_run", "lstm_mdn"}};
  for (size_t i = 0; i < all.size(); ++i) {
    const auto& st = all[i];
    INFO(st.name);
    // directly or through a stage it waits for
    std::vector<char> upstream(all.size(), 0);
    std::vector<size_t> todo{i};
    while (!todo.empty()) {
      const size_t j = todo.back();
      todo.pop_back();
      for (const auto& a : all[j].after)
        if (index.count(a) && !upstream[index[a]]) upstream[index[a]] = 1, todo.push_back(index[a]);
    }
    auto waits_for = [&](size_t k) { return upstream[k] != 0; };
    for (const auto& a : st.after) {
      REQUIRE(index.count(a) == 1);
      CHECK(index[a] < i);
    }
    std::vector<std::string> set_keys;
    for (const auto& kv : st.set) {
      set_keys.push_back(kv.substr(0, kv.find('=')));
      const std::string v = value(kv);
      if (kv.rfind("out=", 0) != 0 && v.rfind("{out}/data/", 0) == 0) {
        INFO(kv);
        REQUIRE(file_from.count(v) == 1);
        CHECK(waits_for(file_from[v]));
      }
      if (v.rfind("latest:", 0) == 0) {
        INFO(kv);
        REQUIRE(run_from.count(v.substr(7)) == 1);
        CHECK(waits_for(run_from[v.substr(7)]));
      }
    }
    const YAML::Node cfg = YAML::LoadFile(st.config);
    for (const auto& section : cfg)
      if (section.second.IsMap())
        for (const auto& kv : section.second) {
          const std::string key = section.first.as<std::string>() + "." + kv.first.as<std::string>();
          if (!kv.second.IsScalar() || kv.second.Scalar() != "latest" ||
              std::find(set_keys.begin(), set_keys.end(), key) != set_keys.end())
            continue;
          INFO(key << ": latest");
          REQUIRE(latest_of.count(kv.first.as<std::string>()) == 1);
          CHECK(waits_for(run_from.at(latest_of.at(kv.first.as<std::string>()))));
        }
  }
}

TEST_CASE("the stages' wall time is this run's span plus the span of each earlier run whose stages were skipped", "[reproduce]") {
  using teleintent::sweep::StageResult;
  auto done = [](double start, double seconds) {
    StageResult r;
    r.started_s = start, r.seconds = seconds;
    return r;
  };
  auto skipped = [](const std::string& run, double start, double seconds) {
    StageResult r;
    r.seconds = seconds, r.first_run = run, r.first_started_s = start;
    return r;
  };
  // this run: two stages side by side, then one: 0..10
  std::vector<StageResult> rs{done(0, 6), done(1, 4), done(6, 4)};
  CHECK(teleintent::sweep::stages_wall_seconds(rs) == Approx(10));
  // an earlier run did three stages from 2 to 9, two of them side by side: 7 s, not their 12 summed
  rs.push_back(skipped("A", 2, 5)), rs.push_back(skipped("A", 3, 4)), rs.push_back(skipped("A", 7, 2));
  CHECK(teleintent::sweep::stages_wall_seconds(rs) == Approx(17));
  // another earlier run (5 s), and a record from before starts were kept (its seconds, 3)
  rs.push_back(skipped("B", 0, 5));
  StageResult old;
  old.seconds = 3;
  rs.push_back(old);
  CHECK(teleintent::sweep::stages_wall_seconds(rs) == Approx(25));
  // a report-only rewrite: every stage skipped, all from one run
  CHECK(teleintent::sweep::stages_wall_seconds({skipped("A", 0, 6), skipped("A", 1, 4), skipped("A", 6, 4)}) == Approx(10));
}

TEST_CASE("the stage scheduler fills its cores in order, waits for inputs and stops on a failure", "[reproduce]") {
  using namespace teleintent::sweep;
  TempDir t;
  const std::string sh = "/bin/sh";
  int logs = 0;
  auto job = [&](const std::string& script, std::vector<size_t> after, int cores) {
    return Job{{"-c", script}, t / ("job" + std::to_string(logs++) + ".log"), std::move(after), cores, true};
  };
  std::vector<std::string> events;
  JobEvents ev;
  ev.started = [&](size_t i) { events.push_back("start " + std::to_string(i)); };
  ev.finished = [&](size_t i, const JobResult&) { events.push_back("end " + std::to_string(i)); };
  auto at = [&](const std::string& e) { return std::find(events.begin(), events.end(), e) - events.begin(); };
  const std::string flag = t / "flag";
  SECTION("a later one-core job starts beside a one-core job while a two-core one waits") {
    // job 1 ends only once job 3 has run (it waits up to 20 s for the flag job 3 writes): job 3
    // must start beside it, after job 0, ahead of job 2, which needs both cores
    const std::vector<Job> jobs{job("true", {}, 1),
                                job("i=0; while [ ! -f '" + flag + "' ] && [ $i -lt 400 ]; do sleep 0.05; i=$((i+1)); done; "
                                    "test -f '" + flag + "'", {}, 1),
                                job("true", {}, 2), job("touch '" + flag + "'", {0}, 1)};
    const auto r = run_jobs(sh, jobs, 2, ev);
    for (const auto& x : r) CHECK((x.ran && x.rc == 0));
    CHECK(at("start 1") < at("end 0"));
    CHECK(at("end 0") < at("start 3"));
    CHECK(at("start 3") < at("end 1"));
    CHECK(at("end 1") < at("start 2"));
    CHECK(at("end 3") < at("start 2"));
    CHECK(r[2].started_s >= r[1].started_s + r[1].seconds - 1e-9);
  }
  SECTION("on one core, one job at a time") {
    const auto r = run_jobs(sh, {job("true", {}, 1), job("true", {}, 1), job("true", {}, 2)}, 1, ev);
    CHECK(events == std::vector<std::string>{"start 0", "end 0", "start 1", "end 1", "start 2", "end 2"});
  }
  SECTION("a failed job stops the ones beside it and starts no other") {
    size_t failed = 99;
    const auto r = run_jobs(sh, {job("exit 3", {}, 1), job("sleep 30; touch '" + flag + "'", {}, 1), job("true", {0}, 1)},
                            2, ev, &failed);
    CHECK(failed == 0);
    CHECK((r[0].ran && r[0].rc == 3));
    CHECK((r[1].stopped && !r[1].ran));
    CHECK_FALSE(r[2].ran);
    CHECK(std::find(events.begin(), events.end(), "start 2") == events.end());
    CHECK(std::find(events.begin(), events.end(), "end 0") == events.end());  // finished: success only
    CHECK_FALSE(fs::exists(flag));
  }
  SECTION("an event that throws stops the jobs still running before the error goes on") {
    JobEvents throwing = ev;
    throwing.finished = [](size_t, const JobResult&) { throw std::runtime_error("disk full"); };
    // job 1 writes its pid, then sleeps; job 0 ends once that pid is there
    const std::string pidfile = t / "pid";
    CHECK_THROWS_WITH(run_jobs(sh,
                               {job("while [ ! -s '" + pidfile + "' ]; do sleep 0.02; done", {}, 1),
                                job("echo $$ > '" + pidfile + ".tmp' && mv '" + pidfile + ".tmp' '" + pidfile +
                                        "'; sleep 30",
                                    {}, 1)},
                               2, throwing),
                      "disk full");
    const pid_t pid = std::stoi(testutil::read_file(pidfile));
    CHECK(::kill(pid, 0) == -1);  // stopped and reaped, not left running
  }
  SECTION("a job may only wait for an earlier one") {
    CHECK_THROWS_AS(run_jobs(sh, {job("true", {1}, 1), job("true", {}, 1)}, 2, ev), std::logic_error);
  }
}

TEST_CASE("the transfer stages cover every operator style of the simulator", "[reproduce]") {
  CHECK(teleintent::sweep::transfer_styles() == teleintent::sim::operator_styles());
  teleintent::sweep::Profile p;
  p.styles = {"fast"};
  int transfer = 0;
  for (const auto& st : teleintent::sweep::profile_stages(p))
    if (!st.style.empty()) {
      CHECK(st.style == "fast");
      ++transfer;
    }
  CHECK(transfer == 4);
}

namespace {
// A grasp evaluation's results.json as the ablation reads it: four episodes, three methods.
YAML::Node grasp_results(const std::vector<double>& mixture, const std::vector<double>& mask) {
  YAML::Node r;
  for (const char* n : {"ep_a", "ep_b", "ep_c", "ep_d"}) r["episode_names"].push_back(n);
  r["bootstrap"]["seed"] = 7;
  r["bootstrap"]["resamples"] = 500;
  auto method = [&](const char* key, const std::vector<double>& rates) {
    double mean = 0;
    for (double v : rates) mean += v / double(rates.size());
    YAML::Node m;
    m["all"] = mean, m["before_contact"] = mean - 0.1;
    for (double v : {mean - 0.05, mean + 0.05}) m["all_ci"].push_back(v), m["before_contact_ci"].push_back(v - 0.1);
    for (double v : rates) m["episode_all"].push_back(v), m["episode_before"].push_back(v - 0.1);
    r["methods"][key] = m;
  };
  method("ray_baseline", {0.4, 0.5, 0.5, 0.6});
  method("mixture_mean", mixture);
  if (!mask.empty()) method("mask_posterior", mask);
  return r;
}
}  // namespace

TEST_CASE("the Table 4.6 ablation pairs the two grasp evaluations and rejects mismatched ones", "[reproduce]") {
  using teleintent::sweep::grasp_ablation_table;
  const auto hand = grasp_results({0.6, 0.7, 0.5, 0.8}, {0.75, 0.75, 0.65, 0.85});
  const auto prior = grasp_results({0.5, 0.5, 0.5, 0.5}, {0.9, 0.9, 0.8, 1.0});
  const auto t = grasp_ablation_table(hand, prior);
  REQUIRE(t.rows.size() == 6);
  CHECK(t.rows[0] == std::vector<std::string>{"ray baseline", "50.0", "[45.0, 55.0]", "40.0", "[35.0, 45.0]"});
  CHECK(t.rows[1][1] == "65.0");  // hand-only mixture mean
  CHECK(t.rows[2][1] == "75.0");  // hand-only x mask
  CHECK(t.rows[3][1] == "90.0");  // the mask-prior network's mask_posterior, not its mixture mean
  // paired differences: the mean of per-episode differences (before contact shifts both by the same 0.1)
  CHECK(t.rows[4][0] == "difference: trained with the mask prior - hand only");
  CHECK(t.rows[4][1] == "25.0");
  CHECK(t.rows[4][3] == "25.0");
  CHECK(t.rows[5][1] == "15.0");
  CHECK(t.rows[5][2] == "[15.0, 15.0]");  // every episode differs by exactly 0.15
  CHECK(t.rows[4][2] != "[25.0, 25.0]");  // these differ per episode: a real interval
  // an evaluation without the mask method
  auto no_mask = grasp_results({0.6, 0.7, 0.5, 0.8}, {});
  CHECK_THROWS_WITH(grasp_ablation_table(no_mask, prior), Catch::Contains("no mask_posterior method"));
  CHECK_THROWS_WITH(grasp_ablation_table(hand, no_mask), Catch::Contains("no mask_posterior method"));
  // other episodes, or none named
  auto other = grasp_results({0.6, 0.7, 0.5, 0.8}, {0.7, 0.8, 0.6, 0.9});
  other["episode_names"][3] = "ep_e";
  CHECK_THROWS_WITH(grasp_ablation_table(other, prior), Catch::Contains("scored different episodes"));
  auto unnamed = YAML::Clone(prior);
  unnamed.remove("episode_names");
  CHECK_THROWS_WITH(grasp_ablation_table(hand, unnamed), Catch::Contains("scored different episodes"));
  // a rate list shorter than the episode list
  auto short_rates = YAML::Clone(hand);
  short_rates["methods"]["mixture_mean"]["episode_before"] = std::vector<double>{0.5, 0.6, 0.4};
  CHECK_THROWS_WITH(grasp_ablation_table(short_rates, prior), Catch::Contains("episode_before does not have one rate per episode"));
}
