// Reading an HDF5 file in a forked child first, so that a damaged or hostile
// file that crashes Debian's libhdf5 itself (its global-heap reader,
// H5HG_read, on a corrupted variable-length string), or sends it into an
// endless loop there, ends in one error line and exit status 3 instead of a
// crash or a hang of the command (docs/safety.md).
#pragma once
#include <functional>
#include <string>

namespace teleintent::data {

// What the child runs: it reads the file and calls `send` with each part it
// has read (the metadata, each episode), encoded; an empty part is progress
// alone.
using ChildRead = std::function<void(const std::function<void(const std::string& part)>& send)>;

// Runs `read` in a forked child and reports how it ended: an Error as the
// same error (message and exit status), a crash as a DataError naming `path`
// and the signal. The parts the child sends reach `receive` in the parent, in
// order, while the child goes on; a child that goes TELEINTENT_READ_STALL_S
// seconds (default 60) without sending one is killed and reported as hung.
// When this throws, the parts received so far are not the file's. Returns
// false, having run nothing, inside such a child (the reader's own call) or
// with TELEINTENT_DIRECT_READ=1 (for a debugger): the caller reads the file
// itself. Hand-written: the child runs this process's reader, so posix_spawn
// (core/process.h) does not fit.
bool read_in_child(const std::string& path, const ChildRead& read,
                   const std::function<void(std::string&& part)>& receive = {});

}  // namespace teleintent::data
