#include "teleintent/sweep/stage_scheduler.h"

#include <sys/resource.h>
#include <sys/wait.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <map>
#include <stdexcept>

#include "teleintent/core/error.h"
#include "teleintent/core/signals.h"
#include "teleintent/sweep/sweep.h"

namespace teleintent::sweep {

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Waits for any child; retries on EINTR. Throws when there is none to wait for.
pid_t wait_any(int& status, struct rusage& ru) {
  pid_t w;
  while ((w = ::wait4(-1, &status, 0, &ru)) < 0 && errno == EINTR) {
  }
  if (w < 0) throw IoError(std::string("reproduce: lost a stage process: ") + std::strerror(errno));
  return w;
}

int exit_code(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status); }

}  // namespace

std::vector<JobResult> run_jobs(const std::string& binary, const std::vector<Job>& jobs, int cores,
                                const JobEvents& events, size_t* failed) {
  cores = std::max(1, cores);
  for (size_t i = 0; i < jobs.size(); ++i)
    for (size_t a : jobs[i].after)
      if (a >= i) throw std::logic_error("run_jobs: job " + std::to_string(i) + " waits for a later job");
  std::vector<JobResult> res(jobs.size());
  std::vector<char> started(jobs.size(), 0), done(jobs.size(), 0);
  std::map<pid_t, size_t> running;
  const auto t0 = Clock::now();
  int free = cores;
  bool stop = false;
  auto ready = [&](size_t i) {
    return !started[i] && std::all_of(jobs[i].after.begin(), jobs[i].after.end(), [&](size_t a) { return done[a] != 0; });
  };
  auto need = [&](size_t i) { return std::min(std::max(1, jobs[i].cores), cores); };
  auto launch_ready = [&] {
    for (size_t i = 0; i < jobs.size() && free > 0; ++i) {
      if (!ready(i) || need(i) > free) continue;
      res[i].started_s = since(t0);
      const pid_t pid = spawn_process(binary, jobs[i].args, jobs[i].log, jobs[i].one_thread);
      running[pid] = i;
      started[i] = 1;
      free -= need(i);
      if (events.started) events.started(i);
    }
  };
  auto schedule_loop = [&] {
    while (true) {
      if (!stop) launch_ready();
      if (running.empty()) break;
      int status = 0;
      struct rusage ru {};
      const pid_t pid = wait_any(status, ru);
      const auto it = running.find(pid);
      if (it == running.end()) continue;  // not a stage (none are expected)
      unregister_child(pid);
      const size_t i = it->second;
      running.erase(it);
      free += need(i);
      JobResult& r = res[i];
      r.seconds = since(t0) - r.started_s;
      r.peak_rss_mb = ru.ru_maxrss / 1024.0;
      r.rc = exit_code(status);
      if (stop) {  // stopped because another failed: not a result
        r.stopped = true;
        continue;
      }
      r.ran = true;
      if (r.rc != 0) {
        stop = true;
        if (failed) *failed = i;
        for (const auto& [other, j] : running) ::kill(other, SIGTERM);
        continue;
      }
      done[i] = 1;
      if (events.finished) events.finished(i, r);
    }
  };
  // A stage that cannot start, or a record that cannot be written, ends the
  // run: the stages still running are stopped and waited for, not orphaned.
  try {
    schedule_loop();
  } catch (...) {
    for (const auto& [pid, i] : running) ::kill(pid, SIGTERM);
    for (const auto& [pid, i] : running) {
      int status = 0;
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      unregister_child(pid);
    }
    throw;
  }
  return res;
}

}  // namespace teleintent::sweep
