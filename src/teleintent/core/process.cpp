#include "teleintent/core/process.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <sstream>

#include "teleintent/core/signals.h"

extern char** environ;

namespace teleintent {

bool program_available(const std::string& name) {
  if (name.empty()) return false;
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0;
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "/usr/bin:/bin");
  for (std::string d; std::getline(dirs, d, ':');)
    if (!d.empty() && ::access((d + "/" + name).c_str(), X_OK) == 0) return true;
  return false;
}

ProcessResult run_process(const std::vector<std::string>& argv, const ProcessOptions& opt) {
  ProcessResult res;
  if (argv.empty()) return res;
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  int pipefd[2] = {-1, -1};
  if (opt.capture && ::pipe2(pipefd, O_CLOEXEC) != 0) return res;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  if (opt.capture) posix_spawn_file_actions_adddup2(&fa, pipefd[1], 1);
  else posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  if (opt.capture && opt.merge_stderr) posix_spawn_file_actions_adddup2(&fa, pipefd[1], 2);
  else if (!opt.stderr_path.empty())
    posix_spawn_file_actions_addopen(&fa, 2, opt.stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  else posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  // after the opens, so that they are relative to our folder (addchdir_np: glibc >= 2.29)
  if (!opt.cwd.empty()) posix_spawn_file_actions_addchdir_np(&fa, opt.cwd.c_str());
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc == 0) register_child(pid);  // our SIGINT / SIGTERM reach it too (core/signals.h)
  if (opt.capture) ::close(pipefd[1]);
  if (rc != 0) {
    if (opt.capture) ::close(pipefd[0]);
    return res;
  }
  if (opt.capture) {
    char buf[4096];
    for (ssize_t n; (n = ::read(pipefd[0], buf, sizeof buf)) != 0;) {
      if (n < 0) {
        if (errno == EINTR) continue;
        break;
      }
      res.out.append(buf, size_t(n));
    }
    ::close(pipefd[0]);
  }
  int st = 0;
  int waited = 0;
  while ((waited = ::waitpid(pid, &st, 0)) < 0 && errno == EINTR) {
  }
  unregister_child(pid);
  if (waited < 0) return res;
  res.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return res;
}

}  // namespace teleintent
