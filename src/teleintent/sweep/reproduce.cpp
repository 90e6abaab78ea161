#include "teleintent/sweep/reproduce.h"

#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <unistd.h>

#include "teleintent/sweep/override_errors.h"
#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/json.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/core/table.h"
#include "teleintent/core/text.h"
#include "teleintent/sweep/grasp_ablation.h"
#include "teleintent/sweep/report_yaml.h"
#include "teleintent/sweep/stage_scheduler.h"
#include "teleintent/sweep/sweep.h"

namespace fs = std::filesystem;

namespace teleintent::sweep {

namespace {

[[noreturn]] void bad(const std::string& file, const std::string& key, const std::string& what) {
  throw ConfigError(file + ": key '" + key + "': " + what);
}

std::string read_text(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The files each evaluation writes that the report copies (tables as .md/.csv/.json, figures as .png).
const std::vector<std::string> kTargetTables{"table_4_2_training", "table_4_3_correct_rate", "table_calibration",
                                             "table_earliness", "fig_4_1_curves"};
const std::vector<std::string> kTargetFigures{"fig_4_1a_correct_rate", "fig_4_1b_target_probability", "fig_4_2_episode",
                                              "fig_3_3_beta_density", "reliability"};
const std::vector<std::string> kGraspTables{"table_4_4_autoencoder", "table_4_5_lstm_mdn", "table_4_6_correct_rate",
                                            "table_paired_network_ray", "table_palm_cosine", "fig_4_4_4_5_curves"};
const std::vector<std::string> kGraspFigures{"fig_4_3_reconstruction", "fig_4_4a_all_episode", "fig_4_4b_before_contact",
                                             "fig_4_5_palm_cosine",    "fig_4_6_mdn_example",  "fig_4_7_density_sequence"};
const std::string kSweepTable = "table_4_1_feature_selection";
const std::string kRecipeTable = "table_recipe_ablation";
const std::string kAblationTable = "table_4_6_ablation";
const std::string kHandOnly = "lstm_mdn_hand_only";
const std::string kStyleTable = "table_per_style";
const std::string kTransferTable = "table_transfer_styles";
const std::string kReferenceTable = "table_reference_lstm";
const std::string kShippedTable = "table_shipped_zoo";
// shared autonomy in closed loop (docs/assist.md), the shipped models on every operator style
const std::vector<std::string> kAssistTables{"table_assist", "table_assist_styles"};
const std::vector<std::string> kAssistFigures{"fig_time_saved"};
const std::string kAssistRun = "assist_zoo";  // configs/assist/zoo.yaml's name

std::vector<std::string> manifest_files(const Profile& p) {
  std::vector<std::string> f{"REPORT.md"};
  for (const auto* list : {&kTargetTables, &kGraspTables, &kAssistTables})
    for (const auto& t : *list)
      for (const char* ext : {".md", ".csv", ".json"}) f.push_back("tables/" + t + ext);
  for (const auto* t : {&kSweepTable, &kRecipeTable, &kAblationTable, &kStyleTable, &kShippedTable})
    for (const char* ext : {".md", ".csv", ".json"}) f.push_back("tables/" + *t + ext);
  if (!p.styles.empty())
    for (const char* ext : {".md", ".csv", ".json"}) f.push_back("tables/" + kTransferTable + ext);
  if (!p.reference_lstm.empty() && fs::exists(p.reference_lstm))
    for (const char* ext : {".md", ".csv", ".json"}) f.push_back("tables/" + kReferenceTable + ext);
  for (const auto* list : {&kTargetFigures, &kGraspFigures, &kAssistFigures})
    for (const auto& fig : *list) f.push_back("figures/" + fig + ".png");
  for (const auto& s : profile_stages(p)) f.push_back("stages/" + s.name + ".json");
  return f;
}

std::string with_out(std::string s, const std::string& out) {
  for (size_t at; (at = s.find("{out}")) != std::string::npos;) s.replace(at, 5, out);
  return s;
}

// Whether the stage runs on one thread, beside another (Stage::cores).
bool one_core(const Stage& st, const Profile& p) { return p.side_by_side && st.cores == Cores::one; }

}  // namespace

std::vector<std::string> stage_args(const Stage& st, const Profile& p) {
  std::vector<std::string> a{st.command};
  if (st.command == "sweep")
    a.insert(a.end(), {"--config", st.config, "--jobs", std::to_string(p.jobs), "--set", "set.data.file=" + p.out + "/data/pick_place.h5"});
  else
    a.insert(a.end(), {"--config", st.config, "--threads", std::to_string(one_core(st, p) ? 1 : p.threads), "--set",
                       "runs_dir=" + p.out + "/runs"});
  if (st.command == "simulate" || st.command == "train") a.push_back("-q");  // their progress bars
  for (const auto& o : st.set) a.insert(a.end(), {"--set", with_out(o, p.out)});
  for (const std::string& name : stage_setting_names(st)) {
    const auto it = p.set.find(name);
    if (it != p.set.end())
      for (const auto& o : it->second) a.insert(a.end(), {"--set", o});
  }
  return a;
}

std::vector<std::string> stage_setting_names(const Stage& st) {
  std::vector<std::string> names;
  if (!st.mirror.empty()) names.push_back(st.mirror);
  if (!st.style.empty()) names.push_back(st.name.substr(0, st.name.size() - st.style.size() - 1));
  names.push_back(st.name);
  return names;
}

namespace {

std::string first_line_of(const std::string& file, const std::string& key) {
  std::ifstream in(file);
  for (std::string l; std::getline(in, l);)
    if (l.find(key) != std::string::npos) {
      const auto c = l.find(':');
      auto v = c == std::string::npos ? l : l.substr(c + 1);
      v.erase(0, v.find_first_not_of(' '));
      return v;
    }
  return "unknown";
}

std::string machine() {
  std::string cpu = first_line_of("/proc/cpuinfo", "model name");
  std::string mem = first_line_of("/proc/meminfo", "MemTotal");
  std::string os = first_line_of("/etc/os-release", "PRETTY_NAME");
  os.erase(std::remove(os.begin(), os.end(), '"'), os.end());
  if (auto p = os.find('='); p != std::string::npos) os = os.substr(p + 1);
  return std::to_string(std::thread::hardware_concurrency()) + " cores (" + cpu + "), " + mem + " RAM, " + os;
}

// The current UTC time in strftime's `format`.
std::string utc_time(const char* format) {
  const std::time_t t = std::time(nullptr);
  char b[32];
  std::strftime(b, sizeof b, format, std::gmtime(&t));
  return b;
}

// Names one reproduce run in the records of the stages it does, so that a
// later rewrite can take each earlier run's span: its start, to the second, and pid.
std::string invocation_id() { return utc_time("%Y-%m-%dT%H:%M:%SZ") + " pid " + std::to_string(::getpid()); }

std::string now_utc() { return utc_time("%Y-%m-%d %H:%M UTC"); }

// A stage's output copied into the report; one error naming it when it is
// gone (removed after its stage finished), not a raw filesystem message.
void copy_report_file(const std::string& from, const std::string& to) {
  std::error_code ec;
  if (!fs::is_regular_file(from, ec))
    throw DataError(from + ": missing or not a file (a stage's output that the report copies; remove that "
                           "stage's record in the stages/ folder to run it again, or run with --fresh)");
  copy_file_atomic(from, to);
}

void copy_outputs(const std::string& from, const std::string& out, const std::vector<std::string>& tables,
                  const std::vector<std::string>& figures) {
  for (const auto& t : tables)
    for (const char* ext : {".md", ".csv", ".json"}) copy_report_file(from + "/" + t + ext, out + "/tables/" + t + ext);
  for (const auto& f : figures) copy_report_file(from + "/" + f + ".png", out + "/figures/" + f + ".png");
}

struct Claim {
  std::string where, claim, thesis, here;
  bool holds;
};

std::string pc(double v) { return tables::pct(v); }

}  // namespace

const std::vector<std::string>& transfer_styles() {
  static const std::vector<std::string> s{"default", "cautious", "fast", "curved", "tremor", "delayed", "drift"};
  return s;
}

namespace {

const char* kZoo = "configs/sim/pick_place_zoo.yaml";
const char* kBetaLstm = "configs/models/beta_lstm.yaml";
const char* kBlended = "configs/models/blended_mlp.yaml";
const char* kEvalTarget = "configs/eval/pick_place.yaml";
const std::string kShippedLstm = "beta_lstm_shipped", kShippedBlend = "blended_mlp_shipped";

constexpr Cores kOne = Cores::one, kAll = Cores::all;

// Leave one style out: a zoo training set without `style` (its own seed, so
// other scenes than the scored zoo file), the shipped LSTM and blender
// recipes trained on it, scored on the zoo file's episodes of `style`.
void add_transfer_stages(std::vector<Stage>& s, const std::string& style) {
  std::string others;
  for (const auto& o : transfer_styles())
    if (o != style) others += (others.empty() ? "" : ", ") + o;
  const std::string data = "{out}/data/zoo_without_" + style + ".h5";
  const std::string lstm = "beta_lstm_without_" + style, blend = "blended_mlp_without_" + style;
  const std::string sim = "transfer_simulate_" + style, train = "transfer_train_beta_lstm_" + style,
                    blender = "transfer_train_blended_mlp_" + style;
  s.push_back({sim, "simulate", kZoo, {"out=" + data, "seed=3", "sim.episodes=467", "sim.operator.styles=[" + others + "]"},
               {}, kOne, "simulate_zoo", style});
  s.push_back({train, "train", kBetaLstm, {"name=" + lstm, "data.file=" + data}, {sim}, kOne, "train_beta_lstm", style});
  s.push_back({blender, "train", kBlended, {"name=" + blend, "blend.lstm_run=latest:" + lstm}, {train}, kOne,
               "train_blended_mlp", style});
  s.push_back({"transfer_eval_" + style, "eval", kEvalTarget,
               {"name=eval_without_" + style, "eval.lstm_run=latest:" + lstm, "eval.blended_run=latest:" + blend,
                "eval.file={out}/data/pick_place_zoo.h5", "eval.split=all", "eval.styles=[" + style + "]", "eval.plots=false"},
               {blender, "simulate_zoo"}, kOne, "eval_target", style});
}

}  // namespace

// `after` names every stage whose outputs a stage reads, including the ones
// its base config names (latest:beta_lstm in configs/models/blended_mlp.yaml,
// the LSTM run's data file in the evaluations): a stage started too early
// would read a missing or another run's folder.
const std::vector<Stage>& stages() {
  static const std::vector<Stage> s = [] {
    const std::string mdn = "train_lstm_mdn", ae = "train_autoencoder";
    std::vector<Stage> v{
        {"simulate_pick_place", "simulate", "configs/sim/pick_place.yaml", {"out={out}/data/pick_place.h5"}, {}, kOne},
        {"simulate_grasp", "simulate", "configs/sim/grasp.yaml", {"out={out}/data/grasp.h5"}, {}, kAll},
        {"train_beta_lstm", "train", kBetaLstm, {"data.file={out}/data/pick_place.h5"}, {"simulate_pick_place"}, kOne},
        {"train_blended_mlp", "train", kBlended, {}, {"train_beta_lstm"}, kOne},
        {"eval_target", "eval", kEvalTarget, {}, {"train_beta_lstm", "train_blended_mlp"}, kOne},
        {ae, "train", "configs/models/autoencoder.yaml", {"data.file={out}/data/grasp.h5"}, {"simulate_grasp"}, kAll},
        {mdn, "train", "configs/models/lstm_mdn.yaml", {}, {ae}, kAll},
        {"eval_grasp", "eval", "configs/eval/grasp.yaml", {}, {ae, mdn}, kAll},
        // Table 4.6 ablation: the shipped LSTM-MDN (the scene encoder's decoded mask as its trained
        // prior) against the same network without the encoder (docs/grasp.md: as the thesis's latent
        // input the encoder loses on unseen scenes)
        {"train_lstm_mdn_hand_only", "train", "configs/models/lstm_mdn.yaml",
         {"name=" + kHandOnly, "model.encoder=false", "model.mask_prior=false"}, {ae}, kAll, mdn},
        // the mask posterior row stays on (the ablation reads it); no figures
        {"eval_grasp_hand_only", "eval", "configs/eval/grasp.yaml",
         {"name=eval_" + kHandOnly, "eval.mdn_run=latest:" + kHandOnly, "eval.plots=false"},
         {ae, "train_lstm_mdn_hand_only"}, kAll, "eval_grasp"},
        {"sweep_feature_selection", "sweep", "configs/sweeps/feature_selection.yaml", {"out={out}/sweeps/feature_selection"},
         {"simulate_pick_place"}, kAll},
        // the recipe ablation, one factor at a time, with the Table 4.1 sweep's settings
        {"sweep_recipe", "sweep", "configs/sweeps/recipe.yaml", {"out={out}/sweeps/recipe"}, {"simulate_pick_place"}, kAll,
         "sweep_feature_selection"},
        // the operator zoo: the shipped models per style, then leave one style out
        {"simulate_zoo", "simulate", kZoo, {"out={out}/data/pick_place_zoo.h5"}, {}, kOne},
        {"eval_target_zoo", "eval", kEvalTarget,
         {"name=eval_pick_place_zoo", "eval.file={out}/data/pick_place_zoo.h5", "eval.split=all", "eval.plots=false"},
         {"train_beta_lstm", "train_blended_mlp", "simulate_zoo"}, kOne, "eval_target"},
        // the shipped configs as shipped (trained on the zoo), scored on the default dataset's
        // test split and per style on a zoo file of other scenes (seed 4)
        {"train_beta_lstm_shipped", "train", kBetaLstm, {"name=" + kShippedLstm, "data.file={out}/data/pick_place_zoo.h5"},
         {"simulate_zoo"}, kOne, "train_beta_lstm"},
        {"train_blended_mlp_shipped", "train", kBlended, {"name=" + kShippedBlend, "blend.lstm_run=latest:" + kShippedLstm},
         {"train_beta_lstm_shipped"}, kOne, "train_blended_mlp"},
        {"eval_target_shipped", "eval", kEvalTarget,
         {"name=eval_shipped", "eval.lstm_run=latest:" + kShippedLstm, "eval.blended_run=latest:" + kShippedBlend,
          "eval.file={out}/data/pick_place.h5", "eval.split=test", "eval.plots=false"},
         {"simulate_pick_place", "train_beta_lstm_shipped", "train_blended_mlp_shipped"}, kOne, "eval_target"},
        {"simulate_zoo_test", "simulate", kZoo, {"out={out}/data/pick_place_zoo_test.h5", "seed=4"}, {}, kOne,
         "simulate_zoo"},
        {"eval_target_shipped_zoo", "eval", kEvalTarget,
         {"name=eval_shipped_zoo", "eval.lstm_run=latest:" + kShippedLstm, "eval.blended_run=latest:" + kShippedBlend,
          "eval.file={out}/data/pick_place_zoo_test.h5", "eval.split=all", "eval.plots=false"},
         {"train_beta_lstm_shipped", "train_blended_mlp_shipped", "simulate_zoo_test"}, kOne, "eval_target"},
        // beyond the thesis: assistance driven by the shipped predictors, every operator style
        {"assist", "assist", "configs/assist/zoo.yaml", {"assist.blended_run=latest:" + kShippedBlend},
         {"train_beta_lstm_shipped", "train_blended_mlp_shipped"}, kOne},
    };
    for (const auto& style : transfer_styles()) add_transfer_stages(v, style);
    return v;
  }();
  return s;
}

std::vector<Stage> profile_stages(const Profile& p) {
  std::vector<Stage> out;
  for (const auto& st : stages())
    if (st.style.empty() || std::find(p.styles.begin(), p.styles.end(), st.style) != p.styles.end()) out.push_back(st);
  return out;
}

std::string profile_file(const std::string& name) { return "configs/reproduce/" + name + ".yaml"; }

namespace {
Profile parse_profile(const std::string& path, const std::vector<std::string>& overrides);
}  // namespace

Profile load_profile(const std::string& path, const std::vector<std::string>& overrides) {
  return naming_overrides(path, overrides, "key '", [&] { return parse_profile(path, overrides); });
}

namespace {
Profile parse_profile(const std::string& path, const std::vector<std::string>& overrides) {
  if (!fs::exists(path)) throw ConfigError(path + ": no such profile file (profiles: configs/reproduce/quick.yaml, paper.yaml)");
  YAML::Node root = config::load_file(path);
  for (const auto& o : overrides) config::apply_override(root, o);
  Profile p;
  p.file = path;
  static const std::vector<std::string> known{"name", "description", "out", "threads", "jobs", "side_by_side",
                                              "shortened", "transfer_styles", "reference_lstm", "stages"};
  for (const auto& kv : root) {
    const auto k = kv.first.as<std::string>();
    if (std::find(known.begin(), known.end(), k) == known.end())
      bad(path, k, "unknown key (expected one of: name, description, out, threads, jobs, side_by_side, shortened, "
                   "transfer_styles, reference_lstm, stages)");
  }
  auto str = [&](const char* k, const std::string& def) {
    if (!root[k]) return def;
    if (!root[k].IsScalar()) bad(path, k, "expected a string");
    return root[k].Scalar();
  };
  auto count = [&](const char* k, int def) {
    if (!root[k]) return def;
    // decimal digits only (yaml-cpp would also take 0x10 as 16)
    const std::string text = root[k].IsScalar() ? root[k].Scalar() : "";
    if (text.empty() || text.size() > 3 || text.find_first_not_of("0123456789") != std::string::npos ||
        std::stoi(text) < 1 || std::stoi(text) > 256)
      bad(path, k, "expected an integer in [1, 256], got '" + clip_value(root[k].IsScalar() ? text : "a non-scalar") + "'");
    return std::stoi(text);
  };
  p.name = str("name", fs::path(path).stem().string());
  if (!valid_run_name(p.name))
    bad(path, "name", std::string("expected a name of ") + kRunNameRule + ", got '" +
                          clip_value(p.name) + "'");
  p.description = str("description", "");
  p.out = str("out", "experiments/reproduce/" + p.name);
  if (!usable_out_folder(p.out))
    bad(path, "out", "expected a folder for the reproduction (not empty, '.' or '/'), got '" + clip_value(p.out) + "'");
  p.threads = count("threads", 2);
  p.jobs = count("jobs", 2);
  if (root["side_by_side"]) {
    const std::string v = root["side_by_side"].IsScalar() ? root["side_by_side"].Scalar() : "";
    if (v != "true" && v != "false") bad(path, "side_by_side", "expected true or false, got '" + v + "'");
    p.side_by_side = v == "true";
  }
  p.reference_lstm = str("reference_lstm", "");
  if (root["shortened"]) {
    if (!root["shortened"].IsSequence()) bad(path, "shortened", "expected a list of sentences");
    for (const auto& s : root["shortened"]) {
      if (!s.IsScalar() || s.Scalar().empty()) bad(path, "shortened", "expected a list of sentences (text), got a non-text entry");
      p.shortened.push_back(s.Scalar());
    }
  }
  if (root["transfer_styles"]) {
    const YAML::Node& ts = root["transfer_styles"];
    if (!ts.IsSequence()) bad(path, "transfer_styles", "expected a list of operator styles (default, cautious, ...; [] = none)");
    p.styles.clear();
    for (const auto& s : ts) {
      const auto& all = transfer_styles();
      if (!s.IsScalar() || std::find(all.begin(), all.end(), s.Scalar()) == all.end())
        bad(path, "transfer_styles", "expected operator styles (default, cautious, fast, curved, tremor, delayed, drift), got '" +
                                         (s.IsScalar() ? s.Scalar() : std::string("a non-scalar")) + "'");
      if (std::find(p.styles.begin(), p.styles.end(), s.Scalar()) != p.styles.end())
        bad(path, "transfer_styles", "style '" + s.Scalar() + "' given twice");
      p.styles.push_back(s.Scalar());
    }
  }
  if (root["stages"]) {
    if (!root["stages"].IsMap()) bad(path, "stages", "expected a mapping of stage names to {set: {dotted.key: value}}");
    for (const auto& kv : root["stages"]) {
      const auto name = kv.first.as<std::string>();
      const bool found = std::any_of(stages().begin(), stages().end(), [&](const Stage& s) {
        return s.name == name || (!s.style.empty() && s.name == name + "_" + s.style);  // transfer_train_beta_lstm: every style's
      });
      if (!found) {
        std::string names;
        for (const auto& s : stages()) names += (names.empty() ? "" : ", ") + s.name;
        bad(path, "stages." + name, "unknown stage (expected one of: " + names + ")");
      }
      for (const auto& s : stages())  // one style's transfer stage, of a style the profile leaves out: never runs
        if (s.name == name && !s.style.empty() && std::find(p.styles.begin(), p.styles.end(), s.style) == p.styles.end())
          bad(path, "stages." + name, "a stage that does not run: style '" + s.style + "' is not in transfer_styles");
      const YAML::Node& v = kv.second;
      if (v.IsNull()) continue;
      if (!v.IsMap() || (v["set"] && !v["set"].IsMap()) || v.size() != (v["set"] ? 1u : 0u))
        bad(path, "stages." + name, "expected {set: {dotted.key: value, ...}}");
      p.set[name] = flatten_overrides(v["set"]);
      for (const auto& o : p.set[name]) {  // where a stage writes is the reproduction's: its report reads them there
        const std::string key = o.substr(0, o.find('='));
        if (key == "runs_dir" || key == "out" || key == "run_folder")
          bad(path, "stages." + name + ".set." + key, "set by reproduce (the stage writes under the profile's out folder)");
      }
    }
  }
  return p;
}
}  // namespace

namespace {

// The keys the report reads from each kind of result file (dotted paths).
std::vector<std::string> target_keys() {
  std::vector<std::string> k{"episodes", "paired.blended_minus_baseline.estimate", "paired.blended_minus_baseline.ci_low",
                             "paired.blended_minus_baseline.ci_high"};
  for (const char* m : {"lstm", "baseline", "blended"})
    for (const char* f : {"correct_rate", "ci_low", "ci_high"}) k.push_back(std::string("methods.") + m + "." + f);
  return k;
}
std::vector<std::string> zoo_keys() {
  auto k = target_keys();
  k.push_back("per_style");
  return k;
}
std::vector<std::string> grasp_keys() {
  std::vector<std::string> k{"palm_cosine", "autoencoder_test_mse", "mean_mask_test_mse", "episode_names", "bootstrap.seed",
                             "bootstrap.resamples"};
  for (const char* m : {"ray_baseline", "mixture_mean", "top_component"})
    for (const char* f : {"all", "before_contact", "all_ci", "before_contact_ci"}) k.push_back(std::string("methods.") + m + "." + f);
  return k;
}
const std::vector<std::string> kReferenceKeys{"test.episodes", "test.correct_rate"};

// A JSON result the report reads (a stage's results.json, the reference
// LSTM's file); a DataError naming it when it is missing, does not parse or
// lacks one of `keys` (a file of another version, or edited), instead of a
// raw yaml-cpp message or a NaN cell.
YAML::Node load_result(const std::string& path, const std::vector<std::string>& keys) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw DataError(path + ": missing or not a file");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw DataError(path + ": not a JSON result file (" + e.msg + ")");
  }
  for (const auto& key : keys) {
    YAML::Node n = root;  // reset, never assigned: assigning a node writes through to the tree
    for (size_t from = 0; from <= key.size();) {
      const size_t dot = std::min(key.find('.', from), key.size());
      const YAML::Node& now = n;
      const YAML::Node next = now.IsMap() ? now[key.substr(from, dot - from)] : YAML::Node();
      if (!now.IsMap() || !next)
        throw DataError(path + ": no '" + key + "' (a result file of another version, or edited; run its stage again)");
      n.reset(next);
      from = dot + 1;
    }
  }
  return root;
}

// Leave-one-style-out transfer: per held-out style, the models trained without
// it and the shipped models (trained on the default operator only), scored on
// the zoo file's episodes of that style.
tables::Table transfer_table(const Profile& p, const std::string& runs, const YAML::Node& zoo) {
  tables::Table t{"Transfer to an operator style never seen in training (leave one style out; reach-phase correct rate, %)",
                  {"Held-out style", "Episodes", "LSTM model", "Baseline method", "Blended model", "Blended - baseline",
                   "95 % CI", "Shipped blended (default operator only)", "Shipped blended - baseline"},
                  {},
                  "Each row: configs/models/beta_lstm.yaml and blended_mlp.yaml as shipped, trained on 467 zoo episodes "
                  "of the six other styles (configs/sim/pick_place_zoo.yaml, seed 3), scored on every episode of the "
                  "held-out style in the zoo file (seed 2, other scenes); paired bootstrap over those episodes. The "
                  "shipped columns: the models of Table 4.3 (default operator only) on the same episodes."};
  for (const auto& s : p.styles) {
    const YAML::Node r = load_result(latest_run(runs, "eval_without_" + s, "results.json") + "/results.json", target_keys());
    const YAML::Node m = r["methods"], d = r["paired"]["blended_minus_baseline"], z = zoo["per_style"][s];
    const double base = yaml_number(m["baseline"]["correct_rate"]);
    t.rows.push_back({s, tables::fmt(yaml_number(r["episodes"]), 0), pc(yaml_number(m["lstm"]["correct_rate"])), pc(base),
                      pc(yaml_number(m["blended"]["correct_rate"])), pc(yaml_number(d["estimate"])),
                      "[" + pc(yaml_number(d["ci_low"])) + ", " + pc(yaml_number(d["ci_high"])) + "]",
                      pc(yaml_number(z["blended"])), pc(yaml_number(z["blended_minus_baseline"]))});
  }
  return t;
}

// Re-collects (idempotent) the sweep configs/sweeps/<name>.yaml that stage
// `stage` ran, with the profile's settings of that stage.
std::vector<PointResult> collect_sweep(const Profile& p, const std::string& name, const std::string& stage) {
  std::vector<std::string> set{"out=" + p.out + "/sweeps/" + name, "set.data.file=" + p.out + "/data/pick_place.h5"};
  for (const std::string& s : {std::string("sweep_feature_selection"), stage})
    if (auto it = p.set.find(s); it != p.set.end()) set.insert(set.end(), it->second.begin(), it->second.end());
  return collect(load("configs/sweeps/" + name + ".yaml", set));
}

double point_value(const std::vector<PointResult>& points, const std::string& label, const std::string& metric) {
  for (const auto& r : points)
    if (r.point.label == label)
      for (const auto& [k, v] : r.values)
        if (k == metric) return v;
  return NAN;
}

// The recipe ablation: the shipped recipe (the Table 4.1 sweep's line-frame
// point) and one factor changed per row, with the change in points.
tables::Table recipe_table(const std::vector<PointResult>& fs, const std::vector<PointResult>& recipe) {
  tables::Table t{"Beta-LSTM recipe ablation - one factor at a time (validation correct rate, %)",
                  {"Recipe", "Reach", "Change (points)", "All steps", "Change (points)"},
                  {},
                  "configs/sweeps/recipe.yaml: configs/models/beta_lstm.yaml with one key changed per row (the Table 4.1 "
                  "sweep's settings), per-step correct rate on the validation split. Shipped: the Table 4.1 sweep's "
                  "'line frame (scene-aware)' point; thesis features: its '7 relative unknown' point."};
  const std::string shipped = "line frame (scene-aware)";
  const double r0 = point_value(fs, shipped, "val_correct_reach"), a0 = point_value(fs, shipped, "val_correct_all");
  auto row = [&](const std::string& name, double r, double a) {
    t.rows.push_back({name, pc(r), pc(r - r0), pc(a), pc(a - a0)});
  };
  row("shipped", r0, a0);
  for (const auto& p : recipe) row(p.point.label, point_value(recipe, p.point.label, "val_correct_reach"),
                                   point_value(recipe, p.point.label, "val_correct_all"));
  row("thesis 7 features", point_value(fs, "7 relative unknown", "val_correct_reach"),
      point_value(fs, "7 relative unknown", "val_correct_all"));
  return t;
}

// The shipped Beta-LSTM (trained on the default operator) against the plain
// PyTorch reference of issue 15 trained on the same file, on the test split
// and on each operator style of the zoo file (styles never seen in training).
tables::Table reference_table(const Profile& p, const YAML::Node& target, const YAML::Node& zoo) {
  const YAML::Node ref = load_result(p.reference_lstm, kReferenceKeys);
  tables::Table t{"Shipped Beta-LSTM against a plain PyTorch reference (reach-phase correct rate, %)",
                  {"Data", "Episodes", "Shipped LSTM", "Reference LSTM", "Shipped - reference (points)"},
                  {},
                  "Reference: scripts/reference_beta_lstm.py (" + p.reference_lstm + "; the thesis's 7 features, look-back "
                  "7, LSTM 100-50-20-2 with the m/k head, Beta NLL, Adam 1e-3, batch 512, early stopping on validation "
                  "NLL, every training episode), trained on " + ref["train_file"].as<std::string>("?") + " and scored on " +
                  ref["score_file"].as<std::string>("?") + ". Both trained on the default operator only; the zoo rows "
                  "other than 'default' are operators neither has seen."};
  auto row = [&](const std::string& name, double n, double shipped, double r) {
    t.rows.push_back({name, tables::fmt(n, 0), pc(shipped), pc(r), pc(shipped - r)});
  };
  row("default test split", yaml_number(ref["test"]["episodes"]), yaml_number(target["lstm"]["correct_rate"]),
      yaml_number(ref["test"]["correct_rate"]));
  for (const auto& s : transfer_styles()) {
    const YAML::Node z = zoo["per_style"][s], r = ref["per_style"][s];
    if (z && r) row("zoo: " + s, yaml_number(r["episodes"]), yaml_number(z["lstm"]), yaml_number(r["correct_rate"]));
  }
  return t;
}

// The shipped configs trained as shipped (on the operator zoo): the default
// dataset's test split, then each style of a zoo file of other scenes.
tables::Table shipped_table(const std::string& runs) {
  tables::Table t{"Shipped configs, trained on the operator zoo (reach-phase correct rate, %)",
                  {"Data", "Episodes", "LSTM model", "Baseline method", "Blended model", "Blended - baseline", "95 % CI"},
                  {},
                  "configs/models/beta_lstm.yaml and blended_mlp.yaml as shipped: trained on the zoo file "
                  "(configs/sim/pick_place_zoo.yaml, seed 2, every style), scored on the default dataset's test split "
                  "(configs/sim/pick_place.yaml) and on every episode of a zoo file of other scenes (seed 4); paired "
                  "bootstrap over episodes."};
  auto ci = [](double lo, double hi) { return "[" + pc(lo) + ", " + pc(hi) + "]"; };
  const YAML::Node d = load_result(latest_run(runs, "eval_shipped", "results.json") + "/results.json", target_keys());
  const YAML::Node m = d["methods"], pd = d["paired"]["blended_minus_baseline"];
  t.rows.push_back({"default test split", tables::fmt(yaml_number(d["episodes"]), 0),
                    pc(yaml_number(m["lstm"]["correct_rate"])), pc(yaml_number(m["baseline"]["correct_rate"])),
                    pc(yaml_number(m["blended"]["correct_rate"])), pc(yaml_number(pd["estimate"])),
                    ci(yaml_number(pd["ci_low"]), yaml_number(pd["ci_high"]))});
  const YAML::Node z = load_result(latest_run(runs, "eval_shipped_zoo", "results.json") + "/results.json", zoo_keys())["per_style"];
  for (const auto& s : transfer_styles()) {
    const YAML::Node r = z[s];
    if (!r) continue;
    t.rows.push_back({"zoo (seed 4): " + s, tables::fmt(yaml_number(r["episodes"]), 0), pc(yaml_number(r["lstm"])),
                      pc(yaml_number(r["baseline"])), pc(yaml_number(r["blended"])),
                      pc(yaml_number(r["blended_minus_baseline"])),
                      ci(yaml_number(r["ci_low"]), yaml_number(r["ci_high"]))});
  }
  return t;
}

// The tables of "Other operators": per style (copied from the zoo
// evaluation), the transfer table and, when its JSON exists, the reference
// comparison. Returns whether the reference table was written.
bool other_operator_tables(const Profile& p, const std::string& zoo_dir, const YAML::Node& target) {
  copy_outputs(zoo_dir, p.out, {kStyleTable}, {});
  const YAML::Node zoo = load_result(zoo_dir + "/results.json", zoo_keys());
  if (!p.styles.empty()) transfer_table(p, p.out + "/runs", zoo).write(p.out + "/tables", kTransferTable);
  const bool have_reference = !p.reference_lstm.empty() && fs::exists(p.reference_lstm);
  if (have_reference) reference_table(p, target, zoo).write(p.out + "/tables", kReferenceTable);
  shipped_table(p.out + "/runs").write(p.out + "/tables", kShippedTable);
  return have_reference;
}

void write_report(const Profile& p, const std::vector<StageResult>& results) {
  const std::string& out = p.out;
  fs::create_directories(out + "/tables");
  fs::create_directories(out + "/figures");
  const std::string runs = out + "/runs";
  const std::string target_dir = latest_run(runs, "eval_pick_place", "REPORT.md");
  const std::string grasp_dir = latest_run(runs, "eval_grasp", "REPORT.md");
  copy_outputs(target_dir, out, kTargetTables, kTargetFigures);
  copy_outputs(grasp_dir, out, kGraspTables, kGraspFigures);
  // the sweeps: re-collected for their numbers; Table 4.1 copied, the recipe ablation built
  const auto points = collect_sweep(p, "feature_selection", "sweep_feature_selection");
  for (const char* ext : {".md", ".csv", ".json"})
    copy_report_file(out + "/sweeps/feature_selection/results" + ext, out + "/tables/" + kSweepTable + ext);
  recipe_table(points, collect_sweep(p, "recipe", "sweep_recipe")).write(out + "/tables", kRecipeTable);

  // ---- claims --------------------------------------------------------------
  const YAML::Node tj = load_result(target_dir + "/results.json", target_keys())["methods"];
  const YAML::Node gj = load_result(grasp_dir + "/results.json", grasp_keys());
  const std::string hand_dir = latest_run(runs, "eval_" + kHandOnly, "results.json");
  grasp_ablation_table(load_result(hand_dir + "/results.json", grasp_keys()), gj).write(out + "/tables", kAblationTable);
  const std::string zoo_dir = latest_run(runs, "eval_pick_place_zoo", "REPORT.md");
  const bool have_reference = other_operator_tables(p, zoo_dir, tj);
  const std::string assist_dir = latest_run(runs, kAssistRun, "REPORT.md");
  copy_outputs(assist_dir, out, kAssistTables, kAssistFigures);
  const double lstm = yaml_number(tj["lstm"]["correct_rate"]), base = yaml_number(tj["baseline"]["correct_rate"]),
               blend = yaml_number(tj["blended"]["correct_rate"]);
  const double lstm_lo = yaml_number(tj["lstm"]["ci_low"]), base_hi = yaml_number(tj["baseline"]["ci_high"]);
  auto point = [&](const std::string& label) { return point_value(points, label, "val_correct_all"); };
  const double r13 = point("13 relative known"), r7 = point("7 relative unknown"), a13 = point("13 absolute known"),
               a7 = point("7 absolute unknown");
  const YAML::Node gm = gj["methods"];
  // the shipped network's own prediction (eval's `network`: the mask posterior of a mask-prior run)
  const std::string net = gj["network"] && gm[gj["network"].as<std::string>()] ? gj["network"].as<std::string>() : "mixture_mean";
  const double mean_all = yaml_number(gm[net]["all"]), ray_all = yaml_number(gm["ray_baseline"]["all"]);
  const double mean_b = yaml_number(gm[net]["before_contact"]), ray_b = yaml_number(gm["ray_baseline"]["before_contact"]);
  const double top_all = yaml_number(gm["top_component"]["all"]), top_b = yaml_number(gm["top_component"]["before_contact"]);
  const double cosine = yaml_number(gj["palm_cosine"]), ae_loss = yaml_number(gj["autoencoder_test_mse"]),
               mean_mask = yaml_number(gj["mean_mask_test_mse"]);
  std::vector<Claim> claims{
      {"Table 4.1", "Relative hand position beats absolute hand position", "98.3 / 98.6 vs 83.4 / 84.1 %",
       pc(r13) + " / " + pc(r7) + " vs " + pc(a13) + " / " + pc(a7) + " %", std::min(r13, r7) > std::max(a13, a7)},
      {"Table 4.1", "Knowing the object positions does not help (13 vs 7 relative features within 3 points)",
       "98.29 vs 98.59 %", pc(r13) + " vs " + pc(r7) + " %", std::abs(r13 - r7) < 0.03},
      {"Table 4.1", "The Beta-LSTM reaches ~98 % per-step validation correct rate", "98.59 %", pc(std::max(r13, r7)) + " %",
       std::max(r13, r7) >= 0.95},
      {"Table 4.3", "The Beta-LSTM beats the goal-posterior baseline", "81.1 vs 72.7 %",
       pc(lstm) + " vs " + pc(base) + " %" + (lstm > base && lstm_lo <= base_hi ? " (95 % intervals overlap)" : ""),
       lstm > base},
      {"Table 4.3", "Blending the LSTM with the baseline beats both", "86.6 % vs 81.1 / 72.7 %",
       pc(blend) + " % vs " + pc(lstm) + " / " + pc(base) + " %", blend > std::max(lstm, base)},
      {"Table 4.4", "The autoencoder reconstructs the object masks almost exactly (test MSE ~1e-4)", "1.20E-04",
       tables::fmt(ae_loss, 6) + " (mean-mask predictor " + tables::fmt(mean_mask, 6) + ")", ae_loss < 1e-3},
      {"Table 4.6", "Over the whole episode the ray baseline beats the network", "58.1 vs 50.1 %",
       pc(ray_all) + " vs " + pc(mean_all) + " % (top component " + pc(top_all) + " %)", ray_all > mean_all},
      {"Table 4.6", "Before contact the network beats the ray baseline", "39.5 vs 36.9 %",
       pc(mean_b) + " vs " + pc(ray_b) + " % (top component " + pc(top_b) + " %)", mean_b > ray_b},
      {"Fig. 4.5", "The palm normal is predicted with a mean cosine similarity of ~0.95", "0.948 (18.55 deg)",
       tables::fmt(cosine, 3) + " (" + tables::fmt(std::acos(std::clamp(cosine, -1.0, 1.0)) * 180 / M_PI, 1) + " deg)",
       cosine >= 0.93},
  };

  // ---- REPORT.md -------------------------------------------------------------
  double summed = 0;
  for (const auto& r : results) summed += r.seconds;
  std::ostringstream md;
  md << "# Reproduction of the thesis - profile `" << p.name << "`\n\n";
  if (!p.description.empty()) md << p.description << "\n\n";
  md << "- Command: `teleintent reproduce --profile " << p.name << "` (profile file `" << p.file << "`, output `" << out
     << "`)\n- Commit: " << git_commit() << "\n- Written: " << now_utc() << "\n- Machine: " << machine()
     << "\n- Threads: " << p.threads << " per stage, sweep " << p.jobs << " workers x 1 thread"
     << (p.side_by_side ? "; the one-core stages (`--threads 1`) up to " + std::to_string(p.threads) + " side by side" : "")
     << "\n- Seed: each config's `seed` (1 unless the profile overrides it)\n- Wall time of all stages: "
     << tables::fmt(stages_wall_seconds(results) / 60, 1) << " min from the first stage's start to the last one's end ("
     << tables::fmt(summed / 60, 1) << " min summed over the stages; skipped stages count the span of the run that did them)\n\n";
  md << "## Stages\n\n| Stage | Command | Start (s) | Wall (s) | Peak RSS (MB) | Status | Commit |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const auto& r : results)
    md << "| " << r.stage << " | `" << r.command << "` | " << (r.started_s < 0 ? "-" : tables::fmt(r.started_s, 1)) << " | "
       << tables::fmt(r.seconds, 1) << " | " << tables::fmt(r.peak_rss_mb, 0) << " | " << r.status << " | " << r.commit
       << " |\n";
  md << "\nStart: seconds after this run's first stage started (- for a stage skipped as done before). Peak RSS: the "
        "stage process's maximum resident set (wait4; for the sweep, its largest worker). Logs: `" << out
     << "/logs/`.\n\n";
  if (!p.shortened.empty()) {
    md << "## What this profile shortens compared with the thesis\n\n";
    for (const auto& s : p.shortened) md << "- " << s << "\n";
    md << "\n";
  }
  md << "## Claims of the thesis on the simulated data\n\n| Where | Claim | Thesis | Here | Reproduced |\n|---|---|---|---|---|\n";
  for (const auto& c : claims)
    md << "| " << c.where << " | " << c.claim << " | " << c.thesis << " | " << c.here << " | " << (c.holds ? "yes" : "no")
       << " |\n";
  md << "\nThe data are simulated (BRIEF §3), not the thesis's recordings, and the trainings are shortened as listed "
        "above. A claim that does not hold here is therefore either a way in which the simulated operator differs from "
        "the thesis's users or a consequence of the shortened training (the grasp network depends on the autoencoder's "
        "features: Tables 4.4 and 4.6 move together), not evidence against the thesis.\n\n";
  auto include = [&](const std::string& t) { md << read_text(out + "/tables/" + t + ".md") << "\n"; };
  md << "## Target-object prediction (thesis §4.1)\n\n";
  include(kSweepTable);
  include(kRecipeTable);
  for (const auto& t : kTargetTables) include(t);
  for (const auto& f : kTargetFigures) md << "![" << f << "](figures/" << f << ".png)\n";
  md << "\n## Other operators (beyond the thesis)\n\nThe shipped configs train on the operator zoo "
        "(configs/sim/pick_place_zoo.yaml: seven simulated operator styles, docs/simulator.md), so that no single "
        "operator's habits are learned as the task. Below: the shipped configs as shipped; the models of Table 4.3 "
        "(default operator only) per style; the shipped recipe trained without each style in turn.\n\n";
  include(kShippedTable);
  include(kStyleTable);
  if (!p.styles.empty()) include(kTransferTable);
  if (have_reference) include(kReferenceTable);
  else if (!p.reference_lstm.empty())
    md << "The comparison with the plain PyTorch reference needs " << p.reference_lstm
       << ", which scripts/reference_beta_lstm.py writes (python3-torch; docs/reproduce.md).\n\n";
  md << "\n## Shared autonomy in closed loop (beyond the thesis)\n\nThe shipped predictors drive an assistance "
        "policy in closed loop with the simulated operator of every style (configs/assist/zoo.yaml; the loop, the "
        "arbitrations and the metrics: docs/assist.md), each row paired with no assistance on the same scenes. Run "
        "folder: `" << assist_dir << "`.\n\n";
  for (const auto& t : kAssistTables) include(t);
  for (const auto& f : kAssistFigures) md << "![" << f << "](figures/" << f << ".png)\n";
  md << "\n## Point-of-grasp prediction (thesis §4.2)\n\n";
  for (const auto& t : kGraspTables) include(t);
  include(kAblationTable);
  for (const auto& f : kGraspFigures) md << "![" << f << "](figures/" << f << ".png)\n";
  md << "\n## Files\n\n`manifest.json` lists the " << manifest_files(p).size()
     << " files this report must contain; `teleintent reproduce --check " << out
     << "` fails on a missing one or a NaN cell. Evaluation run folders: `" << target_dir << "`, `" << zoo_dir << "`, `"
     << grasp_dir << "`, `" << hand_dir << "`.\n";
  write_file_atomic(out + "/REPORT.md", md.str());
  const json::Json manifest = {{"profile", p.name}, {"commit", git_commit()}, {"files", manifest_files(p)}};
  write_file_atomic(out + "/manifest.json", json::text(manifest, 1));
}

}  // namespace

namespace {

// The value of a stage's last `--set KEY=VALUE` for `key`, or "".
std::string set_value(const std::vector<std::string>& args, const std::string& key) {
  std::string v;
  for (size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == "--set" && args[i + 1].rfind(key + "=", 0) == 0) v = args[i + 1].substr(key.size() + 1);
  return v;
}

// What a finished stage wrote for later stages and the report: the data file
// or sweep folder its `out` names, or the newest folder of its run name (a
// `name=` override, else its config's `name`) under OUT/runs.
std::string stage_output(const Stage& st, const Profile& p) {
  const auto args = stage_args(st, p);
  if (st.command == "simulate" || st.command == "sweep") {
    const std::string out = set_value(args, "out");
    if (out.empty()) throw std::logic_error("reproduce: stage " + st.name + " names no out= file");
    return out;
  }
  std::string name = set_value(args, "name");
  if (name.empty()) name = YAML::LoadFile(st.config)["name"].as<std::string>();
  return latest_run(p.out + "/runs", name, "config.yaml");
}

// The first of `outputs` that is gone (not a file with bytes, nor a folder
// with something in it), or "".
std::string missing_output(const std::vector<std::string>& outputs) {
  for (const auto& o : outputs) {
    std::error_code ec;
    const bool folder = fs::is_directory(o, ec) && !fs::is_empty(o, ec);
    if (!(folder || (fs::is_regular_file(o, ec) && fs::file_size(o, ec) > 0))) return o;
  }
  return "";
}

// A stage record as reproduce wrote it (strict JSON), or why it is not one:
// such a record is damaged, and its stage runs again.
std::string record_problem(const json::Json& y, const Profile& p) {
  if (!y.is_object()) return "not a JSON object";
  if (!y.contains("rc") || !y["rc"].is_number_integer()) return "'rc' is not an integer";
  if (!y.contains("command") || !y["command"].is_string()) return "'command' is not a string";
  for (const char* k : {"seconds", "peak_rss_mb"})
    if (!y.contains(k) || !y[k].is_number() || !(y[k].get<double>() >= 0 && y[k].get<double>() < 1e9))
      return std::string("'") + k + "' is not a number >= 0";
  if (y.contains("commit") && (!y["commit"].is_string() || !std::regex_match(y["commit"].get<std::string>(), std::regex("[A-Za-z0-9._-]{1,64}"))))
    return "'commit' is not a commit id";
  if (y.contains("config_hash") && !y["config_hash"].is_string()) return "'config_hash' is not a string";
  if (y.contains("run") != y.contains("started_s")) return "'run' and 'started_s' come together";
  if (y.contains("run") && !y["run"].is_string()) return "'run' is not a string";
  if (y.contains("started_s") && (!y["started_s"].is_number() || !(y["started_s"].get<double>() >= 0 && y["started_s"].get<double>() < 1e9)))
    return "'started_s' is not a number >= 0";
  if (!y.contains("outputs")) return "";  // records written before outputs were kept
  if (!y["outputs"].is_array() || y["outputs"].empty()) return "'outputs' is not a list of paths";
  const std::string inside = (fs::path(p.out) / "").lexically_normal().string();
  for (const auto& o : y["outputs"])
    if (!o.is_string() || fs::path(o.get<std::string>()).lexically_normal().string().rfind(inside, 0) != 0)
      return "'outputs' names a path outside " + p.out;
  return "";
}

// A stage finished before with this command and config, and what it wrote is
// still there: its record's figures.
bool done_before(const Stage& st, const Profile& p, const std::string& rec, StageResult& r) {
  std::error_code ec;
  if (!fs::exists(rec, ec)) return false;
  const json::Json y = fs::is_regular_file(rec, ec) ? json::Json::parse(read_text(rec), nullptr, false) : json::Json();
  if (const std::string why = record_problem(y, p); !why.empty()) {
    spdlog::warn("stage {}: its record {} is damaged ({}); run again", st.name, rec, why);
    return false;
  }
  if (y["rc"].get<int64_t>() != 0 || y["command"].get<std::string>() != r.command) return false;
  // records written before config hashes were kept (no key) only match on the command
  if (y.contains("config_hash") && y["config_hash"].get<std::string>() != hex64(file_hash(st.config))) return false;
  std::string gone;
  if (y.contains("outputs")) {
    gone = missing_output(y["outputs"].get<std::vector<std::string>>());
  } else {  // records written before outputs were kept: the output the stage would write now
    try {
      gone = missing_output({stage_output(st, p)});
    } catch (const ConfigError& e) {  // no run folder of its name
      gone = e.what();
    }
  }
  if (!gone.empty()) {
    spdlog::info("stage {}: its output is gone ({}), run again", st.name, gone);
    return false;
  }
  r.status = "skipped (done before)";
  r.seconds = y["seconds"].get<double>();
  r.peak_rss_mb = y["peak_rss_mb"].get<double>();
  r.commit = y.contains("commit") ? y["commit"].get<std::string>() : "unknown";
  if (y.contains("run") && y.contains("started_s")) r.first_run = y["run"].get<std::string>(), r.first_started_s = y["started_s"].get<double>();
  return true;
}

// The index of the stage named `name`, which stage i reads: it must come earlier.
size_t input_stage(const std::vector<Stage>& st, size_t i, const std::string& name) {
  const auto it = std::find_if(st.begin(), st.end(), [&](const Stage& s) { return s.name == name; });
  const size_t k = static_cast<size_t>(it - st.begin());
  if (it == st.end() || k >= i)
    throw std::logic_error("reproduce: stage " + st[i].name + " reads " + name + ", which is not an earlier stage");
  return k;
}

// The scheduler's jobs for the stages `runs` (indices in `st`, ascending);
// `after` only on stages that run (a skipped stage's outputs are there already).
std::vector<Job> stage_jobs(const std::vector<Stage>& st, const std::vector<size_t>& runs, const Profile& p,
                            const std::vector<StageResult>& results) {
  std::vector<Job> jobs;
  for (const size_t i : runs) {
    Job j{stage_args(st[i], p), results[i].log, {}, one_core(st[i], p) ? 1 : p.threads, one_core(st[i], p)};
    for (const auto& name : st[i].after) {
      const auto at = std::find(runs.begin(), runs.end(), input_stage(st, i, name));
      if (at != runs.end()) j.after.push_back(static_cast<size_t>(at - runs.begin()));
    }
    jobs.push_back(std::move(j));
  }
  return jobs;
}

}  // namespace

double stages_wall_seconds(const std::vector<StageResult>& results) {
  double end = 0, alone = 0;
  std::map<std::string, std::pair<double, double>> earlier;  // run -> (first start, last end)
  for (const auto& r : results) {
    if (r.started_s >= 0) {
      end = std::max(end, r.started_s + r.seconds);
    } else if (r.first_run.empty() || r.first_started_s < 0) {
      alone += r.seconds;
    } else {
      auto [it, fresh] = earlier.try_emplace(r.first_run, r.first_started_s, r.first_started_s + r.seconds);
      if (!fresh)
        it->second = {std::min(it->second.first, r.first_started_s), std::max(it->second.second, r.first_started_s + r.seconds)};
    }
  }
  for (const auto& [run, span] : earlier) alone += span.second - span.first;
  return end + alone;
}

std::vector<StageResult> reproduce(const Profile& p, const std::string& binary, bool fresh) {
  const auto run_stages = profile_stages(p);
  for (const auto& st : run_stages)
    if (!fs::exists(st.config))
      throw ConfigError(st.config + ": missing (run reproduce from the repository root, where configs/ is)");
  if (fresh && fs::exists(p.out + "/stages"))  // only a reproduce folder, and only what reproduce writes
    for (const char* sub : {"runs", "sweeps", "stages", "logs", "data", "tables", "figures", "REPORT.md", "manifest.json"})
      fs::remove_all(p.out + "/" + sub);
  for (const char* sub : {"", "/stages", "/logs", "/runs", "/data"}) {  // a file in the way is one line, not a raw error
    std::error_code ec;
    if (!fs::create_directories(p.out + sub, ec) && !fs::is_directory(p.out + sub))
      throw IoError(p.out + sub + ": cannot make the folder (" + (ec ? ec.message() : "a file is in the way") + ")");
  }
  const size_t n = run_stages.size();
  std::vector<StageResult> results(n);
  // A stage runs when it has no record of this command and config, or when a
  // stage whose outputs it reads runs (`after`; then it would read new outputs).
  std::vector<size_t> runs;
  for (size_t i = 0; i < n; ++i) {
    StageResult& r = results[i];
    r.stage = run_stages[i].name;
    std::vector<std::string> shown{"teleintent"};
    const auto args = stage_args(run_stages[i], p);
    shown.insert(shown.end(), args.begin(), args.end());
    r.command = shell_join(shown);
    r.log = p.out + "/logs/" + r.stage + ".log";
    const bool input_runs = std::any_of(run_stages[i].after.begin(), run_stages[i].after.end(), [&](const auto& name) {
      return std::find(runs.begin(), runs.end(), input_stage(run_stages, i, name)) != runs.end();
    });
    if (!input_runs && done_before(run_stages[i], p, p.out + "/stages/" + r.stage + ".json", r))
      spdlog::info("stage {}/{} {}: done before, skipped", i + 1, n, r.stage);
    else
      runs.push_back(i);
  }
  const auto jobs = stage_jobs(run_stages, runs, p, results);
  const std::string run_id = invocation_id();
  for (const auto& j : jobs) std::ofstream truncate(j.log);
  JobEvents events;
  events.started = [&](size_t j) {
    spdlog::info("stage {}/{} {}: {}", runs[j] + 1, n, results[runs[j]].stage, results[runs[j]].command);
  };
  events.finished = [&](size_t j, const JobResult& jr) {
    const Stage& st = run_stages[runs[j]];
    StageResult& r = results[runs[j]];
    r.seconds = jr.seconds, r.peak_rss_mb = jr.peak_rss_mb, r.started_s = jr.started_s, r.rc = 0;
    r.status = "done";
    r.commit = git_commit();
    spdlog::info("stage {}/{} {}: done in {:.1f} s, peak RSS {:.0f} MB", runs[j] + 1, n, st.name, r.seconds, r.peak_rss_mb);
    const json::Json record = {{"stage", st.name},
                               {"command", r.command},
                               {"rc", 0},
                               {"seconds", json::number(r.seconds, 3)},
                               {"peak_rss_mb", json::number(r.peak_rss_mb, 1)},
                               {"commit", r.commit},
                               {"run", run_id},
                               {"started_s", json::number(r.started_s, 3)},
                               {"config_hash", hex64(file_hash(st.config))},
                               {"outputs", json::Json::array({stage_output(st, p)})}};
    write_file_atomic(p.out + "/stages/" + st.name + ".json", json::text(record));
  };
  size_t failed = jobs.size();
  const auto jr = run_jobs(binary, jobs, p.side_by_side ? p.threads : 1, events, &failed);
  if (failed < jobs.size()) {
    const StageResult& r = results[runs[failed]];
    std::string last, line;
    std::ifstream lg(r.log);
    while (std::getline(lg, line))
      if (!line.empty()) last = line;
    std::string stopped;
    for (size_t j = 0; j < jr.size(); ++j)
      if (jr[j].stopped) stopped += (stopped.empty() ? "; stopped beside it: " : ", ") + results[runs[j]].stage;
    throw Error("reproduce: stage " + r.stage + " failed (exit " + std::to_string(jr[failed].rc) + "): " + last +
                    " (log: " + r.log + stopped + "; rerun to resume: stages done are skipped)", 1);
  }
  write_report(p, results);
  return results;
}

std::vector<std::string> check_report(const std::string& dir) {
  std::vector<std::string> problems;
  const std::string man = dir + "/manifest.json";
  if (!fs::exists(man)) return {man + ": missing (not a reproduce report folder?)"};
  json::Json m;  // strict JSON, as reproduce writes it (YAML would also take a YAML manifest)
  try {
    m = json::Json::parse(read_text(man));
  } catch (const json::Json::exception& e) {
    return {man + ": not valid JSON: " + json::error_text(e)};
  }
  if (!m.is_object() || !m.contains("files") || !m["files"].is_array() || m["files"].empty()) return {man + ": no 'files' list"};
  // a NaN or infinity anywhere in a cell, e.g. "nan vs 62.8 %", not only a cell that is one
  const std::regex bad_cell(R"((^|[^A-Za-z])[-+]?(nan|inf|infinity)([^A-Za-z]|$))", std::regex::icase);
  const std::regex bad_json(R"([:\[,]\s*[-+]?(nan|inf)\b)", std::regex::icase);
  for (const auto& f : m["files"]) {
    const std::string name = f.is_string() ? f.get<std::string>() : "";
    // an entry is a path inside the report folder
    if (name.empty() || fs::path(name).is_absolute() || fs::path(name).lexically_normal().string().rfind("..", 0) == 0) {
      problems.push_back(man + ": entry " + clip_value(f.dump()) + " is not a path inside " + dir);
      continue;
    }
    const std::string path = dir + "/" + name;
    std::error_code ec;
    if (!fs::exists(path)) {
      problems.push_back(path + ": missing");
      continue;
    }
    if (!fs::is_regular_file(path, ec)) {
      problems.push_back(path + ": not a file");
      continue;
    }
    if (fs::file_size(path, ec) == 0) {
      problems.push_back(path + ": empty");
      continue;
    }
    const auto ext = fs::path(path).extension().string();
    if (ext != ".csv" && ext != ".md" && ext != ".json") continue;
    if (ext == ".json") {  // whole-document check: syntax, and numbers beyond double (1e999)
      try {
        const json::Json doc = json::Json::parse(read_text(path));
        (void)doc;
      } catch (const json::Json::exception& e) {
        problems.push_back(path + ": not valid JSON: " + json::error_text(e));
        continue;
      }
    }
    std::ifstream in(path);
    int ln = 0;
    for (std::string line; std::getline(in, line);) {
      ++ln;
      if (ext == ".json") {
        if (std::regex_search(line, bad_json)) problems.push_back(path + ": line " + std::to_string(ln) + ": NaN or inf value");
        continue;
      }
      // cells: CSV split on commas outside quotes; Markdown table rows on '|'
      if (ext == ".md" && (line.empty() || line[0] != '|')) continue;
      const char sep = ext == ".csv" ? ',' : '|';
      std::vector<std::string> cells{""};
      bool quoted = false;
      for (char c : line) {
        if (c == '"') quoted = !quoted;
        else if (c == sep && !quoted) cells.emplace_back();
        else cells.back() += c;
      }
      for (size_t c = 0; c < cells.size(); ++c)
        if (std::regex_search(cells[c], bad_cell))
          problems.push_back(path + ": line " + std::to_string(ln) + ", column " + std::to_string(ext == ".md" ? c : c + 1) +
                             ": NaN cell");
    }
  }
  return problems;
}

}  // namespace teleintent::sweep
