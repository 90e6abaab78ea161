// Options every configurable subcommand shares, and the start-up sequence
// (resolve config -> logging -> threads -> run folder).
#pragma once
#include <CLI/CLI.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "../cli_checks.h"
#include "teleintent/core/config.h"
#include "teleintent/core/logging.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/threads.h"

namespace teleintent::cli {

using Runner = std::function<int()>;

struct CommonOptions {
  std::string config;
  std::vector<std::string> sets;
  bool print_config = false;
  std::optional<std::string> seed;  // checked by the config layer, as --set seed=N
  std::optional<int> threads;
  std::string log_level;
};

// set_example: a --set KEY=VALUE of this command, shown in its --help.
void add_common_options(CLI::App* cmd, CommonOptions& o, const std::string& set_example);
// --config file + --set overrides + flag shortcuts, in that order of precedence.
std::vector<std::string> overrides(const CommonOptions& o);
// f(), with a ConfigError about a key that came from the --config file naming
// that file (config::attribute_error), as config::load does: for commands
// that resolve their YAML themselves.
template <class F>
auto naming_config_file(const CommonOptions& o, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const ConfigError& e) {
    throw ConfigError(config::attribute_error(e.what(), o.config, overrides(o)));
  }
}
// run_folder: false is simulate's (its file alone); the commands whose
// outputs are a run folder refuse it rather than ignore it.
void require_run_folder(const RunCommon& c, const std::string& command);
// The full command line of this process (for run folders).
const std::vector<std::string>& argv_copy();
void set_argv(int argc, char** argv);

// Registered subcommands (one file each).
void register_simulate(CLI::App& app, Runner& run);
void register_inspect(CLI::App& app, Runner& run);
void register_train(CLI::App& app, Runner& run);
void register_eval(CLI::App& app, Runner& run);
void register_sweep(CLI::App& app, Runner& run);
void register_reproduce(CLI::App& app, Runner& run);
void register_predict(CLI::App& app, Runner& run);
void register_bench(CLI::App& app, Runner& run);
void register_import(CLI::App& app, Runner& run);
void register_assist(CLI::App& app, Runner& run);

std::string read_text(const std::string& path);  // "" when missing

// Resolves a `train` config (its model kind's keys and values) without
// training and returns its model kind; a ConfigError names the bad key
// (cmd_train.cpp).
std::string check_train_config(const YAML::Node& root);
// The same for the other commands a reproduction stage runs (each in its
// command's file): resolved without reading the inputs, which a stage's
// earlier stages have not written yet.
void check_simulate_config(const YAML::Node& root);
void check_eval_config(const YAML::Node& root);
void check_assist_config(const YAML::Node& root);
// A sweep file with its --set overrides, and every point's train config.
void check_sweep_config(const std::string& file, const std::vector<std::string>& sets);


// IoError when what was printed on standard output could not be written (a
// full disk, a closed pipe): results lost are a failure, not a success.
void check_stdout_written();

}  // namespace teleintent::cli
