#include "teleintent/train/callbacks.h"

#include <spdlog/spdlog.h>

#include <cmath>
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

// A resumed run keeps the metric rows of the epochs its checkpoint covers.
bool MetricsLog::on_fit_begin(FitContext& c, bool resumed) {
  history_.clear();
  if (!resumed) return false;
  std::ifstream in(c.run_dir + "/metrics.csv");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    EpochStats e;
    char sep;
    std::istringstream ls(line);
    int improved = 0;
    ls >> e.epoch >> sep >> e.step >> sep >> e.train_loss >> sep >> e.val_loss >> sep >> e.lr >> sep >> e.seconds >> sep >>
        improved;
    e.improved = improved;
    if (ls >> sep) ls >> e.train_seconds >> sep >> e.comm_seconds >> sep >> e.rows;
    if (e.epoch >= 1 && e.epoch <= c.state.epoch) history_.push_back(e);
  }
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
  o << "epoch,step,train_loss,val_loss,lr,seconds,improved,train_seconds,comm_seconds,rows\n";
  o.precision(10);
  for (const auto& h : history_)
    o << h.epoch << ',' << h.step << ',' << h.train_loss << ',' << h.val_loss << ',' << h.lr << ',' << h.seconds << ','
      << int(h.improved) << ',' << h.train_seconds << ',' << h.comm_seconds << ',' << h.rows << '\n';
  write_file_atomic(c.run_dir + "/metrics.csv", o.str());
}

}  // namespace teleintent::train
