#include "client/task_client.h"

#include <unistd.h>

#include <atomic>
#include <stdexcept>

#include <fmt/format.h>

#include "insat/cancel_t.hpp"
#include "insat/plan_request_t.hpp"
#include "server/lcm_subscribe.h"

namespace insat::service {
namespace {
using Clock = std::chrono::steady_clock;
Clock::duration Duration(double seconds) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}
}  // namespace

TaskClient::TaskClient(ClientOptions options) : options_(std::move(options)), lcm_(service::WithReceiveBuffer(options_.lcm_url)) {
  if (!lcm_.good()) throw std::runtime_error("cannot open LCM at '" + options_.lcm_url + "'");
  const Channels& c = options_.channels;
  Subscribe<&TaskClient::OnAck>(lcm_, c.ack, this);
  Subscribe<&TaskClient::OnPlan>(lcm_, c.plan, this);
  Subscribe<&TaskClient::OnProgress>(lcm_, c.progress, this);
  Subscribe<&TaskClient::OnStatus>(lcm_, c.server_status, this);
}

std::string TaskClient::NewTaskId() {
  static std::atomic<int> counter{0};
  char host[64] = "host";
  gethostname(host, sizeof host - 1);
  return fmt::format("{}-{}-{}-{}", host, getpid(), NowMicros(), counter.fetch_add(1));
}

void TaskClient::Submit(insat::task_t task) {
  if (task.task_id.empty()) throw std::invalid_argument("task_id is empty");
  if (tasks_.count(task.task_id)) throw std::invalid_argument("task '" + task.task_id + "' is already submitted");
  task.utime = NowMicros();
  TrackedTask& t = tasks_[task.task_id];
  t.task = std::move(task);
  t.submissions = 1;
  t.last_sent = t.last_heard = Clock::now();
  lcm_.publish(options_.channels.task, &t.task);
}

void TaskClient::OnAck(const lcm::ReceiveBuffer*, const std::string&, const insat::ack_t* ack) {
  if (ack->request != insat::ack_t::TASK) {
    other_acks_.push_back(*ack);
    auto it = tasks_.find(ack->task_id);
    if (it != tasks_.end()) it->second.last_heard = Clock::now();
    return;
  }
  auto it = tasks_.find(ack->task_id);
  if (it == tasks_.end()) return;  // another client's task
  TrackedTask& t = it->second;
  t.last_heard = Clock::now();
  if (!t.ack) t.ack = *ack;
}

void TaskClient::OnPlan(const lcm::ReceiveBuffer*, const std::string&, const insat::plan_t* plan) {
  if (plan->task_id.empty()) {
    anonymous_plans_.push_back(*plan);
    return;
  }
  auto it = tasks_.find(plan->task_id);
  if (it == tasks_.end()) {
    fetched_.emplace(plan->task_id, *plan);
    return;
  }
  TrackedTask& t = it->second;
  t.last_heard = Clock::now();
  ++t.plans_received;
  if (!t.plan) {
    t.plan = *plan;
    plan_order_.push_back(plan->task_id);
  }
}

void TaskClient::OnProgress(const lcm::ReceiveBuffer*, const std::string&, const insat::progress_t* progress) {
  auto it = tasks_.find(progress->task_id);
  if (it == tasks_.end()) return;
  it->second.progress = *progress;
  ++it->second.progress_received;
  it->second.last_heard = Clock::now();
  if (on_progress_) on_progress_(*progress);
}

void TaskClient::OnStatus(const lcm::ReceiveBuffer*, const std::string&, const insat::server_status_t* status) {
  status_ = *status;
  ++status_count_;
}

void TaskClient::Resend() {
  const auto now = Clock::now();
  for (auto& [id, t] : tasks_) {
    if (t.done()) continue;
    if (!t.ack) {
      if (now - t.last_sent >= Duration(options_.resend_period)) {
        t.task.utime = NowMicros();
        lcm_.publish(options_.channels.task, &t.task);
        ++t.submissions;
        t.last_sent = now;
      }
    } else if (now - t.last_heard >= Duration(options_.plan_request_period) &&
               now - t.last_sent >= Duration(options_.plan_request_period)) {
      insat::plan_request_t r{};
      r.utime = NowMicros();
      r.task_id = id;
      lcm_.publish(options_.channels.plan_request, &r);
      ++t.plan_requests;
      t.last_sent = now;
    }
  }
}

void TaskClient::PumpUntil(const std::function<bool()>& done, double timeout) {
  const bool forever = !(timeout > 0.0);
  const auto deadline = Clock::now() + Duration(forever ? 0.0 : timeout);
  while (!done()) {
    const auto now = Clock::now();
    if (!forever && now >= deadline) return;
    int ms = 20;
    if (!forever) {
      ms = std::clamp(static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now).count()), 1, 20);
    }
    if (lcm_.handleTimeout(ms) < 0) throw std::runtime_error("LCM failed while receiving");
    Resend();
  }
}

void TaskClient::Pump(double seconds) {
  PumpUntil([] { return false; }, std::max(seconds, 1e-3));
}

bool TaskClient::WaitForAck(const std::string& task_id, double timeout) {
  const TrackedTask& t = tasks_.at(task_id);
  PumpUntil([&] { return t.acknowledged(); }, timeout);
  return t.acknowledged();
}

bool TaskClient::WaitForPlan(const std::string& task_id, double timeout,
                             const std::function<void(const insat::progress_t&)>& on_progress) {
  const TrackedTask& t = tasks_.at(task_id);
  on_progress_ = [&](const insat::progress_t& p) {
    if (on_progress && p.task_id == task_id) on_progress(p);
  };
  try {
    PumpUntil([&] { return t.done(); }, timeout);
  } catch (...) {
    on_progress_ = nullptr;
    throw;
  }
  on_progress_ = nullptr;
  return t.done();
}

bool TaskClient::WaitForAll(double timeout) {
  auto all = [&] {
    for (const auto& [id, t] : tasks_) {
      if (!t.done()) return false;
    }
    return true;
  };
  PumpUntil(all, timeout);
  return all();
}

std::optional<insat::ack_t> TaskClient::Cancel(const std::string& task_id, double timeout) {
  const size_t seen = other_acks_.size();
  auto answer = [&]() -> std::optional<insat::ack_t> {
    for (size_t i = seen; i < other_acks_.size(); ++i) {
      if (other_acks_[i].task_id == task_id && other_acks_[i].request == insat::ack_t::CANCEL) return other_acks_[i];
    }
    return std::nullopt;
  };
  const auto deadline = Clock::now() + Duration(timeout);
  while (Clock::now() < deadline) {
    insat::cancel_t c{};
    c.utime = NowMicros();
    c.task_id = task_id;
    lcm_.publish(options_.channels.cancel, &c);
    PumpUntil([&] { return answer().has_value(); }, std::min(options_.resend_period, timeout));
    if (auto a = answer()) return a;
  }
  return std::nullopt;
}

std::optional<insat::plan_t> TaskClient::FetchPlan(const std::string& task_id, double timeout) {
  const auto deadline = Clock::now() + Duration(timeout);
  while (Clock::now() < deadline) {
    if (fetched_.count(task_id)) return fetched_.at(task_id);
    if (tasks_.count(task_id) && tasks_.at(task_id).plan) return tasks_.at(task_id).plan;
    insat::plan_request_t r{};
    r.utime = NowMicros();
    r.task_id = task_id;
    lcm_.publish(options_.channels.plan_request, &r);
    const size_t seen = other_acks_.size();
    PumpUntil([&] { return fetched_.count(task_id) > 0; }, std::min(0.5, timeout));
    for (size_t i = seen; i < other_acks_.size(); ++i) {
      const auto& a = other_acks_[i];
      if (a.task_id == task_id && a.request == insat::ack_t::PLAN_REQUEST && a.state == insat::ack_t::UNKNOWN) {
        return std::nullopt;  // the server does not know it
      }
    }
  }
  if (fetched_.count(task_id)) return fetched_.at(task_id);
  return std::nullopt;
}

std::optional<insat::server_status_t> TaskClient::WaitForStatus(double timeout) {
  const long seen = status_count_;
  PumpUntil([&] { return status_count_ > seen; }, timeout);
  if (status_count_ > seen) return status_;
  return std::nullopt;
}

}  // namespace insat::service
