// The robot side of insat-bridge (client/robot/): SimRobot, JointTorqueServo and plan execution.
// A real plan (INSAT on planar_ledge) is tracked in simulation with torques close to the plan's;
// stale commands and tracking errors hold the robot and report the fault; plans beyond the limits
// are refused with the reason.

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>

#include <catch2/catch.hpp>

#include "client/robot/joint_torque_servo.h"
#include "client/robot/plan_execution.h"
#include "client/robot/sim_robot.h"
#include "core/search/insat_planner.h"
#include "core/settings/plan_json.h"
#include "core/plan/robustness.h"
#include "insat/execution_t.hpp"
#include "insat/plan_t.hpp"
#include "insat/robot_command_t.hpp"
#include "insat/robot_status_t.hpp"
#include "server/channels.h"
#include "server/lcm_subscribe.h"
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>
#include "child_process.h"
#include "test_paths.h"

extern char** environ;

using namespace insat;
using namespace insat::robot;

namespace {

// planar_ledge from the arm lying on the ledge with joint 5 raised 0.1 rad: a CI-sized real plan.
std::shared_ptr<const Scenario> LedgeScenario() {
  Scenario s = Scenario::Load(test::ScenarioPath("planar_ledge"));
  Eigen::VectorXd q(5);
  q << -1.5707963, 0, 0, 0, -0.1;
  return std::make_shared<const Scenario>(s.WithStartGoal(State{q, Eigen::VectorXd::Zero(5)}, std::nullopt));
}

const ExecutablePlan& LedgePlan() {
  static const ExecutablePlan plan = [] {
    InsatPlanner planner(LedgeScenario());
    const PlanResult result = planner.Plan(StopCondition::AfterSeconds(30));
    INFO(result.message);
    REQUIRE(result.solved());
    return FromTrajectory(result.trajectory, "ledge-test");
  }();
  return plan;
}

SimRobotOptions Fast() {
  SimRobotOptions o;
  o.realtime_factor = 0.0;
  return o;
}

}  // namespace

TEST_CASE("CommandAt interpolates q, q̇ inside an interval, holds u, and holds the end") {
  ExecutablePlan p;
  p.dt = 0.1;
  p.q = {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1), Eigen::Vector2d(2, 0)};
  p.qd = {Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 0), Eigen::Vector2d(0, 0)};
  p.u = {Eigen::Vector2d(3, 4), Eigen::Vector2d(5, 6)};
  JointCommand c = CommandAt(p, 0.025);
  CHECK(c.q_des[0] == Approx(0.25));
  CHECK(c.q_des[1] == Approx(-0.25));
  CHECK(c.qd_des[0] == Approx(2.5));
  CHECK(c.tau_ff == Eigen::VectorXd(Eigen::Vector2d(3, 4)));
  c = CommandAt(p, 0.15);
  CHECK(c.q_des[0] == Approx(1.5));
  CHECK(c.tau_ff == Eigen::VectorXd(Eigen::Vector2d(5, 6)));
  c = CommandAt(p, 7.0);
  CHECK(c.q_des == p.q.back());
  CHECK(c.qd_des == p.qd.back());
  CHECK(c.tau_ff == p.u.back());
  CHECK(p.RmsTorque()[0] == Approx(std::sqrt((9.0 + 25.0) / 2)));
}

TEST_CASE("a real INSAT plan on planar_ledge is tracked in simulation with the plan's torques") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& plan = LedgePlan();
  REQUIRE(CheckPlanLimits(plan, *scenario) == "");
  SimRobot robot(scenario, Fast());
  robot.Reset({plan.q.front(), plan.qd.front()});
  JointTorqueServo servo(scenario->limits());
  int ticks = 0, executing = 0;
  const auto wall0 = std::chrono::steady_clock::now();
  const ExecutionReport r = ExecutePlan(robot, servo, plan, 0.5, [&](const RobotState&, const JointCommand&, ServoMode m, int) {
    ++ticks;
    executing += m == ServoMode::kExecuting;
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const Eigen::VectorXd plan_rms = plan.RmsTorque();
  INFO(r.message);
  INFO("plan " << plan.intervals() << " intervals of " << plan.dt << " s; wall " << wall << " s");
  INFO("rms executed " << r.rms_torque.transpose() << " | plan " << plan_rms.transpose());
  INFO("max tracking error " << r.max_tracking_error << " rad, final error " << r.final_error
                             << " rad, max torque ratio " << r.max_torque_ratio);
  REQUIRE(r.completed);
  CHECK(r.fault_flags == 0);
  CHECK(ticks == r.ticks);
  CHECK(executing == ticks);
  CHECK(r.duration == Approx(plan.duration() + 0.5).margin(2e-3));
  // The plan was validated in the same physics (the sim runs at the scenario's own timestep) and is
  // executed by its own feedback law: the tracking error is that of q interpolated inside an interval.
  CHECK(r.max_tracking_error < 0.01);   // measured 0.0033 rad
  CHECK(r.final_error < 0.005);         // measured 3e-5 rad
  CHECK(r.max_torque_ratio <= 1.0 + 1e-12);
  REQUIRE(r.rms_torque.size() == plan_rms.size());
  // Within 5 % of the plan's RMS plus 0.5 % of the joint's limit: the servo's PD (Kp = τ_lim/0.05 rad)
  // gives 0.5 % of τ_lim for 0.25 mrad of tracking error, and the braced plan's small torques (0.2 N·m
  // on an 8 N·m joint) make its corrections large relative to the RMS (measured: joint 2 0.268 vs
  // 0.233 N·m at 1 kHz, 0.252 at the planner's own 2 ms step, tracking error 1.4 mrad).
  for (int j = 0; j < plan_rms.size(); ++j) {
    CHECK(std::abs(r.rms_torque[j] - plan_rms[j]) <= 0.05 * plan_rms[j] + 0.005 * scenario->limits().torque[j]);
  }
}

TEST_CASE("the plan's feedback law executes on the sim as the planner replayed it, and holds a perturbed start") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& plan = LedgePlan();
  REQUIRE(plan.has_feedback());
  REQUIRE(static_cast<int>(plan.K.size()) == plan.intervals());
  const int n = scenario->dof();
  // The state at the start of every control interval and the torque applied over it, per tick.
  struct Sample {
    double t;
    Eigen::VectorXd q, qd, tau;
  };
  auto run = [&](const Eigen::VectorXd& q0, ExecutionOptions eo, const std::shared_ptr<const Scenario>& physics) {
    SimRobot robot(physics, Fast());  // the scenario's own 2 ms timestep
    robot.Reset({q0, plan.qd.front()});
    JointTorqueServo servo(physics->limits());
    std::vector<Sample> samples;
    eo.settle_seconds = 0.3;
    const ExecutionReport r = ExecutePlan(robot, servo, plan, eo, [&](const RobotState& st, const JointCommand&, ServoMode, int) {
      samples.push_back({st.time, st.q, st.qd, st.tau_measured});
    });
    return std::pair{r, samples};
  };

  SECTION("nominal: the executed states and torques are the plan's to round-off") {
    const auto [r, samples] = run(plan.q.front(), ExecutionOptions{}, scenario);
    INFO(r.message);
    REQUIRE(r.completed);
    const int per_interval = static_cast<int>(std::lround(plan.dt / scenario->model().opt.timestep));
    REQUIRE(per_interval == 10);
    double state_error = 0.0, torque_error = 0.0;
    for (int k = 0; k < plan.intervals(); ++k) {
      for (int s = 0; s < per_interval; ++s) {
        const Sample& x = samples[static_cast<size_t>(k * per_interval + s)];
        torque_error = std::max(torque_error, (x.tau - plan.u[static_cast<size_t>(k)]).cwiseAbs().maxCoeff());
        if (s == 0) {
          state_error = std::max(state_error, (x.q - plan.q[static_cast<size_t>(k)]).cwiseAbs().maxCoeff());
          state_error = std::max(state_error, (x.qd - plan.qd[static_cast<size_t>(k)]).cwiseAbs().maxCoeff());
        }
      }
    }
    INFO("max state error " << state_error << ", max torque error " << torque_error);
    CHECK(state_error == 0.0);  // bit for bit: the same physics, the same law, the same arithmetic
    CHECK(torque_error == 0.0);
    CHECK(r.final_error <= 0.02);
  }
  SECTION("a start 1e-3 rad off (along the ledge), a 5 % heavier payload, 20 % less friction: completed within the limits") {
    const Eigen::VectorXd q0 = OffsetAlongSurfaces(scenario, plan.q.front(), Eigen::VectorXd::Constant(n, 1e-3));
    CHECK((q0 - plan.q.front()).cwiseAbs().maxCoeff() == Approx(1e-3));
    auto changed = std::make_shared<const Scenario>(
        scenario->WithBodyMassScale(PerturbedLoadBody(*scenario), 1.05).WithFrictionScale(0.8));
    const auto [law, law_samples] = run(q0, ExecutionOptions{}, changed);
    INFO("law: " << law.message << "; tracking error " << law.max_tracking_error << " rad");
    REQUIRE(law.completed);
    CHECK(law.final_error <= 0.02);
    CHECK(law.max_torque_ratio <= 1.0 + 1e-12);
    for (const Sample& x : law_samples) CHECK((x.qd.cwiseAbs().array() <= scenario->limits().velocity.array()).all());
    // The same with the servo's joint PD on top of the law, and with the PD alone (the plan's K
    // ignored): all three complete. Tracking (max |q − q_plan(t)|, q_plan interpolated in an interval)
    // measured: law 8.1 mrad, law + PD 2.7 mrad, PD alone 3.8 mrad; the law alone is what the planner
    // validated (and reproduces it exactly on the nominal run), the PD a stiffer layer on top.
    ExecutionOptions with_pd;
    with_pd.servo_pd = true;
    const auto [both, both_samples] = run(q0, with_pd, changed);
    ExecutionOptions pd_only;
    pd_only.feedback_law = false;
    const auto [pd, pd_samples] = run(q0, pd_only, changed);
    INFO("law + PD: " << both.message << "; tracking error " << both.max_tracking_error << " rad");
    INFO("PD only: " << pd.message << "; tracking error " << pd.max_tracking_error << " rad");
    CHECK(both.completed);
    CHECK(pd.completed);
    CHECK(law.max_tracking_error < 0.02);  // a tenth of the bridge's safety limit (0.2 rad)
    CHECK(both.max_tracking_error < law.max_tracking_error);
  }
}

TEST_CASE("stale commands hold the position where they went stale and report FAULT_STALE_COMMAND") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& plan = LedgePlan();
  SECTION("in the servo: one setpoint, then silence") {
    SimRobot robot(scenario, Fast());
    robot.Reset({plan.q.front(), plan.qd.front()});
    JointTorqueServo servo(scenario->limits());
    JointCommand c = CommandAt(plan, 0.0);
    c.time = robot.ReadState().time;
    servo.SetCommand(c);
    double stale_at = -1;
    Eigen::VectorXd q_stale;
    for (int k = 0; k < 400; ++k) {
      const RobotState s = robot.ReadState();
      robot.ApplyTorque(servo.Compute(s));
      if (stale_at < 0 && servo.mode() == ServoMode::kHolding) {
        stale_at = s.time;
        q_stale = s.q;
      }
      if (stale_at < 0) CHECK(servo.mode() == ServoMode::kExecuting);
    }
    REQUIRE(stale_at > 0);
    CHECK(stale_at > 0.050);
    CHECK(stale_at < 0.052);
    CHECK(servo.faults() == fault::kStaleCommand);
    CHECK_THAT(servo.fault_message(), Catch::Contains("stale"));
    CHECK(servo.active_command().q_des == q_stale);
    // 0.35 s later the arm still holds there (it lies on the ledge with its last feed-forward).
    CHECK((robot.ReadState().q - q_stale).cwiseAbs().maxCoeff() < 0.01);
    CHECK(robot.ReadState().qd.cwiseAbs().maxCoeff() < 0.05);
    // Later commands are ignored: the fault latches.
    servo.SetCommand(CommandAt(plan, plan.duration()));
    CHECK(servo.mode() == ServoMode::kHolding);
  }
  SECTION("in an execution: the setpoint stream stalls for 80 ms") {
    SimRobot robot(scenario, Fast());
    robot.Reset({plan.q.front(), plan.qd.front()});
    JointTorqueServo servo(scenario->limits());
    ExecutionOptions options;
    options.settle_seconds = 0.3;
    options.dropout_start = 0.2;
    options.dropout_duration = 0.08;
    double hold_at = -1;
    Eigen::VectorXd q_hold;
    const ExecutionReport r = ExecutePlan(robot, servo, plan, options, [&](const RobotState& s, const JointCommand& c, ServoMode m, int) {
      if (hold_at < 0 && m == ServoMode::kHolding) {
        hold_at = s.time;
        q_hold = c.q_des;
      }
    });
    INFO(r.message);
    CHECK_FALSE(r.completed);
    CHECK(r.fault_flags == fault::kStaleCommand);
    CHECK(hold_at == Approx(0.2 + 0.05).margin(2.5e-3));
    CHECK(r.duration == Approx(hold_at + 0.3).margin(2.5e-3));
    CHECK((robot.ReadState().q - q_hold).cwiseAbs().maxCoeff() < 0.01);
  }
  SECTION("a stream that never stalls longer than the timeout is fine") {
    SimRobot robot(scenario, Fast());
    robot.Reset({plan.q.front(), plan.qd.front()});
    JointTorqueServo servo(scenario->limits());
    ExecutionOptions options;
    options.settle_seconds = 0.1;
    options.dropout_start = 0.2;
    options.dropout_duration = 0.04;
    const ExecutionReport r = ExecutePlan(robot, servo, plan, options);
    INFO(r.message);
    CHECK(r.completed);
  }
}

TEST_CASE("a tracking error beyond the threshold holds the robot and reports FAULT_TRACKING_ERROR") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& plan = LedgePlan();
  SECTION("a setpoint far from the robot") {
    SimRobot robot(scenario, Fast());
    robot.Reset({plan.q.front(), plan.qd.front()});
    JointTorqueServo servo(scenario->limits());
    JointCommand c = CommandAt(plan, 0.0);
    c.q_des[1] += 0.3;  // 0.3 rad > 0.2 rad
    const RobotState s0 = robot.ReadState();
    c.time = s0.time;
    servo.SetCommand(c);
    const Eigen::VectorXd tau = servo.Compute(s0);
    CHECK(servo.mode() == ServoMode::kHolding);
    CHECK(servo.faults() == fault::kTrackingError);
    CHECK_THAT(servo.fault_message(), Catch::Contains("joint 2"));
    CHECK(servo.active_command().q_des == s0.q);  // holds where it is, not where it was sent
    CHECK((tau - c.tau_ff.cwiseMax(-scenario->limits().torque).cwiseMin(scenario->limits().torque)).norm() < 1e-12);
  }
  SECTION("a push on the arm during an execution") {
    SimRobot robot(scenario, Fast());
    robot.Reset({plan.q.front(), plan.qd.front()});
    JointTorqueServo servo(scenario->limits());
    // Joint 5 (limit 2 N·m) pushed up off the ledge by 6 N·m: more than the servo can resist.
    Eigen::VectorXd push = Eigen::VectorXd::Zero(5);
    push[4] = -6.0;
    robot.SetDisturbance(push);
    double hold_at = -1;
    const ExecutionReport r = ExecutePlan(robot, servo, plan, 0.2, [&](const RobotState& s, const JointCommand&, ServoMode m, int) {
      if (hold_at < 0 && m == ServoMode::kHolding) hold_at = s.time;
    });
    INFO(r.message);
    CHECK_FALSE(r.completed);
    CHECK(r.fault_flags == fault::kTrackingError);
    CHECK_THAT(r.message, Catch::Contains("tracking error") && Catch::Contains("joint 5"));
    CHECK(hold_at > 0);
    CHECK(hold_at < plan.duration());
    CHECK(r.max_tracking_error <= servo.options().tracking_error_limit + 0.01);
    CHECK(r.duration == Approx(hold_at + 0.2).margin(2.5e-3));
  }
  SECTION("a robot not at the plan's first state is refused") {
    SimRobot robot(scenario, Fast());
    Eigen::VectorXd q = plan.q.front();
    q[0] += 0.5;
    robot.Reset({q, Eigen::VectorXd::Zero(5)});
    JointTorqueServo servo(scenario->limits());
    const ExecutionReport r = ExecutePlan(robot, servo, plan, 0.1);
    CHECK_FALSE(r.completed);
    CHECK(r.fault_flags == fault::kPlanRefused);
    CHECK(r.ticks == 0);
    CHECK_THAT(r.message, Catch::Contains("first state"));
  }
}

TEST_CASE("CheckPlanLimits refuses plans beyond the robot's limits and names the problem") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& good = LedgePlan();
  REQUIRE(CheckPlanLimits(good, *scenario) == "");
  const JointLimits& lim = scenario->limits();
  const int mid = good.intervals() / 2;
  SECTION("torque") {
    ExecutablePlan p = good;
    p.u[mid][2] = lim.torque[2] * 1.01;
    const std::string m = CheckPlanLimits(p, *scenario);
    CHECK_THAT(m, Catch::Contains("torque limit") && Catch::Contains("joint3") && Catch::Contains("u[" + std::to_string(mid) + "]"));
  }
  SECTION("velocity") {
    ExecutablePlan p = good;
    p.qd[mid][0] = -lim.velocity[0] - 0.1;
    p.qd[mid + 1][0] = -lim.velocity[0] - 0.1;
    const std::string m = CheckPlanLimits(p, *scenario);
    CHECK_THAT(m, Catch::Contains("velocity limit") && Catch::Contains("joint1") && Catch::Contains("1 more"));
  }
  SECTION("joint range") {
    ExecutablePlan p = good;
    p.q.back()[3] = lim.q_max[3] + 0.01;
    CHECK_THAT(CheckPlanLimits(p, *scenario), Catch::Contains("joint range") && Catch::Contains("joint4"));
  }
  SECTION("NaN") {
    ExecutablePlan p = good;
    p.u[0][1] = std::numeric_limits<double>::quiet_NaN();
    CHECK_THAT(CheckPlanLimits(p, *scenario), Catch::Contains("u[0] is not finite"));
  }
  SECTION("wrong sizes") {
    ExecutablePlan p = good;
    p.q.pop_back();
    CHECK_THAT(CheckPlanLimits(p, *scenario), Catch::Contains("sizes"));
    ExecutablePlan w = good;
    w.u[3] = Eigen::VectorXd::Zero(4);
    CHECK_THAT(CheckPlanLimits(w, *scenario), Catch::Contains("u[3] has 4 entries"));
    ExecutablePlan e = good;
    e.u.clear();
    e.q.resize(1);
    e.qd.resize(1);
    CHECK_THAT(CheckPlanLimits(e, *scenario), Catch::Contains("no intervals"));
    ExecutablePlan d = good;
    d.dt = 0;
    CHECK_THAT(CheckPlanLimits(d, *scenario), Catch::Contains("dt"));
  }
  SECTION("a commanded feed-forward beyond the limits is refused by the servo too") {
    SimRobot robot(scenario, Fast());
    robot.Reset({good.q.front(), good.qd.front()});
    JointTorqueServo servo(lim);
    JointCommand c = CommandAt(good, 0.0);
    c.tau_ff[4] = lim.torque[4] * 2;
    const RobotState s = robot.ReadState();
    c.time = s.time;
    servo.SetCommand(c);
    const Eigen::VectorXd tau = servo.Compute(s);
    CHECK(servo.faults() == fault::kTorqueLimit);
    CHECK(servo.mode() == ServoMode::kHolding);
    CHECK((tau.cwiseAbs().array() <= lim.torque.array()).all());
  }
}

TEST_CASE("SimRobot clamps torques to the actuator limits and paces to wall time") {
  auto scenario = LedgeScenario();
  SimRobotOptions o;
  o.rate = 1000;
  o.realtime_factor = 1.0;
  SimRobot robot(scenario, o);
  CHECK(robot.period() == Approx(1e-3));
  Eigen::VectorXd tau = Eigen::VectorXd::Constant(5, 100.0);
  const auto wall0 = std::chrono::steady_clock::now();
  for (int k = 0; k < 100; ++k) robot.ApplyTorque(tau);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  CHECK(robot.ReadState().tau_measured == scenario->limits().torque);
  CHECK(robot.ReadState().time == Approx(0.1));
  CHECK(wall > 0.095);
  CHECK(wall < 0.3);
  CHECK_THROWS(SimRobot(scenario, SimRobotOptions{-1.0, 1.0}));
  CHECK_THROWS(SimRobot(scenario, SimRobotOptions{5.0, 1.0}));
  // Rate 0: the scenario's own timestep (the physics the planner validated its plans in).
  CHECK(SimRobot(scenario, SimRobotOptions{0.0, 0.0}).period() == scenario->model().opt.timestep);
}

namespace {

insat::plan_t ToPlanMessage(const ExecutablePlan& p, const Scenario& s, const std::string& task_id) {
  insat::plan_t m{};
  m.utime = 1;
  m.task_id = task_id;
  m.status = insat::plan_t::SOLVED;
  m.message = "test plan";
  m.scenario = s.name();
  m.scenario_path = test::ScenarioPath("planar_ledge");
  m.payload_mass = s.payload_mass();
  m.num_joints = s.dof();
  m.joint_names = s.joint_names();
  m.torque_limit.assign(s.limits().torque.data(), s.limits().torque.data() + s.dof());
  m.dt = p.dt;
  m.num_states = static_cast<int>(p.q.size());
  m.num_intervals = p.intervals();
  auto row = [](const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  for (int i = 0; i < m.num_states; ++i) {
    m.t.push_back(i * p.dt);
    m.q.push_back(row(p.q[i]));
    m.qd.push_back(row(p.qd[i]));
  }
  for (const auto& u : p.u) m.u.push_back(row(u));
  m.contact.assign(m.num_intervals, 0);
  m.num_surfaces = 0;
  return m;
}

// What the test hears from the bridge.
struct Listener {
  struct Status {
    double wall;
    insat::robot_status_t msg;
  };
  std::vector<Status> status;
  std::vector<insat::execution_t> executions;
  int commands = 0;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  void OnStatus(const lcm::ReceiveBuffer*, const std::string&, const insat::robot_status_t* m) {
    status.push_back({std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), *m});
  }
  void OnExecution(const lcm::ReceiveBuffer*, const std::string&, const insat::execution_t* m) { executions.push_back(*m); }
  void OnCommand(const lcm::ReceiveBuffer*, const std::string&, const insat::robot_command_t*) { ++commands; }
};

// LCM queues at most 30 undispatched messages per subscription and drops the rest (LCM 1.3's
// default): with --realtime-factor 0 a bridge publishes an execution's ~100 statuses within a few
// milliseconds, and a test process that is descheduled meanwhile (a loaded machine, a sanitizer
// build) lost the last of them, the hold's (seen on this VM beside two fuzzers and a build).
constexpr int kHearEveryMessage = 1 << 20;

template <typename Pred>
bool HandleUntil(lcm::LCM& lcm, Pred done, double seconds) {  // seconds × INSAT_TEST_TIME_SCALE (Scaled)
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(test::Scaled(seconds));
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    lcm.handleTimeout(20);
  }
  return true;
}

}  // namespace

TEST_CASE("insat-bridge over LCM: refuses, queues, executes, reports at >= 200 Hz, stops on SIGTERM", "[lcm]") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& plan = LedgePlan();
  const int pid = static_cast<int>(getpid());
  const std::string url = "udpm://239.255.76.67:" + std::to_string(7700 + pid % 250) + "?ttl=0";  // this host only
  const std::string prefix = "RBT" + std::to_string(pid) + "_";
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("robot_bridge_test_" + std::to_string(pid));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);

  lcm::LCM lcm(service::WithReceiveBuffer(url));  // as the programs do (server/channels.h)
  REQUIRE(lcm.good());
  Listener heard;
  // Every message is judged: no subscription may drop one behind LCM's queue of 30 (kHearEveryMessage).
  service::Subscribe<&Listener::OnStatus>(lcm, prefix + "ROBOT_STATUS", &heard)->setQueueCapacity(kHearEveryMessage);
  service::Subscribe<&Listener::OnExecution>(lcm, prefix + "ROBOT_EXECUTION", &heard)->setQueueCapacity(kHearEveryMessage);
  service::Subscribe<&Listener::OnCommand>(lcm, prefix + "ROBOT_COMMAND", &heard)->setQueueCapacity(kHearEveryMessage);

  const std::string log_dir = (dir / "logs").string(), out = (dir / "bridge.out").string();
  test::ChildProcess bridge(INSAT_BRIDGE_EXE, {"--lcm-url", url, "--channel-prefix", prefix, "--log-dir", log_dir, "--settle", "0.3"},
                            out);
  auto bridge_output = [&] { return bridge.log(); };

  // Ready: the idle heartbeat.
  REQUIRE(HandleUntil(lcm, [&] { return !heard.status.empty(); }, 10.0));
  CHECK(heard.status.back().msg.mode == +insat::robot_status_t::IDLE);

  // Garbage and an unsolved plan on the plan channel: logged, ignored.
  const std::string garbage = "not an lcm message";
  lcm.publish(prefix + "INSAT_PLAN", garbage.data(), garbage.size());
  insat::plan_t unsolved{};
  unsolved.task_id = "unsolved";
  unsolved.status = insat::plan_t::TIMEOUT;
  lcm.publish(prefix + "INSAT_PLAN", &unsolved);
  // A plan beyond joint 3's torque limit: refused with the reason.
  ExecutablePlan bad = plan;
  bad.u[3][2] = scenario->limits().torque[2] * 1.5;
  const insat::plan_t bad_msg = ToPlanMessage(bad, *scenario, "too-strong");
  lcm.publish(prefix + "INSAT_PLAN", &bad_msg);
  // Two good plans back to back: the second is queued behind the first.
  const insat::plan_t a = ToPlanMessage(plan, *scenario, "plan-a"), b = ToPlanMessage(plan, *scenario, "plan-b");
  lcm.publish(prefix + "INSAT_PLAN", &a);
  lcm.publish(prefix + "INSAT_PLAN", &b);
  INFO(bridge_output());
  REQUIRE(HandleUntil(lcm, [&] { return heard.executions.size() >= 3; }, 15.0));
  REQUIRE(heard.executions.size() == 3);
  CHECK(heard.executions[0].task_id == "too-strong");
  CHECK_FALSE(heard.executions[0].completed);
  CHECK(heard.executions[0].fault_flags == +insat::robot_status_t::FAULT_PLAN_REFUSED);
  CHECK_THAT(heard.executions[0].message, Catch::Contains("torque limit") && Catch::Contains("joint3"));
  const Eigen::VectorXd plan_rms = plan.RmsTorque();
  for (int k = 1; k <= 2; ++k) {
    const insat::execution_t& e = heard.executions[k];
    INFO(e.task_id << ": " << e.message);
    CHECK(e.task_id == (k == 1 ? "plan-a" : "plan-b"));
    CHECK(e.completed);
    CHECK(e.fault_flags == 0);
    CHECK(e.duration == Approx(plan.duration() + 0.3).margin(2e-3));
    CHECK(e.max_tracking_error < 0.01);
    REQUIRE(e.num_joints == 5);
    for (int j = 0; j < 5; ++j) {  // the tolerance of the in-process case above (5 % + 0.5 % of τ_lim)
      CHECK(std::abs(e.rms_torque[j] - plan_rms[j]) <= 0.05 * plan_rms[j] + 0.005 * LedgeScenario()->limits().torque[j]);
    }
    // ROBOT_STATUS during the execution, real time: >= 200 Hz in wall time, executed torques within the limits.
    std::vector<const Listener::Status*> mine;
    for (const auto& s : heard.status) {
      if (s.msg.task_id == e.task_id) mine.push_back(&s);
    }
    REQUIRE(mine.size() > 10);
    const double span = mine.back()->wall - mine.front()->wall;
    const double rate = (mine.size() - 1) / span;
    INFO("status messages " << mine.size() << " over " << span << " s wall: " << rate << " Hz");
    CHECK(rate >= 200.0);
    CHECK(span == Approx(plan.duration() + 0.3).margin(0.3));  // paced to wall time (shared CI cores: loose)
    bool executing = false;
    for (const auto* s : mine) {
      executing |= s->msg.mode == insat::robot_status_t::EXECUTING;
      REQUIRE(s->msg.num_joints == 5);
      for (int j = 0; j < 5; ++j) CHECK(std::abs(s->msg.tau_measured[j]) <= scenario->limits().torque[j] + 1e-12);
    }
    CHECK(executing);
    // The log.
    std::ifstream log(std::filesystem::path(log_dir) / (e.task_id + ".execution.json"));
    REQUIRE(log.good());
    const nlohmann::json j = nlohmann::json::parse(log);
    CHECK(j["completed"] == true);
    CHECK(j["rms_torque"].size() == 5);
    CHECK(j["rms_torque"][0].get<double>() == Approx(e.rms_torque[0]));
    CHECK(j["series"].size() >= mine.size() - 2);
  }
  CHECK(heard.commands >= 200);
  // plan-b started after plan-a had ended (queued, not dropped, not overlapping).
  {
    double a_last = 0, b_first = 1e9;
    for (const auto& s : heard.status) {
      if (s.msg.task_id == "plan-a") a_last = std::max(a_last, s.wall);
      if (s.msg.task_id == "plan-b") b_first = std::min(b_first, s.wall);
    }
    CHECK(b_first >= a_last);
  }

  // SIGTERM during an execution: it stops within 2 s and reports the stopped execution.
  const insat::plan_t c = ToPlanMessage(plan, *scenario, "plan-c");
  lcm.publish(prefix + "INSAT_PLAN", &c);
  REQUIRE(HandleUntil(lcm, [&] { return !heard.status.empty() && heard.status.back().msg.task_id == "plan-c"; }, 10.0));
  const auto t_kill = std::chrono::steady_clock::now();
  bridge.Signal(SIGTERM);
  while (!bridge.WaitExit(0.0) && std::chrono::steady_clock::now() - t_kill < std::chrono::seconds(3)) {
    lcm.handleTimeout(10);
  }
  const double stop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
  REQUIRE(bridge.WaitExit(0.0));
  CHECK(stop_seconds < 2.0);
  CHECK(bridge.exit_code() == 0);
  HandleUntil(lcm, [&] { return heard.executions.size() >= 4; }, 0.5);
  REQUIRE(heard.executions.size() == 4);
  CHECK(heard.executions[3].task_id == "plan-c");
  CHECK_FALSE(heard.executions[3].completed);
  CHECK_THAT(heard.executions[3].message, Catch::Contains("stopped"));
  const std::string output = bridge_output();
  CHECK_THAT(output, Catch::Contains("malformed message"));
  CHECK_THAT(output, Catch::Contains("unsolved"));
  CHECK_THAT(output, Catch::Contains("task plan-a: completed"));
  std::filesystem::remove_all(dir);
}

namespace {
// One insat-bridge process with `args` on its own port and prefix, and what the test hears from it.
struct BridgeUnderTest {
  std::string url, prefix;
  std::unique_ptr<lcm::LCM> lcm;
  Listener heard;
  std::unique_ptr<test::ChildProcess> process;

  BridgeUnderTest(const std::string& name, int port_offset, std::vector<std::string> args) {
    const int pid = static_cast<int>(getpid());
    url = "udpm://239.255.76.67:" + std::to_string(7950 + (pid + port_offset) % 40) + "?ttl=0";  // this host only
    prefix = "RBF" + std::to_string(pid) + name + "_";
    lcm = std::make_unique<lcm::LCM>(service::WithReceiveBuffer(url));  // as the programs do
    REQUIRE(lcm->good());
    service::Subscribe<&Listener::OnStatus>(*lcm, prefix + "ROBOT_STATUS", &heard)->setQueueCapacity(kHearEveryMessage);
    service::Subscribe<&Listener::OnExecution>(*lcm, prefix + "ROBOT_EXECUTION", &heard)->setQueueCapacity(kHearEveryMessage);
    args.insert(args.begin(), {"--lcm-url", url, "--channel-prefix", prefix, "--realtime-factor", "0", "--settle", "0.2"});
    const auto log = std::filesystem::temp_directory_path() / ("robot_bridge_fault_" + std::to_string(pid) + name + ".out");
    process = std::make_unique<test::ChildProcess>(INSAT_BRIDGE_EXE, args, log.string());
    REQUIRE(HandleUntil(*lcm, [&] { return !heard.status.empty(); }, 10.0));  // the idle heartbeat: up
  }
  // Publishes the plan and waits for its execution_t.
  const insat::execution_t& Run(const insat::plan_t& plan) {
    const std::size_t before = heard.executions.size();
    lcm->publish(prefix + "INSAT_PLAN", &plan);
    INFO(process->log());
    REQUIRE(HandleUntil(*lcm, [&] { return heard.executions.size() > before; }, 30.0));
    HandleUntil(*lcm, [] { return false; }, 0.1);  // the final status after it
    return heard.executions.back();
  }
  // The ROBOT_STATUS messages of one task.
  std::vector<insat::robot_status_t> StatusOf(const std::string& task_id) const {
    std::vector<insat::robot_status_t> out;
    for (const auto& s : heard.status) {
      if (s.msg.task_id == task_id) out.push_back(s.msg);
    }
    return out;
  }
};

// After a fault the robot holds: the statuses from the hold on are HOLDING, still, and within the limits.
void CheckHolds(const std::vector<insat::robot_status_t>& status, const Scenario& s) {
  auto hold = std::find_if(status.begin(), status.end(), [](const auto& m) { return m.mode == +insat::robot_status_t::HOLDING; });
  REQUIRE(hold != status.end());
  const std::vector<double> q_hold = hold->q;
  int holding = 0;
  for (auto it = hold; it != status.end(); ++it) {
    if (it->mode != +insat::robot_status_t::HOLDING) continue;
    ++holding;
    for (int j = 0; j < s.dof(); ++j) {
      CHECK(std::abs(it->q[j] - q_hold[j]) < 0.02);
      CHECK(std::abs(it->tau_measured[j]) <= s.limits().torque[j] + 1e-9);
    }
  }
  CHECK(holding >= 10);  // ~0.2 s of --settle at the 250 Hz status rate
}
}  // namespace

TEST_CASE("insat-bridge faults end in a hold, are reported with their reason, and the next plan runs", "[lcm]") {
  auto scenario = LedgeScenario();
  const ExecutablePlan& plan = LedgePlan();
  const insat::plan_t good = ToPlanMessage(plan, *scenario, "good");
  REQUIRE((plan.q.back() - plan.q.front()).cwiseAbs().maxCoeff() > 0.09);  // its end is 0.1 rad from its start

  SECTION("--continuous: a plan that starts away from the robot; NaN torques") {
    // A start tolerance (the tracking error limit) of 0.05 rad; the plan tracks within 0.01.
    BridgeUnderTest bridge("c", 0, {"--continuous", "--tracking-error-limit", "0.05"});
    const insat::execution_t first = bridge.Run(good);
    INFO(first.message);
    CHECK(first.completed);
    // The robot is at the plan's end now: the same plan again starts 0.1 rad away.
    insat::plan_t again = good;
    again.task_id = "again";
    const insat::execution_t refused = bridge.Run(again);
    CHECK_FALSE(refused.completed);
    CHECK(refused.fault_flags == +insat::robot_status_t::FAULT_PLAN_REFUSED);
    CHECK_THAT(refused.message, Catch::Contains("from the plan's first state"));
    // NaN in a torque: refused before it reaches the robot.
    insat::plan_t nan_plan = good;
    nan_plan.task_id = "nan";
    nan_plan.u[5][1] = std::nan("");
    const insat::execution_t nan_refused = bridge.Run(nan_plan);
    CHECK_FALSE(nan_refused.completed);
    CHECK(nan_refused.fault_flags == +insat::robot_status_t::FAULT_PLAN_REFUSED);
    CHECK_THAT(nan_refused.message, Catch::Contains("finite"));
    // A plan for another robot: refused, naming both robots' joints (the state kept is planar_ledge's).
    {
      const Scenario tube = Scenario::Load(test::ScenarioPath("hyper9_tube_step"));
      ExecutablePlan other;
      other.dt = plan.dt;
      other.q.assign(3, tube.start().q);
      other.qd.assign(3, Eigen::VectorXd::Zero(tube.dof()));
      other.u.assign(2, Eigen::VectorXd::Zero(tube.dof()));
      insat::plan_t other_msg = ToPlanMessage(other, tube, "other-robot");
      other_msg.scenario_path = test::ScenarioPath("hyper9_tube_step");
      const insat::execution_t other_refused = bridge.Run(other_msg);
      CHECK_FALSE(other_refused.completed);
      CHECK(other_refused.fault_flags == +insat::robot_status_t::FAULT_PLAN_REFUSED);
      CHECK_THAT(other_refused.message, Catch::Contains("--continuous") && Catch::Contains(tube.joint_names().back()) &&
                                            Catch::Contains(scenario->joint_names().front()));
    }
    // The next plan, from where the robot is (holding the plan's last state): runs.
    ExecutablePlan hold = plan;
    for (auto& q : hold.q) q = plan.q.back();
    for (auto& qd : hold.qd) qd.setZero();
    for (auto& u : hold.u) u = plan.u.back();
    const insat::execution_t next = bridge.Run(ToPlanMessage(hold, *scenario, "next"));
    INFO(next.message);
    CHECK(next.completed);
    CHECK(next.fault_flags == 0);
    CHECK(next.final_error < 0.02);
  }
  SECTION("the setpoint stream stalls: the watchdog holds; then the next plan runs") {
    BridgeUnderTest bridge("d", 1, {"--command-dropout", "0.2", "0.08"});
    const insat::execution_t stalled = bridge.Run(good);
    INFO(stalled.message);
    CHECK_FALSE(stalled.completed);
    CHECK(stalled.fault_flags == +insat::robot_status_t::FAULT_STALE_COMMAND);
    CHECK_THAT(stalled.message, Catch::Contains("stale"));
    CheckHolds(bridge.StatusOf("good"), *scenario);
    insat::plan_t next = good;
    next.task_id = "next";
    const insat::execution_t after = bridge.Run(next);
    INFO(after.message);
    CHECK(after.completed);
    CHECK(after.fault_flags == 0);
  }
  SECTION("a motion the arm cannot follow: the tracking error holds the robot; then the next plan runs") {
    BridgeUnderTest bridge("t", 2, {});
    // Joint 1 raised 0.4 rad in 0.5 s (lifting the arm off the ledge) with the start's torques: within
    // every limit the bridge checks, but beyond what the torque-limited arm can do.
    ExecutablePlan lift = plan;
    const int T = lift.intervals();
    for (int k = 0; k <= T; ++k) {
      lift.q[k] = plan.q.front();
      lift.q[k][0] += 0.4 * k / T;
      lift.qd[k].setZero();
      lift.qd[k][0] = 0.4 / (T * lift.dt);
    }
    for (auto& u : lift.u) u = plan.u.front();
    const insat::execution_t lifted = bridge.Run(ToPlanMessage(lift, *scenario, "lift"));
    INFO(lifted.message);
    CHECK_FALSE(lifted.completed);
    CHECK(lifted.fault_flags == +insat::robot_status_t::FAULT_TRACKING_ERROR);
    CHECK_THAT(lifted.message, Catch::Contains("tracking error"));
    CheckHolds(bridge.StatusOf("lift"), *scenario);
    const insat::execution_t next = bridge.Run(good);
    INFO(next.message);
    CHECK(next.completed);
    CHECK(next.fault_flags == 0);
  }
}

namespace {

std::string ReadText(const std::string& file) {
  std::ifstream f(file);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A number as the table prints it (2 decimals).
std::string fmt2(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", x);
  return buf;
}

// RMS of joint j's torque in a plan.json (u held per interval).
double PlanRms(const nlohmann::json& plan, int j) {
  double sum = 0.0;
  for (const auto& u : plan["u"]) sum += u[j].get<double>() * u[j].get<double>();
  return std::sqrt(sum / static_cast<double>(plan["u"].size()));
}

// A Gen3 plan of the free-space twin of gen3_cabinets, by the baseline planner through the
// insat-plan command (a few seconds): a real 7-DoF plan.json to execute.
const std::filesystem::path& BaselinePlanFile() {
  static const std::filesystem::path file = [] {
    const auto dir = std::filesystem::temp_directory_path() / ("robot_bridge_plan_" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    const auto out = dir / "base.json";
    const int rc = test::RunProgram(INSAT_PLAN_EXE,
                                    {test::ScenarioPath("gen3_cabinets_freespace"), "--planner", "baseline", "--quiet", "--out",
                                     out.string()},
                                    (dir / "insat-plan.log").string(), 300.0);
    INFO(ReadText((dir / "insat-plan.log").string()));
    REQUIRE(rc == 0);
    return out;
  }();
  return file;
}

nlohmann::json ReadJson(const std::filesystem::path& file) {
  std::ifstream f(file);
  INFO(file);
  REQUIRE(f.good());
  return nlohmann::json::parse(f);
}

// The one execution log a bridge wrote into `dir`.
nlohmann::json OnlyLog(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> logs;
  if (std::filesystem::exists(dir)) {
    for (const auto& e : std::filesystem::directory_iterator(dir)) logs.push_back(e.path());
  }
  REQUIRE(logs.size() == 1);
  return ReadJson(logs.front());
}

struct Run {
  int rc;
  std::string output;
};

Run Execute(const std::string& url, const std::string& prefix, const std::vector<std::string>& args, const std::string& log,
            const std::string& bridge_timeout = "10") {
  std::vector<std::string> argv{"--lcm-url", url, "--channel-prefix", prefix, "--answer-timeout", bridge_timeout, "execute"};
  argv.insert(argv.end(), args.begin(), args.end());
  const int rc = test::RunProgram(INSAT_CLIENT_EXE, argv, log, 120.0);
  return {rc, ReadText(log)};
}

}  // namespace

TEST_CASE("insat-client execute: a stored Gen3 plan.json on insat-bridge, as is and with --scenario", "[lcm]") {
  const std::filesystem::path plan_file = BaselinePlanFile();
  const nlohmann::json plan = ReadJson(plan_file);
  REQUIRE(plan["status"] == "solved");
  const int n = static_cast<int>(plan["joint_names"].size());
  REQUIRE(n == 7);
  const int pid = static_cast<int>(getpid());
  const std::string url = "udpm://239.255.76.67:" + std::to_string(7700 + (pid + 125) % 250) + "?ttl=0";  // this host only
  const std::string prefix = "EXE" + std::to_string(pid) + "_";
  const auto dir = std::filesystem::temp_directory_path() / ("robot_bridge_execute_" + std::to_string(pid));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::vector<std::string> bridge_args{"--lcm-url", url, "--channel-prefix", prefix, "--realtime-factor", "0", "--settle", "0.2"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = bridge_args;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  // The per-joint RMS the client wrote is the bridge's log's, exactly, and finite.
  auto check_same_rms = [&](const nlohmann::json& out, const nlohmann::json& log) {
    REQUIRE(out["rms_torque"].size() == static_cast<size_t>(n));
    REQUIRE(log["rms_torque"].size() == static_cast<size_t>(n));
    double sum = 0.0;
    for (int j = 0; j < n; ++j) {
      const double r = out["rms_torque"][j].get<double>();
      CHECK(std::isfinite(r));
      CHECK(r >= 0.0);
      CHECK(r == log["rms_torque"][j].get<double>());
      sum += r;
    }
    CHECK(out["rms_torque_sum"].get<double>() == Approx(sum).epsilon(1e-12));
    CHECK(out["max_torque_ratio"].get<double>() == log["max_torque_ratio"].get<double>());
    CHECK(out["max_tracking_error"].get<double>() == log["max_tracking_error"].get<double>());
    CHECK(out["task_id"] == log["task_id"]);
  };

  // 1. On the plan's own scenario.
  nlohmann::json own;
  {
    const auto logs = dir / "logs-own";
    test::ChildProcess bridge(INSAT_BRIDGE_EXE, with({"--log-dir", logs.string()}), (dir / "bridge-own.log").string());
    const Run r = Execute(url, prefix, {plan_file.string(), "--wait", "--out", (dir / "own.json").string()}, (dir / "client-own.log").string());
    INFO(r.output);
    INFO(bridge.log());
    REQUIRE(r.rc == 0);
    own = ReadJson(dir / "own.json");
    const nlohmann::json log = OnlyLog(logs);
    CHECK(own["completed"] == true);
    CHECK(own["scenario"] == "gen3_cabinets_freespace");
    CHECK(log["scenario"] == "gen3_cabinets_freespace");
    CHECK(log["scenario_override"] == "");
    check_same_rms(own, log);
    // The plan was validated in this physics: the executed torques are the plan's.
    for (int j = 0; j < n; ++j) {
      const double planned = PlanRms(plan, j);
      CHECK(std::abs(own["rms_torque"][j].get<double>() - planned) <= 0.05 * planned + 0.05);
    }
    CHECK(own["max_tracking_error"].get<double>() < 0.02);
    // The printed table: one line per joint and the sum.
    CHECK_THAT(r.output, Catch::Contains("completed on gen3_cabinets_freespace") && Catch::Contains("joint_7") &&
                             Catch::Contains("sum"));
    // A rerun of the same file gets another task id: no collision, another log.
    const Run again = Execute(url, prefix, {plan_file.string(), "--wait"}, (dir / "client-own2.log").string());
    CHECK(again.rc == 0);
    size_t count = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(logs)) ++count;
    CHECK(count == 2);
  }

  // 2. --scenario: a copy of the free-space twin under another model name and with a 1 kg payload;
  //    the plan's 2.5 kg are applied, so the torques are those of run 1.
  {
    std::ifstream in(test::ScenarioPath("gen3_cabinets_freespace"));
    std::stringstream text;
    text << in.rdbuf();
    std::string xml = text.str();
    auto replace = [&](const std::string& from, const std::string& to) {
      const auto at = xml.find(from);
      REQUIRE(at != std::string::npos);
      xml.replace(at, from.size(), to);
    };
    replace("model=\"gen3_cabinets_freespace\"", "model=\"gen3_freespace_copy\"");
    replace("mass=\"2.5\"", "mass=\"1.0\"");
    // MuJoCo resolves an include against the including file's directory, also an absolute path.
    const auto robot = std::filesystem::relative(test::SourceDir() / "configs" / "robots" / "gen3.xml", dir);
    replace("file=\"../robots/gen3.xml\"", "file=\"" + robot.string() + "\"");
    const auto copy = dir / "gen3_freespace_copy.xml";
    std::ofstream(copy) << xml;
    const auto logs = dir / "logs-copy";
    test::ChildProcess bridge(INSAT_BRIDGE_EXE, with({"--log-dir", logs.string(), "--scenario", copy.string()}),
                              (dir / "bridge-copy.log").string());
    const Run r = Execute(url, prefix, {plan_file.string(), "--wait", "--out", (dir / "copy.json").string()}, (dir / "client-copy.log").string());
    INFO(r.output);
    INFO(bridge.log());
    REQUIRE(r.rc == 0);
    const nlohmann::json out = ReadJson(dir / "copy.json");
    const nlohmann::json log = OnlyLog(logs);
    CHECK(out["completed"] == true);
    CHECK(out["scenario"] == "gen3_freespace_copy");
    CHECK(out["plan_scenario"] == "gen3_cabinets_freespace");
    CHECK(log["scenario"] == "gen3_freespace_copy");
    CHECK(log["scenario_override"] == copy.string());
    CHECK(log["plan_scenario"] == "gen3_cabinets_freespace");
    CHECK(log["payload_mass"].get<double>() == 2.5);
    check_same_rms(out, log);
    for (int j = 0; j < n; ++j) {
      // With 1 kg joint 2 would need ~9 N·m less; the same model at 2.5 kg gives run 1's torques.
      CHECK(out["rms_torque"][j].get<double>() == Approx(own["rms_torque"][j].get<double>()).epsilon(1e-3).margin(1e-3));
    }
    CHECK_THAT(bridge.log(), Catch::Contains("gen3_freespace_copy") && Catch::Contains("instead of"));
  }

  // 3. --scenario with another robot: refused with the reason, and the bridge keeps serving.
  {
    test::ChildProcess bridge(INSAT_BRIDGE_EXE, with({"--scenario", test::ScenarioPath("planar_ledge")}),
                              (dir / "bridge-ledge.log").string());
    for (int k = 0; k < 2; ++k) {
      const Run r = Execute(url, prefix, {plan_file.string(), "--wait", "--out", (dir / "ledge.json").string()},
                            (dir / "client-ledge.log").string());
      INFO(r.output);
      INFO(bridge.log());
      CHECK(r.rc == 9);
      CHECK_THAT(r.output, Catch::Contains("REFUSED") && Catch::Contains("7 joints") && Catch::Contains("planar_ledge"));
      const nlohmann::json out = ReadJson(dir / "ledge.json");
      CHECK(out["refused"] == true);
      CHECK(out["completed"] == false);
      CHECK(out["rms_torque"].empty());
      CHECK(bridge.running());
    }
    CHECK_THAT(bridge.log(), Catch::Contains("REFUSED"));
  }

  // 4. Bad input and no bridge: clear errors, nothing executed.
  {
    const std::string nobody = prefix + "NOBODY_";
    Run r = Execute(url, nobody, {plan_file.string(), "--wait"}, (dir / "client-none.log").string(), "1");
    INFO(r.output);
    CHECK(r.rc == 8);
    CHECK_THAT(r.output, Catch::Contains("no insat-bridge heard") && Catch::Contains("within 1 s") &&
                             Catch::Contains("nothing was executed"));

    nlohmann::json unsolved = plan;
    unsolved["status"] = "timeout";
    unsolved["message"] = "time limit reached";
    for (const char* key : {"t", "q", "qd", "u", "contact"}) unsolved[key] = nlohmann::json::array();
    std::ofstream(dir / "unsolved.json") << unsolved.dump();
    r = Execute(url, prefix, {(dir / "unsolved.json").string(), "--wait"}, (dir / "client-unsolved.log").string());
    CHECK(r.rc == 1);
    CHECK_THAT(r.output, Catch::Contains("no plan to execute") && Catch::Contains("'timeout'"));

    std::ofstream(dir / "garbage.json") << "{ not json";
    r = Execute(url, prefix, {(dir / "garbage.json").string(), "--wait"}, (dir / "client-garbage.log").string());
    CHECK(r.rc == 1);
    CHECK_THAT(r.output, Catch::Contains("not a plan.json") && Catch::Contains("not JSON"));

    nlohmann::json broken = plan;
    broken["u"][3].erase(0);
    std::ofstream(dir / "broken.json") << broken.dump();
    r = Execute(url, prefix, {(dir / "broken.json").string(), "--wait"}, (dir / "client-broken.log").string());
    CHECK(r.rc == 1);
    CHECK_THAT(r.output, Catch::Contains("'u[3]'"));

    r = Execute(url, prefix, {(dir / "missing.json").string(), "--wait"}, (dir / "client-missing.log").string());
    CHECK(r.rc == 1);
    CHECK_THAT(r.output, Catch::Contains("no such file"));

    r = Execute(url, prefix, {plan_file.string(), "--out", (dir / "x.json").string()}, (dir / "client-nowait.log").string());
    CHECK(r.rc == 1);
    CHECK_THAT(r.output, Catch::Contains("--out needs --wait"));
  }

  // 5. A bridge that is heard but never executes it (here: only its heartbeat, published by the
  //    test): the timeout says that nothing was executed.
  {
    lcm::LCM lcm(service::WithReceiveBuffer(url));  // as the programs do
    REQUIRE(lcm.good());
    const std::string silent = prefix + "SILENT_";
    test::ChildProcess client(INSAT_CLIENT_EXE,
                              {"--lcm-url", url, "--channel-prefix", silent, "execute", plan_file.string(), "--wait", "--timeout", "1.5"},
                              (dir / "client-silent.log").string());
    insat::robot_status_t heartbeat{};
    heartbeat.mode = insat::robot_status_t::IDLE;
    const auto t0 = std::chrono::steady_clock::now();
    while (!client.WaitExit(0.02) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20)) {
      lcm.publish(silent + "ROBOT_STATUS", &heartbeat);
    }
    REQUIRE(client.WaitExit(0.0));
    INFO(client.log());
    CHECK(client.exit_code() == 8);
    CHECK_THAT(client.log(), Catch::Contains("within 1.5 s") && Catch::Contains("nothing was executed"));
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE("scripts/table1: two bridges, the table's numbers are the execution logs'", "[lcm]") {
  const std::filesystem::path plan_file = BaselinePlanFile();
  const int pid = static_cast<int>(getpid());
  const auto dir = std::filesystem::temp_directory_path() / ("robot_bridge_table1_" + std::to_string(pid));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string build = std::filesystem::path(INSAT_BRIDGE_EXE).parent_path().parent_path().string();
  // The free-space plan executed among the cabinets (the reverse of the paper's direction).
  const int rc = test::RunProgram("/usr/bin/python3",
                                  {(test::SourceDir() / "scripts" / "table1").string(), plan_file.string(), "--freespace",
                                   test::ScenarioPath("gen3_cabinets"), "--build-dir", build, "--port",
                                   std::to_string(7700 + (pid + 60) % 250), "--work-dir", (dir / "work").string(), "--out",
                                   (dir / "table1.md").string(), "--json", (dir / "table1.json").string()},
                                  (dir / "table1.log").string(), 120.0);
  INFO(ReadText((dir / "table1.log").string()));
  REQUIRE(rc == 0);
  const nlohmann::json t = ReadJson(dir / "table1.json");
  const std::string md = ReadText((dir / "table1.md").string());
  for (const char* run : {"braced", "freespace"}) {
    INFO(run);
    const nlohmann::json& r = t["runs"][run];
    // The committed JSON names the work directory as "<work-dir>" (no path of this machine).
    std::string log_file = r["log_file"].get<std::string>();
    REQUIRE(log_file.rfind("<work-dir>/", 0) == 0);
    log_file = (dir / "work").string() + log_file.substr(std::string("<work-dir>").size());
    const nlohmann::json log = ReadJson(log_file);
    CHECK(r["rms_torque"] == log["rms_torque"]);
    CHECK(r["scenario"] == log["scenario"]);
    double sum = 0.0;
    for (const auto& x : log["rms_torque"]) {
      CHECK(std::isfinite(x.get<double>()));
      sum += x.get<double>();
    }
    CHECK(t["totals_rms_torque_sum"][run].get<double>() == Approx(sum).epsilon(1e-12));
    CHECK_THAT(md, Catch::Contains(fmt2(sum)));
  }
  CHECK(t["runs"]["braced"]["scenario"] == "gen3_cabinets_freespace");
  CHECK(t["runs"]["freespace"]["scenario"] == "gen3_cabinets");
  CHECK(t["runs"]["braced"]["completed"] == true);
  for (int j = 0; j < 7; ++j) {
    CHECK(t["per_joint_difference"][j].get<double>() ==
          Approx(t["runs"]["braced"]["rms_torque"][j].get<double>() - t["runs"]["freespace"]["rms_torque"][j].get<double>()));
  }
  // Whether the run among the cabinets completed, the table says so.
  if (t["runs"]["freespace"]["completed"] == false) CHECK_THAT(md, Catch::Contains("did not complete"));
  CHECK_THAT(md, Catch::Contains("| **total** (sum over joints) |") && Catch::Contains("joint_7") && Catch::Contains("66.86"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("insat-bridge --perturb-start --payload-scale --friction-scale: the plan's law completes within the limits", "[lcm]") {
  // The ledge plan as insat-plan writes it, with its feedback law.
  const int pid = static_cast<int>(getpid());
  const auto dir = std::filesystem::temp_directory_path() / ("robot_bridge_perturbed_" + std::to_string(pid));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  auto scenario = LedgeScenario();
  InsatPlanner planner(scenario);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(60));
  REQUIRE(result.solved());
  nlohmann::json plan = PlanToJson(result, *scenario, InsatOptions::Defaults());
  REQUIRE(plan.contains("feedback"));
  plan["scenario_file"] = test::ScenarioPath("planar_ledge");
  const auto plan_file = dir / "ledge.json";
  std::ofstream(plan_file) << plan.dump(1);

  const std::string url = "udpm://239.255.76.67:" + std::to_string(7700 + (pid + 175) % 250) + "?ttl=0";  // this host only
  const std::string prefix = "PRT" + std::to_string(pid) + "_";
  const auto logs = dir / "logs";
  test::ChildProcess bridge(INSAT_BRIDGE_EXE,
                            {"--lcm-url", url, "--channel-prefix", prefix, "--realtime-factor", "0", "--settle", "0.3", "--log-dir",
                             logs.string(), "--perturb-start", "0.001", "--payload-scale", "1.05", "--friction-scale", "0.8"},
                            (dir / "bridge.log").string());
  const Run r = Execute(url, prefix, {plan_file.string(), "--wait", "--out", (dir / "out.json").string()}, (dir / "client.log").string());
  INFO(r.output);
  INFO(bridge.log());
  REQUIRE(r.rc == 0);
  const nlohmann::json out = ReadJson(dir / "out.json");
  CHECK(out["completed"] == true);
  CHECK(out["max_torque_ratio"].get<double>() <= 1.0 + 1e-12);
  CHECK(out["final_error"].get<double>() <= 0.02);
  CHECK(out["max_tracking_error"].get<double>() < 0.05);
  const nlohmann::json log = OnlyLog(logs);
  CHECK(log["rate"].get<double>() == Approx(500.0));  // the scenario's own 2 ms timestep
  CHECK_THAT(bridge.log(), Catch::Contains("start perturbed by 0.001 rad per joint"));
}
