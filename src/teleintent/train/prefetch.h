// A loader thread that prepares the next batches while the model trains
// (bounded queue of `depth` batches). Batches come out in index order.
#pragma once
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace teleintent::train {

template <class Batch>
class Prefetcher {
 public:
  Prefetcher() = default;
  Prefetcher(std::function<Batch(int64_t)> make, int64_t n, size_t depth = 2) { start(std::move(make), n, depth); }
  ~Prefetcher() { stop(); }
  Prefetcher(const Prefetcher&) = delete;
  Prefetcher& operator=(const Prefetcher&) = delete;

  void start(std::function<Batch(int64_t)> make, int64_t n, size_t depth = 2) {
    stop();
    make_ = std::move(make);
    n_ = n;
    depth_ = depth;
    next_ = 0;
    cancel_ = false;
    error_ = nullptr;
    queue_.clear();
    worker_ = std::thread([this] { run(); });
  }

  // The next batch (blocks until the loader has it).
  Batch next() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [this] { return !queue_.empty() || error_; });
    if (error_ && queue_.empty()) std::rethrow_exception(error_);
    Batch b = std::move(queue_.front());
    queue_.pop_front();
    cv_.notify_all();
    return b;
  }

  void stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      cancel_ = true;
    }
    cv_.notify_all();
    if (worker_.joinable()) worker_.join();
  }

 private:
  void run() {
    try {
      for (int64_t i = 0; i < n_; ++i) {
        {
          std::unique_lock<std::mutex> lock(mu_);
          cv_.wait(lock, [this] { return queue_.size() < depth_ || cancel_; });
          if (cancel_) return;
        }
        Batch b = make_(i);
        std::lock_guard<std::mutex> lock(mu_);
        queue_.push_back(std::move(b));
        cv_.notify_all();
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu_);
      error_ = std::current_exception();
      cv_.notify_all();
    }
  }

  std::function<Batch(int64_t)> make_;
  int64_t n_ = 0;
  size_t depth_ = 2;
  int64_t next_ = 0;
  bool cancel_ = false;
  std::exception_ptr error_;
  std::deque<Batch> queue_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::thread worker_;
};

}  // namespace teleintent::train
