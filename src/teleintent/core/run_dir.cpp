#include "teleintent/core/run_dir.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>

#include "teleintent/core/error.h"
#include "teleintent/core/process.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/text.h"

namespace fs = std::filesystem;

namespace teleintent {

// The trimmed stdout of a program (no shell), or "" when it fails.
static std::string program_output(const std::vector<std::string>& argv) {
  ProcessOptions o;
  o.capture = true;
  ProcessResult r = run_process(argv, o);
  if (r.status != 0) return "";
  while (!r.out.empty() && (r.out.back() == '\n' || r.out.back() == ' ')) r.out.pop_back();
  return r.out;
}

std::string git_commit() {
  const std::string src = TELEINTENT_SOURCE_DIR;
  std::string sha = program_output({"git", "-C", src, "rev-parse", "--short=12", "HEAD"});
  if (sha.empty()) return TELEINTENT_GIT_COMMIT;
  // Committed outputs under experiments/ (reports a fresh reproduction
  // rewrites while it runs) do not make the code dirty.
  const std::string dirty = program_output(
      {"git", "-C", src, "status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)experiments"});
  return dirty.empty() ? sha : sha + "-dirty";
}

std::string version_string() { return std::string("teleintent ") + TELEINTENT_VERSION; }

RunInfo create_run_dir(const std::string& root, const std::string& name,
                       const std::string& resolved_config_yaml, const std::vector<std::string>& argv) {
  std::error_code ec;
  fs::create_directories(root, ec);
  if (ec) throw IoError(root + ": cannot create runs folder: " + ec.message());
  char stamp[32];
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  ::localtime_r(&now, &tm);
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
  std::string dir = (fs::path(root) / (name + "-" + stamp)).string();
  for (int i = 1; !fs::create_directory(dir, ec); ++i) {
    if (ec) throw IoError(dir + ": cannot create run folder: " + ec.message());
    dir = (fs::path(root) / (name + "-" + stamp + "-" + std::to_string(i))).string();
  }
  remember_new_run_dir(dir);
  write_provenance(dir, resolved_config_yaml, argv);
  return {dir};
}

namespace {
struct NewRunDir {
  std::string dir, created_from;
};
std::vector<NewRunDir>& new_run_dirs() {
  static std::vector<NewRunDir> v;
  return v;
}
}  // namespace

void remember_new_run_dir(const std::string& dir, const std::string& created_from) {
  new_run_dirs().push_back({dir, created_from.empty() ? dir : created_from});
}

std::string first_missing_folder(const std::string& dir) {
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec).lexically_normal(), missing;
  for (; !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    missing = p;
    if (p == p.root_path()) break;
  }
  return missing.string();
}

bool holds_checkpoint(const std::string& dir) {
  std::error_code ec;
  const fs::path p(dir);
  return fs::exists(p / "last.pt", ec) || fs::exists(p / "last.prev.pt", ec) || fs::exists(p / "folds", ec);
}

void discard_unfinished_run_dirs() {
  for (const auto& d : new_run_dirs()) {
    std::error_code ec;
    if (holds_checkpoint(d.dir)) continue;
    fs::remove_all(d.dir, ec);
    // the empty folders made along with it, up to the outermost (fs::remove leaves a non-empty one)
    const fs::path top = fs::absolute(d.created_from, ec).lexically_normal();
    for (fs::path p = fs::absolute(d.dir, ec).lexically_normal(); p != top && p.has_parent_path() && p != p.root_path();) {
      p = p.parent_path();
      if (!fs::is_directory(p, ec) || !fs::is_empty(p, ec) || !fs::remove(p, ec)) break;
      if (p == top) break;
    }
  }
  new_run_dirs().clear();
}

std::string shell_join(const std::vector<std::string>& argv) {
  std::string cmd;
  for (const auto& a : argv) {
    const bool plain = a.find_first_of(" \t'\"$\\") == std::string::npos && !a.empty();
    cmd += (cmd.empty() ? "" : " ") + (plain ? a : "'" + a + "'");
  }
  return cmd;
}

void lock_run_folder(const std::string& dir) {
  const std::string file = dir + "/config.yaml";
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(file + ": cannot open to lock the run folder: " + std::strerror(errno));
  if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return;  // kept open (and locked) until the process ends
  const int err = errno;
  ::close(fd);
  if (err == EWOULDBLOCK)
    throw ConfigError(dir + ": another teleintent process is training in this run folder (its config.yaml is locked); "
                      "wait for it to end, or stop it, before resuming");
  spdlog::debug("{}: no lock on the run folder ({}); a second process training in it is not refused", dir,
                std::strerror(err));
}

void write_provenance(const std::string& dir, const std::string& resolved_config_yaml, const std::vector<std::string>& argv) {
  write_file_atomic(dir + "/config.yaml", resolved_config_yaml);
  write_file_atomic(dir + "/command.txt", shell_join(argv) + "\n");
  write_file_atomic(dir + "/git_commit.txt", git_commit() + "\n");
}

}  // namespace teleintent

namespace teleintent {
namespace {
// The time of a run folder named PREFIX-YYYYMMDD-HHMMSS or PREFIX-YYYYMMDD-HHMMSS-N
// (create_run_dir's names) as (stamp, N); false for any other name, such as
// another run name that begins with PREFIX- ("beta_lstm-tiny-...").
bool run_stamp(const std::string& n, const std::string& prefix, std::pair<std::string, long>& at) {
  if (n.rfind(prefix + "-", 0) != 0) return false;
  const std::string rest = n.substr(prefix.size() + 1);
  const auto digits = [&](size_t from, size_t count) {
    return rest.size() >= from + count &&
           std::all_of(rest.begin() + from, rest.begin() + from + count, [](char c) { return c >= '0' && c <= '9'; });
  };
  if (!digits(0, 8) || rest.size() < 15 || rest[8] != '-' || !digits(9, 6)) return false;
  long seq = 0;
  if (rest.size() > 15) {
    if (rest[15] != '-' || rest.size() > 22 || !digits(16, rest.size() - 16)) return false;
    seq = std::stol(rest.substr(16));
  }
  at = {rest.substr(0, 15), seq};
  return true;
}
}  // namespace

std::string latest_run(const std::string& runs_dir, const std::string& prefix, const std::string& must_contain) {
  std::string best;
  std::pair<std::string, long> best_at;
  std::error_code ec;
  if (fs::is_directory(runs_dir, ec))
    for (const auto& e : fs::directory_iterator(runs_dir, ec)) {
      std::pair<std::string, long> at;
      if (e.is_directory() && run_stamp(e.path().filename().string(), prefix, at) && fs::exists(e.path() / must_contain) &&
          (best.empty() || at > best_at))
        best = e.path().string(), best_at = at;
    }
  if (best.empty())
    throw ConfigError("no run folder " + runs_dir + "/" + prefix + "-* with " + must_contain +
                      " (train one first, or give the folder explicitly)");
  return best;
}
std::string run_model_kind(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_regular_file(dir + "/config.yaml", ec)) return "";
  try {
    const YAML::Node n = YAML::LoadFile(dir + "/config.yaml");
    if (n["model"] && n["model"]["kind"]) return n["model"]["kind"].as<std::string>();
  } catch (const std::exception&) {  // YAML errors, and libstdc++'s filebuf on a read error
  }
  return "";
}

std::string resolve_run_folder(const std::string& v, const std::string& runs_dir, const std::string& prefix,
                               const std::string& key) {
  const auto latest = [&](const std::string& name) {
    try {
      return latest_run(runs_dir, name, "best.pt");
    } catch (const ConfigError& e) {
      throw ConfigError("config key '" + key + "': '" + clip_value(v) + "': " + e.what());
    }
  };
  if (v == "latest") return latest(prefix);
  if (v.rfind("latest:", 0) == 0) {
    const std::string name = v.substr(7);
    if (!valid_run_name(name))
      throw ConfigError("config key '" + key + "': '" + clip_value(v) + "' (expected latest:NAME with a run name of " + kRunNameRule + ")");
    return latest(name);
  }
  std::error_code ec;
  if (fs::is_regular_file(v, ec)) throw ConfigError("config key '" + key + "': '" + v + "' is a file, expected a run folder");
  if (!fs::is_directory(v, ec)) throw ConfigError("config key '" + key + "': no such run folder '" + v + "'");
  return v;
}

}  // namespace teleintent
