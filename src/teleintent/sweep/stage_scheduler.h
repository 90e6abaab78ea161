// Runs `teleintent` child processes side by side on a fixed number of cores,
// for `reproduce`: each job needs some cores and starts once the jobs whose
// outputs it reads are done. Jobs start in list order; a later job starts
// first when it fits and no earlier ready one does (the one-core stages of a
// reproduction pair up this way while a two-core stage waits for both cores).
//
// What a job computes must not depend on what runs beside it: the scheduler
// only decides when a job starts, never its arguments.
#pragma once
#include <functional>
#include <string>
#include <vector>

namespace teleintent::sweep {

struct Job {
  std::vector<std::string> args;  // arguments after the binary
  std::string log;                // stdout and stderr, appended
  std::vector<size_t> after;      // indices of earlier jobs that must be done first
  int cores = 1;                  // cores it occupies while it runs (clamped to the budget)
  bool one_thread = false;        // OPENBLAS_NUM_THREADS=OMP_NUM_THREADS=1 in its environment
};

struct JobResult {
  bool ran = false;      // started and waited for (false: never started, or stopped after another failed)
  bool stopped = false;  // started, then stopped (SIGTERM) because another job failed
  int rc = -1;       // exit status; 128 + signal when it died of one
  double started_s = 0, seconds = 0;  // start offset from run_jobs's start; wall time
  double peak_rss_mb = 0;             // its maximum resident set (wait4)
};

struct JobEvents {
  std::function<void(size_t)> started;                   // after the process started
  std::function<void(size_t, const JobResult&)> finished;  // after it exited with status 0
};

// Runs every job on `cores` cores and returns their results (indexed like
// `jobs`). When one fails (non-zero exit) no further job starts, the ones
// running are stopped (SIGTERM) and waited for, and the failed one's result
// has ran = true and its rc; `failed` (if given) gets its index. Throws
// IoError when a process cannot start or be waited for, and passes on what an
// event throws, after stopping and waiting for the jobs still running; throws
// logic_error for an `after` index that is not an earlier job.
std::vector<JobResult> run_jobs(const std::string& binary, const std::vector<Job>& jobs, int cores,
                                const JobEvents& events, size_t* failed = nullptr);

}  // namespace teleintent::sweep
