#include "teleintent/runs/checkpoint.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "teleintent/core/error.h"
#include "teleintent/core/signals.h"

namespace fs = std::filesystem;

namespace teleintent::runs {

std::string prev_path(const std::string& path) {
  const fs::path p(path);
  return (p.parent_path() / (p.stem().string() + ".prev" + p.extension().string())).string();
}

namespace {
std::string shape_text(c10::IntArrayRef s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}
}  // namespace

void load_module_checked(torch::nn::Module& m, torch::serialize::InputArchive& ar) {
  std::vector<std::pair<std::string, std::vector<int64_t>>> expected;
  for (const auto& p : m.named_parameters()) expected.emplace_back(p.key(), p.value().sizes().vec());
  for (const auto& b : m.named_buffers()) expected.emplace_back(b.key(), b.value().sizes().vec());
  m.load(ar);
  size_t i = 0;
  auto check = [&](const std::string& name, const torch::Tensor& t) {
    const auto& want = expected[i++].second;
    if (t.sizes().vec() != want)
      throw DataError("checkpoint tensor '" + name + "' has shape " + shape_text(t.sizes()) + ", the config's " +
                      m.name() + " expects " + shape_text(want) + " (a checkpoint of another architecture)");
    if (t.is_floating_point() && t.numel() > 0) {
      const double worst = t.detach().abs().max().item<double>();
      if (!std::isfinite(worst) || worst > 1e6)
        throw DataError("checkpoint tensor '" + name + "' holds " + std::to_string(worst) +
                        " (expected finite values with |v| <= 1e6: a damaged checkpoint)");
    }
  };
  for (const auto& p : m.named_parameters()) check(p.key(), p.value());
  for (const auto& b : m.named_buffers()) check(b.key(), b.value());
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
  const TempFileGuard guard(tmp);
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

void write_train_state(torch::serialize::OutputArchive& ar, const TrainState& s) {
  ar.write("epoch", c10::IValue(s.epoch));
  ar.write("step", c10::IValue(s.step));
  ar.write("best_val", c10::IValue(s.best_val));
  ar.write("best_epoch", c10::IValue(s.best_epoch));
  ar.write("since_best", c10::IValue(s.since_best));
  ar.write("since_lr_drop", c10::IValue(s.since_lr_drop));
  ar.write("lr", c10::IValue(s.lr));
  ar.write("best_train_loss", c10::IValue(s.best_train_loss));
}
void read_train_state(torch::serialize::InputArchive& ar, TrainState& s) {
  c10::IValue v;
  ar.read("epoch", v), s.epoch = v.toInt();
  ar.read("step", v), s.step = v.toInt();
  ar.read("best_val", v), s.best_val = v.toDouble();
  ar.read("best_epoch", v), s.best_epoch = v.toInt();
  ar.read("since_best", v), s.since_best = v.toInt();
  ar.read("since_lr_drop", v), s.since_lr_drop = v.toInt();
  ar.read("lr", v), s.lr = v.toDouble();
  ar.read("best_train_loss", v), s.best_train_loss = v.toDouble();
}

CheckpointInfo read_checkpoint_info(torch::serialize::InputArchive& ar) {
  CheckpointInfo info;
  c10::IValue v;
  ar.read("kind", v), info.kind = v.toStringRef();
  ar.read("config", v), info.config_yaml = v.toStringRef();
  read_train_state(ar, info.state);
  return info;
}

int64_t epochs_completed(const std::string& run_dir, int64_t fallback) {
  int64_t e = fallback;
  try {
    load_checkpoint(run_dir + "/last.pt", [&](torch::serialize::InputArchive& ar) { e = read_checkpoint_info(ar).state.epoch; });
  } catch (const Error&) {
  }
  return e;
}

std::string load_run_checkpoint(const std::string& run_dir, ModelTask task, CheckpointInfo& info,
                                const std::function<void(torch::serialize::InputArchive&)>& read) {
  const std::string used = load_checkpoint(run_dir + "/best.pt", [&](torch::serialize::InputArchive& ar) {
    info = read_checkpoint_info(ar);
    bool ok = false;
    for (const auto& k : model_kinds()) ok |= k.name == info.kind && k.task == task;
    if (!ok)
      throw DataError(run_dir + ": checkpoint holds a '" + info.kind + "' model, expected a " + task_name(task) + " (" +
                      kind_list(task) + ")");
    read(ar);
  });
  info.epochs_run = epochs_completed(run_dir, info.state.epoch);
  return used;
}

}  // namespace teleintent::runs
