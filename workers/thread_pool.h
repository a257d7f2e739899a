#pragma once
// The worker pool of multithreaded INSAT (design card): K std::threads that run the tasks of one
// TaskRunner::Run call, each task told its worker index so that it uses that worker's private
// state (own mjModel copy, mjData, optimizer; see core/search/insat_planner.h). Tasks are taken in index
// order from a shared counter; which worker runs which task varies, the results must not (the
// planner folds them back in task order).

#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "core/search/task_runner.h"

namespace insat {

class ThreadPool final : public TaskRunner {
 public:
  /// K ≥ 1 worker threads (the calling thread only waits).
  explicit ThreadPool(int threads);
  ~ThreadPool() override;
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int workers() const override { return static_cast<int>(threads_.size()); }
  /// Runs every task; an exception escaping fn is caught and rethrown here after all tasks finished.
  void Run(int count, const std::function<void(int task, int worker)>& fn) override;

 private:
  void Loop(int worker);
  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable work_ready_, work_done_;
  const std::function<void(int, int)>* job_ = nullptr;
  int count_ = 0, next_ = 0, running_ = 0;
  long generation_ = 0;
  bool stopping_ = false;
  std::exception_ptr error_;
};

}  // namespace insat
