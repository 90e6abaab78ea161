// What SIGINT and SIGTERM do: the handler that install_signal_cleanup() sets
// forwards the signal to every registered child process (sweep workers,
// reproduce stages, --nproc ranks), removes every registered temporary file
// of an atomic write (write to a temporary name, then rename), and ends the
// process with the signal's default action, so the shell sees exit status
// 130 (SIGINT) or 143 (SIGTERM) and no `.tmp` file is left. The file being
// replaced is untouched: the rename never happened.
#pragma once
#include <sys/types.h>

#include <string>

namespace teleintent {

// Registers `path` with the signal handler for the guard's lifetime (at most
// 64 at once; more are simply not registered). The guard does not remove the
// file itself: the writer renames or removes it.
class TempFileGuard {
 public:
  explicit TempFileGuard(const std::string& path);
  ~TempFileGuard();
  TempFileGuard(const TempFileGuard&) = delete;
  TempFileGuard& operator=(const TempFileGuard&) = delete;

 private:
  int slot_ = -1;
};

// The suffix of an atomic write's temporary name: ".tmp.<pid>.<n>", n counting
// up in this process, so two writers (threads or processes) of one path never
// share a temporary.
std::string temp_suffix();

// Child processes that receive the signal too (at most 64 at once).
void register_child(pid_t pid);
void unregister_child(pid_t pid);

// Sets the SIGINT and SIGTERM handlers and ignores SIGXFSZ (once, in main).
void install_signal_cleanup();

// Test hook: with TELEINTENT_TEST_SIGNAL=<point> the process raises SIGTERM
// when it reaches `point` (h5_write: after the temporary HDF5 file exists).
void maybe_signal(const char* point);

}  // namespace teleintent
