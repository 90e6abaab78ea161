#include "common.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "teleintent/core/error.h"

namespace teleintent::cli {

static std::vector<std::string> g_argv;

void set_argv(int argc, char** argv) { g_argv.assign(argv, argv + argc); }
const std::vector<std::string>& argv_copy() { return g_argv; }

void add_common_options(CLI::App* cmd, CommonOptions& o, const std::string& set_example) {
  cmd->add_option("-c,--config", o.config, "YAML config file (see configs/)")->check(non_empty())->check(CLI::ExistingFile);
  cmd->add_option("--set", o.sets, "dotted override KEY=VALUE, e.g. --set " + set_example + " (repeatable)")
      ->allow_extra_args(false);
  cmd->add_flag("--print-config", o.print_config, "print the resolved config (every default filled in) and exit");
  cmd->add_option("--seed", o.seed, "seed of all randomness (same as --set seed=N)")->check(non_empty());
  cmd->add_option("--threads", o.threads, "worker threads (same as --set threads=N)")->check(int_range(1, 256));
  cmd->add_option("--log-level", o.log_level, "trace|debug|info|warn|error|off (same as --set log_level=...)")
      ->check(non_empty());
}

void check_stdout_written() {
  if (std::fflush(stdout) != 0 || std::ferror(stdout))
    throw IoError(std::string("standard output: write failed: ") + std::strerror(errno));
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void require_run_folder(const RunCommon& c, const std::string& command) {
  if (!c.run_folder)
    throw ConfigError("config key 'run_folder': false, but " + command +
                      " writes its outputs into a run folder (run_folder: false is for simulate, whose --out file can stand alone)");
}

std::vector<std::string> overrides(const CommonOptions& o) {
  std::vector<std::string> v = o.sets;
  if (o.seed) v.push_back("seed=" + *o.seed);
  if (o.threads) v.push_back("threads=" + std::to_string(*o.threads));
  if (!o.log_level.empty()) v.push_back("log_level=" + o.log_level);
  return v;
}

}  // namespace teleintent::cli
