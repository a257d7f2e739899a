#include "server/planning_service.h"

#include <malloc.h>

#include <cstdio>
#include <stdexcept>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "insat/cancel_t.hpp"
#include "insat/plan_request_t.hpp"
#include "insat/progress_t.hpp"
#include "insat/task_t.hpp"
#include "server/lcm_subscribe.h"

namespace insat::service {
namespace {
using Clock = std::chrono::steady_clock;
double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
}  // namespace

void ServiceOptions::Validate() const {
  if (queue_capacity < 1) throw std::invalid_argument("queue capacity must be >= 1");
  if (keep_plans < 1) throw std::invalid_argument("keep_plans must be >= 1");
  if (defaults.max_threads < 1) throw std::invalid_argument("threads must be >= 1");
  if (!(heartbeat_period > 0.0) || !(progress_period > 0.0)) throw std::invalid_argument("periods must be > 0");
  if (!(drop_incoming >= 0.0 && drop_incoming < 1.0) || !(drop_outgoing >= 0.0 && drop_outgoing < 1.0)) {
    throw std::invalid_argument("drop fractions must be in [0, 1)");
  }
  if (!(defaults.configuration.time_limit > 0.0)) throw std::invalid_argument("default time limit must be > 0");
}

PlanningService::PlanningService(ServiceOptions options)
    : options_(std::move(options)), lcm_(WithReceiveBuffer(options_.lcm_url)), drop_rng_(options_.drop_seed) {
  options_.Validate();
  if (!lcm_.good()) throw std::runtime_error("cannot open LCM at '" + options_.lcm_url + "'");
  if (!options_.journal.empty()) {
    journal_ = std::make_unique<TaskJournal>(options_.journal);  // throws on a file it must refuse
    Recover();
  }
  const Channels& c = options_.channels;
  Subscribe<&PlanningService::OnTask>(lcm_, c.task, this);
  Subscribe<&PlanningService::OnCancel>(lcm_, c.cancel, this);
  Subscribe<&PlanningService::OnPlanRequest>(lcm_, c.plan_request, this);
  planning_thread_ = std::thread([this] { PlanningLoop(); });
}

PlanningService::~PlanningService() {
  Stop();
  if (planning_thread_.joinable()) planning_thread_.join();
}

template <class... Args>
void PlanningService::Log(fmt::format_string<Args...> format, Args&&... args) {
  if (!options_.verbose) return;
  const double t = Seconds(Clock::now() - started_);
  fmt::print(stderr, "[insat-server {:9.3f}] {}\n", t, fmt::format(format, std::forward<Args>(args)...));
  std::fflush(stderr);
}

bool PlanningService::DropIncoming() {
  if (options_.drop_incoming <= 0.0) return false;
  std::lock_guard lock(publish_mutex_);
  return std::uniform_real_distribution<double>(0.0, 1.0)(drop_rng_) < options_.drop_incoming;
}

template <class Message>
void PlanningService::Publish(const std::string& channel, const Message& message, bool droppable) {
  std::lock_guard lock(publish_mutex_);
  if (droppable && options_.drop_outgoing > 0.0 &&
      std::uniform_real_distribution<double>(0.0, 1.0)(drop_rng_) < options_.drop_outgoing) {
    return;  // fault injection: lost on the wire
  }
  lcm_.publish(channel, &message);
}

int PlanningService::QueuePositionLocked(const std::string& task_id) const {
  for (size_t i = 0; i < queue_.size(); ++i) {
    if (queue_[i] == task_id) return static_cast<int>(i) + 1;
  }
  return 0;
}

std::int8_t PlanningService::AckStateLocked(const std::string& task_id) const {
  auto it = records_.find(task_id);
  if (it == records_.end()) return insat::ack_t::UNKNOWN;
  switch (it->second.state) {
    case TaskState::kQueued: return insat::ack_t::QUEUED;
    case TaskState::kRunning: return insat::ack_t::RUNNING;
    case TaskState::kFinished: return insat::ack_t::FINISHED;
  }
  return insat::ack_t::UNKNOWN;
}

insat::ack_t PlanningService::MakeAck(const std::string& task_id, std::int8_t request, bool accepted,
                                      const std::string& reason) {
  insat::ack_t a{};
  a.utime = NowMicros();
  a.task_id = task_id;
  a.request = request;
  a.accepted = accepted;
  a.duplicate = false;
  a.state = AckStateLocked(task_id);
  a.queue_position = QueuePositionLocked(task_id);
  a.reason = reason;
  return a;
}

std::shared_ptr<insat::plan_t> PlanningService::FinishLocked(const std::string& task_id, insat::plan_t plan) {
  plan.utime = NowMicros();
  auto kept = std::make_shared<insat::plan_t>(std::move(plan));
  Record& r = records_[task_id];
  r.state = TaskState::kFinished;
  r.task.reset();
  r.plan = kept;
  finished_order_.push_back(task_id);
  ++plans_published_;
  if (journal_) {
    try {
      journal_->Finished(task_id, *kept);
    } catch (const std::exception& e) {  // the plan still goes out; after a restart the task is planned again
      Log("{}", e.what());
    }
  }
  ForgetOldPlansLocked();
  return kept;
}

void PlanningService::ForgetOldPlansLocked() {
  while (static_cast<int>(finished_order_.size()) > options_.keep_plans) {
    if (journal_) {
      try {
        journal_->Forget(finished_order_.front());
      } catch (const std::exception& e) {
        Log("{}", e.what());
      }
    }
    records_.erase(finished_order_.front());
    finished_order_.pop_front();
  }
}

void PlanningService::Recover() {
  const std::vector<TaskJournal::Entry> entries = journal_->Load();
  int finished = 0, requeued = 0, unplannable = 0;
  std::lock_guard lock(mutex_);
  for (const TaskJournal::Entry& e : entries) {
    if (e.plan) {
      Record& r = records_[e.task_id];
      r.state = TaskState::kFinished;
      r.taken = e.taken;
      r.plan = std::make_shared<insat::plan_t>(*e.plan);
      finished_order_.push_back(e.task_id);
      ++finished;
      continue;
    }
    // Taken but not finished: the server stopped without answering it (SIGKILL, power loss).
    std::string why;
    std::int8_t status = insat::plan_t::INTERNAL_ERROR;
    try {
      auto prepared = std::make_shared<PreparedTask>(PrepareTask(e.task, options_.defaults, scenarios_));
      Record& r = records_[e.task_id];
      r.taken = true;
      r.state = TaskState::kQueued;
      r.task = std::move(prepared);
      r.accepted = Clock::now();
      queue_.push_back(e.task_id);
      ++requeued;
      continue;
    } catch (const TaskRejected& ex) {
      why = ex.what();
      status = ex.status();
    } catch (const std::exception& ex) {
      why = fmt::format("internal error preparing the task: {}", ex.what());
    }
    records_[e.task_id].taken = false;
    FinishLocked(e.task_id, ErrorPlanMessage(e.task_id, status, "after a server restart: " + why));
    ++unplannable;
  }
  ForgetOldPlansLocked();
  Log("journal {}: {} finished task(s) kept, {} taken but unfinished task(s) queued to be planned again{}",
      journal_->path().string(), finished, requeued,
      unplannable > 0 ? fmt::format(", {} no longer plannable (answered with why)", unplannable) : std::string());
}

void PlanningService::Refuse(std::unique_lock<std::mutex>& lock, const std::string& task_id, const std::string& reason) {
  ++refused_;
  insat::ack_t ack = MakeAck(task_id, insat::ack_t::TASK, false, reason);
  ack.state = insat::ack_t::REFUSED;
  lock.unlock();
  Log("task '{}' refused: {}", task_id, reason);
  Publish(options_.channels.ack, ack, true);
}

void PlanningService::OnTask(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
  if (DropIncoming()) return;
  insat::task_t task;
  if (!DecodeMessage(task, buffer->data, static_cast<int>(buffer->data_size))) {
    std::shared_ptr<insat::plan_t> plan;
    {
      std::lock_guard lock(mutex_);
      ++bad_messages_;
    }
    const std::string why = fmt::format(
        "a message of {} bytes on {} is not an insat.task_t (another type, or corrupt): ignored", buffer->data_size, channel);
    Log("bad message: {}", why);
    Publish(options_.channels.plan, ErrorPlanMessage("", insat::plan_t::INVALID_REQUEST, why), true);
    return;
  }

  std::unique_lock lock(mutex_);
  auto it = records_.find(task.task_id);
  if (it != records_.end() && !task.task_id.empty()) {  // a resubmission: answer again, never plan twice
    ++duplicates_;
    const Record& r = it->second;
    insat::ack_t ack = MakeAck(task.task_id, insat::ack_t::TASK, r.taken,
                               r.taken ? "already submitted (not planned again)" : r.plan->message);
    ack.duplicate = true;
    std::shared_ptr<insat::plan_t> plan = r.plan;
    lock.unlock();
    Publish(options_.channels.ack, ack, true);
    if (plan) Publish(options_.channels.plan, *plan, true);
    return;
  }
  if (stopping_ || static_cast<int>(queue_.size()) >= options_.queue_capacity) {
    Refuse(lock, task.task_id, stopping_ ? "server is stopping"
                                         : fmt::format("queue full ({} tasks): not taken, resubmit later", queue_.size()));
    return;
  }
  ++tasks_received_;
  lock.unlock();

  // Prepare outside the lock (loads the scenario). Only this thread adds records, so the id stays new.
  std::shared_ptr<PreparedTask> prepared;
  std::shared_ptr<insat::plan_t> error_plan;
  std::string reason;
  try {
    prepared = std::make_shared<PreparedTask>(PrepareTask(task, options_.defaults, scenarios_));
  } catch (const TaskRejected& e) {
    reason = e.what();
    error_plan = std::make_shared<insat::plan_t>(ErrorPlanMessage(task.task_id, e.status(), e.what()));
  } catch (const std::exception& e) {
    reason = fmt::format("internal error preparing the task: {}", e.what());
    error_plan = std::make_shared<insat::plan_t>(ErrorPlanMessage(task.task_id, insat::plan_t::INTERNAL_ERROR, reason));
  }

  // On disk before the ack: a task acknowledged as taken survives a crash of the server.
  if (!error_plan && journal_) {
    try {
      journal_->Accepted(task, /*taken=*/true);
    } catch (const std::exception& e) {
      lock.lock();
      --tasks_received_;
      Refuse(lock, task.task_id, fmt::format("{}: not taken, resubmit later", e.what()));
      return;
    }
  }
  lock.lock();
  if (error_plan) {
    if (task.task_id.empty()) {  // cannot be kept under a key; answer once
      ++plans_published_;
      lock.unlock();
      Log("task without id answered: {}", reason);
      Publish(options_.channels.plan, *error_plan, true);
      return;
    }
    if (journal_) {
      try {
        journal_->Accepted(task, /*taken=*/false);
      } catch (const std::exception& e) {  // answered all the same; not kept across a restart
        Log("{}", e.what());
      }
    }
    auto plan = FinishLocked(task.task_id, *error_plan);
    insat::ack_t ack = MakeAck(task.task_id, insat::ack_t::TASK, false, reason);
    lock.unlock();
    Log("task '{}' cannot be planned ({}): {}", task.task_id, StatusName(plan->status), reason);
    Publish(options_.channels.ack, ack, true);
    Publish(options_.channels.plan, *plan, true);
    return;
  }
  Record& r = records_[task.task_id];
  r.taken = true;
  r.state = TaskState::kQueued;
  r.task = prepared;
  r.accepted = Clock::now();
  queue_.push_back(task.task_id);
  insat::ack_t ack = MakeAck(task.task_id, insat::ack_t::TASK, true, "queued");
  lock.unlock();
  queue_changed_.notify_all();
  Log("task '{}' accepted: {} ({} DoF), queue position {}", task.task_id, prepared->scenario->name(),
      prepared->scenario->dof(), ack.queue_position);
  Publish(options_.channels.ack, ack, true);
}

template <class Message>
bool PlanningService::Decode(const lcm::ReceiveBuffer* buffer, const std::string& channel, const char* type,
                             Message& message) {
  if (DecodeMessage(message, buffer->data, static_cast<int>(buffer->data_size))) return true;
  {
    std::lock_guard lock(mutex_);
    ++bad_messages_;
  }
  Log("bad message: {} bytes on {} are not an {}: ignored", buffer->data_size, channel, type);
  return false;
}

void PlanningService::OnCancel(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
  if (DropIncoming()) return;
  insat::cancel_t cancel;
  if (!Decode(buffer, channel, "insat.cancel_t", cancel)) return;
  std::unique_lock lock(mutex_);
  auto it = records_.find(cancel.task_id);
  if (it == records_.end()) {
    insat::ack_t ack = MakeAck(cancel.task_id, insat::ack_t::CANCEL, false, "no such task");
    lock.unlock();
    Publish(options_.channels.ack, ack, true);
    return;
  }
  if (it->second.state == TaskState::kQueued) {
    std::erase(queue_, cancel.task_id);
    auto plan = FinishLocked(cancel.task_id, ErrorPlanMessage(cancel.task_id, insat::plan_t::CANCELLED,
                                                              "cancelled while queued (never planned)"));
    insat::ack_t ack = MakeAck(cancel.task_id, insat::ack_t::CANCEL, true, "cancelled while queued");
    lock.unlock();
    Log("task '{}' cancelled while queued", cancel.task_id);
    Publish(options_.channels.ack, ack, true);
    Publish(options_.channels.plan, *plan, true);
    return;
  }
  if (it->second.state == TaskState::kRunning) {
    if (running_ && running_->task_id == cancel.task_id) running_->stop.Cancel();
    insat::ack_t ack = MakeAck(cancel.task_id, insat::ack_t::CANCEL, true, "cancelling the running task");
    lock.unlock();
    Log("task '{}': cancelling while planning", cancel.task_id);
    Publish(options_.channels.ack, ack, true);
    return;
  }
  auto plan = it->second.plan;
  insat::ack_t ack = MakeAck(cancel.task_id, insat::ack_t::CANCEL, false, "already finished: " + StatusName(plan->status));
  lock.unlock();
  Publish(options_.channels.ack, ack, true);
  Publish(options_.channels.plan, *plan, true);
}

void PlanningService::OnPlanRequest(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
  if (DropIncoming()) return;
  insat::plan_request_t request;
  if (!Decode(buffer, channel, "insat.plan_request_t", request)) return;
  std::unique_lock lock(mutex_);
  auto it = records_.find(request.task_id);
  if (it != records_.end() && it->second.state == TaskState::kFinished) {
    auto plan = it->second.plan;
    insat::ack_t ack = MakeAck(request.task_id, insat::ack_t::PLAN_REQUEST, true, "plan republished");
    lock.unlock();
    Publish(options_.channels.plan, *plan, true);
    Publish(options_.channels.ack, ack, true);
    return;
  }
  const bool known = it != records_.end();
  insat::ack_t ack = MakeAck(request.task_id, insat::ack_t::PLAN_REQUEST, known,
                             known ? "not finished yet: the plan follows when it is" : "no such task (or its plan is no longer kept)");
  lock.unlock();
  Publish(options_.channels.ack, ack, true);
}

void PlanningService::PlanningLoop() {
  for (;;) {
    std::shared_ptr<PreparedTask> task;
    Clock::time_point accepted;
    StopCondition stop;
    {
      std::unique_lock lock(mutex_);
      queue_changed_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      const std::string id = queue_.front();
      queue_.pop_front();
      Record& r = records_.at(id);
      r.state = TaskState::kRunning;
      task = r.task;
      accepted = r.accepted;
      stop = StopCondition::AfterSeconds(task->configuration.time_limit);
      running_ = std::make_unique<Running>();
      running_->task_id = id;
      running_->stop = stop;
      running_->started = Clock::now();
      running_->time_limit = task->configuration.time_limit;
      running_->threads = task->threads;
      ++tasks_planned_;
    }
    const double queue_seconds = Seconds(Clock::now() - accepted);
    Log("task '{}': planning {} on {} thread(s), time limit {} s", task->task_id, task->scenario->name(), task->threads,
        task->configuration.time_limit);

    insat::plan_t plan;
    try {
      std::shared_ptr<TaskRunner> runner;
      if (task->threads > 1) {
        auto& pool = pools_[task->threads];
        if (!pool) pool = std::make_shared<ThreadPool>(task->threads);
        runner = pool;
      }
      std::unique_ptr<Planner> planner = MakePlanner(task->configuration, task->scenario, runner);
      const PlanResult result = planner->Plan(stop, [this](const PlanProgress& p) {
        std::lock_guard lock(mutex_);
        if (running_) running_->progress = p;
      });
      plan = PlanMessage(result, *task, queue_seconds);
    } catch (const std::exception& e) {
      plan = ErrorPlanMessage(task->task_id, insat::plan_t::INTERNAL_ERROR, fmt::format("planner failed: {}", e.what()));
    }
    std::shared_ptr<insat::plan_t> kept;
    {
      std::lock_guard lock(mutex_);
      running_.reset();
      kept = FinishLocked(task->task_id, std::move(plan));
    }
    Log("task '{}': {} after {:.2f} s: {}", task->task_id, StatusName(kept->status), kept->planning_time, kept->message);
    Publish(options_.channels.plan, *kept, true);
    ReturnFreedMemory();
  }
}

void PlanningService::ReturnFreedMemory() {
  // glibc keeps what a task freed in its malloc arenas, and a thread that finds its arena locked
  // moves to another one (up to 8 per core): without this the server's resident memory climbed to
  // 9 arenas of ~60 MB in 11 minutes of scripts/soak (docs/BENCHMARKS.md, "Soak"). A few
  // milliseconds per task.
  malloc_trim(0);
}

void PlanningService::PublishHeartbeat(bool stopped) {
  insat::server_status_t s{};
  {
    std::lock_guard lock(mutex_);
    s.utime = NowMicros();
    s.version = kServiceVersion;
    s.state = stopped     ? insat::server_status_t::STOPPED
              : stopping_ ? insat::server_status_t::STOPPING
              : running_  ? insat::server_status_t::PLANNING
                          : insat::server_status_t::IDLE;
    s.threads = options_.defaults.max_threads;
    s.busy_workers = running_ ? running_->threads : 0;
    s.running_task_id = running_ ? running_->task_id : "";
    s.queue_length = static_cast<int>(queue_.size());
    s.queue_capacity = options_.queue_capacity;
    s.tasks_received = tasks_received_;
    s.tasks_planned = tasks_planned_;
    s.plans_published = plans_published_;
    s.duplicates = duplicates_;
    s.refused = refused_;
    s.bad_messages = bad_messages_;
    s.uptime = Seconds(Clock::now() - started_);
  }
  Publish(options_.channels.server_status, s, false);
}

void PlanningService::PublishProgress() {
  insat::progress_t p{};
  {
    std::lock_guard lock(mutex_);
    if (!running_) return;
    p.utime = NowMicros();
    p.task_id = running_->task_id;
    p.expansions = running_->progress.expansions;
    p.open_size = running_->progress.open_size;
    p.best_heuristic = running_->progress.best_heuristic;
    p.optimizations = running_->progress.optimizations;
    p.phase = running_->progress.phase;
    p.elapsed = Seconds(Clock::now() - running_->started);
    p.time_limit = running_->time_limit;
  }
  Publish(options_.channels.progress, p, false);
}

void PlanningService::Run(const std::atomic<bool>& stop_requested) {
  Log("serving on {} (threads {}, queue capacity {}, task channel {}, scenario dir {})", options_.lcm_url,
      options_.defaults.max_threads, options_.queue_capacity, options_.channels.task,
      options_.defaults.scenario_dir.string());
  auto next_heartbeat = Clock::now();
  auto next_progress = Clock::now();
  int lcm_errors = 0;
  while (!stop_requested.load()) {
    const auto now = Clock::now();
    if (now >= next_heartbeat) {
      PublishHeartbeat();
      next_heartbeat = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.heartbeat_period));
    }
    if (now >= next_progress) {
      PublishProgress();
      next_progress = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.progress_period));
    }
    const auto wake = std::min(next_heartbeat, next_progress);
    const int ms = std::clamp(static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(wake - Clock::now()).count()), 1, 50);
    if (lcm_.handleTimeout(ms) < 0) {  // a signal interrupting select() lands here too
      if (stop_requested.load()) break;
      if (++lcm_errors > 100) {
        Log("LCM keeps failing to receive; stopping");
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    lcm_errors = 0;
  }
  Stop();
}

void PlanningService::Stop() {
  std::vector<std::shared_ptr<insat::plan_t>> cancelled;
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    if (running_) running_->stop.Cancel();
    while (!queue_.empty()) {
      const std::string id = queue_.front();
      queue_.pop_front();
      cancelled.push_back(FinishLocked(id, ErrorPlanMessage(id, insat::plan_t::CANCELLED, "server stopped before planning this task")));
    }
  }
  Log("stopping: {} queued task(s) cancelled, running task (if any) cancelled", cancelled.size());
  PublishHeartbeat();  // STOPPING
  queue_changed_.notify_all();
  for (const auto& plan : cancelled) Publish(options_.channels.plan, *plan, false);
  if (planning_thread_.joinable()) planning_thread_.join();  // publishes the running task's cancelled plan
  PublishHeartbeat(/*stopped=*/true);
  Log("stopped");
}

}  // namespace insat::service
