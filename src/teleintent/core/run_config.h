// Keys every result-producing command shares (name, seed, threads, logging,
// run folder), visited at the top level of each command's config.
#pragma once
#include <cstdint>
#include <string>

#include "teleintent/core/threads.h"

namespace teleintent {

struct RunCommon {
  std::string name;
  int64_t seed = 1;
  int threads = 1;
  std::string log_level = "info";
  std::string runs_dir = "experiments/runs";
  bool run_folder = true;
  ThreadSettings compute;

  explicit RunCommon(std::string default_name = "run") : name(std::move(default_name)) {}
  template <class V>
  void visit(V& v) {
    v("name", name, "run name (run folder prefix)");
    v("seed", seed, 0, INT64_MAX, "seed of all randomness; same seed, same bytes");
    v("threads", threads, 1, 256, "worker threads (results identical for any count)");
    v.choice("log_level", log_level, {"trace", "debug", "info", "warn", "error", "off"}, "console and log file level");
    v("runs_dir", runs_dir, "folder of run folders");
    v("run_folder", run_folder, "write a run folder (config, command line, commit, log)");
    v.section("compute_threads", compute);
  }
};

}  // namespace teleintent
