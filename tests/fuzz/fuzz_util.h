// Shared by the fuzz targets (tests/fuzz/README.md): the input as a file for
// the parsers that read paths, and the rule every target checks: a bad input
// ends in a teleintent::Error (the one-line error of the CLI), never in a
// crash, a hang, a sanitizer report or another exception type.
#pragma once
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "teleintent/core/error.h"

namespace teleintent::fuzz {

// Removes the input file when the process ends (a replay or fuzz run left
// one file per target and pid behind before).
struct RemoveAtExit {
  std::string path;
  ~RemoveAtExit() {
    if (!path.empty()) std::remove(path.c_str());
  }
};

// A file of this process (one per target and pid, under $TMPDIR or /tmp)
// holding `data`; it is removed at exit.
inline std::string as_file(const uint8_t* data, size_t size, const char* ext) {
  static RemoveAtExit cleanup;
  const char* dir = std::getenv("TMPDIR");
  const std::string path = std::string(dir && *dir ? dir : "/tmp") + "/teleintent-fuzz-" + std::to_string(::getpid()) + ext;
  cleanup.path = path;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  if (std::fclose(f) != 0) std::abort();
  return path;
}

// Runs `body`; a teleintent::Error is the expected answer to bad input.
template <class F>
void expect_clean(F&& body) {
  try {
    body();
  } catch (const teleintent::Error&) {
  }
}

}  // namespace teleintent::fuzz
