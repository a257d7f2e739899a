#pragma once
// The client side of the planning service's request/response protocol over best-effort LCM
// (docs/messages.md): a task is resubmitted until the server acknowledges it (the server
// recognises the repeated task_id and never plans it twice), and a missing final plan is asked for
// again by task_id. Used by insat-client, the integration tests and scripts/bench-server.
//
// Single-threaded: every method handles LCM on the caller's thread.
#include <chrono>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "insat/ack_t.hpp"
#include "insat/plan_t.hpp"
#include "insat/progress_t.hpp"
#include "insat/server_status_t.hpp"
#include "insat/task_t.hpp"
#include "server/channels.h"

namespace insat::service {

struct ClientOptions {
  std::string lcm_url = kDefaultLcmUrl;
  Channels channels;
  double resend_period = 0.25;        ///< [s] resubmit a task not yet acknowledged
  double plan_request_period = 2.0;   ///< [s] ask again for a plan when nothing was heard for this long
};

/// What the client knows of one submitted task.
struct TrackedTask {
  insat::task_t task;
  std::optional<insat::ack_t> ack;            ///< the first acknowledgement of the task
  std::optional<insat::plan_t> plan;          ///< the first final plan received
  std::optional<insat::progress_t> progress;  ///< the latest progress
  int plans_received = 0;                     ///< final plans received for this id (resends count)
  int progress_received = 0;                  ///< progress messages received
  int submissions = 0;                        ///< times the task was sent
  int plan_requests = 0;                      ///< plan requests sent
  std::chrono::steady_clock::time_point last_sent, last_heard;

  bool acknowledged() const { return ack.has_value(); }
  /// Refused without being taken (queue full, server stopping): no plan will come.
  bool refused() const { return ack && ack->state == insat::ack_t::REFUSED; }
  bool done() const { return plan.has_value() || refused(); }
};

class TaskClient {
 public:
  /// Throws std::runtime_error if LCM cannot start.
  explicit TaskClient(ClientOptions options);

  /// A fresh task id: host-pid-microseconds-counter.
  static std::string NewTaskId();

  /// Sends the task (utime set now) and tracks it. Throws std::invalid_argument for an empty or
  /// already tracked task_id.
  void Submit(insat::task_t task);
  /// Handles messages for `seconds`, resubmitting and asking for plans as needed.
  void Pump(double seconds);

  /// Pumps until the task is acknowledged (true) or `timeout` [s] passes (false).
  bool WaitForAck(const std::string& task_id, double timeout);
  /// Pumps until the task has its final plan or was refused (true) or `timeout` passes (false;
  /// timeout ≤ 0 waits forever). `on_progress` sees every progress message of the task.
  bool WaitForPlan(const std::string& task_id, double timeout,
                   const std::function<void(const insat::progress_t&)>& on_progress = {});
  /// Pumps until every tracked task is done (true) or `timeout` passes.
  bool WaitForAll(double timeout);

  /// Sends cancel_t until the server acknowledges the cancel (the ack) or `timeout` passes.
  std::optional<insat::ack_t> Cancel(const std::string& task_id, double timeout);
  /// Asks for a task's plan (republished by the server) without having submitted it here; pumps
  /// until it arrives or `timeout` passes.
  std::optional<insat::plan_t> FetchPlan(const std::string& task_id, double timeout);
  /// Waits for the next heartbeat of the server.
  std::optional<insat::server_status_t> WaitForStatus(double timeout);

  const TrackedTask& tracked(const std::string& task_id) const { return tasks_.at(task_id); }
  const std::map<std::string, TrackedTask>& tasks() const { return tasks_; }
  /// Task ids in the order their first final plan arrived.
  const std::vector<std::string>& plan_order() const { return plan_order_; }
  /// Final plans that carry no task_id (answers to messages that did not decode).
  const std::vector<insat::plan_t>& anonymous_plans() const { return anonymous_plans_; }
  const std::optional<insat::server_status_t>& last_status() const { return status_; }
  /// Acks of cancel and plan requests, in arrival order.
  const std::vector<insat::ack_t>& other_acks() const { return other_acks_; }
  lcm::LCM& lcm() { return lcm_; }
  const Channels& channels() const { return options_.channels; }

 private:
  void OnAck(const lcm::ReceiveBuffer*, const std::string&, const insat::ack_t* ack);
  void OnPlan(const lcm::ReceiveBuffer*, const std::string&, const insat::plan_t* plan);
  void OnProgress(const lcm::ReceiveBuffer*, const std::string&, const insat::progress_t* progress);
  void OnStatus(const lcm::ReceiveBuffer*, const std::string&, const insat::server_status_t* status);
  void Resend();
  void PumpUntil(const std::function<bool()>& done, double timeout);

  ClientOptions options_;
  lcm::LCM lcm_;
  std::map<std::string, TrackedTask> tasks_;
  std::vector<std::string> plan_order_;
  std::vector<insat::plan_t> anonymous_plans_;
  std::map<std::string, insat::plan_t> fetched_;
  std::vector<insat::ack_t> other_acks_;
  std::optional<insat::server_status_t> status_;
  long status_count_ = 0;
  std::function<void(const insat::progress_t&)> on_progress_;
};

}  // namespace insat::service
