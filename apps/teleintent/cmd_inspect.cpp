// `teleintent inspect FILE`: validate an episode file, print its summary and
// the baseline calibration guard; optionally draw episodes. `--isolated`
// first validates the file in a child process, so that a file that crashes
// libhdf5 itself (docs/safety.md, Known limits) ends this command with one
// line instead of a crash.
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <cstring>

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
  bool isolated = false;
};

// Reads `file` in a forked child (nothing else has started: no threads, no
// HDF5 state) and reports how it ended: a schema error as the same error, a
// crash of the library as a DataError naming the signal. Hand-written: the
// child must run this process's reader, so posix_spawn (core/process.h) does not fit.
void validate_in_child(const std::string& file) {
  int fds[2];
  if (::pipe(fds) != 0) throw IoError(std::string("inspect --isolated: pipe: ") + std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) throw IoError(std::string("inspect --isolated: fork: ") + std::strerror(errno));
  if (pid == 0) {
    ::close(fds[0]);
    int code = 0;
    std::string msg;
    try {
      if (std::getenv("TELEINTENT_TEST_CRASH_READ")) ::raise(SIGSEGV);  // test hook: a library crash
      (void)data::read_dataset(file);
    } catch (const Error& e) {
      code = e.exit_code(), msg = e.what();
    } catch (const std::exception& e) {
      code = kExitFailure, msg = e.what();
    }
    if (!msg.empty() && ::write(fds[1], msg.data(), msg.size()) < 0) code = kExitFailure;
    ::_exit(code);
  }
  ::close(fds[1]);
  std::string msg;
  char buf[4096];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) msg.append(buf, size_t(n));
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status))
    throw DataError(file + ": reading it killed the reader process (signal " + std::to_string(WTERMSIG(status)) + ", " +
                    strsignal(WTERMSIG(status)) + "): a damaged or hostile file that crashes the HDF5 library");
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : kExitFailure;
  if (code == kExitData) throw DataError(msg);
  if (code == kExitIo) throw IoError(msg);
  if (code != 0) throw Error(msg.empty() ? file + ": the isolated reader failed" : msg, code);
}

int run_inspect(const InspectOptions& o) {
  logging::init("info");
  std::error_code ec;  // before the summary, not after it
  if (!o.plot_dir.empty() && std::filesystem::exists(o.plot_dir, ec) && !std::filesystem::is_directory(o.plot_dir, ec))
    throw IoError(o.plot_dir + ": --plot expects a folder for the PNGs; this exists and is not one");
  if (o.isolated) validate_in_child(o.file);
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
                "validate the file in a child process first: a file that crashes the HDF5 library is one error line");
  cmd->callback([&run, o] { run = [o] { return run_inspect(*o); }; });
}

}  // namespace teleintent::cli
