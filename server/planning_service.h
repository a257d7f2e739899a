#pragma once
// The planning service behind insat-server (docs/messages.md, docs/ARCHITECTURE.md "Service").
//
// Threads: Run()'s thread handles LCM (tasks, cancels, plan requests), publishes the 1 Hz heartbeat
// and the running task's progress (≥ 2 Hz); one planning thread takes tasks from the FIFO queue and
// runs the multithreaded INSAT planner on a ThreadPool of K workers.
//
// Protocol (request/response over best-effort UDP):
//  - every task_t is acknowledged on the ack channel: accepted with its queue position, or refused
//    with the reason. A refused task (queue full, server stopping) was not taken: no plan follows.
//    A task that cannot be planned (broken scenario, wrong sizes, NaN, out-of-limit start...) is
//    taken and answered at once with a final plan whose status says what is wrong (ack: refused,
//    state FINISHED).
//  - a task_id already known is a resubmission: acknowledged again (duplicate), never planned twice;
//    if it is finished its final plan is published again.
//  - every taken task gets exactly one final plan; the last `keep_plans` final plans are kept and
//    republished on a plan_request_t.
//  - a message that does not decode (another type, garbage) is answered with a plan of status
//    INVALID_REQUEST and an empty task_id; the service keeps serving.
//  - Stop(): the running task is cancelled and every queued task is answered with a CANCELLED plan.
//  - with a journal (ServiceOptions::journal, server/task_journal.h) every taken task is on disk before
//    its ack goes out, and every final plan before it is published; a service started on a journal
//    answers from it: its finished tasks keep their plans (resubmissions are duplicates), its queued
//    and running ones (the server was killed) are planned again, in the order they were taken.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "insat/ack_t.hpp"
#include "insat/plan_t.hpp"
#include "insat/server_status_t.hpp"
#include "server/channels.h"
#include "server/messages.h"
#include "server/task_journal.h"
#include "workers/thread_pool.h"

namespace insat::service {

inline constexpr const char* kServiceVersion = "0.2.0";

struct ServiceOptions {
  std::string lcm_url = kDefaultLcmUrl;
  Channels channels;
  ServiceDefaults defaults;        ///< scenario dir, threads K, default time limit, planner options
  int queue_capacity = 32;         ///< queued tasks beyond the running one
  int keep_plans = 256;            ///< final plans kept for plan requests and resubmissions
  double heartbeat_period = 1.0;   ///< [s]
  double progress_period = 0.25;   ///< [s]
  bool verbose = true;             ///< a log line per event on stderr
  /// Fault injection (tests of the resubmission protocol): drop this fraction of received task,
  /// cancel and plan-request messages, and of published acks and plans, pseudo-randomly.
  double drop_incoming = 0.0, drop_outgoing = 0.0;
  std::uint32_t drop_seed = 1;
  /// The durable journal of taken tasks and final plans (server/task_journal.h); empty: none (the
  /// queue lives in memory only). insat-server's default: DefaultJournalPath().
  std::filesystem::path journal;
  void Validate() const;
};

class PlanningService {
 public:
  /// Opens the LCM connection and subscribes; throws std::runtime_error if LCM cannot start.
  explicit PlanningService(ServiceOptions options);
  ~PlanningService();
  PlanningService(const PlanningService&) = delete;
  PlanningService& operator=(const PlanningService&) = delete;

  /// Serves until `stop_requested` becomes true, then stops (see Stop) and returns.
  void Run(const std::atomic<bool>& stop_requested);

 private:
  enum class TaskState { kQueued, kRunning, kFinished };
  struct Record {
    TaskState state = TaskState::kQueued;
    bool taken = false;                    // queued for planning (false: answered at once as invalid)
    std::shared_ptr<PreparedTask> task;    // while queued or running
    std::shared_ptr<insat::plan_t> plan;   // when finished
    std::chrono::steady_clock::time_point accepted;
  };
  struct Running {
    std::string task_id;
    StopCondition stop;
    std::chrono::steady_clock::time_point started;
    PlanProgress progress;
    double time_limit = 0.0;
    int threads = 0;
  };

  void OnTask(const lcm::ReceiveBuffer* buffer, const std::string& channel);
  void OnCancel(const lcm::ReceiveBuffer* buffer, const std::string& channel);
  void OnPlanRequest(const lcm::ReceiveBuffer* buffer, const std::string& channel);
  /// Decodes a request; one that does not decode is counted and logged (false).
  template <class Message>
  bool Decode(const lcm::ReceiveBuffer* buffer, const std::string& channel, const char* type, Message& message);
  void PlanningLoop();
  void Stop();
  /// Before serving: the journal's tasks back in records_ and queue_ (see the protocol above).
  void Recover();

  // With mutex_ held: finish a task with its final plan (kept, counted) and return it to publish.
  std::shared_ptr<insat::plan_t> FinishLocked(const std::string& task_id, insat::plan_t plan);
  // With mutex_ held: only the last keep_plans final plans are kept (and journaled).
  void ForgetOldPlansLocked();
  int QueuePositionLocked(const std::string& task_id) const;
  // With `lock` (on mutex_) held: a task not taken (no record) is acknowledged REFUSED with the reason;
  // unlocks before publishing.
  void Refuse(std::unique_lock<std::mutex>& lock, const std::string& task_id, const std::string& reason);
  std::int8_t AckStateLocked(const std::string& task_id) const;
  insat::ack_t MakeAck(const std::string& task_id, std::int8_t request, bool accepted, const std::string& reason);
  /// The heartbeat; its state follows from stopping_ and running_ (or STOPPED, the last one).
  void PublishHeartbeat(bool stopped = false);
  void PublishProgress();
  bool DropIncoming();
  // After each task: the memory the planner freed goes back to the system (malloc_trim).
  static void ReturnFreedMemory();
  template <class Message>
  void Publish(const std::string& channel, const Message& message, bool droppable);
  template <class... Args>
  void Log(fmt::format_string<Args...> format, Args&&... args);

  ServiceOptions options_;
  std::unique_ptr<TaskJournal> journal_;  // null: none
  lcm::LCM lcm_;
  const std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();

  std::mutex publish_mutex_;  // LCM publish + the drop generator
  std::mt19937 drop_rng_;

  mutable std::mutex mutex_;  // everything below
  std::condition_variable queue_changed_;
  std::deque<std::string> queue_;
  std::map<std::string, Record> records_;
  std::deque<std::string> finished_order_;
  std::unique_ptr<Running> running_;
  bool stopping_ = false;
  std::int64_t tasks_received_ = 0, tasks_planned_ = 0, plans_published_ = 0, duplicates_ = 0, refused_ = 0,
               bad_messages_ = 0;

  ScenarioCache scenarios_;
  std::map<int, std::shared_ptr<ThreadPool>> pools_;  // planning thread only
  std::thread planning_thread_;
};

}  // namespace insat::service
