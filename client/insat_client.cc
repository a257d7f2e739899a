// insat-client: submit tasks to insat-server over LCM, wait for and save plans, cancel, status.
//   insat-client submit SCENARIO [options] [--wait] [--out plan.json]
//   insat-client cancel TASK_ID
//   insat-client get TASK_ID [--out plan.json]
//   insat-client status
//   insat-client execute PLAN.json [--wait] [--timeout S] [--out EXECUTION.json]   (to insat-bridge)
// Exit codes: 0 validated plan (or, without --wait, task accepted), 1 bad input, 2 no path,
// 3 time limit, 4 cancelled, 5 invalid start or goal, 6 internal error, 7 invalid request,
// 8 no answer from the server, 9 refused (queue full or server stopping).
// execute: 0 completed, 1 bad input, 8 no bridge / no outcome in time, 9 refused by the bridge,
// 10 executed but not completed (client/execute_command.h).

#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "client/execute_command.h"
#include "client/parse_vector.h"
#include "client/settings_flags.h"
#include "client/task_client.h"
#include "server/messages.h"

using namespace insat;
using namespace insat::service;

namespace {
volatile std::sig_atomic_t g_interrupted = 0;
void OnSignal(int) { g_interrupted = 1; }

int ExitCode(std::int8_t status) {
  switch (status) {
    case plan_t::SOLVED: return 0;
    case plan_t::NO_PATH: return 2;
    case plan_t::TIMEOUT: return 3;
    case plan_t::CANCELLED: return 4;
    case plan_t::INVALID_START:
    case plan_t::INVALID_GOAL: return 5;
    case plan_t::INTERNAL_ERROR: return 6;
    case plan_t::INVALID_REQUEST: return 7;
  }
  return 6;
}

void PrintSummary(const plan_t& p) {
  fmt::print(stderr, "insat-client: task '{}': {}: {}\n", p.task_id, StatusName(p.status), p.message);
  if (p.threads == 0) return;  // answered without planning
  fmt::print(stderr, "  planned in {:.2f} s on {} thread(s) after {:.2f} s in the queue; {} expansions, {} optimizations ({} succeeded)\n",
             p.planning_time, p.threads, p.queue_time, p.expansions, p.optimizations, p.optimizations_succeeded);
  if (p.status == plan_t::SOLVED) {
    fmt::print(stderr, "  plan: {:.2f} s, {} intervals, max |u|/u_lim {:.3f}, goal error {:.4f} rad, within 2 mm of a surface {:.0f}% of the intervals\n",
               p.dt * p.num_intervals, p.num_intervals, p.max_torque_ratio, p.goal_error, 100.0 * p.contact_fraction);
  }
}

bool WritePlan(const plan_t& p, const std::string& out) {
  if (out.empty()) return true;
  std::ofstream f(out);
  if (!f) {
    fmt::print(stderr, "insat-client: cannot write {}\n", out);
    return false;
  }
  f << PlanMessageToJson(p).dump(1) << "\n";
  fmt::print(stderr, "  wrote {}\n", out);
  return true;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"insat-client: talk to insat-server over LCM (docs/messages.md).\n"
               "Exit codes: 0 validated plan (submit without --wait: accepted), 1 bad input, 2 no path, 3 time limit,\n"
               "4 cancelled, 5 invalid start/goal, 6 internal error, 7 invalid request, 8 no answer, 9 refused.\n"
               "execute: 0 completed, 1 bad input, 8 no bridge or no outcome in time, 9 refused by the bridge,\n"
               "10 executed but not completed (a fault, or stopped)."};
  app.require_subcommand(1);
  app.fallthrough();  // --lcm-url etc. may also follow the subcommand
  ClientOptions options;
  std::string prefix;
  std::vector<std::string> overrides;
  double answer_timeout = 5.0;
  app.add_option("--lcm-url", options.lcm_url, "LCM URL (keep ttl=0: traffic stays on this host)")->capture_default_str();
  app.add_option("--channel-prefix", prefix, "prefix of every channel name (as given to insat-server)");
  app.add_option("--channel", overrides, "rename one channel: KEY=NAME");
  app.add_option("--answer-timeout", answer_timeout, "give up when the server does not acknowledge within this [s] (execute: when no insat-bridge is heard)")->check(CLI::PositiveNumber)->capture_default_str();

  auto* submit = app.add_subcommand("submit", "submit a task (a scenario file or name) and optionally wait for its plan");
  std::string scenario, start_text, goal_text, task_id, out;
  double payload_mass = -1.0, wait_timeout = 0.0;
  int threads = 0;
  bool inline_xml = false, wait = false, quiet = false;
  submit->add_option("scenario", scenario, "scenario MJCF file, or a name the server finds in its --scenario-dir (planar_ledge)")->required();
  submit->add_option("--start", start_text, "start q (space-separated, at rest) instead of the 'start' keyframe");
  submit->add_option("--goal", goal_text, "goal q (space-separated, at rest) instead of the 'goal' keyframe");
  submit->add_option("--payload-mass", payload_mass, "payload mass override [kg] (default: the scenario's)");
  submit->add_option("--threads", threads, "planner threads (0: the server's)")->check(CLI::NonNegativeNumber);
  std::string settings_file;
  submit->add_option("--settings", settings_file,
                     "planner settings from FILE (a JSON object of KEY: VALUE, or a plan.json: its \"options\"), sent with the "
                     "task; the flags below override it; the server applies them over its own defaults");
  nlohmann::json given_settings;
  AddSettingFlags(*submit, given_settings, "Planner settings (sent to the server; unset: the server's defaults)");
  submit->add_flag("--inline", inline_xml, "send the scenario file's MJCF text instead of its path (<include>s resolve on the server)");
  submit->add_option("--task-id", task_id, "task id (default: host-pid-time-counter)");
  submit->add_flag("--wait", wait, "wait for the final plan, showing progress");
  submit->add_option("--wait-timeout", wait_timeout, "with --wait: give up after this [s] (0: wait as long as the server lives)")->check(CLI::NonNegativeNumber);
  submit->add_option("--out", out, "with --wait: write plan.json here (docs/plan-format.md)");
  submit->add_flag("--quiet", quiet, "no progress line");

  auto* cancel = app.add_subcommand("cancel", "cancel a queued or running task");
  std::string cancel_id;
  cancel->add_option("task_id", cancel_id, "the task's id")->required();

  auto* get = app.add_subcommand("get", "fetch a finished task's plan (the server keeps recent plans)");
  std::string get_id, get_out;
  get->add_option("task_id", get_id, "the task's id")->required();
  get->add_option("--out", get_out, "write plan.json here");

  auto* status = app.add_subcommand("status", "print the server's heartbeat");

  auto* execute = app.add_subcommand(
      "execute",
      "execute a stored plan.json on insat-bridge: sent as a plan_t on the plan channel (once a bridge is heard on "
      "ROBOT_STATUS), with --wait the bridge's ROBOT_EXECUTION awaited and the per-joint RMS executed torque printed.\n"
      "Exit codes: 0 completed, 1 bad input, 8 no bridge heard or no outcome in time, 9 refused by the bridge, 10 executed "
      "but not completed.");
  ExecuteArgs exec;
  execute->add_option("plan", exec.plan_file, "plan.json of a solved plan (insat-plan --out, insat-client submit --wait --out)")->required();
  execute->add_flag("--wait", exec.wait, "wait for the execution's outcome (ROBOT_EXECUTION) and print it");
  execute->add_option("--timeout", exec.timeout, "with --wait: give up after this [s] (0: 30 s + twice the plan's duration)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  execute->add_option("--out", exec.out, "with --wait: write the execution here (JSON: RMS torques, faults, scenario executed on)");
  execute->add_option("--task-id", exec.task_id, "task id of the execution (default: exec-<file stem>-<local time>-<µs>-<pid>)");
  CLI11_PARSE(app, argc, argv);

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  try {
    options.channels = Channels::Make(prefix, overrides);
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-client: {}\n", e.what());
    return 1;
  }
  if (*execute) {
    if (!exec.out.empty() && !exec.wait) {
      fmt::print(stderr, "insat-client: execute --out needs --wait (the execution is only known once it ends)\n");
      return 1;
    }
    exec.lcm_url = options.lcm_url;
    exec.channels = options.channels;
    exec.bridge_timeout = answer_timeout;
    return RunExecute(exec);
  }
  std::unique_ptr<TaskClient> client;
  try {
    client = std::make_unique<TaskClient>(options);
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-client: {}\n", e.what());
    return 8;
  }

  if (*status) {
    auto s = client->WaitForStatus(std::max(answer_timeout, 1.5));
    if (!s) {
      fmt::print(stderr, "insat-client: no heartbeat on {} within {} s: is insat-server running?\n",
                 options.channels.server_status, std::max(answer_timeout, 1.5));
      return 8;
    }
    static const char* kStates[] = {"idle", "planning", "stopping", "stopped"};
    fmt::print("insat-server {}: {}, up {:.0f} s, {} threads ({} busy){}\n", s->version,
               s->state >= 0 && s->state <= 3 ? kStates[s->state] : "?", s->uptime, s->threads, s->busy_workers,
               s->running_task_id.empty() ? "" : ", running '" + s->running_task_id + "'");
    fmt::print("  queue {}/{}; tasks received {}, planned {}, plans published {}, duplicates {}, refused {}, bad messages {}\n",
               s->queue_length, s->queue_capacity, s->tasks_received, s->tasks_planned, s->plans_published, s->duplicates,
               s->refused, s->bad_messages);
    return 0;
  }
  if (*cancel) {
    auto a = client->Cancel(cancel_id, answer_timeout);
    if (!a) {
      fmt::print(stderr, "insat-client: no answer to the cancel of '{}' within {} s\n", cancel_id, answer_timeout);
      return 8;
    }
    fmt::print(stderr, "insat-client: cancel '{}': {}\n", cancel_id, a->accepted ? a->reason : "refused: " + a->reason);
    return a->accepted ? 0 : 1;
  }
  if (*get) {
    auto p = client->FetchPlan(get_id, answer_timeout);
    if (!p) {
      fmt::print(stderr, "insat-client: no plan for '{}' (unknown, not finished, or no longer kept)\n", get_id);
      return 8;
    }
    PrintSummary(*p);
    if (!WritePlan(*p, get_out)) return 1;
    return ExitCode(p->status);
  }

  // submit
  insat::task_t task{};
  task.task_id = task_id.empty() ? TaskClient::NewTaskId() : task_id;
  task.payload_mass = payload_mass;
  task.threads = threads;
  // The settings the task carries: the file's, then the flags'; each value checked here already
  // (the server checks the whole over its defaults again).
  try {
    nlohmann::json settings = settings_file.empty() ? nlohmann::json::object() : ReadSettingsFile(settings_file);
    for (const auto& [key, value] : given_settings.items()) settings[key] = value;
    for (const auto& [key, value] : settings.items()) {
      const PlannerSetting* row = FindPlannerSetting(key);
      if (!row) throw std::invalid_argument(fmt::format("unknown setting '{}' (insat-plan --list-settings lists them)", key));
      row->Check(value);
    }
    task.settings = settings.empty() ? std::string() : settings.dump();
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "insat-client: {}\n", e.what());
    return 1;
  }
  try {
    namespace fs = std::filesystem;
    const bool local = fs::is_regular_file(scenario);
    if (inline_xml) {
      if (!local) throw std::invalid_argument("--inline needs a scenario file here: '" + scenario + "' is not one");
      std::ifstream f(scenario);
      std::stringstream text;
      text << f.rdbuf();
      task.scenario_xml = text.str();
    } else {
      task.scenario_path = local ? fs::absolute(scenario).string() : scenario;
    }
    std::vector<double> start_q, goal_q;
    if (!start_text.empty()) start_q = ParseVector(start_text, "--start");
    if (!goal_text.empty()) goal_q = ParseVector(goal_text, "--goal");
    if (!start_q.empty() && !goal_q.empty() && start_q.size() != goal_q.size()) {
      throw std::invalid_argument("--start and --goal have different numbers of joints");
    }
    task.num_joints = static_cast<int>(std::max(start_q.size(), goal_q.size()));
    task.has_start = !start_q.empty();
    task.has_goal = !goal_q.empty();
    task.start_q = task.has_start ? start_q : std::vector<double>(task.num_joints, 0.0);
    task.goal_q = task.has_goal ? goal_q : std::vector<double>(task.num_joints, 0.0);
    task.start_qd.assign(task.num_joints, 0.0);
    task.goal_qd.assign(task.num_joints, 0.0);
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-client: {}\n", e.what());
    return 1;
  }
  const std::string id = task.task_id;
  client->Submit(std::move(task));
  if (!client->WaitForAck(id, answer_timeout)) {
    fmt::print(stderr, "insat-client: insat-server did not acknowledge task '{}' within {} s ({} submissions on {}): is it running?\n",
               id, answer_timeout, client->tracked(id).submissions, options.channels.task);
    return 8;
  }
  const ack_t ack = *client->tracked(id).ack;
  if (ack.state == ack_t::REFUSED) {
    fmt::print(stderr, "insat-client: task '{}' refused: {}\n", id, ack.reason);
    return 9;
  }
  if (ack.accepted) {
    fmt::print(stderr, "insat-client: task '{}' accepted, queue position {}\n", id, ack.queue_position);
  } else {
    fmt::print(stderr, "insat-client: task '{}' cannot be planned: {}\n", id, ack.reason);
  }
  if (!wait && ack.accepted) {
    fmt::print("{}\n", id);
    return 0;
  }
  const bool live = !quiet && isatty(fileno(stderr));
  auto last_line = std::chrono::steady_clock::now();
  auto on_progress = [&](const progress_t& p) {
    if (quiet) return;
    if (live) {
      fmt::print(stderr, "\r\033[K[insat-client] {:.1f}/{:.0f} s  expansions {}  OPEN {}  best h {:.3f} rad  optimizations {}  {}",
                 p.elapsed, p.time_limit, p.expansions, p.open_size, p.best_heuristic, p.optimizations, p.phase);
      std::fflush(stderr);
    } else if (std::chrono::steady_clock::now() - last_line > std::chrono::seconds(5)) {
      last_line = std::chrono::steady_clock::now();
      fmt::print(stderr, "[insat-client] {:.1f} s  expansions {}  OPEN {}  best h {:.3f} rad  optimizations {}  {}\n", p.elapsed,
                 p.expansions, p.open_size, p.best_heuristic, p.optimizations, p.phase);
    }
  };
  // Wait in slices so that Ctrl-C cancels the task and a silent server is noticed.
  const auto started = std::chrono::steady_clock::now();
  bool cancelled_by_user = false;
  while (!client->tracked(id).done()) {
    client->WaitForPlan(id, 0.25, on_progress);
    if (g_interrupted && !cancelled_by_user) {
      cancelled_by_user = true;
      if (live) fmt::print(stderr, "\n");
      fmt::print(stderr, "insat-client: interrupted: cancelling task '{}'\n", id);
      client->Cancel(id, answer_timeout);
    }
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    if (wait_timeout > 0.0 && waited > wait_timeout && !client->tracked(id).done()) {
      if (live) fmt::print(stderr, "\n");
      fmt::print(stderr, "insat-client: no plan for '{}' within {} s (still {}); it keeps running on the server\n", id,
                 wait_timeout, client->tracked(id).progress ? "planning" : "queued");
      return 8;
    }
    const auto& hb = client->last_status();
    if (waited > 5.0 && (!hb || NowMicros() - hb->utime > 5'000'000)) {
      if (live) fmt::print(stderr, "\n");
      fmt::print(stderr, "insat-client: no heartbeat from insat-server for 5 s while waiting for '{}'\n", id);
      return 8;
    }
  }
  if (live) fmt::print(stderr, "\n");
  const TrackedTask& t = client->tracked(id);
  if (t.refused()) {
    fmt::print(stderr, "insat-client: task '{}' refused: {}\n", id, t.ack->reason);
    return 9;
  }
  PrintSummary(*t.plan);
  if (!WritePlan(*t.plan, out)) return 1;
  return ExitCode(t.plan->status);
}
