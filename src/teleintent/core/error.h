// Error types shared by every layer. Each carries the process exit status the
// CLI returns for it, so that a one-line message plus a specific non-zero exit
// code is the contract for bad input everywhere.
#pragma once
#include <stdexcept>
#include <string>

namespace teleintent {

enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,  // internal or unexpected failure
  kExitUsage = 2,    // bad command line or configuration
  kExitData = 3,     // an input file that violates the data contract
  kExitIo = 4,       // a file that cannot be read or written
};

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what, int exit_code = kExitFailure)
      : std::runtime_error(what), exit_code_(exit_code) {}
  int exit_code() const { return exit_code_; }

 private:
  int exit_code_;
};

// A configuration key or command-line value that is unknown, of the wrong type
// or out of range. The message names the key, the value and what was expected.
class ConfigError : public Error {
 public:
  explicit ConfigError(const std::string& what) : Error(what, kExitUsage) {}
};

// A data file that violates schema v1 (the message names file, episode, path).
class DataError : public Error {
 public:
  explicit DataError(const std::string& what) : Error(what, kExitData) {}
};

class IoError : public Error {
 public:
  explicit IoError(const std::string& what) : Error(what, kExitIo) {}
};

// f(), with a DataError that does not name `file` rethrown as "FILE: what":
// for checks deep in the data layers that see episodes, not the file they
// came from (other errors pass unchanged).
template <class F>
auto with_file(const std::string& file, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const DataError& e) {
    if (std::string(e.what()).find(file) != std::string::npos) throw;
    throw DataError(file + ": " + e.what());
  }
}

// Writes `contents` to `path` (created or truncated), fsyncs and closes it,
// each step checked; on failure `path` is removed and IoError names `name`
// (the final file whose temporary `path` is). The step before a rename.
void write_file_synced(const std::string& path, const std::string& contents, const std::string& name);
// fsync of an existing file, checked: IoError naming `name` (the final file
// of the temporary `path`) when it cannot be opened or synced.
void fsync_file(const std::string& path, const std::string& name);
// fsync of a folder after a rename into it; best effort (some file systems
// cannot sync a folder).
void fsync_folder(const std::string& dir);
// Writes `contents` to `path` atomically: a temporary file in the same folder,
// fsync, rename. An existing file at `path` survives any failure.
void write_file_atomic(const std::string& path, const std::string& contents);
// Copies the file `from` to `to` with write_file_atomic: `to` is the old
// file or the whole copy, never a part. IoError naming the file that failed.
void copy_file_atomic(const std::string& from, const std::string& to);
// Throws IoError when `path` exists and is not a regular file (a folder, a
// device such as /dev/null, a pipe): an atomic write would replace it.
void check_output_path(const std::string& path);
// check_output_path, and also an IoError when the folder `path` would be
// written into is missing or not writable: for an output written only at the
// end of a long command (`bench --out`, the ROS node's --stats), checked first.
void check_output_writable(const std::string& path);
// check_output_path, and that the folders of `path` exist or can be made:
// the nearest existing one above it is a writable folder, not a file.
void check_output_creatable(const std::string& path);

// "" when `path` opens for reading, else why not (strerror: "Permission
// denied", ...): for readers that would otherwise blame an unreadable file on
// its contents ("not an HDF5 file", "corrupt").
std::string read_problem(const std::string& path);
// The same for an input that must be a file: a folder is named as such
// ("a folder, not a file") rather than opened and read as empty.
std::string file_read_problem(const std::string& path);

}  // namespace teleintent
