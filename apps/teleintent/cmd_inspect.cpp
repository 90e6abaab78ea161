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
  bool isolated = false;  // kept for old command lines: every read is isolated now (data/isolated_read.h)
};

int run_inspect(const InspectOptions& o) {
  logging::init("info");
  std::error_code ec;  // before the summary, not after it
  if (!o.plot_dir.empty() && std::filesystem::exists(o.plot_dir, ec) && !std::filesystem::is_directory(o.plot_dir, ec))
    throw IoError(o.plot_dir + ": --plot expects a folder for the PNGs; this exists and is not one");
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
  if (o.check_calibration && !s.has_baseline)
    throw DataError(o.file + ": --check-calibration: " +
                    (s.no_baseline.empty() ? std::string("a ") + data::scenario_name(ds.info.scenario) +
                                                 " file has no goal-posterior baseline (pick_place files do)"
                                           : "the baseline was " + s.no_baseline));
  if (o.check_calibration && !s.in_band()) {
    check_stdout_written();  // a lost summary is an I/O failure before it is a calibration verdict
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
  cmd->add_option("file", o->file, "HDF5 episode file (schema v1)")->required()->check(non_empty());
  auto* plot = cmd->add_option("--plot", o->plot_dir, "draw episodes (trajectory and speed profile) as PNG into this folder")
                   ->check(non_empty());
  cmd->add_option("--plot-episodes", o->plot_episodes, "how many episodes to draw (one per group first)")
      ->check(int_range(1, 1000))
      ->needs(plot);
  cmd->add_option("--seed", o->seed, "seed of the bootstrap intervals")->check(int_range(0, INT64_MAX));
  cmd->add_flag("--check-calibration", o->check_calibration,
                "exit 5 when the baseline falls outside the 65-80 % calibration band");
  cmd->add_flag("--isolated", o->isolated,
                "accepted for old command lines: every command now reads an HDF5 file in a child process first "
                "(docs/safety.md)");
  cmd->callback([&run, o] { run = [o] { return run_inspect(*o); }; });
}

}  // namespace teleintent::cli
