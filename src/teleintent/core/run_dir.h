// Run folders: experiments/runs/<name>-<YYYYmmdd-HHMMSS>/ holding the resolved
// config (config.yaml), the command line (command.txt), the git commit
// (git_commit.txt) and the log (log.txt).
#pragma once
#include <string>
#include <vector>

namespace teleintent {

struct RunInfo {
  std::string dir;  // the created folder
};

// Creates a fresh run folder (a numeric suffix keeps it unique) and writes the
// provenance files. `argv` is the full command line.
RunInfo create_run_dir(const std::string& root, const std::string& name,
                       const std::string& resolved_config_yaml, const std::vector<std::string>& argv);

// Run folders this process created (create_run_dir, or a new folder given by
// the caller through remember_new_run_dir). When the command fails,
// discard_unfinished_run_dirs() removes those that hold no training
// checkpoint (last.pt, last.prev.pt or folds/, which `train --resume`
// continues from), so a failed
// eval, simulation, assistance run or a training that failed before its first
// epoch leaves no half-written folder behind. Not on a signal: the handler
// only removes temporary files (core/signals.h).
// `created_from`: the outermost folder made along with it (`dir` itself, or
// an ancestor that a --run-dir a/b/c created too): those left empty when
// `dir` is removed go as well.
void remember_new_run_dir(const std::string& dir, const std::string& created_from = "");
// The outermost folder that create_directories(dir) would make ("" when
// `dir` exists): pass it to remember_new_run_dir after making `dir`.
std::string first_missing_folder(const std::string& dir);
// Whether a run folder holds a checkpoint `train --resume` continues from:
// last.pt, last.prev.pt, or out-of-fold models under folds/.
bool holds_checkpoint(const std::string& dir);
void discard_unfinished_run_dirs();

// Marks `dir` (a run folder with its config.yaml) as trained by this process
// until it exits: an exclusive flock(2) on config.yaml, released by the kernel
// however the process ends (SIGKILL too). A second process (a `train --resume`
// of a run still training) gets a ConfigError naming the folder. On a file
// system without locks it only logs a debug line.
void lock_run_folder(const std::string& dir);

// Writes config.yaml, command.txt and git_commit.txt into an existing folder.
void write_provenance(const std::string& dir, const std::string& resolved_config_yaml, const std::vector<std::string>& argv);
// The command line, shell-quoted where needed.
std::string shell_join(const std::vector<std::string>& argv);

// The source tree's commit ("<sha>" or "<sha>-dirty"), falling back to the
// commit the binary was configured at when no git checkout is reachable.
std::string git_commit();
std::string version_string();

}  // namespace teleintent

namespace teleintent {
// model.kind of a run folder's config.yaml ("" when unreadable).
std::string run_model_kind(const std::string& dir);

// The newest run folder RUNS_DIR/<prefix>-* that holds `must_contain`; throws
// ConfigError naming the pattern when there is none.
std::string latest_run(const std::string& runs_dir, const std::string& prefix, const std::string& must_contain);

// A run folder given in config key `key`: 'latest' = the newest
// RUNS_DIR/<prefix>-* holding best.pt, 'latest:NAME' the newest NAME-* (a run
// trained with --set name=NAME), else a folder that must exist. Throws
// ConfigError naming the key.
std::string resolve_run_folder(const std::string& value, const std::string& runs_dir, const std::string& prefix,
                               const std::string& key);
}  // namespace teleintent
