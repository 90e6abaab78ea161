// `teleintent sweep`: run a config-driven sweep (workers, shards, resume) and
// collect its results into one table.
#include <spdlog/spdlog.h>

#include <filesystem>

#include "common.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/sweep/sweep.h"

namespace teleintent::cli {

namespace {
struct SweepOptions {
  std::string config;
  std::vector<std::string> sets;
  int jobs = 1;
  std::string shard = "0/1";
  bool collect_only = false;
  bool no_collect = false;
};

// Every point's train config resolved before anything is written: a bad key or
// value in the sweep file is one error, not a failed point each.
void check_points(const sweep::Spec& spec) {
  using runs::ModelTask;
  for (const auto& p : spec.points) {
    YAML::Node root = config::load_file(spec.base);
    std::string kind;
    try {
      for (const auto& kv : p.overrides) config::apply_override(root, kv);
      kind = check_train_config(root);
    } catch (const ConfigError& e) {
      // a key the point's overrides did not set came from the base config: say so
      const std::string what = config::attribute_error(e.what(), spec.base, p.overrides);
      throw ConfigError(spec.file + ": point " + std::to_string(p.index) + " (" + p.label + "): " +
                        (what.rfind(spec.base, 0) == 0 ? "base " + what : what));
    }
    // only the Beta sequence models write the scores.json rates a sweep collects
    if (runs::find_model_kind(kind, "model.kind").task != ModelTask::kTargetSequence)
      throw ConfigError(spec.file + ": point " + std::to_string(p.index) + " (" + p.label + "): a " + kind +
                        " config; a sweep trains " + runs::kind_list(ModelTask::kTargetSequence) +
                        " models, whose scores.json it collects");
  }
}

}  // namespace

void check_sweep_config(const std::string& file, const std::vector<std::string>& sets) {
  check_points(sweep::load(file, sets));
}

namespace {

int run_sweep(const SweepOptions& o) {
  logging::init("info");
  const auto spec = sweep::load(o.config, o.sets);
  const auto shard = sweep::parse_shard(o.shard);
  if (!o.collect_only) check_points(spec);
  int failed = 0;
  if (!o.collect_only) {
    const auto binary = std::filesystem::read_symlink("/proc/self/exe").string();
    for (const auto& r : sweep::run(spec, o.jobs, shard, binary)) {
      std::printf("point %3d  %-40s %s\n", r.point.index, r.point.label.c_str(), r.status.c_str());
      failed += r.status.rfind("failed", 0) == 0;
    }
  }
  if (o.collect_only && !std::filesystem::is_directory(spec.out + "/points"))
    throw IoError(spec.out + ": no sweep here (no points/ folder): run the sweep without --collect first");
  if (!o.no_collect) {
    const auto res = sweep::collect(spec, o.collect_only);
    int done = 0;
    int damaged = 0;
    for (const auto& r : res) done += r.status == "done";
    for (const auto& r : res) {
      if (r.status.rfind("damaged", 0) != 0) continue;
      ++damaged;
      const size_t open = r.status.find('(');
      std::fprintf(stderr, "teleintent: error: %s/%s/scores.json: %s\n", spec.out.c_str(), r.point.dir().c_str(),
                   r.status.substr(open + 1, r.status.size() - open - 2).c_str());
    }
    std::printf("results         %s/results.md (%d of %zu points done)\n", spec.out.c_str(), done, res.size());
    if (damaged && !failed) return kExitData;  // the table names them; their numbers are left out
  }
  if (failed) {
    std::fprintf(stderr, "teleintent: error: %d sweep point(s) failed (see their logs in %s/points/)\n", failed,
                 spec.out.c_str());
    return kExitFailure;
  }
  return 0;
}
}  // namespace

void register_sweep(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("sweep", "run a config-driven sweep of training runs and collect one results table");
  auto o = std::make_shared<SweepOptions>();
  cmd->add_option("-c,--config", o->config, "sweep file (see configs/sweeps/)")->required()->check(non_empty())->check(CLI::ExistingFile);
  cmd->add_option("--set", o->sets, "override a key of the sweep file, e.g. --set set.train.epochs=5");
  cmd->add_option("-j,--jobs", o->jobs, "worker processes on this machine (each pinned to one BLAS thread)")
      ->check(int_range(1, 256));
  cmd->add_option("--shard", o->shard, "run only points with index % N == i (i/N), e.g. a Slurm array task");
  auto* collect = cmd->add_flag("--collect", o->collect_only, "only merge the results present (after shards finished)");
  cmd->add_flag("--no-collect", o->no_collect, "do not write the results table (shard workers)")->excludes(collect);
  cmd->callback([&run, o] { run = [o] { return run_sweep(*o); }; });
}

}  // namespace teleintent::cli
