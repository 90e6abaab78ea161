// Reading an HDF5 file in a forked child first, so that a damaged or hostile
// file that crashes Debian's libhdf5 itself (its global-heap reader,
// H5HG_read, on a corrupted variable-length string), or sends it into an
// endless loop there, ends in one error line and exit status 3 instead of a
// crash or a hang of the command (docs/safety.md).
#pragma once
#include <functional>
#include <string>

namespace teleintent::data {

// Runs `read` in a forked child and reports how it ended: an Error as the
// same error (message and exit status), a crash as a DataError naming `path`
// and the signal. `read` calls its argument after each part it has read (the
// metadata, each episode); a child that goes TELEINTENT_READ_STALL_S seconds
// (default 60) without one is killed and reported as hung. The parent then
// reads the file itself; the child's read took the same code path on the same
// bytes. Does nothing inside such a child (the reader's own call) or with
// TELEINTENT_DIRECT_READ=1 (for a debugger). Hand-written: the child runs this
// process's reader, so posix_spawn (core/process.h) does not fit.
void read_in_child(const std::string& path, const std::function<void(const std::function<void()>& progress)>& read);

}  // namespace teleintent::data
