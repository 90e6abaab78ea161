// `teleintent inspect FILE`: validate an episode file, print its summary and
// the baseline calibration guard; optionally draw episodes.
#include <spdlog/spdlog.h>

#include "common.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/eval/dataset_summary.h"
#include "teleintent/eval/episode_plots.h"

namespace teleintent::cli {

namespace {
struct InspectOptions {
  std::string file;
  std::string plot_dir;
  int plot_episodes = 6;
  int64_t seed = 1;
  bool check_calibration = false;
};

int run_inspect(const InspectOptions& o) {
  logging::init("info");
  apply_thread_settings({});
  const data::Dataset ds = data::read_dataset(o.file);
  std::printf("file            %s: valid (schema %s v%lld.%lld, generator '%s')\n", o.file.c_str(),
              ds.info.schema.c_str(), (long long)ds.info.version, (long long)ds.info.minor, ds.info.generator.c_str());
  const auto s = eval::summarize(ds, static_cast<uint64_t>(o.seed));
  std::printf("%s", eval::format_summary(s).c_str());
  if (!o.plot_dir.empty()) {
    const auto pngs = eval::plot_episodes(ds, o.plot_dir, o.plot_episodes);
    for (const auto& p : pngs) std::printf("plot            %s\n", p.c_str());
  }
  if (o.check_calibration && s.has_baseline && !s.in_band()) {
    std::fprintf(stderr, "teleintent: error: %s: baseline reach-phase correct rate %.1f %% outside the calibration band\n",
                 o.file.c_str(), 100 * s.test_rate.estimate);
    return 5;
  }
  return 0;
}
}  // namespace

void register_inspect(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("inspect", "validate an episode file and print its summary");
  auto o = std::make_shared<InspectOptions>();
  cmd->add_option("file", o->file, "HDF5 episode file (schema v1)")->required();
  cmd->add_option("--plot", o->plot_dir, "draw episodes (trajectory and speed profile) as PNG into this folder");
  cmd->add_option("--plot-episodes", o->plot_episodes, "how many episodes to draw (one per group first)")
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--seed", o->seed, "seed of the bootstrap intervals");
  cmd->add_flag("--check-calibration", o->check_calibration,
                "exit 5 when the baseline falls outside the 65-80 % calibration band");
  cmd->callback([&run, o] { run = [o] { return run_inspect(*o); }; });
}

}  // namespace teleintent::cli
