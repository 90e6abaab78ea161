// External programs run without a shell: an argument vector (posix_spawnp),
// never a command line built from data, paths or options, so names with
// quotes, spaces or newlines are passed through as they are.
#pragma once
#include <string>
#include <vector>

namespace teleintent {

struct ProcessOptions {
  std::string cwd;          // working folder of the child (empty: ours)
  std::string stderr_path;  // the child's stderr goes here (empty: /dev/null)
  bool capture = false;     // collect the child's stdout (else /dev/null)
  bool merge_stderr = false;  // with capture: stderr into the captured output too
};

struct ProcessResult {
  int status = -1;  // exit status; -1 when it could not start or died of a signal
  std::string out;  // captured stdout (capture = true)
};

// Runs argv[0] (looked up on PATH when it has no '/') with argv[1..]; waits for it.
ProcessResult run_process(const std::vector<std::string>& argv, const ProcessOptions& opt = {});

// Whether `name` is an executable on PATH (or, with a '/', that file).
bool program_available(const std::string& name);

}  // namespace teleintent
