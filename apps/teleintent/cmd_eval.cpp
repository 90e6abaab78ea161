// `teleintent eval`: score trained models on a data file's test split and
// write the thesis's tables and figures into a run folder.
#include <spdlog/spdlog.h>

#include "common.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/core/text.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/eval/grasp_eval.h"
#include "teleintent/eval/target_eval.h"

namespace teleintent::cli {

namespace {

// After the inputs were resolved (a bad input leaves nothing behind): checks
// eval.file, applies logging and threads, creates the run folder.
template <class Cfg>
RunInfo open_eval_run(const Cfg& cfg) {
  if (!cfg.eval.file.empty()) data::EpisodeReader check(cfg.eval.file);
  logging::init(cfg.common.log_level);
  apply_thread_settings(cfg.common.compute_settings());
  auto run = create_run_dir(cfg.common.runs_dir, cfg.common.name, config::to_yaml(cfg), argv_copy());
  logging::add_file(run.dir + "/log.txt");
  return run;
}

int run_grasp_eval(const YAML::Node& root, const CommonOptions& o) {
  auto cfg = naming_config_file(o, [&] { return config::resolve<eval::GraspEvalRunConfig>(root); });
  naming_config_file(o, [&] { require_run_folder(cfg.common, "eval"); });
  if (o.print_config) return std::fputs(config::to_yaml(cfg).c_str(), stdout), 0;
  cfg.eval.mdn_run = naming_config_file(
      o, [&] { return eval::resolve_run(cfg.eval.mdn_run, cfg.common.runs_dir, "lstm_mdn", "mdn_run"); });
  const auto run = open_eval_run(cfg);
  const auto r = eval::evaluate_grasp(cfg, run.dir);
  std::printf("episodes        %lld (%lld steps)\n", (long long)r.episodes, (long long)r.steps);
  for (const auto& s : r.methods) {
    std::printf("%-24s all %.1f %% [%.1f, %.1f] (thesis %s), before contact %.1f %% [%.1f, %.1f] (thesis %s)\n",
                s.method.c_str(), 100 * s.all.estimate, 100 * s.all.lo, 100 * s.all.hi, s.thesis_all.c_str(),
                100 * s.before.estimate, 100 * s.before.lo, 100 * s.before.hi, s.thesis_before.c_str());
  }
  std::printf("palm cosine     %.3f [%.3f, %.3f] = %.1f deg (thesis 0.948 = 18.55 deg)\n", r.cosine.estimate, r.cosine.lo,
              r.cosine.hi, r.angle_deg);
  const auto &na = r.network_minus_ray_all, &nb = r.network_minus_ray_before;
  std::printf("network - ray   all %+.1f points [95 %% CI %+.1f, %+.1f], before contact %+.1f [%+.1f, %+.1f] (paired over "
              "episodes; the network's prediction: %s)\n",
              100 * na.estimate, 100 * na.lo, 100 * na.hi, 100 * nb.estimate, 100 * nb.lo, 100 * nb.hi,
              r.network == "mixture_mean" ? "mixture mean" : "x encoder mask");
  std::printf("report          %s/REPORT.md (%zu files)\n", run.dir.c_str(), r.files.size());
  return 0;
}

// eval.task: target (the default) or grasp.
bool grasp_task(const YAML::Node& root) {
  const YAML::Node task = root["eval"] && root["eval"].IsMap() ? root["eval"]["task"] : YAML::Node();
  const std::string kind = task && task.IsScalar() ? task.as<std::string>() : "target";
  if (kind != "target" && kind != "grasp")
    throw ConfigError("config key 'eval.task': expected one of target|grasp, got '" + clip_value(kind) + "'");
  return kind == "grasp";
}

int run_eval(const CommonOptions& o) {
  YAML::Node root = o.config.empty() ? YAML::Node(YAML::NodeType::Map) : config::load_file(o.config);
  for (const auto& s : overrides(o)) config::apply_override(root, s);
  if (naming_config_file(o, [&] { return grasp_task(root); })) return run_grasp_eval(root, o);
  auto cfg = naming_config_file(o, [&] { return config::resolve<eval::TargetEvalRunConfig>(root); });
  naming_config_file(o, [&] { require_run_folder(cfg.common, "eval"); });
  if (o.print_config) return std::fputs(config::to_yaml(cfg).c_str(), stdout), 0;
  // Resolve the inputs before creating the run folder: a bad input leaves nothing behind.
  naming_config_file(o, [&] {
    cfg.eval.lstm_run = eval::resolve_run(cfg.eval.lstm_run, cfg.common.runs_dir, "beta_lstm", "lstm_run");
    cfg.eval.blended_run = eval::resolve_run(cfg.eval.blended_run, cfg.common.runs_dir, "blended_mlp", "blended_run");
  });
  const auto run = open_eval_run(cfg);
  const auto r = eval::evaluate_target(cfg, run.dir);
  std::printf("episodes        %lld (%lld reach-phase steps), baseline beta %.3f /m\n", (long long)r.episodes,
              (long long)r.steps, r.baseline_beta);
  for (const auto& s : r.methods) {
    std::printf("%-16s correct %.1f %% [95 %% CI %.1f, %.1f] (thesis %.1f %%), NLL %.3f, Brier %.3f, ECE %.3f\n",
                s.method.c_str(), 100 * s.correct.estimate, 100 * s.correct.lo, 100 * s.correct.hi, s.thesis_rate, s.nll,
                s.brier, s.ece);
  }
  for (const auto& d : r.paired)
    std::printf("%-16s %+.1f points [95 %% CI %+.1f, %+.1f] (paired over episodes)\n", (d.a + " - " + d.b).c_str(),
                100 * d.diff.estimate, 100 * d.diff.lo, 100 * d.diff.hi);
  std::printf("report          %s/REPORT.md (%zu files)\n", run.dir.c_str(), r.files.size());
  return 0;
}
}  // namespace

void check_eval_config(const YAML::Node& root) {
  if (grasp_task(root)) config::resolve<eval::GraspEvalRunConfig>(root);
  else config::resolve<eval::TargetEvalRunConfig>(root);
}

void register_eval(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("eval", "score trained models on a data file and write tables and figures (eval.task: target | grasp)");
  auto o = std::make_shared<CommonOptions>();
  add_common_options(cmd, *o, "eval.bootstrap=200");
  cmd->callback([&run, o] { run = [o] { return run_eval(*o); }; });
}

}  // namespace teleintent::cli
