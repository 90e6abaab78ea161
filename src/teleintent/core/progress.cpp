#include "teleintent/core/progress.h"

#include <unistd.h>

#include <cmath>

namespace teleintent {

Progress::Progress(std::string label, int64_t total, std::FILE* out)
    : label_(std::move(label)), total_(total), out_(out) {
  tty_ = out_ && ::isatty(::fileno(out_));
  start_ = last_print_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { finish(); }

std::string Progress::format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  if (s < 60) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, (int(s) % 3600) / 60);
  return buf;
}

std::string Progress::line() const {
  const int64_t d = done_.load();
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = el > 0 ? d / el : 0.0;
  const double eta = rate > 0 ? (total_ - d) / rate : NAN;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s %lld/%lld (%3.0f%%) %.1f/s elapsed %s ETA %s", label_.c_str(),
                static_cast<long long>(d), static_cast<long long>(total_),
                total_ > 0 ? 100.0 * d / total_ : 100.0, rate, format_duration(el).c_str(),
                format_duration(eta).c_str());
  return buf;
}

void Progress::add(int64_t n) {
  done_.fetch_add(n);
  maybe_print(false);
}

void Progress::maybe_print(bool force) {
  if (!out_) return;
  std::unique_lock<std::mutex> lock(mu_, std::try_to_lock);
  if (!lock.owns_lock() && !force) return;
  if (!lock.owns_lock()) lock.lock();
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  const int64_t d = done_.load();
  if (tty_) {
    if (!force && since < 0.1) return;
    std::fprintf(out_, "\r\033[K%s", line().c_str());
    if (force) std::fputc('\n', out_);
  } else {
    const int64_t step = std::max<int64_t>(1, total_ / 10);
    if (!force && since < 5.0 && d - last_printed_count_ < step) return;
    std::fprintf(out_, "%s\n", line().c_str());
  }
  std::fflush(out_);
  last_print_ = now;
  last_printed_count_ = d;
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  maybe_print(true);
}

}  // namespace teleintent
