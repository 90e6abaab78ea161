// `teleintent assist`: shared autonomy in closed loop (docs/assist.md): the
// simulated operator with a predictor-driven policy and an arbitration, per
// predictor x arbitration on seeded scenes, into a run folder.
#include <cstdio>

#include "common.h"
#include "teleintent/assist/assist_run.h"
#include "teleintent/core/run_dir.h"

namespace teleintent::cli {

namespace {

int run_assist(const CommonOptions& o) {
  YAML::Node root = o.config.empty() ? YAML::Node(YAML::NodeType::Map) : config::load_file(o.config);
  for (const auto& s : overrides(o)) config::apply_override(root, s);
  auto cfg = naming_config_file(o, [&] { return config::resolve<assist::AssistRunConfig>(root); });
  if (o.print_config) return std::fputs(config::to_yaml(cfg).c_str(), stdout), 0;
  bool learned = false;
  for (const auto& p : cfg.assist.predictors) learned |= p != "none" && p != "oracle";
  // Resolve the input before creating the run folder: a bad input leaves nothing behind.
  naming_config_file(o, [&] {
    require_run_folder(cfg.common, "assist");
    if (learned)
      cfg.assist.blended_run = resolve_run_folder(cfg.assist.blended_run, cfg.common.runs_dir, "blended_mlp", "assist.blended_run");
    assist::check_assist_inputs(cfg);
  });
  logging::init(cfg.common.log_level);
  apply_thread_settings(cfg.common.compute_settings());
  auto run = create_run_dir(cfg.common.runs_dir, cfg.common.name, config::to_yaml(cfg), argv_copy());
  logging::add_file(run.dir + "/log.txt");
  const auto r = assist::run_assist(cfg, run.dir);
  for (const auto& row : r.rows)
    std::printf("%-9s %-13s success %5.1f %%  time %6.2f s  saved %+6.2f s [%+.2f, %+.2f] (%+.1f %%)  collisions %lld (in reach %lld)  wrong %lld\n",
                row.predictor.c_str(), row.arbitration.c_str(), 100 * row.success_rate.estimate, row.time_s.estimate,
                row.time_saved_s.estimate, row.time_saved_s.lo, row.time_saved_s.hi, 100 * row.time_saved_fraction,
                (long long)row.collisions, (long long)row.collisions_in_reach, (long long)row.wrong_object);
  std::printf("closed loop     %.1f s for %zu rows x %lld scenes\n", r.seconds, r.rows.size(), (long long)cfg.assist.episodes);
  std::printf("report          %s/REPORT.md (%zu files)\n", run.dir.c_str(), r.files.size());
  return 0;
}

}  // namespace

void check_assist_config(const YAML::Node& root) { config::resolve<assist::AssistRunConfig>(root); }

void register_assist(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("assist", "shared autonomy in closed loop: assistance driven by the predictors, scored against none");
  auto o = std::make_shared<CommonOptions>();
  add_common_options(cmd, *o, "assist.episodes=50");
  cmd->callback([&run, o] { run = [o] { return run_assist(*o); }; });
}

}  // namespace teleintent::cli
