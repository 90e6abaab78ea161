#include "teleintent/core/threads.h"

#include <ATen/Parallel.h>
#include <algorithm>
#include <dlfcn.h>
#include <spdlog/spdlog.h>

namespace teleintent {

// OpenBLAS is reached through libblas.so.3 (Debian alternatives), so its
// symbols are looked up at run time instead of linking libopenblas directly.
using SetFn = void (*)(int);
using GetFn = int (*)();

void apply_thread_settings(const ThreadSettings& s) {
  at::set_num_threads(std::max(1, s.intra_op));  // 0 (a config's "follow threads") is never applied as 0
  if (auto set = reinterpret_cast<SetFn>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) {
    set(std::max(1, s.blas));
  } else {
    spdlog::debug("OpenBLAS not loaded; blas thread setting has no effect");
  }
}

int torch_threads() { return at::get_num_threads(); }

int blas_threads() {
  if (auto get = reinterpret_cast<GetFn>(::dlsym(RTLD_DEFAULT, "openblas_get_num_threads"))) return get();
  return -1;
}

}  // namespace teleintent
