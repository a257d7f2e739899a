#include "client/execute_command.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <functional>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>

#include "client/robot/joint_torque_servo.h"
#include "client/robot/plan_execution.h"
#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"
#include "insat/execution_t.hpp"
#include "insat/plan_t.hpp"
#include "insat/robot_status_t.hpp"
#include "server/lcm_subscribe.h"
#include "server/messages.h"

namespace insat::service {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void OnInterrupt(int) { g_interrupted = 1; }

template <typename... Args>
void Error(fmt::format_string<Args...> f, Args&&... args) {
  fmt::print(stderr, "insat-client: {}\n", fmt::format(f, std::forward<Args>(args)...));
}

// What the client hears from the bridge.
struct BridgeListener {
  std::string task_id;
  long statuses = 0;                 // any ROBOT_STATUS (the bridge's heartbeat included)
  long mine = 0;                     // ROBOT_STATUS of this task's execution
  Clock::time_point last_status{};
  std::optional<robot_status_t> last_mine;
  std::optional<execution_t> execution;

  void OnStatus(const lcm::ReceiveBuffer*, const std::string&, const robot_status_t* s) {
    ++statuses;
    last_status = Clock::now();
    if (!task_id.empty() && s->task_id == task_id) {
      ++mine;
      last_mine = *s;
    }
  }
  void OnExecution(const lcm::ReceiveBuffer*, const std::string&, const execution_t* e) {
    if (!task_id.empty() && e->task_id == task_id && !execution) execution = *e;
  }
};

bool Pump(lcm::LCM& lcm, const std::function<bool()>& done, double seconds) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  while (!done()) {
    if (g_interrupted || Clock::now() >= deadline) return done();
    lcm.handleTimeout(20);
  }
  return true;
}

std::string DefaultTaskId(const fs::path& file) {
  std::string stem;
  for (char c : file.stem().string()) stem += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  if (stem.empty()) stem = "plan";
  if (stem.size() > 80) stem.resize(80);
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm local{};
  localtime_r(&t, &local);  // thread-safe, unlike std::localtime's static result
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", &local);
  const auto micros = std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() % 1000000;
  return fmt::format("exec-{}-{}-{:06d}-{}", stem, buf, micros, getpid());
}

// A relative scenario_file is the path insat-plan was given, relative to where it ran: made absolute
// here when it exists from this directory or the plan file's (else the bridge tries its source tree).
std::string ResolveScenarioPath(const std::string& path, const fs::path& plan_file) {
  if (path.empty() || fs::path(path).is_absolute()) return path;
  std::error_code ec;
  for (const fs::path& base : {fs::current_path(), fs::absolute(plan_file).parent_path()}) {
    if (fs::is_regular_file(base / path, ec)) return fs::weakly_canonical(base / path, ec).string();
  }
  return path;
}

double Sum(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return s;
}

}  // namespace

int RunExecute(const ExecuteArgs& args) {
  // The plan.
  const fs::path file = args.plan_file;
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) {
    Error("cannot read {}: {}", file.string(), fs::exists(file, ec) ? "not a regular file" : "no such file");
    return 1;
  }
  plan_t plan;
  try {
    std::ifstream in(file);
    if (!in) throw std::runtime_error("cannot open it");
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(fmt::format("not JSON ({})", e.what()));
    }
    plan = PlanJsonToMessage(j);
  } catch (const std::exception& e) {
    Error("{} is not a plan.json (docs/plan-format.md): {}", file.string(), e.what());
    return 1;
  }
  if (plan.status != plan_t::SOLVED) {
    Error("{} holds no plan to execute: its status is '{}'{}", file.string(), StatusName(plan.status),
          plan.message.empty() ? "" : " (" + plan.message + ")");
    return 1;
  }
  plan.scenario_path = ResolveScenarioPath(plan.scenario_path, file);
  if (plan.scenario_path.empty() && plan.scenario_xml.empty()) {
    Error("{} names no scenario (scenario_file and scenario_xml are empty): the bridge could not load its robot", file.string());
    return 1;
  }
  if (plan.payload_mass < 0.0) {
    // An insat-plan file from before payload_mass was written: planned with its scenario's own payload.
    try {
      InstallMujocoErrorHandlers();
      if (plan.scenario_path.empty()) throw std::runtime_error("it has no scenario_file");
      const Scenario s = Scenario::Load(plan.scenario_path);
      plan.payload_mass = s.payload_mass();
      fmt::print(stderr, "insat-client: {} does not say its payload mass: {:.3f} kg, its scenario file's\n", file.string(),
                 plan.payload_mass);
    } catch (const std::exception& e) {
      Error("{} does not say its payload mass and its scenario '{}' cannot be loaded here to find it: {}", file.string(),
            plan.scenario_path, e.what());
      return 1;
    }
  }
  plan.task_id = args.task_id.empty() ? DefaultTaskId(file) : args.task_id;
  robot::ExecutablePlan executable;
  executable.dt = plan.dt;
  for (const auto& u : plan.u) executable.u.push_back(Eigen::Map<const Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size())).eval());
  const Eigen::VectorXd plan_rms = executable.RmsTorque();
  const double duration = executable.duration();
  const double timeout = args.timeout > 0.0 ? args.timeout : 30.0 + 2.0 * duration;

  // The bridge: heard before anything is sent, so that a missing one executes nothing.
  lcm::LCM lcm(service::WithReceiveBuffer(args.lcm_url));
  if (!lcm.good()) {
    Error("cannot open LCM at '{}'", args.lcm_url);
    return 8;
  }
  std::signal(SIGINT, OnInterrupt);
  std::signal(SIGTERM, OnInterrupt);
  BridgeListener heard;
  heard.task_id = plan.task_id;
  Subscribe<&BridgeListener::OnStatus>(lcm, args.channels.robot_status, &heard);
  Subscribe<&BridgeListener::OnExecution>(lcm, args.channels.robot_execution, &heard);
  if (!Pump(lcm, [&] { return heard.statuses > 0; }, args.bridge_timeout)) {
    Error("no insat-bridge heard on {} ({}) within {} s: nothing was executed", args.channels.robot_status, args.lcm_url,
          args.bridge_timeout);
    return g_interrupted ? 130 : 8;
  }
  plan.utime = NowMicros();
  if (lcm.publish(args.channels.plan, &plan) != 0) {
    Error("cannot publish the plan on {}: nothing was executed", args.channels.plan);
    return 8;
  }
  fmt::print(stderr, "insat-client: sent {} ({}, {} joints, {} intervals = {:.2f} s, payload {:.2f} kg) as task '{}' on {}\n",
             file.string(), plan.scenario, plan.num_joints, plan.num_intervals, duration, plan.payload_mass, plan.task_id,
             args.channels.plan);
  if (!args.wait) {
    fmt::print("{}\n", plan.task_id);
    return 0;
  }

  // The outcome.
  const bool live = isatty(fileno(stderr));
  const auto started = Clock::now();
  while (!heard.execution) {
    Pump(lcm, [&] { return heard.execution.has_value(); }, 0.25);
    if (heard.execution) break;
    if (live && heard.last_mine) {
      fmt::print(stderr, "\r\033[K[insat-client] executing '{}': {:.2f}/{:.2f} s", plan.task_id, heard.last_mine->plan_time, duration);
      std::fflush(stderr);
    }
    const double waited = std::chrono::duration<double>(Clock::now() - started).count();
    const double silent = std::chrono::duration<double>(Clock::now() - heard.last_status).count();
    std::string why;
    if (g_interrupted) {
      why = "interrupted";
    } else if (waited > timeout) {
      why = fmt::format("no ROBOT_EXECUTION for task '{}' within {} s", plan.task_id, timeout);
    } else if (silent > 5.0) {
      why = fmt::format("insat-bridge went silent (no ROBOT_STATUS on {} for 5 s)", args.channels.robot_status);
    }
    if (why.empty()) continue;
    if (live) fmt::print(stderr, "\n");
    if (heard.mine == 0) {
      Error("{}; the bridge never reported executing it: nothing was executed{}", why,
            g_interrupted ? "" : " (a bridge with --once that took another plan ignores it)");
    } else {
      Error("{}; the bridge was executing it (last heard at plan time {:.2f} of {:.2f} s), its outcome is unknown here", why,
            heard.last_mine->plan_time, duration);
    }
    return g_interrupted ? 130 : 8;
  }
  if (live && heard.mine > 0) fmt::print(stderr, "\n");

  const execution_t& e = *heard.execution;
  const bool refused = (e.fault_flags & robot_status_t::FAULT_PLAN_REFUSED) != 0;
  const bool per_joint = e.num_joints == plan.num_joints && e.num_joints > 0;
  if (refused) {
    fmt::print("task {}: REFUSED by insat-bridge: {}\n", e.task_id, e.message);
  } else {
    fmt::print("task {}: {} on {} ({:.2f} s executed, plan {:.2f} s){}\n", e.task_id,
               e.completed ? "completed" : fmt::format("NOT completed ({})", e.fault_flags ? robot::FaultNames(e.fault_flags) : "stopped"),
               e.scenario.empty() ? "?" : e.scenario, e.duration, duration, e.completed ? "" : ": " + e.message);
    if (per_joint) {
      fmt::print("  {:<12} {:>12} {:>12} {:>8}\n", "joint", "RMS τ [N·m]", "plan [N·m]", "limit");
      for (int k = 0; k < e.num_joints; ++k) {
        fmt::print("  {:<12} {:>12.3f} {:>12.3f} {:>8.3g}\n", plan.joint_names[k], e.rms_torque[k], plan_rms[k], plan.torque_limit[k]);
      }
      fmt::print("  {:<12} {:>12.3f} {:>12.3f}\n", "sum", Sum(e.rms_torque), plan_rms.sum());
    } else {
      Error("the execution reports {} joints, the plan has {}: no per-joint table", e.num_joints, plan.num_joints);
    }
    fmt::print("  max |τ|/τ_lim {:.3f}, max tracking error {:.4f} rad, final error {:.4f} rad\n", e.max_torque_ratio,
               e.max_tracking_error, e.final_error);
  }
  std::fflush(stdout);

  if (!args.out.empty()) {
    nlohmann::json j = {
        {"format", "insat-execution/1"},
        {"task_id", e.task_id},
        {"plan_file", fs::absolute(file).string()},
        {"plan_scenario", plan.scenario},
        {"scenario", e.scenario},
        {"payload_mass", plan.payload_mass},
        {"lcm_url", args.lcm_url},
        {"plan_channel", args.channels.plan},
        {"completed", static_cast<bool>(e.completed)},
        {"refused", refused},
        {"fault_flags", e.fault_flags},
        {"faults", robot::FaultNames(e.fault_flags)},
        {"message", e.message},
        {"duration", e.duration},
        {"plan_duration", duration},
        {"joint_names", plan.joint_names},
        {"torque_limit", plan.torque_limit},
        {"rms_torque", e.rms_torque},
        {"rms_torque_sum", per_joint ? nlohmann::json(Sum(e.rms_torque)) : nlohmann::json()},
        {"plan_rms_torque", std::vector<double>(plan_rms.data(), plan_rms.data() + plan_rms.size())},
        {"plan_rms_torque_sum", plan_rms.sum()},
        {"max_torque_ratio", e.max_torque_ratio},
        {"max_tracking_error", e.max_tracking_error},
        {"final_error", e.final_error},
        {"utime", e.utime},
    };
    std::ofstream f(args.out);
    f << j.dump(1) << "\n";
    if (!f) {
      Error("cannot write {}", args.out);
      return 1;
    }
    fmt::print(stderr, "insat-client: wrote {}\n", args.out);
  }
  if (refused) return 9;
  return e.completed ? 0 : 10;
}

}  // namespace insat::service
