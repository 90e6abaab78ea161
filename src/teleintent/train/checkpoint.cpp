#include "teleintent/train/checkpoint.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "teleintent/core/error.h"

namespace fs = std::filesystem;

namespace teleintent::train {

std::string prev_path(const std::string& path) {
  const fs::path p(path);
  return (p.parent_path() / (p.stem().string() + ".prev" + p.extension().string())).string();
}

void maybe_kill(const char* point, int64_t n) {
  static const char* spec = std::getenv("TELEINTENT_TEST_KILL");
  if (!spec) return;
  const std::string s(spec);
  const auto colon = s.find(':');
  if (colon == std::string::npos || s.substr(0, colon) != point) return;
  // TELEINTENT_TEST_KILL_RANK=R: only the data-parallel rank R dies.
  static const char* only_rank = std::getenv("TELEINTENT_TEST_KILL_RANK");
  static const char* rank = std::getenv("RANK");
  if (only_rank && std::string(only_rank) != (rank ? rank : "0")) return;
  if (std::atoll(s.c_str() + colon + 1) == n) ::raise(SIGKILL);
}

namespace {
void fsync_file(const std::string& p) {
  int fd = ::open(p.c_str(), O_RDONLY);
  if (fd < 0) throw IoError(p + ": cannot open for fsync: " + std::strerror(errno));
  ::fsync(fd);
  ::close(fd);
}
}  // namespace

void save_checkpoint(const std::string& path, const ArchiveWriter& write) {
  const fs::path p(path);
  const std::string tmp = (p.parent_path() / ("." + p.filename().string() + ".tmp")).string();
  torch::serialize::OutputArchive ar;
  write(ar);
  try {
    ar.save_to(tmp);
  } catch (const c10::Error& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw IoError(path + ": cannot write checkpoint: " + e.what_without_backtrace());
  }
  fsync_file(tmp);
  static int64_t saves = 0;
  ++saves;
  maybe_kill("before_rename", saves);
  std::error_code ec;
  if (fs::exists(path)) {
    fs::rename(path, prev_path(path), ec);
    if (ec) throw IoError(path + ": cannot keep the previous checkpoint: " + ec.message());
  }
  fs::rename(tmp, path, ec);
  if (ec) throw IoError(path + ": cannot move the checkpoint into place: " + ec.message());
  fsync_file(p.parent_path().empty() ? "." : p.parent_path().string());
  maybe_kill("after_rename", saves);
}

std::string load_checkpoint(const std::string& path, const ArchiveReader& read) {
  std::string first_error;
  for (const std::string& candidate : {path, prev_path(path)}) {
    if (!fs::exists(candidate)) {
      if (first_error.empty()) first_error = candidate + ": missing";
      continue;
    }
    try {
      torch::serialize::InputArchive ar;
      ar.load_from(candidate);
      read(ar);
      if (candidate != path) spdlog::warn("{} ({}); resumed from the previous checkpoint {}", path, first_error, candidate);
      return candidate;
    } catch (const c10::Error& e) {
      if (first_error.empty()) first_error = "corrupt: " + std::string(e.what_without_backtrace()).substr(0, 200);
    } catch (const std::exception& e) {
      if (first_error.empty()) first_error = std::string("corrupt: ") + e.what();
    }
  }
  throw IoError(path + ": no loadable checkpoint (" + first_error + ", and no usable " + prev_path(path) + ")");
}

}  // namespace teleintent::train
