// Keys every result-producing command shares (name, seed, threads, logging,
// run folder), visited at the top level of each command's config.
#pragma once
#include <cctype>
#include <cstdint>
#include <string>

#include "teleintent/core/threads.h"

namespace teleintent {

// A run name becomes a folder name under runs_dir: it must not be empty,
// hold a path separator or be "." / "..", so that no run folder is written
// outside runs_dir.
inline bool valid_run_name(const std::string& n) {
  if (n.empty() || n == "." || n == "..") return false;
  for (char c : n)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) return false;
  return true;
}
// What valid_run_name accepts, for error messages.
inline constexpr const char* kRunNameRule = "letters, digits, '.', '_' or '-' (no path, not empty, not . or ..)";

struct RunCommon {
  std::string name;
  int64_t seed = 1;
  int threads = 1;
  std::string log_level = "info";
  std::string runs_dir = "experiments/runs";
  bool run_folder = true;
  ThreadSettings compute{0, 0};  // 0: follow `threads` (see compute_settings)

  explicit RunCommon(std::string default_name = "run") : name(std::move(default_name)) {}
  // The compute pools a command applies: `threads` (--threads N) is the torch
  // intra-op pool unless compute_threads.intra_op is set, and OpenBLAS gets one
  // thread unless compute_threads.blas is set (both pools at 2 threads on 2
  // cores oversubscribe: BRIEF §6).
  ThreadSettings compute_settings() const { return {compute.intra_op ? compute.intra_op : threads, compute.blas ? compute.blas : 1}; }
  template <class V>
  void visit(V& v) {
    v("name", name, "run name (run folder prefix)");
    v.require(valid_run_name(name), "name", std::string("a run name of ") + kRunNameRule);
    v("seed", seed, 0, INT64_MAX, "seed of all randomness; same seed, same bytes");
    v("threads", threads, 1, 256, "worker threads, and the torch intra-op pool unless compute_threads.intra_op is set");
    v.choice("log_level", log_level, {"trace", "debug", "info", "warn", "error", "off"}, "console and log file level");
    v("runs_dir", runs_dir, "folder of run folders");
    v("run_folder", run_folder, "write a run folder (config, command line, commit, log); false only for simulate");
    v.section("compute_threads", compute);
  }
};

}  // namespace teleintent
