#pragma once
// How the planner runs independent tasks (the successors of one expansion): serially here, on a
// thread pool in workers/thread_pool.h. core/ stays free of threads of its own.

#include <functional>

namespace insat {

class TaskRunner {
 public:
  virtual ~TaskRunner() = default;
  /// Number of workers; tasks are given a worker index in [0, workers()).
  virtual int workers() const = 0;
  /// Runs fn(task, worker) for every task in [0, count) and returns when all are done. At most one
  /// task runs on a worker index at a time. fn must not throw (wrap it).
  virtual void Run(int count, const std::function<void(int task, int worker)>& fn) = 0;
};

/// Every task on the calling thread, in order, worker 0.
class SerialRunner final : public TaskRunner {
 public:
  int workers() const override { return 1; }
  void Run(int count, const std::function<void(int task, int worker)>& fn) override {
    for (int i = 0; i < count; ++i) fn(i, 0);
  }
};

}  // namespace insat
