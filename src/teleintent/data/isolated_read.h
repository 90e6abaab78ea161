// Reading a file in a forked child, so that a damaged or hostile file that
// crashes the library reading it ends in one error line and exit status 3
// instead of a crash or a hang of the command (docs/safety.md): Debian's
// libhdf5 (its global-heap reader, H5HG_read, on a corrupted variable-length
// string: a segfault or an endless loop) and librosbag_storage (an index
// entry past its chunk: a segfault in Bag::readHeaderFromBuffer).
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
// `library` names what reads the file in the child, for the crash and hang
// messages ("the HDF5 library").
bool read_in_child(const std::string& path, const std::string& library, const ChildRead& read,
                   const std::function<void(std::string&& part)>& receive = {});
// The same for a child that reads several files: `current()` names the file
// it was reading when it crashed or hung (the caller knows from the parts).
bool read_in_child(const std::function<std::string()>& current, const std::string& library, const ChildRead& read,
                   const std::function<void(std::string&& part)>& receive);

}  // namespace teleintent::data
