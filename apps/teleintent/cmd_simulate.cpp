// `teleintent simulate`: write a simulated dataset (HDF5 schema v1) and print its summary.
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>

#include "common.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/progress.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/eval/dataset_summary.h"
#include "teleintent/sim/simulate.h"
#include "teleintent/sim/simulate_config.h"

namespace teleintent::cli {

namespace {

using sim::SimulateConfig;

// A file with an empty split is written (an all-test file is a held-out set
// for eval), with a warning naming the commands that will refuse it.
void warn_empty_splits(const data::Splits& s, const std::string& out) {
  if (!s.train.empty() && !s.val.empty() && !s.test.empty()) return;
  spdlog::warn("{}: an empty split (train {}, val {}, test {}): train refuses this file{} (sim.episodes, "
               "sim.splits.test_per_group, sim.splits.val_fraction)",
               out, s.train.size(), s.val.size(), s.test.size(),
               s.test.empty() ? ", and eval has no test episodes to score" : "; eval and predict read it");
}

int run_simulate(const CommonOptions& o, const std::string& out_flag, bool quiet) {
  auto ov = overrides(o);
  if (!out_flag.empty()) ov.push_back("out=" + out_flag);
  const auto cfg = config::load<SimulateConfig>(o.config, ov);
  if (o.print_config) {
    std::fputs(config::to_yaml(cfg).c_str(), stdout);
    return 0;
  }
  const auto& c = cfg.common;
  check_output_creatable(cfg.out);  // before the work, not after it
  logging::init(c.log_level);
  apply_thread_settings(c.compute_settings());
  if (c.run_folder) {
    const RunInfo run = create_run_dir(c.runs_dir, c.name, config::to_yaml(cfg), argv_copy());
    logging::add_file(run.dir + "/log.txt");
    spdlog::info("run folder {}", run.dir);
  }
  const bool grasp = cfg.sim.scenario == "grasp";
  const int64_t n = grasp ? cfg.sim.grasp.episodes() : cfg.sim.pick_place.episodes;
  spdlog::info("simulating {} {} episodes, seed {}, {} thread(s)", n, cfg.sim.scenario, c.seed, c.threads);
  const auto t0 = std::chrono::steady_clock::now();
  sim::PickPlaceDataset result;
  {
    Progress progress("simulate", n, quiet ? nullptr : stderr);
    if (grasp) result.dataset = sim::simulate_grasp(cfg.sim.grasp, static_cast<uint64_t>(c.seed), c.threads, &progress);
    else result = sim::simulate_pick_place(cfg.sim.pick_place, static_cast<uint64_t>(c.seed), c.threads, &progress);
  }
  const auto t1 = std::chrono::steady_clock::now();
  warn_empty_splits(result.dataset.splits, cfg.out);
  data::write_dataset(cfg.out, result.dataset, {cfg.gzip_level, c.threads});
  const auto t2 = std::chrono::steady_clock::now();
  const double sim_s = std::chrono::duration<double>(t1 - t0).count();
  const double write_s = std::chrono::duration<double>(t2 - t1).count();
  const auto bytes = std::filesystem::file_size(cfg.out);
  spdlog::info("wrote {} ({:.1f} MB): simulate {:.2f} s + write {:.2f} s = {:.2f} s", cfg.out, bytes / 1e6, sim_s,
               write_s, sim_s + write_s);
  const auto summary = eval::summarize(result.dataset, static_cast<uint64_t>(c.seed));
  std::printf("%s", eval::format_summary(summary).c_str());
  std::printf("written         %s (%.1f MB) in %.2f s (simulate %.2f s, write %.2f s)\n", cfg.out.c_str(), bytes / 1e6,
              sim_s + write_s, sim_s, write_s);
  return 0;
}

}  // namespace

void check_simulate_config(const YAML::Node& root) { config::resolve<SimulateConfig>(root); }

void register_simulate(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("simulate", "simulate a dataset of teleoperation episodes (HDF5 schema v1)");
  auto o = std::make_shared<CommonOptions>();
  auto out = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  add_common_options(cmd, *o, "sim.episodes=50");
  cmd->add_option("-o,--out", *out, "output file (same as --set out=FILE)")->check(non_empty());
  cmd->add_flag("-q,--quiet", *quiet, "no progress bar");
  cmd->callback([&run, o, out, quiet] { run = [o, out, quiet] { return run_simulate(*o, *out, *quiet); }; });
}

}  // namespace teleintent::cli
