// teleintent: predict a teleoperator's intent from hand motion.
// Thin front end: each subcommand lives in its own cmd_*.cpp file.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>

#include "common.h"
#include "teleintent/core/allocator.h"
#include "teleintent/core/error.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/core/signals.h"
#include "teleintent/data/h5_store.h"

namespace {
// CLI11 answers a mistyped command with "A subcommand is required": the
// first word (before any option) that is no command of its parent, named with
// the commands expected there; "" when every command word is known.
std::string unknown_command(CLI::App& app, int argc, char** argv) {
  CLI::App* cur = &app;
  for (int i = 1; i < argc && argv[i][0] != '-'; ++i) {
    const auto subs = cur->get_subcommands([](CLI::App*) { return true; });
    if (subs.empty()) break;
    const auto it = std::find_if(subs.begin(), subs.end(), [&](CLI::App* s) { return s->check_name(argv[i]); });
    if (it == subs.end()) {
      std::string names;
      for (const auto* s : subs) names += (names.empty() ? "" : ", ") + s->get_name();
      return "unknown command '" + std::string(argv[i]) + "' (expected one of: " + names + ")";
    }
    cur = *it;
  }
  return "";
}
// rc, or kExitIo when rc is 0 but standard output could not be written.
int checked_stdout(int rc) {
  if (rc != 0) return rc;
  try {
    teleintent::cli::check_stdout_written();
  } catch (const teleintent::Error& e) {
    std::fprintf(stderr, "teleintent: error: %s\n", e.what());
    return e.exit_code();
  }
  return rc;
}
}  // namespace

int main(int argc, char** argv) {
  using namespace teleintent;
  if (const auto a = tune_allocator(); a.bad_value) {  // before the first tensor: docs/performance.md "Allocator"
    std::fprintf(stderr, "teleintent: error: %s\n", a.reason.c_str());
    return kExitUsage;
  }
  cli::set_argv(argc, argv);
  install_signal_cleanup();  // SIGINT / SIGTERM: remove temporary files, exit 130 / 143
  CLI::App app{"teleintent: predict a teleoperator's intent (target object, point of grasp) from hand motion"};
  app.set_version_flag("--version", version_string());
  app.require_subcommand(1, 1);
  cli::Runner run;
  cli::register_simulate(app, run);
  cli::register_inspect(app, run);
  cli::register_train(app, run);
  cli::register_eval(app, run);
  cli::register_sweep(app, run);
  cli::register_reproduce(app, run);
  cli::register_predict(app, run);
  cli::register_bench(app, run);
  cli::register_import(app, run);
  cli::register_assist(app, run);
  if (const std::string bad = unknown_command(app, argc, argv); !bad.empty()) {
    std::fprintf(stderr, "teleintent: error: %s (see teleintent --help)\n", bad.c_str());
    return kExitUsage;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return checked_stdout(app.exit(e));
  } catch (const CLI::CallForAllHelp& e) {
    return checked_stdout(app.exit(e));
  } catch (const CLI::CallForVersion& e) {
    return checked_stdout(app.exit(e));
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "teleintent: error: %s (see teleintent --help)\n", e.what());
    return kExitUsage;
  }
  int rc = kExitFailure;
  try {
    rc = run ? run() : kExitUsage;
  } catch (const Error& e) {
    std::fprintf(stderr, "teleintent: error: %s\n", e.what());
    rc = e.exit_code();
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "teleintent: error: out of memory (a config value such as an episode count too large for this machine?)\n");
  } catch (const std::exception& e) {
    // an unexpected library error (libtorch's carries its stack trace after the first line): one line
    std::string what = e.what();
    what.resize(std::min(what.find('\n'), what.size()));
    std::fprintf(stderr, "teleintent: error: %s\n", what.c_str());
  }
  if (rc != 0) discard_unfinished_run_dirs();  // a failed command leaves no half-written run folder
  rc = checked_stdout(rc);  // results printed to a full disk or a closed pipe are an error, not a success
  if (data::hdf5_write_failed()) {
    // libhdf5 1.10 crashes in its exit handler (H5F__close_cb) on a file whose
    // write failed; the temporary file is already gone, so skip the handlers.
    std::fflush(nullptr);
    std::_Exit(rc);
  }
  return rc;
}
