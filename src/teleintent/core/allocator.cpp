#include "teleintent/core/allocator.h"

#include <malloc.h>

#include <cstdlib>
#include <cstring>

namespace teleintent {

namespace {

AllocatorTuning& last_tuning() {
  static AllocatorTuning t{false, false, "tune_allocator() not called: glibc defaults"};
  return t;
}

AllocatorTuning apply() {
  const char* mode = std::getenv("TELEINTENT_MALLOC");
  if (mode && std::strcmp(mode, "system") == 0) return {false, false, "TELEINTENT_MALLOC=system: glibc defaults"};
  if (mode && *mode && std::strcmp(mode, "tuned") != 0)
    return {false, true, std::string("environment variable TELEINTENT_MALLOC='") + mode + "': expected tuned or system"};
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables && std::strstr(tunables, "glibc.malloc."))
    return {false, false, "GLIBC_TUNABLES sets glibc.malloc: left as set"};
  // mallopt takes an int; 256 MB fits. Setting either value also turns off
  // glibc's adaptive thresholds, which is the point.
  const int keep = static_cast<int>(kAllocatorKeepBytes);
  if (::mallopt(M_MMAP_THRESHOLD, keep) != 1 || ::mallopt(M_TRIM_THRESHOLD, keep) != 1)
    return {false, false, "mallopt refused the thresholds (another allocator?): its defaults"};
  return {true, false, "malloc mmap and trim thresholds 256 MB"};
}

}  // namespace

AllocatorTuning tune_allocator() { return last_tuning() = apply(); }

const AllocatorTuning& allocator_tuning() { return last_tuning(); }

}  // namespace teleintent
