#include "teleintent/train/callbacks.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleintent/core/run_dir.h"

namespace fs = std::filesystem;

namespace teleintent::train {

namespace {
std::string last_good(const FitContext& c) {
  const std::string last = c.last_checkpoint();
  return fs::exists(last) ? last + " (epoch " + std::to_string(c.state.epoch) + ")" : std::string("none");
}
}  // namespace

void NanGuard::on_batch_loss(FitContext& c, int64_t epoch, double loss, bool finite) {
  if (finite) return;
  throw TrainingError("non-finite loss" + (c.parallel ? std::string(" on a rank") : " (" + std::to_string(loss) + ")") +
                      " at epoch " + std::to_string(epoch) + ", step " + std::to_string(c.state.step + 1) +
                      "; training stopped, the last good checkpoint is " + last_good(c));
}

void NanGuard::on_grad_norm(FitContext& c, int64_t epoch, double norm) {
  if (std::isfinite(norm)) return;
  const std::string last = c.last_checkpoint();
  throw TrainingError("non-finite gradient at epoch " + std::to_string(epoch) + ", step " +
                      std::to_string(c.state.step + 1) + "; training stopped, the last good checkpoint is " +
                      (fs::exists(last) ? last : std::string("none")));
}

bool NanGuard::on_epoch_end(FitContext& c, const EpochStats& st) {
  if (!std::isfinite(st.val_loss))
    throw TrainingError("non-finite validation loss at epoch " + std::to_string(st.epoch) +
                        "; the last good checkpoint is " + c.last_checkpoint());
  return false;
}

void LrSchedule::on_epoch_begin(FitContext& c, int64_t epoch) {
  if (c.cfg.schedule != "cosine") return;
  c.set_lr(c.cfg.min_lr + (c.cfg.lr - c.cfg.min_lr) * 0.5 * (1 + std::cos(M_PI * (epoch - 1) / c.cfg.epochs)));
}

bool LrSchedule::on_epoch_end(FitContext& c, const EpochStats& st) {
  auto& s = c.state;
  if (st.improved) {
    s.since_lr_drop = 0;
  } else if (c.cfg.schedule == "plateau" && ++s.since_lr_drop >= c.cfg.lr_patience) {
    c.set_lr(std::max(c.cfg.min_lr, s.lr * c.cfg.lr_factor));
    s.since_lr_drop = 0;
  }
  return false;
}

bool Checkpointing::on_epoch_end(FitContext& c, const EpochStats& st) {
  if (!c.main) return false;
  if (st.improved) c.write_checkpoint(c.best_checkpoint());
  c.write_checkpoint(c.last_checkpoint());
  return false;
}

namespace {
constexpr const char* kMetricsHeader = "epoch,step,train_loss,val_loss,lr,seconds,improved,train_seconds,comm_seconds,rows";

// One metrics.csv row; runs from before the timing columns have only the
// first seven. strtod, not a stream: a stream refuses the "nan" a row may hold.
bool parse_metrics_row(const std::string& line, EpochStats& e) {
  std::vector<double> v;
  for (size_t at = 0; at <= line.size();) {
    const size_t end = std::min(line.find(',', at), line.size());
    const std::string f = line.substr(at, end - at);
    char* stop = nullptr;
    v.push_back(std::strtod(f.c_str(), &stop));
    if (f.empty() || *stop != '\0') return false;
    at = end + 1;
  }
  if (v.size() != 7 && v.size() != 10) return false;
  if (v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]) || (v[6] != 0 && v[6] != 1)) return false;
  e.epoch = int64_t(v[0]), e.step = int64_t(v[1]);
  e.train_loss = v[2], e.val_loss = v[3], e.lr = v[4], e.seconds = v[5], e.improved = v[6] == 1;
  if (v.size() == 10) e.train_seconds = v[7], e.comm_seconds = v[8], e.rows = v[9];
  return true;
}
}  // namespace

// A resumed run keeps the metric rows of the epochs its checkpoint covers. A
// metrics.csv that lacks some of them (edited, damaged) is kept beside as
// metrics.csv.damaged, with a warning, before the run writes a new one.
bool MetricsLog::on_fit_begin(FitContext& c, bool resumed) {
  history_.clear();
  if (!resumed) return false;
  const std::string path = c.run_dir + "/metrics.csv";
  std::ifstream in(path);
  std::string line, problem;
  std::getline(in, line);
  if (!in) problem = "missing or empty";
  else if (line.rfind("epoch,step,train_loss,val_loss,lr,seconds,improved", 0) != 0) problem = "line 1 is not its header";
  for (int64_t n = 2; problem.empty() && std::getline(in, line); ++n) {
    EpochStats e;
    if (!parse_metrics_row(line, e)) problem = "line " + std::to_string(n) + " is not a row of epoch metrics";
    else if (e.epoch >= 1 && e.epoch <= c.state.epoch) history_.push_back(e);
  }
  if (problem.empty() && int64_t(history_.size()) != c.state.epoch)
    problem = "it has rows for " + std::to_string(history_.size()) + " of the " + std::to_string(c.state.epoch) +
              " epochs the checkpoint covers";
  if (problem.empty() || !c.main) return false;
  if (fs::exists(path)) {
    try {
      copy_file_atomic(path, path + ".damaged");
    } catch (const IoError& e) {
      throw IoError(path + ".damaged: cannot keep the damaged metrics.csv (" + e.what() + ")");
    }
  }
  spdlog::warn("{}: {}; the resumed run writes a new one from the rows it could read{}", path, problem,
               fs::exists(path) ? " (the old file is kept as metrics.csv.damaged)" : "");
  return false;
}

bool MetricsLog::on_epoch_end(FitContext& c, const EpochStats& st) {
  history_.push_back(st);
  if (!c.main) return false;
  write(c);
  std::string comm;
  if (c.parallel) comm = fmt::format("  all-reduce {:.2f}s", st.comm_seconds);
  spdlog::info("epoch {:4d} step {:7d}  train {:.6f}  val {:.6f}{}  lr {:.2e}  {:.1f}s{}", st.epoch, st.step,
               st.train_loss, st.val_loss, st.improved ? " *" : "  ", c.state.lr, st.seconds, comm);
  return false;
}

void MetricsLog::write(const FitContext& c) const {
  std::ostringstream o;
  o << kMetricsHeader << '\n';
  o.precision(10);
  for (const auto& h : history_)
    o << h.epoch << ',' << h.step << ',' << h.train_loss << ',' << h.val_loss << ',' << h.lr << ',' << h.seconds << ','
      << int(h.improved) << ',' << h.train_seconds << ',' << h.comm_seconds << ',' << h.rows << '\n';
  write_file_atomic(c.run_dir + "/metrics.csv", o.str());
}

}  // namespace teleintent::train
