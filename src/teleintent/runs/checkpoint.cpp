#include "teleintent/runs/checkpoint.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>
#include <unzip.h>  // minizip

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>

#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/signals.h"
#include "teleintent/core/text.h"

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
constexpr const char* kChecksumKey = "checksum";

void hash_value(Hasher& h, const c10::IValue& v);

void hash_tensor(Hasher& h, const torch::Tensor& t) {
  const auto c = t.detach().to(torch::kCPU).contiguous();
  h.add_value(static_cast<int>(c.scalar_type()));
  for (const int64_t d : c.sizes()) h.add_value(d);
  h.add(c.data_ptr(), c.numel() * c.element_size());
}

void hash_value(Hasher& h, const c10::IValue& v) {
  if (v.isTensor()) return hash_tensor(h, v.toTensor());
  if (v.isDouble()) return h.add("d").add_value(v.toDouble()), void();
  if (v.isInt()) return h.add("i").add_value(v.toInt()), void();
  if (v.isBool()) return h.add("b").add_value(v.toBool()), void();
  if (v.isString()) return h.add("s").add(v.toStringRef()), void();
  if (v.isList()) {
    h.add("l");
    for (const auto& e : v.toListRef()) hash_value(h, e);
    return;
  }
  if (v.isTuple()) {
    h.add("t");
    for (const auto& e : v.toTupleRef().elements()) hash_value(h, e);
    return;
  }
  std::ostringstream os;  // None and anything rarer: its printed form
  os << v;
  h.add("o").add(os.str());
}

void hash_archive(Hasher& h, torch::serialize::InputArchive& ar) {
  auto keys = ar.keys();
  std::sort(keys.begin(), keys.end());
  for (const auto& k : keys) {
    if (k == kChecksumKey) continue;
    h.add(k);
    c10::IValue v;
    ar.try_read(k, v);
    if (v.isObject()) {  // a nested archive (model, optimiser, task extras)
      torch::serialize::InputArchive nested;
      ar.try_read(k, nested);
      hash_archive(h, nested);
    } else {
      hash_value(h, v);
    }
  }
}
}  // namespace

std::string archive_checksum(torch::serialize::InputArchive& ar) {
  Hasher h;
  hash_archive(h, ar);
  return h.hex();
}

void verify_checksum(torch::serialize::InputArchive& ar, const std::string& file) {
  c10::IValue stored;
  if (!ar.try_read(kChecksumKey, stored)) {  // runs trained before checkpoints carried one stay loadable
    spdlog::warn("{}: no payload checksum (written before checkpoints carried one): not verified", file);
    return;
  }
  if (!stored.isString()) throw DataError(file + ": the payload checksum is not a string (a damaged or edited checkpoint)");
  const std::string actual = archive_checksum(ar);
  if (stored.toStringRef() != actual)
    throw DataError(file + ": payload checksum " + actual + " does not match the stored " + stored.toStringRef() +
                    " (a damaged or edited checkpoint)");
}

namespace {
// Writes `ar` with its checksum to `tmp`, fsyncs it and reads it back; on
// any failure `tmp` is removed and IoError names `path`.
void write_verified(torch::serialize::OutputArchive& ar, const std::string& tmp, const std::string& path) {
  try {
    // The checksum covers the archive as it reads back (serialise, reload,
    // hash), so the reader that loads the file can verify it the same way.
    std::ostringstream mem;
    ar.save_to(mem);
    const std::string bytes = mem.str();
    torch::serialize::InputArchive back;
    back.load_from(bytes.data(), bytes.size());
    ar.write(kChecksumKey, c10::IValue(archive_checksum(back)));
    // Serialised through a stream, not save_to(tmp): libtorch names a file
    // archive's zip folder after the file, which would be ".best.pt" (the
    // temporary name); a stream's folder is "archive", as PyTorch's own.
    std::ostringstream out;
    ar.save_to(out);
    write_file_synced(tmp, out.str(), path);
    torch::serialize::InputArchive written;  // what reached the disk, before it replaces anything
    written.load_from(tmp);
    verify_checksum(written, tmp);
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    if (const auto* io = dynamic_cast<const IoError*>(&e)) throw *io;  // "PATH: write failed: ...", from write_file_synced
    const auto* c10e = dynamic_cast<const c10::Error*>(&e);
    throw IoError(path + ": cannot write checkpoint: " + (c10e ? c10e->what_without_backtrace() : e.what()));
  }
}
}  // namespace

void save_checkpoint(const std::string& path, const ArchiveWriter& write) {
  const fs::path p(path);
  const std::string tmp = (p.parent_path() / ("." + p.filename().string() + ".tmp")).string();
  const TempFileGuard guard(tmp);
  torch::serialize::OutputArchive ar;
  write(ar);
  write_verified(ar, tmp, path);
  static int64_t saves = 0;
  ++saves;
  maybe_kill("before_rename", saves);
  std::error_code ec;
  if (fs::exists(path)) {
    fs::rename(path, prev_path(path), ec);
    if (ec) {
      fs::remove(tmp, ec);
      throw IoError(path + ": cannot keep the previous checkpoint: " + ec.message());
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw IoError(path + ": cannot move the checkpoint into place: " + ec.message());
  }
  fsync_folder(p.parent_path().string());
  maybe_kill("after_rename", saves);
}

void warn_other_rate(const std::string& run_dir, double trained_hz, const std::string& data, double data_hz) {
  if (trained_hz > 0 && data_hz > 0 && std::abs(trained_hz - data_hz) > 1e-6 * trained_hz)
    spdlog::warn("{} is sampled at {:g} Hz, but {} was trained on {:g} Hz data: its look-back of samples spans another "
                 "time, so its predictions are not those it was scored on (resample the data, or train on its rate)",
                 data, data_hz, run_dir, trained_hz);
}

namespace {
// libtorch's archive reader checks no CRC, and a few damaged bytes in a
// checkpoint's TorchScript type annotations send its type parser into a
// recursion that overflows the stack (a segfault of the command; found by
// scripts/damage_search.py, docs/safety.md). So every zip entry is read once
// through minizip, which checks its CRC-32, before libtorch parses any.
// "" when all entries check, or when the file is no zip at all (libtorch's
// reader then says so, in the words below).
std::string zip_damage(const std::string& path) {
  unzFile z = unzOpen64(path.c_str());
  if (!z) return "";
  std::string bad;
  std::vector<char> buf(1 << 16);
  int r = unzGoToFirstFile(z);
  for (; r == UNZ_OK && bad.empty(); r = unzGoToNextFile(z)) {
    char name[512] = {};
    unz_file_info64 info{};
    if (unzGetCurrentFileInfo64(z, &info, name, sizeof name, nullptr, 0, nullptr, 0) != UNZ_OK ||
        unzOpenCurrentFile(z) != UNZ_OK) {
      bad = "a damaged zip entry after '" + printable(name) + "'";
      break;
    }
    int n = 0;
    while ((n = unzReadCurrentFile(z, buf.data(), unsigned(buf.size()))) > 0) {
    }
    const int closed = unzCloseCurrentFile(z);
    if (n < 0 || closed != UNZ_OK) bad = "zip entry '" + printable(name) + "' fails its CRC-32 check";
  }
  if (bad.empty() && r != UNZ_END_OF_LIST_OF_FILE) bad = "a damaged zip directory";
  unzClose(z);
  return bad;
}
// The fallback to the previous checkpoint, named once per file and process
// (predict reads a blended run twice: to pick its backend, then to serve it),
// in words that fit training and inference alike.
void warn_fallback_once(const std::string& path, const std::string& why, const std::string& used) {
  static std::mutex mutex;
  static std::set<std::string> warned;
  const std::lock_guard<std::mutex> lock(mutex);
  if (!warned.insert(path).second) return;
  spdlog::warn("{} ({}); using the previous checkpoint {} instead (the one saved before it)", path, why, used);
}
}  // namespace

std::string load_checkpoint(const std::string& path, const ArchiveReader& read) {
  std::string first_error;
  for (const std::string& candidate : {path, prev_path(path)}) {
    if (!fs::exists(candidate)) {
      if (first_error.empty()) first_error = candidate + ": missing";
      continue;
    }
    // what libtorch would word as its reader's internals: a folder, a file that cannot be opened
    std::error_code ec;
    if (!fs::is_regular_file(candidate, ec)) {
      if (first_error.empty()) first_error = "not a file (a folder or special file)";
      continue;
    }
    if (const auto why = read_problem(candidate); !why.empty()) {
      if (first_error.empty()) first_error = "cannot be read: " + why;
      continue;
    }
    if (const auto why = zip_damage(candidate); !why.empty()) {
      if (first_error.empty()) first_error = "corrupt: " + why + " (damaged bytes)";
      continue;
    }
    try {
      torch::serialize::InputArchive ar;
      ar.load_from(candidate);
      verify_checksum(ar, candidate);
      read(ar);
      if (candidate != path) warn_fallback_once(path, first_error, candidate);
      return candidate;
    } catch (const ConfigError&) {
      throw;  // a sound checkpoint of the wrong kind of run: the caller named the wrong folder
    } catch (const RunInputError&) {
      throw;  // a sound checkpoint whose input changed: the previous one names the same input
    } catch (const c10::Error& e) {
      const std::string what = e.what_without_backtrace();
      // the zip reader's own words ("PytorchStreamReader failed reading zip archive: ...") say only that
      if (first_error.empty())
        first_error = what.find("PytorchStreamReader") != std::string::npos
                          ? "corrupt: not a checkpoint archive (truncated, damaged or another kind of file)"
                          : "corrupt: " + what.substr(0, std::min(what.find('\n'), size_t{200}));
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

namespace {
std::string read_text(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw IoError(path + ": cannot read: not a file");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  try {
    os << in.rdbuf();
  } catch (const std::exception& e) {  // libstdc++'s filebuf throws on a read error
    throw IoError(path + ": cannot read: " + e.what());
  }
  if (!in) throw IoError(path + ": cannot read");
  return os.str();
}
}  // namespace

std::string config_hash(const std::string& config_yaml) { return Hasher().add(config_yaml).hex(); }

std::string module_signature(const torch::nn::Module& m) {
  std::string sig;
  for (const auto& p : m.named_parameters()) sig += p.key() + shape_text(p.value().sizes()) + ";";
  for (const auto& b : m.named_buffers()) sig += b.key() + shape_text(b.value().sizes()) + ";";
  return sig;
}

void write_model_identity(torch::serialize::OutputArchive& ar, const std::string& kind, const std::string& config_yaml,
                          const torch::nn::Module& m) {
  ar.write("kind", c10::IValue(kind));
  ar.write("config", c10::IValue(config_yaml));
  ar.write("config_hash", c10::IValue(config_hash(config_yaml)));
  ar.write("signature", c10::IValue(module_signature(m)));
}

CheckpointInfo read_checkpoint_info(torch::serialize::InputArchive& ar) {
  CheckpointInfo info;
  c10::IValue v;
  ar.read("kind", v), info.kind = v.toStringRef();
  ar.read("config", v), info.config_yaml = v.toStringRef();
  // checkpoints from before these records: the hash of the stored text, no signature
  info.config_hash = ar.try_read("config_hash", v) ? v.toStringRef() : config_hash(info.config_yaml);
  if (ar.try_read("signature", v)) info.signature = v.toStringRef();
  if (ar.try_read(kChecksumKey, v) && v.isString()) info.checksum = v.toStringRef();
  if (info.config_hash != config_hash(info.config_yaml))
    throw DataError("config hash " + info.config_hash + " does not match the stored config (" +
                    config_hash(info.config_yaml) + "): an edited checkpoint");
  read_train_state(ar, info.state);
  return info;
}

TrainState last_train_state(const std::string& run_dir, const TrainState& fallback) {
  TrainState s = fallback;
  try {
    load_checkpoint(run_dir + "/last.pt", [&](torch::serialize::InputArchive& ar) { s = read_checkpoint_info(ar).state; });
  } catch (const Error&) {
  }
  return s;
}

std::string unfinished_training(const CheckpointInfo& info, int64_t epochs, int64_t patience) {
  if (info.epochs_run >= epochs || info.last_since_best >= patience) return "";
  return "its training stopped at epoch " + std::to_string(info.epochs_run) + " of " + std::to_string(epochs) +
         ", before early stopping (interrupted?); best.pt is the best of those epochs (epoch " +
         std::to_string(info.state.best_epoch) + ")";
}

namespace {
std::mutex g_unfinished_mutex;
std::set<std::string> g_unfinished_seen;
// One name per folder however it is written (relative, trailing slash).
std::string folder_key(const std::string& dir) {
  std::error_code ec;
  const auto p = fs::weakly_canonical(dir, ec);
  return ec ? dir : p.string();
}
}  // namespace

void skip_unfinished_warning(const std::string& run_dir) {
  std::lock_guard<std::mutex> lock(g_unfinished_mutex);
  g_unfinished_seen.insert(folder_key(run_dir));
}

void warn_unfinished(const std::string& run_dir, const CheckpointInfo& info, int64_t epochs, int64_t patience) {
  const std::string why = unfinished_training(info, epochs, patience);
  if (why.empty()) return;
  {
    std::lock_guard<std::mutex> lock(g_unfinished_mutex);
    if (!g_unfinished_seen.insert(folder_key(run_dir)).second) return;
  }
  spdlog::warn("{}: {}; `teleintent train --resume {}` continues it", run_dir, why, run_dir);
}

std::string load_run_checkpoint(const std::string& run_dir, ModelTask task, CheckpointInfo& info,
                                const std::function<void(torch::serialize::InputArchive&)>& read) {
  const std::string used = load_checkpoint(run_dir + "/best.pt", [&](torch::serialize::InputArchive& ar) {
    info = read_checkpoint_info(ar);
    bool ok = false;
    for (const auto& k : model_kinds()) ok |= k.name == info.kind && k.task == task;
    if (!ok)
      throw ConfigError(run_dir + ": a '" + info.kind + "' run (its checkpoint's model), expected a " + task_name(task) +
                        " run (" + kind_list(task) + ")");
    read(ar);
  });
  const std::string run_config = run_dir + "/config.yaml";
  std::error_code ec;
  if (fs::exists(run_config, ec)) {
    const std::string h = config_hash(read_text(run_config));
    if (h != info.config_hash)
      throw DataError(used + ": written by another config (hash " + info.config_hash + ") than " + run_config +
                      " (hash " + h + "): a checkpoint copied from another run?");
  }
  const TrainState last = last_train_state(run_dir, info.state);
  info.epochs_run = last.epoch, info.last_since_best = last.since_best;
  return used;
}

}  // namespace teleintent::runs
