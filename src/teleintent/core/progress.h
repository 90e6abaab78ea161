// Progress reporting for long work: count, rate and ETA. On a terminal it
// redraws one line; otherwise (logs, CI) it prints a plain line every 10 % or
// every 5 s, whichever comes first. Thread-safe: workers call add().
#pragma once
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace teleintent {

class Progress {
 public:
  Progress(std::string label, int64_t total, std::FILE* out = stderr);
  ~Progress();
  void add(int64_t n = 1);
  void finish();
  int64_t count() const { return done_.load(); }
  // The line it would print now (exposed for tests).
  std::string line() const;
  static std::string format_duration(double seconds);

 private:
  void maybe_print(bool force);
  std::string label_;
  int64_t total_;
  std::FILE* out_;
  bool tty_;
  bool finished_ = false;
  std::atomic<int64_t> done_{0};
  std::chrono::steady_clock::time_point start_, last_print_;
  int64_t last_printed_count_ = 0;
  std::mutex mu_;
};

}  // namespace teleintent
