// `teleintent reproduce`: the whole thesis in one command (simulate, train,
// evaluate, sweep, REPORT.md), and `--check` of a report folder.
#include <spdlog/spdlog.h>

#include <filesystem>

#include "common.h"
#include "teleintent/core/error.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/sweep/reproduce.h"
#include "teleintent/sweep/sweep.h"

namespace fs = std::filesystem;

namespace teleintent::cli {

namespace {
struct ReproduceOptions {
  std::string profile = "quick", config, out, check;
  std::vector<std::string> sets;
  bool fresh = false, dry_run = false;
};

// One stage's command line resolved as its command would resolve it: the
// base config, then its --set and --threads in order (reproduce writes the
// rest: -q, --jobs).
void check_stage_config(const std::vector<std::string>& args) {
  std::string file;
  std::vector<std::string> sets;
  for (size_t i = 1; i + 1 < args.size(); ++i) {
    if (args[i] == "--config") file = args[++i];
    else if (args[i] == "--set") sets.push_back(args[++i]);
    else if (args[i] == "--threads") sets.push_back("threads=" + args[++i]);
  }
  const std::string& command = args.front();
  if (command == "sweep") return check_sweep_config(file, sets);
  YAML::Node root = config::load_file(file);
  for (const auto& s : sets) config::apply_override(root, s);
  if (command == "simulate") check_simulate_config(root);
  else if (command == "train") check_train_config(root);
  else if (command == "eval") check_eval_config(root);
  else if (command == "assist") check_assist_config(root);
  else throw Error("reproduce: stage command '" + command + "' has no config check");
}

// Every stage's config, the profile's `set` included, before the first stage
// runs: a bad key or value is one error now, not a failure after the stages
// before it have run (a paper reproduction's first hour).
// A bad value that reproduce's own --set gave the stage is named by that
// --set, not blamed on the profile file.
void check_stage_configs(const sweep::Profile& p, const std::vector<std::string>& sets) {
  for (const auto& st : sweep::profile_stages(p)) {
    try {
      check_stage_config(sweep::stage_args(st, p));
    } catch (const ConfigError& e) {
      std::vector<std::string> typed, given;  // the --set overrides this stage takes, as its own keys and as typed
      for (const auto& name : sweep::stage_setting_names(st))
        for (const auto& s : sets)
          if (const std::string prefix = "stages." + name + ".set."; s.rfind(prefix, 0) == 0)
            typed.push_back(s.substr(prefix.size())), given.push_back(s);
      const std::string what = e.what();
      for (size_t i = 0; i < typed.size() && what.find("key '") != std::string::npos; ++i)
        if (config::attribute_error(what, "<file>", {typed[i]}) == what)
          throw ConfigError("stage " + st.name + " (" + st.config + " with --set " + given[i] + "): " + what);
      throw ConfigError(p.file + ": stage " + st.name + " (" + st.config + " with the profile's settings): " + e.what());
    }
  }
}

int run_reproduce(const ReproduceOptions& o) {
  logging::init("info");
  if (!o.check.empty()) {
    std::error_code ec;
    const auto st = std::filesystem::status(o.check, ec);
    if (st.type() != std::filesystem::file_type::directory)
      throw IoError("--check " + o.check + ": " +
                    (st.type() == std::filesystem::file_type::not_found ? "no such folder"
                     : ec                                                 ? ec.message()
                                                                          : "not a folder") +
                    ", expected a report folder");
    const auto problems = sweep::check_report(o.check);
    for (const auto& p : problems) std::fprintf(stderr, "teleintent: error: %s\n", p.c_str());
    if (!problems.empty()) return kExitFailure;
    std::printf("check passed    %s: every manifest file present, no NaN cell\n", o.check.c_str());
    return 0;
  }
  auto p = sweep::load_profile(o.config.empty() ? sweep::profile_file(o.profile) : o.config, o.sets);
  if (!o.out.empty()) {
    if (!sweep::usable_out_folder(o.out))
      throw ConfigError("--out " + o.out + ": expected a folder for the reproduction (not empty, '.' or '/')");
    p.out = o.out;
  }
  // what the run's first step would refuse, also for --dry-run: a file at --out or above it
  for (fs::path d = fs::absolute(p.out); !d.empty() && d != d.root_path(); d = d.parent_path()) {
    std::error_code ec;
    if (fs::exists(d, ec) && !fs::is_directory(d, ec))
      throw IoError(p.out + ": cannot make the folder (a file is in the way: " + d.string() + ")");
  }
  check_stage_configs(p, o.sets);
  if (o.dry_run) {  // what would run, nothing written
    for (const auto& st : sweep::profile_stages(p)) {
      std::vector<std::string> argv{"teleintent"};
      for (const auto& a : sweep::stage_args(st, p)) argv.push_back(a);
      std::printf("%-24s %s\n", st.name.c_str(), shell_join(argv).c_str());  // quoted for a shell, as in the stage records
    }
    std::printf("settings ok     %zu stages of %s into %s (nothing ran)\n", sweep::profile_stages(p).size(), p.file.c_str(),
                p.out.c_str());
    check_stdout_written();
    return 0;
  }
  const auto binary = std::filesystem::read_symlink("/proc/self/exe").string();
  const auto results = sweep::reproduce(p, binary, o.fresh);
  for (const auto& r : results)
    std::printf("%-24s %8.1f s %8.0f MB  %s\n", r.stage.c_str(), r.seconds, r.peak_rss_mb, r.status.c_str());
  std::printf("report          %s/REPORT.md (%.1f min of stages)\n", p.out.c_str(), sweep::stages_wall_seconds(results) / 60);
  // the report's own --check: a NaN cell (a number that is text or null in a
  // result file the report reads) leaves a report that is written but not sound
  const auto problems = sweep::check_report(p.out);
  for (const auto& pr : problems) std::fprintf(stderr, "teleintent: error: %s\n", pr.c_str());
  return problems.empty() ? 0 : kExitData;
}
}  // namespace

void register_reproduce(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("reproduce", "run every stage of the thesis (simulate, train, eval, sweep) into one REPORT.md");
  auto o = std::make_shared<ReproduceOptions>();
  auto* profile = cmd->add_option("-p,--profile", o->profile, "profile: quick (minutes) | paper (thesis sizes), configs/reproduce/NAME.yaml")
      ->check(non_empty())->check(CLI::IsMember({"quick", "paper"}));
  auto* config = cmd->add_option("-c,--config", o->config, "a profile file of your own instead of --profile")
      ->check(non_empty())->check(CLI::ExistingFile)
      ->excludes(profile);
  auto* sets = cmd->add_option("--set", o->sets, "override a profile key, e.g. --set stages.train_beta_lstm.set.train.epochs=3");
  auto* out = cmd->add_option("-o,--out", o->out, "output folder (default: the profile's out, experiments/reproduce/NAME)")
                  ->check(non_empty());
  auto* fresh = cmd->add_flag("--fresh", o->fresh, "rerun every stage (default: skip the stages finished before)");
  auto* dry = cmd->add_flag("--dry-run", o->dry_run, "only check every stage's settings and print its command; run nothing");
  cmd->add_option("--check", o->check, "only check a report folder: every manifest file present, no NaN cell")
      ->check(non_empty())
      ->excludes(profile)
      ->excludes(config)
      ->excludes(sets)
      ->excludes(out)
      ->excludes(fresh)
      ->excludes(dry);
  cmd->callback([&run, o] { run = [o] { return run_reproduce(*o); }; });
}

}  // namespace teleintent::cli
