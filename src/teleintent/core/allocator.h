// glibc malloc settings for processes that free and reallocate tensors of
// several MB every training or evaluation step (docs/performance.md,
// "Allocator"). By default glibc serves blocks above a threshold that adapts
// up to 32 MB with mmap and trims the heap's free top above 2x that
// threshold, so each step maps, zero-fills and unmaps the same few hundred MB
// again: 10 % of an autoencoder training epoch's CPU samples were page faults.
#pragma once

#include <string>

namespace teleintent {

struct AllocatorTuning {
  bool applied = false;
  bool bad_value = false;  // TELEINTENT_MALLOC is neither `tuned` nor `system`
  std::string reason;      // what was set, or why nothing was (the error for bad_value)
};

// Sets M_MMAP_THRESHOLD and M_TRIM_THRESHOLD to kAllocatorKeepBytes, so that
// blocks up to that size come from (and return to) the heap and up to that
// much free memory stays mapped for the next step. Does nothing when
// TELEINTENT_MALLOC=system or when GLIBC_TUNABLES names a glibc.malloc
// setting (the user's own settings win), nor, with bad_value set, for any
// TELEINTENT_MALLOC other than `tuned` (the default). Call once, first thing
// in main().
AllocatorTuning tune_allocator();
// The result of the last tune_allocator() call (not applied before one).
const AllocatorTuning& allocator_tuning();

inline constexpr long kAllocatorKeepBytes = 256L << 20;

}  // namespace teleintent
