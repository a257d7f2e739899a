// insat-bridge: executes received plans on a robot backend (client/robot/README.md).
//
//   INSAT_PLAN (plan_t, SOLVED) ─▶ PrepareBridgeJob (client/bridge_plan.h: load scenario,
//     CheckPlanLimits) ─▶ queue ─▶ servo thread:
//     SimRobot reset to the plan's first state ─▶ ExecutePlan (JointTorqueServo at --rate)
//       ─▶ ROBOT_STATUS (robot_status_t) and ROBOT_COMMAND (robot_command_t) at --status-rate
//       ─▶ ROBOT_EXECUTION (execution_t) + execution log JSON (--log-dir) + a summary line.
//   A refused plan gets an execution_t with FAULT_PLAN_REFUSED and the reason at once.
//   --scenario FILE: every plan runs on FILE's model instead of its own (its payload mass applied),
//   e.g. a braced plan in the free-space twin of its scenario (the paper's Table I); a plan whose
//   joints differ from FILE's robot is refused.
//
// Threads: main handles LCM (handleTimeout, 50 ms) and signals; the servo thread owns the robot,
// executes the queued plans one after the other and publishes status (also when idle: a heartbeat
// at the status rate). LCM publish is thread-safe. Status, command and execution times are robot
// time: utime = the wall clock at the execution's start + robot time (with --realtime-factor 0 the
// status rate holds in robot time, so faster than that in wall time).

#include <atomic>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>

#include "client/bridge_plan.h"
#include "client/robot/joint_torque_servo.h"
#include "client/robot/plan_execution.h"
#include "client/robot/sim_robot.h"
#include "core/plan/robustness.h"
#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"
#include "insat/execution_t.hpp"
#include "insat/plan_t.hpp"
#include "insat/robot_command_t.hpp"
#include "insat/robot_status_t.hpp"
#include "server/channels.h"
#include "server/lcm_subscribe.h"

namespace fs = std::filesystem;
using namespace insat;
using namespace insat::robot;

namespace {

std::atomic<bool> g_signal{false};
extern "C" void OnSignal(int) { g_signal.store(true); }

constexpr const char* kRealBackendNeeds =
    "A real Kinova Gen3 backend (a RobotInterface, client/robot/robot_interface.h) needs: the Kortex API "
    "with low-level servoing in torque mode through the BaseCyclic 1 kHz UDP loop (real-time thread), the "
    "actuator torque limits the plan was made with, the joint order and sign conventions checked against "
    "the scenario's model, a gravity/payload model matching the real arm (torque sensors zeroed), and the "
    "e-stop and Kortex protections enabled with a fallback to position mode on any fault. It is not built "
    "here; see client/robot/README.md.";

struct BridgeOptions {
  std::string lcm_url = service::kDefaultLcmUrl;
  std::string prefix;
  std::vector<std::string> channel_overrides;
  std::string backend = "sim";
  double rate = 0.0;  ///< 0: the scenario's own timestep (the physics the plan was validated in)
  double realtime_factor = 1.0;
  double status_rate = 250.0;
  double settle = 0.5;
  std::string log_dir;
  bool once = false;
  double tracking_error_limit = 0.2;
  double stale_timeout = 0.05;
  std::string scenario_dir = DefaultScenarioDirectory().string();
  std::string scenario_override;  ///< --scenario FILE ("" = each plan's own scenario)
  bool feedback_law = true;       ///< execute the plan's feedback law (plan_t.K) when it has one
  bool servo_pd = false;          ///< the joint PD on top of the law while executing
  // Perturbations of the sim (the robustness the planner checked, shown on the bridge).
  double perturb_start = 0.0;     ///< [rad] added to every joint of the start, along the surfaces it rests on
  double payload_scale = 1.0;     ///< the payload's mass (or the tip link's) × this
  double friction_scale = 1.0;    ///< every friction coefficient × this
  /// The sim keeps its state from one plan to the next, as a real arm does: a plan must start where
  /// the robot is (else it is refused); false: the sim is put at each plan's first state.
  bool continuous = false;
  /// Fault injection (tests, demos): the first execution's setpoint stream stops for
  /// dropout[1] s at plan time dropout[0] (the servo's stale-command watchdog).
  std::vector<double> dropout;
};

// The log's clock. localtime_r: both threads log, and std::localtime's one static result (and its
// re-reading of TZ on every call) raced between them (TSan, robot_bridge_test's LCM test).
std::string Now() {
  const std::time_t t = std::time(nullptr);
  std::tm local{};
  localtime_r(&t, &local);
  char buf[32];
  std::strftime(buf, sizeof buf, "%H:%M:%S", &local);
  return buf;
}

template <typename... Args>
void Log(fmt::format_string<Args...> f, Args&&... args) {
  fmt::print(stderr, "[insat-bridge {}] {}\n", Now(), fmt::format(f, std::forward<Args>(args)...));
  std::fflush(stderr);
}

std::vector<double> ToStd(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

std::string Format(const Eigen::VectorXd& v, int precision = 3) {
  std::string s;
  for (int i = 0; i < v.size(); ++i) s += fmt::format("{}{:.{}f}", i ? " " : "", v[i], precision);
  return s;
}

class Bridge {
 public:
  /// `override_scenario`: --scenario's model (null: each plan's own).
  Bridge(lcm::LCM& lcm, service::Channels channels, BridgeOptions options,
         std::shared_ptr<const Scenario> override_scenario = nullptr)
      : lcm_(lcm), channels_(std::move(channels)), options_(std::move(options)), override_(std::move(override_scenario)) {
    model_.source_dir = INSAT_SOURCE_DIR;
    model_.scenario_dir = options_.scenario_dir;
    model_.override_scenario = override_;
    model_.override_name = options_.scenario_override;
    model_.payload_scale = options_.payload_scale;
    model_.friction_scale = options_.friction_scale;
  }

  void Start() { thread_ = std::thread([this] { ServoLoop(); }); }

  void Stop() {
    {
      std::lock_guard lock(mutex_);
      shutdown_ = true;
    }
    stop_.Cancel();
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

  /// --once: one plan executed or refused.
  bool done() const { return options_.once && handled_.load() >= 1; }
  int executions() const { return handled_.load(); }

  // ---- main thread: INSAT_PLAN ---------------------------------------------------------------
  void OnPlan(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    plan_t msg;
    if (!service::DecodeMessage(msg, rbuf->data, static_cast<int>(rbuf->data_size))) {
      Log("malformed message on {} ({} bytes): not a plan_t, ignored", channel, rbuf->data_size);
      return;
    }
    if (msg.status != plan_t::SOLVED) {
      Log("plan for task '{}' has status {} ({}): nothing to execute", msg.task_id, static_cast<int>(msg.status), msg.message);
      return;
    }
    if (options_.once && (handled_.load() > 0 || queued_once_)) {
      Log("plan for task '{}' ignored: --once and a plan was already taken", msg.task_id);
      return;
    }
    BridgeJob job;
    if (const std::string problem = PrepareBridgeJob(msg, model_, job); !problem.empty()) {
      Refuse(msg.task_id, override_ ? override_->name() : msg.scenario, problem);
      return;
    }
    Log("plan for task '{}' accepted: {} ({} intervals of {:.3f} s = {:.2f} s, payload {:.2f} kg){}", msg.task_id,
        job.scenario_label, job.plan.intervals(), job.plan.dt, job.plan.duration(), job.payload_mass,
        busy_.load() ? "; queued behind the running execution" : "");
    {
      std::lock_guard lock(mutex_);
      queue_.push_back(std::move(job));
      queued_once_ = true;
    }
    cv_.notify_all();
  }

 private:
  void Refuse(const std::string& task_id, const std::string& scenario, const std::string& reason) {
    Log("plan for task '{}' REFUSED: {}", task_id, reason);
    execution_t e{};
    e.utime = service::NowMicros();
    e.task_id = task_id;
    e.scenario = scenario;
    e.completed = false;
    e.fault_flags = robot_status_t::FAULT_PLAN_REFUSED;
    e.message = "plan refused: " + reason;
    e.num_joints = 0;
    lcm_.publish(channels_.robot_execution, &e);
    fmt::print("task {}: REFUSED ({})\n", task_id, reason);
    std::fflush(stdout);
    ++handled_;
  }

  // ---- servo thread ----------------------------------------------------------------------------
  void PublishStatus(std::int64_t utime, const std::string& task, double plan_time, const RobotState& s,
                     const Eigen::VectorXd& tau_ff, ServoMode mode, int faults) {
    robot_status_t m{};
    m.utime = utime;
    m.task_id = task;
    m.plan_time = plan_time;
    m.num_joints = static_cast<int32_t>(s.q.size());
    m.q = ToStd(s.q);
    m.qd = ToStd(s.qd);
    m.tau_measured = s.tau_measured.size() == s.q.size() ? ToStd(s.tau_measured) : std::vector<double>(s.q.size(), 0.0);
    m.tau_commanded = tau_ff.size() == s.q.size() ? ToStd(tau_ff) : std::vector<double>(s.q.size(), 0.0);
    m.mode = static_cast<int8_t>(mode);
    m.fault_flags = faults;
    lcm_.publish(channels_.robot_status, &m);
  }

  void ServoLoop() {
    const auto status_period = std::chrono::duration<double>(1.0 / options_.status_rate);
    while (true) {
      std::optional<BridgeJob> job;
      {
        std::unique_lock lock(mutex_);
        cv_.wait_for(lock, status_period, [&] { return shutdown_ || !queue_.empty(); });
        if (shutdown_) return;
        if (!queue_.empty()) {
          job = std::move(queue_.front());
          queue_.pop_front();
        }
      }
      if (!job) {  // idle heartbeat: the last state, the last mode (a fault stays until the next plan)
        PublishStatus(service::NowMicros(), "", 0.0, idle_state_, Eigen::VectorXd(), idle_mode_, idle_faults_);
        continue;
      }
      busy_ = true;
      try {
        Execute(*job);
      } catch (const std::exception& e) {
        Log("execution of task '{}' failed: {}", job->plan.task_id, e.what());
        execution_t x{};
        x.utime = service::NowMicros();
        x.task_id = job->plan.task_id;
        x.scenario = job->scenario->name();
        x.fault_flags = robot_status_t::FAULT_INVALID_STATE;
        x.message = std::string("execution failed: ") + e.what();
        lcm_.publish(channels_.robot_execution, &x);
        ++handled_;
      }
      busy_ = false;
      if (options_.once) {
        std::lock_guard lock(mutex_);
        if (!queue_.empty()) Log("--once: {} queued plan(s) not executed", queue_.size());
        queue_.clear();
      }
    }
  }

  void Execute(const BridgeJob& job) {
    const ExecutablePlan& plan = job.plan;
    if (options_.continuous && robot_state_ && robot_joints_ != job.scenario->joint_names()) {
      Refuse(plan.task_id, job.scenario->name(),
             fmt::format("the robot is where the last plan left it (--continuous), with joints [{}]; this plan is for "
                         "joints [{}] ({})",
                         fmt::join(robot_joints_, " "), fmt::join(job.scenario->joint_names(), " "), job.scenario->name()));
      return;
    }
    SimRobotOptions ro;
    ro.rate = options_.rate;
    ro.realtime_factor = options_.realtime_factor;
    SimRobot robot(job.scenario, ro);
    Eigen::VectorXd q0 = plan.q.front();
    if (options_.perturb_start != 0.0) {
      q0 = OffsetAlongSurfaces(job.scenario, q0, Eigen::VectorXd::Constant(q0.size(), options_.perturb_start));
      Log("start perturbed by {:g} rad per joint (along the surfaces it rests on): {:.3e} rad max-norm", options_.perturb_start,
          (q0 - plan.q.front()).cwiseAbs().maxCoeff());
    }
    if (options_.continuous && robot_state_) {
      robot.Reset(*robot_state_);  // where the last execution left it
    } else {
      robot.Reset({q0, plan.qd.front()});
    }
    const double intervals_per_period = plan.dt / robot.period();
    if (plan.has_feedback() && options_.feedback_law && std::abs(intervals_per_period - std::round(intervals_per_period)) > 1e-6) {
      Log("warning: the control interval {:g} s is not a multiple of the servo period {:g} s: the law's intervals are rounded",
          plan.dt, robot.period());
    }
    ServoOptions so;
    so.tracking_error_limit = options_.tracking_error_limit;
    so.stale_timeout = options_.stale_timeout;
    JointTorqueServo servo(robot.limits(), so);

    const std::int64_t epoch = service::NowMicros();
    const double t0 = robot.ReadState().time;
    const double status_dt = 1.0 / options_.status_rate;
    double next_status = 0.0;
    nlohmann::json series = nlohmann::json::array();
    int published = 0;
    Log("executing task '{}' on {} ({})", plan.task_id, robot.name(), job.scenario_label);
    const auto wall0 = std::chrono::steady_clock::now();
    auto on_tick = [&](const RobotState& s, const JointCommand& c, ServoMode mode, int faults) {
      const double t = s.time - t0;
      if (t + 1e-9 < next_status) return;
      next_status += status_dt;
      const std::int64_t utime = epoch + static_cast<std::int64_t>(std::llround(t * 1e6));
      PublishStatus(utime, plan.task_id, t, s, c.tau_ff, mode, faults);
      robot_command_t cmd{};
      cmd.utime = utime;
      cmd.num_joints = static_cast<int32_t>(c.q_des.size());
      cmd.q_des = ToStd(c.q_des);
      cmd.qd_des = ToStd(c.qd_des);
      cmd.tau_ff = ToStd(c.tau_ff);
      lcm_.publish(channels_.robot_command, &cmd);
      ++published;
      if (!options_.log_dir.empty()) {
        series.push_back({{"t", t}, {"mode", ToString(mode)}, {"faults", faults}, {"q", ToStd(s.q)}, {"qd", ToStd(s.qd)},
                          {"q_des", ToStd(c.q_des)}, {"qd_des", ToStd(c.qd_des)}, {"tau", ToStd(s.tau_measured)},
                          {"tau_ff", ToStd(c.tau_ff)}});
      }
      idle_state_ = s;
      idle_mode_ = mode;
      idle_faults_ = faults;
    };
    ExecutionOptions eo;
    eo.settle_seconds = options_.settle;
    eo.feedback_law = options_.feedback_law;
    eo.servo_pd = options_.servo_pd;
    if (options_.dropout.size() == 2 && executions_started_ == 0) {
      eo.dropout_start = options_.dropout[0];
      eo.dropout_duration = options_.dropout[1];
    }
    ++executions_started_;
    const ExecutionReport r = ExecutePlan(robot, servo, plan, eo, on_tick, stop_);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

    // The final state, then IDLE (or the fault's mode, kept until the next plan).
    RobotState last = robot.ReadState();
    if (options_.continuous) {
      robot_state_ = State{last.q, last.qd};
      robot_joints_ = job.scenario->joint_names();
    }
    const std::int64_t end_utime = epoch + static_cast<std::int64_t>(std::llround((last.time - t0) * 1e6));
    idle_state_ = last;
    idle_mode_ = r.fault_flags ? servo.mode() : ServoMode::kIdle;
    idle_faults_ = r.fault_flags;
    PublishStatus(end_utime, plan.task_id, last.time - t0, last, servo.active_command().tau_ff, idle_mode_, idle_faults_);

    execution_t x{};
    x.utime = end_utime;
    x.task_id = plan.task_id;
    x.scenario = job.scenario->name();
    x.completed = r.completed;
    x.fault_flags = r.fault_flags;
    x.message = r.message;
    x.duration = r.duration;
    x.num_joints = static_cast<int32_t>(r.rms_torque.size());
    x.rms_torque = ToStd(r.rms_torque);
    x.max_torque_ratio = r.max_torque_ratio;
    x.max_tracking_error = r.max_tracking_error;
    x.final_error = r.final_error;
    // The log first: whoever hears ROBOT_EXECUTION may read it at once.
    const Eigen::VectorXd plan_rms = plan.RmsTorque();
    std::string log_path;
    if (!options_.log_dir.empty()) {
      try {
        log_path = WriteLog(job, robot, servo, r, plan_rms, wall, std::move(series));
      } catch (const std::exception& e) {
        Log("task '{}': no execution log: {}", plan.task_id, e.what());
      }
    }
    lcm_.publish(channels_.robot_execution, &x);
    fmt::print("task {}: {} on {} | RMS τ [N·m] {} (plan {}) | max |τ|/τ_lim {:.3f} | max tracking error {:.4f} rad | final error "
               "{:.4f} rad | {:.2f} s robot, {:.2f} s wall, {} status msgs{}\n",
               plan.task_id,
               r.completed ? "completed"
                           : fmt::format("NOT completed ({})", r.stopped && !r.fault_flags ? "stopped" : FaultNames(r.fault_flags)),
               job.scenario->name(), Format(r.rms_torque), Format(plan_rms), r.max_torque_ratio, r.max_tracking_error, r.final_error, r.duration,
               wall, published + 1, log_path.empty() ? "" : " | log " + log_path);
    std::fflush(stdout);
    if (!r.completed) Log("task '{}': {}", plan.task_id, r.message);
    if (robot.overruns() > 0) Log("the sim fell behind real time {} time(s)", robot.overruns());
    ++handled_;
  }

  std::string WriteLog(const BridgeJob& job, const SimRobot& robot, const JointTorqueServo& servo, const ExecutionReport& r,
                       const Eigen::VectorXd& plan_rms, double wall, nlohmann::json series) const {
    std::string stem;
    for (char c : job.plan.task_id) stem += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
    if (stem.empty()) stem = "task";
    fs::create_directories(options_.log_dir);
    fs::path path = fs::path(options_.log_dir) / (stem + ".execution.json");
    for (int k = 2; fs::exists(path); ++k) path = fs::path(options_.log_dir) / fmt::format("{}-{}.execution.json", stem, k);
    const Scenario& s = *job.scenario;
    nlohmann::json j = {
        {"task_id", job.plan.task_id},
        {"scenario", s.name()},
        {"scenario_source", job.scenario_label},
        {"scenario_override", override_ ? options_.scenario_override : std::string()},
        {"plan_scenario", job.plan_scenario},
        {"payload_mass", job.payload_mass},
        {"backend", robot.name()},
        {"rate", 1.0 / robot.period()},
        {"realtime_factor", options_.realtime_factor},
        {"status_rate", options_.status_rate},
        {"settle", options_.settle},
        {"control", r.control},
        {"kp", ToStd(servo.kp())},
        {"kd", ToStd(servo.kd())},
        {"stale_timeout", servo.options().stale_timeout},
        {"tracking_error_limit", servo.options().tracking_error_limit},
        {"completed", r.completed},
        {"fault_flags", r.fault_flags},
        {"faults", FaultNames(r.fault_flags)},
        {"message", r.message},
        {"plan_duration", job.plan.duration()},
        {"duration", r.duration},
        {"wall_time", wall},
        {"joint_names", s.joint_names()},
        {"torque_limit", ToStd(s.limits().torque)},
        {"rms_torque", ToStd(r.rms_torque)},
        {"plan_rms_torque", ToStd(plan_rms)},
        {"rms_torque_total", r.rms_torque.norm()},
        {"plan_rms_torque_total", plan_rms.norm()},
        {"max_torque_ratio", r.max_torque_ratio},
        {"max_tracking_error", r.max_tracking_error},
        {"final_error", r.final_error},
        {"series", std::move(series)},
    };
    std::ofstream out(path);
    out << j.dump(1) << "\n";
    if (!out) throw std::runtime_error("cannot write " + path.string());
    return path.string();
  }

  lcm::LCM& lcm_;
  service::Channels channels_;
  BridgeOptions options_;
  std::shared_ptr<const Scenario> override_;
  BridgeModelOptions model_;  ///< how a received plan gets its model (PrepareBridgeJob)
  // Servo thread: --continuous's robot state between executions; executions begun (--command-dropout).
  std::optional<State> robot_state_;
  std::vector<std::string> robot_joints_;  // the joints of robot_state_
  int executions_started_ = 0;
  StopCondition stop_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<BridgeJob> queue_;
  bool shutdown_ = false;
  bool queued_once_ = false;  // main thread only
  std::atomic<bool> busy_{false};
  std::atomic<int> handled_{0};
  // Servo thread only: what the idle heartbeat reports.
  RobotState idle_state_;
  ServoMode idle_mode_ = ServoMode::kIdle;
  int idle_faults_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  BridgeOptions o;
  CLI::App app{
      "insat-bridge: executes INSAT plans (INSAT_PLAN) on a robot backend under joint torque control "
      "(the plan's feedback law u = clamp(u_plan + K (x − x_plan)) once per control interval; plans without one: "
      "τ = u_plan + Kp(q_plan − q) + Kd(q̇_plan − q̇)), publishes ROBOT_STATUS / ROBOT_COMMAND at the status rate "
      "and ROBOT_EXECUTION per plan. Refuses plans beyond the robot's limits; holds position on stale commands "
      "(> 50 ms) or tracking errors."};
  app.add_option("--lcm-url", o.lcm_url, "LCM URL (keep traffic on this host: udpm://239.255.76.67:PORT?ttl=0 or memq://)")
      ->capture_default_str();
  app.add_option("--channel-prefix", o.prefix, "prefix for every channel name (e.g. TEST_)");
  app.add_option("--channel", o.channel_overrides, "rename one channel, KEY=NAME (KEY: default name, e.g. ROBOT_STATUS=ARM_STATUS); repeatable");
  app.add_option("--backend", o.backend, "robot backend: sim (the scenario's MuJoCo model)")->capture_default_str();
  app.add_option("--rate", o.rate, "servo rate [Hz] (the sim's timestep is 1/rate; 0: the scenario's own timestep)")->capture_default_str();
  app.add_option("--realtime-factor", o.realtime_factor, "sim pacing: 1 real time, 2 twice as fast, 0 as fast as possible")
      ->capture_default_str();
  app.add_option("--status-rate", o.status_rate, "ROBOT_STATUS / ROBOT_COMMAND rate [Hz] in robot time")->capture_default_str();
  app.add_option("--settle", o.settle, "hold the final state (or a fault's hold) this long after the plan [s]")->capture_default_str();
  app.add_option("--tracking-error-limit", o.tracking_error_limit, "hold on a tracking error beyond this [rad]")->capture_default_str();
  app.add_option("--stale-timeout", o.stale_timeout, "hold when the setpoint is older than this [s]")->capture_default_str();
  app.add_option("--scenario", o.scenario_override,
                 "execute every plan on this scenario file's model instead of the plan's own (the plan's payload mass "
                 "applied), e.g. a braced plan in free space: gen3_cabinets_freespace.xml; plans whose joints (number or "
                 "names) differ from its robot are refused");
  app.add_option("--scenario-dir", o.scenario_dir, "include directory for inline scenarios (plan_t.scenario_xml)")->capture_default_str();
  app.add_option("--log-dir", o.log_dir, "write an execution log DIR/<task>.execution.json per plan");
  app.add_flag("--once", o.once, "exit after one plan has been executed or refused");
  bool no_law = false;
  app.add_flag("--no-feedback-law", no_law,
               "ignore the plan's feedback law (plan_t.K) and track its states with the joint PD alone (default: the law, "
               "once per control interval, as the planner validated it)");
  app.add_flag("--servo-pd", o.servo_pd, "with the plan's law: the joint PD on top of it while executing (default: the law alone)");
  app.add_option("--perturb-start", o.perturb_start,
                 "start the sim this far from the plan's first state [rad per joint, along the surfaces it rests on]")
      ->check(CLI::Range(-0.1, 0.1))->capture_default_str();
  app.add_option("--payload-scale", o.payload_scale, "the sim's payload mass (without a payload: its tip link's) × this")
      ->check(CLI::Range(0.01, 100.0))->capture_default_str();
  app.add_option("--friction-scale", o.friction_scale, "the sim's friction coefficients × this")
      ->check(CLI::Range(0.01, 100.0))->capture_default_str();
  app.add_flag("--continuous", o.continuous,
               "the sim keeps its state from one plan to the next, as a real arm: a plan must start where the robot is "
               "(within --tracking-error-limit) or it is refused (default: the sim is put at each plan's first state)");
  app.add_option("--command-dropout", o.dropout,
                 "testing: the first execution's setpoint stream stops for DURATION s at plan time START (the stale-command "
                 "watchdog holds the robot)")
      ->expected(2)->type_name("START DURATION");
  CLI11_PARSE(app, argc, argv);
  o.feedback_law = !no_law;

  if (o.backend != "sim") {
    fmt::print(stderr, "insat-bridge: backend '{}' is not available; the only backend built is 'sim'.\n{}\n", o.backend,
               kRealBackendNeeds);
    return 2;
  }
  service::Channels channels;
  try {
    SimRobotOptions{o.rate, o.realtime_factor}.Validate();
    if (!(o.status_rate > 0 && (o.rate == 0.0 || o.status_rate <= o.rate))) {
      throw std::invalid_argument(fmt::format("--status-rate {} Hz: must be in (0, --rate = {}]", o.status_rate, o.rate));
    }
    if (!(o.settle >= 0)) throw std::invalid_argument("--settle must be >= 0");
    if (!o.dropout.empty() && !(o.dropout[0] >= 0 && o.dropout[1] > 0)) {
      throw std::invalid_argument("--command-dropout START DURATION: START >= 0 and DURATION > 0 [s]");
    }
    ServoOptions so;
    so.tracking_error_limit = o.tracking_error_limit;
    so.stale_timeout = o.stale_timeout;
    so.Validate(1);
    channels = service::Channels::Make(o.prefix, o.channel_overrides);
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-bridge: {}\n", e.what());
    return 2;
  }
  if (o.status_rate < 200) Log("warning: --status-rate {} Hz is below the 200 Hz that ROBOT_STATUS promises", o.status_rate);
  InstallMujocoErrorHandlers();

  lcm::LCM lcm(service::WithReceiveBuffer(o.lcm_url));
  if (!lcm.good()) {
    fmt::print(stderr, "insat-bridge: cannot open LCM at '{}'\n", o.lcm_url);
    return 1;
  }
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  std::shared_ptr<const Scenario> override_scenario;
  if (!o.scenario_override.empty()) {
    try {
      override_scenario = std::make_shared<const Scenario>(Scenario::Load(ResolveScenarioFile(o.scenario_override, INSAT_SOURCE_DIR)));
    } catch (const std::exception& e) {
      fmt::print(stderr, "insat-bridge: --scenario {}: {}\n", o.scenario_override, e.what());
      return 2;
    }
  }
  Bridge bridge(lcm, channels, o, override_scenario);
  service::Subscribe<&Bridge::OnPlan>(lcm, channels.plan, &bridge);
  bridge.Start();
  Log("ready: backend sim at {} (realtime factor {:g}), plans on {}, status on {} at {:g} Hz, LCM {}",
      o.rate > 0 ? fmt::format("{:g} Hz", o.rate) : std::string("each scenario's own timestep"), o.realtime_factor, channels.plan, channels.robot_status, o.status_rate, o.lcm_url);
  if (override_scenario) {
    Log("every plan runs on --scenario {} (model '{}', {} joints: {}) instead of its own", o.scenario_override,
        override_scenario->name(), override_scenario->dof(), fmt::join(override_scenario->joint_names(), " "));
  }

  while (!g_signal.load() && !bridge.done()) {
    const int rc = lcm.handleTimeout(50);
    if (rc < 0 && !g_signal.load()) {
      Log("LCM handle error; continuing");
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  if (g_signal.load()) Log("signal received: stopping");
  bridge.Stop();
  Log("stopped after {} plan(s)", bridge.executions());
  return 0;
}
