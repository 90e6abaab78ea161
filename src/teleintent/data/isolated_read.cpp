#include "teleintent/data/isolated_read.h"

#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>

#include "teleintent/core/error.h"
#include "teleintent/core/signals.h"

namespace teleintent::data {

namespace {
bool g_in_child = false;
constexpr char kProgress = '\x06';  // one per part read; the error text follows kText
constexpr char kText = '\x02';

// The child: read (a progress byte per part), then an error's text, exit with its status.
[[noreturn]] void child_main(int fd, const std::function<void(const std::function<void()>&)>& read) {
  // the parent's handler would forward a signal to the parent's children and remove its temporary files
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  g_in_child = true;
  spdlog::set_level(spdlog::level::off);  // the parent logs what the read says
  int code = 0;
  std::string msg;
  try {
    if (std::getenv("TELEINTENT_TEST_CRASH_READ")) ::raise(SIGSEGV);  // test hook: a library crash
    read([fd] { (void)!::write(fd, &kProgress, 1); });
  } catch (const Error& e) {
    code = e.exit_code(), msg = e.what();
  } catch (const std::exception& e) {
    code = kExitFailure, msg = e.what();
  }
  msg.insert(msg.begin(), kText);
  if (::write(fd, msg.data(), msg.size()) < 0) code = kExitFailure;
  ::_exit(code);
}

int stall_seconds() {
  const char* s = std::getenv("TELEINTENT_READ_STALL_S");
  if (!s || !*s) return 60;
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (*end != '\0' || v < 1 || v > 86400)
    throw ConfigError(std::string("environment variable TELEINTENT_READ_STALL_S: expected whole seconds in [1, 86400], got '") +
                      s + "'");
  return int(v);
}

bool direct_read() {
  const char* d = std::getenv("TELEINTENT_DIRECT_READ");
  const std::string v = d ? d : "";
  if (v != "" && v != "0" && v != "1")
    throw ConfigError("environment variable TELEINTENT_DIRECT_READ: expected 1 (read in this process) or 0, got '" + v + "'");
  return v == "1";
}

// The child's message; false when it went `stall_s` seconds without a byte.
bool collect(int fd, int stall_s, std::string& msg) {
  const int stall_ms = stall_s * 1000;
  bool text = false;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, stall_ms);
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) return false;
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return true;  // the child ended (or the pipe broke)
    for (ssize_t i = 0; i < n; ++i)
      if (text) msg += buf[i];
      else text = buf[i] == kText;
  }
}
}  // namespace

void read_in_child(const std::string& path, const std::function<void(const std::function<void()>&)>& read) {
  if (g_in_child || direct_read()) return;
  const int stall_s = stall_seconds();  // a bad value refused before the fork
  int fds[2];
  if (::pipe(fds) != 0) throw IoError(path + ": cannot start the isolated reader: pipe: " + std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) throw IoError(path + ": cannot start the isolated reader: fork: " + std::strerror(errno));
  if (pid == 0) {
    ::close(fds[0]);
    child_main(fds[1], read);
  }
  register_child(pid);
  ::close(fds[1]);
  std::string msg;
  const bool ended = collect(fds[0], stall_s, msg);
  ::close(fds[0]);
  if (!ended) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  unregister_child(pid);
  if (!ended)
    throw DataError(path + ": reading it sent the HDF5 library into an endless loop (no progress for " +
                    std::to_string(stall_s) + " s; TELEINTENT_READ_STALL_S): a damaged or hostile file");
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGINT || sig == SIGTERM) ::raise(sig);  // an interrupt of the command, not of the file
    throw DataError(path + ": reading it killed the reader process (signal " + std::to_string(sig) + ", " +
                    strsignal(sig) + "): a damaged or hostile file that crashes the HDF5 library");
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : kExitFailure;
  if (code == kExitData) throw DataError(msg);
  if (code == kExitIo) throw IoError(msg);
  if (code == kExitUsage) throw ConfigError(msg);
  if (code != 0) throw Error(msg.empty() ? path + ": the isolated reader failed" : msg, code);
}

}  // namespace teleintent::data
