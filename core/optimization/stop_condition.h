#pragma once
// A stop condition in the manner of OMPL's PlannerTerminationCondition: a deadline OR a
// cancellation flag that another thread may raise. Checked at the top of every iteration loop.
// Cheap to copy; copies share the cancellation flag.

#include <atomic>
#include <chrono>
#include <limits>
#include <memory>

namespace insat {

class StopCondition {
 public:
  using Clock = std::chrono::steady_clock;

  /// Never stops unless cancelled.
  StopCondition() : cancel_(std::make_shared<std::atomic<bool>>(false)) {}

  /// Stops `seconds` from now (or never for +inf), or when cancelled.
  static StopCondition AfterSeconds(double seconds) {
    StopCondition s;
    if (seconds < std::numeric_limits<double>::infinity()) {
      s.deadline_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
      s.has_deadline_ = true;
    }
    return s;
  }

  /// The same cancellation flag with a deadline no later than `seconds` from now.
  StopCondition WithTimeLimit(double seconds) const {
    StopCondition s = AfterSeconds(seconds);
    s.cancel_ = cancel_;
    if (has_deadline_ && (!s.has_deadline_ || deadline_ < s.deadline_)) {
      s.deadline_ = deadline_;
      s.has_deadline_ = true;
    }
    return s;
  }

  void Cancel() const { cancel_->store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancel_->load(std::memory_order_relaxed); }
  bool timed_out() const { return has_deadline_ && Clock::now() >= deadline_; }
  bool ShouldStop() const { return cancelled() || timed_out(); }

 private:
  std::shared_ptr<std::atomic<bool>> cancel_;
  Clock::time_point deadline_{};
  bool has_deadline_ = false;
};

}  // namespace insat
