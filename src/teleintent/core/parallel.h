// Runs fn(i) for i in [0, n) on `threads` threads (work stealing by an atomic
// index); the first exception is rethrown after all threads stopped.
#pragma once
#include <cstdint>
#include <functional>

namespace teleintent {
void parallel_for(int64_t n, int threads, const std::function<void(int64_t)>& fn);
}  // namespace teleintent
