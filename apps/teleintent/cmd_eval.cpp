// `teleintent eval`: score trained models on a data file's test split and
// write the thesis's tables and figures into a run folder.
#include <spdlog/spdlog.h>

#include "common.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/eval/target_eval.h"

namespace teleintent::cli {

namespace {
int run_eval(const CommonOptions& o) {
  auto cfg = config::load<eval::TargetEvalRunConfig>(o.config, overrides(o));
  if (o.print_config) return std::fputs(config::to_yaml(cfg).c_str(), stdout), 0;
  // Resolve the inputs before creating the run folder: a bad input leaves nothing behind.
  cfg.eval.lstm_run = eval::resolve_run(cfg.eval.lstm_run, cfg.common.runs_dir, "beta_lstm");
  cfg.eval.blended_run = eval::resolve_run(cfg.eval.blended_run, cfg.common.runs_dir, "blended_mlp");
  if (!cfg.eval.file.empty()) data::EpisodeReader check(cfg.eval.file);
  logging::init(cfg.common.log_level);
  apply_thread_settings(cfg.common.compute);
  const auto run = create_run_dir(cfg.common.runs_dir, cfg.common.name, config::to_yaml(cfg), argv_copy());
  logging::add_file(run.dir + "/log.txt");
  const auto r = eval::evaluate_target(cfg, run.dir);
  std::printf("episodes        %lld (%lld reach-phase steps), baseline beta %.3f /m\n", (long long)r.episodes,
              (long long)r.steps, r.baseline_beta);
  const double thesis[3] = {81.1, 72.7, 86.6};
  for (size_t m = 0; m < r.methods.size(); ++m) {
    const auto& s = r.methods[m];
    std::printf("%-16s correct %.1f %% [95 %% CI %.1f, %.1f] (thesis %.1f %%), NLL %.3f, Brier %.3f, ECE %.3f\n",
                s.method.c_str(), 100 * s.correct.estimate, 100 * s.correct.lo, 100 * s.correct.hi, thesis[m], s.nll,
                s.brier, s.ece);
  }
  std::printf("report          %s/REPORT.md (%zu files)\n", run.dir.c_str(), r.files.size());
  return 0;
}
}  // namespace

void register_eval(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("eval", "score trained models on a data file and write tables and figures");
  auto o = std::make_shared<CommonOptions>();
  add_common_options(cmd, *o);
  cmd->callback([&run, o] { run = [o] { return run_eval(*o); }; });
}

}  // namespace teleintent::cli
