#include "teleintent/data/isolated_read.h"

#include <fcntl.h>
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
// The child writes frames: a kind byte, a uint64 length, the bytes. Parts are
// what the read hands back (one per part read, so they are its progress too);
// the error text, when there is one, comes last.
constexpr char kPart = 'P';
constexpr char kText = 'E';
constexpr uint64_t kMaxFrame = uint64_t(1) << 40;

bool write_all(int fd, const char* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w, n -= size_t(w);
  }
  return true;
}

bool write_frame(int fd, char kind, const std::string& bytes) {
  char head[1 + sizeof(uint64_t)];
  head[0] = kind;
  const uint64_t n = bytes.size();
  std::memcpy(head + 1, &n, sizeof n);
  return write_all(fd, head, sizeof head) && write_all(fd, bytes.data(), bytes.size());
}

// The child: read (a frame per part), then an error's text, exit with its status.
[[noreturn]] void child_main(int fd, const ChildRead& read) {
  // the parent's handler would forward a signal to the parent's children and remove its temporary files
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  g_in_child = true;
  // The child's only output is its frames: the parent reports what the read
  // says. A library's own lines (rospack's warnings when it cannot create
  // its cache under ~/.ros, say) would come before the command's one error
  // line; TELEINTENT_DIRECT_READ=1 shows them.
  spdlog::set_level(spdlog::level::off);
  if (const int null = ::open("/dev/null", O_WRONLY); null >= 0) {
    ::dup2(null, STDOUT_FILENO);
    ::dup2(null, STDERR_FILENO);
    ::close(null);
  }
  int code = 0;
  std::string msg;
  try {
    if (std::getenv("TELEINTENT_TEST_CRASH_READ")) ::raise(SIGSEGV);  // test hook: a library crash
    read([fd](const std::string& part) {
      if (!write_frame(fd, kPart, part)) ::_exit(kExitFailure);  // the parent has gone
    });
  } catch (const Error& e) {
    code = e.exit_code(), msg = e.what();
  } catch (const std::exception& e) {
    code = kExitFailure, msg = e.what();
  }
  if (!msg.empty() && !write_frame(fd, kText, msg)) code = kExitFailure;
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

enum class Got { kAll, kEnd, kStall };

// n bytes into p, waiting at most stall_ms for each chunk.
Got read_exact(int fd, char* p, size_t n, int stall_ms) {
  while (n > 0) {
    pollfd pf{fd, POLLIN, 0};
    const int r = ::poll(&pf, 1, stall_ms);
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) return Got::kStall;
    const ssize_t k = ::read(fd, p, n);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) return Got::kEnd;  // the child ended (or the pipe broke)
    p += k, n -= size_t(k);
  }
  return Got::kAll;
}

// Hands each part to `receive` and keeps the error text in `msg`; false when
// the child went `stall_s` seconds without a byte. A frame cut short (the
// child died writing it) ends the stream: its exit status says why.
bool collect(int fd, int stall_s, const std::function<void(std::string&&)>& receive, std::string& msg) {
  const int stall_ms = stall_s * 1000;
  for (;;) {
    char head[1 + sizeof(uint64_t)];
    Got g = read_exact(fd, head, sizeof head, stall_ms);
    if (g != Got::kAll) return g != Got::kStall;
    uint64_t n = 0;
    std::memcpy(&n, head + 1, sizeof n);
    if ((head[0] != kPart && head[0] != kText) || n > kMaxFrame)
      throw Error("isolated reader: the child process wrote a malformed frame");
    std::string bytes(n, '\0');
    g = read_exact(fd, bytes.data(), n, stall_ms);
    if (g != Got::kAll) return g != Got::kStall;
    if (head[0] == kText) msg = std::move(bytes);
    else if (receive) receive(std::move(bytes));
  }
}
}  // namespace

namespace {
int wait_child(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  unregister_child(pid);
  return status;
}

// How the child ended, as this process's error; nothing when it read the file.
void report(const std::string& path, const std::string& library, bool ended, int stall_s, int status,
            const std::string& msg) {
  if (!ended)
    throw DataError(path + ": reading it sent " + library + " into an endless loop (no progress for " +
                    std::to_string(stall_s) + " s; TELEINTENT_READ_STALL_S): a damaged or hostile file");
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGINT || sig == SIGTERM) ::raise(sig);  // an interrupt of the command, not of the file
    throw DataError(path + ": reading it killed the reader process (signal " + std::to_string(sig) + ", " +
                    strsignal(sig) + "): a damaged or hostile file that crashes " + library);
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : kExitFailure;
  if (code == kExitData) throw DataError(msg);
  if (code == kExitIo) throw IoError(msg);
  if (code == kExitUsage) throw ConfigError(msg);
  if (code == 0) return;
  if (msg.empty()) throw Error(path + ": the isolated reader failed", code);
  // an error of another kind (a library's std::exception) names the file too
  throw Error(msg.rfind(path + ":", 0) == 0 ? msg : path + ": " + msg, code);
}
}  // namespace

bool read_in_child(const std::string& path, const std::string& library, const ChildRead& read,
                   const std::function<void(std::string&&)>& receive) {
  return read_in_child([&path] { return path; }, library, read, receive);
}

bool read_in_child(const std::function<std::string()>& current, const std::string& library, const ChildRead& read,
                   const std::function<void(std::string&&)>& receive) {
  if (g_in_child || direct_read()) return false;
  const std::string path = current();  // for the errors of starting the child
  const int stall_s = stall_seconds();  // a bad value refused before the fork
  int fds[2];
  if (::pipe(fds) != 0) throw IoError(path + ": cannot start the isolated reader: pipe: " + std::strerror(errno));
  (void)::fcntl(fds[1], F_SETPIPE_SZ, 1 << 20);  // fewer wake-ups for the images; the default 64 KiB works too
  const pid_t pid = ::fork();
  if (pid < 0) throw IoError(path + ": cannot start the isolated reader: fork: " + std::strerror(errno));
  if (pid == 0) {
    ::close(fds[0]);
    child_main(fds[1], read);
  }
  register_child(pid);
  ::close(fds[1]);
  std::string msg;
  bool ended = false;
  try {
    ended = collect(fds[0], stall_s, receive, msg);
  } catch (...) {
    ::close(fds[0]);
    ::kill(pid, SIGKILL);
    wait_child(pid);
    throw;
  }
  ::close(fds[0]);
  if (!ended) ::kill(pid, SIGKILL);
  report(current(), library, ended, stall_s, wait_child(pid), msg);
  return true;
}

}  // namespace teleintent::data
