#include "workers/thread_pool.h"

#include <stdexcept>

namespace insat {

ThreadPool::ThreadPool(int threads) {
  if (threads < 1) throw std::invalid_argument("ThreadPool: at least one thread");
  for (int k = 0; k < threads; ++k) threads_.emplace_back([this, k] { Loop(k); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  work_ready_.notify_all();
  for (auto& t : threads_) t.join();
}

void ThreadPool::Run(int count, const std::function<void(int task, int worker)>& fn) {
  if (count <= 0) return;
  std::unique_lock<std::mutex> lock(mutex_);
  job_ = &fn;
  count_ = count;
  next_ = 0;
  running_ = 0;
  error_ = nullptr;
  ++generation_;
  work_ready_.notify_all();
  work_done_.wait(lock, [this] { return next_ >= count_ && running_ == 0; });
  job_ = nullptr;
  if (error_) std::rethrow_exception(error_);
}

void ThreadPool::Loop(int worker) {
  long seen = 0;
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    work_ready_.wait(lock, [&] { return stopping_ || (generation_ != seen && job_ != nullptr && next_ < count_); });
    if (stopping_) return;
    while (job_ != nullptr && next_ < count_) {
      const int task = next_++;
      ++running_;
      const auto* job = job_;
      lock.unlock();
      try {
        (*job)(task, worker);
      } catch (...) {
        std::lock_guard<std::mutex> relock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
      lock.lock();
      --running_;
    }
    seen = generation_;
    if (next_ >= count_ && running_ == 0) work_done_.notify_all();
  }
}

}  // namespace insat
