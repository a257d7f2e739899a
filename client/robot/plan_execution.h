#pragma once
// Executing a plan on a RobotInterface through the JointTorqueServo.
//
// ExecutablePlan is the bridge's view of a plan (plan_t / Trajectory): T+1 states q, q̇ at t = i·dt
// and T torques u, each held over its interval (zero-order hold, as the planner integrated them).
// CommandAt(plan, t) is the setpoint at plan time t: q, q̇ linearly interpolated inside the interval,
// u held; after the end the final state with the last u (the goal is held by the torque that the
// planner's goal-hold intervals end with).
//
// A plan with a feedback law (plan_t.K, Trajectory::feedback) is executed by that law, as the planner
// validated it: at the start of every control interval k, u_k = clamp(u[k] + K[k] (x − x[k]), ±τ_lim)
// from the measured state x, held over the interval's servo periods (LawTorque); the servo's PD is
// then off while executing (ExecutionOptions::servo_pd puts it on top) and only its safety layer runs.
// After the plan's end the law of the last interval holds x_T. On the planner's own model at its
// timestep (SimRobot's default rate) the nominal execution reproduces the planner's replay.
//
// ExecutePlan streams CommandAt(plan, t) into the servo every servo period for the plan's duration
// plus settle_seconds, applies the servo's torque and measures: per-joint RMS of the applied torques
// over the plan's duration, max |τ|/τ_lim, max tracking error |q − q_plan(t)| while executing, and
// the final error |q_end − q_T|. A servo fault (stale command, tracking error, ...) holds the robot
// for settle_seconds and ends the execution, not completed.

#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "client/robot/joint_torque_servo.h"
#include "client/robot/robot_interface.h"
#include "core/dynamics/scenario.h"
#include "core/optimization/stop_condition.h"
#include "core/optimization/trajectory.h"

namespace insat::robot {

struct ExecutablePlan {
  std::string task_id;
  double dt = 0.0;                    ///< control interval [s]
  std::vector<Eigen::VectorXd> q;     ///< T+1 [rad]
  std::vector<Eigen::VectorXd> qd;    ///< T+1 [rad/s]
  std::vector<Eigen::VectorXd> u;     ///< T [N·m], held over each interval (the feed-forward of the law)
  std::vector<Eigen::MatrixXd> K;     ///< T feedback gains N × 2N, or empty (open loop)

  int intervals() const { return static_cast<int>(u.size()); }
  bool has_feedback() const { return !K.empty(); }
  double duration() const { return dt * intervals(); }
  /// Per-joint RMS of u over the plan's duration (u held per interval) [N·m].
  Eigen::VectorXd RmsTorque() const;
};

/// The plan of a Trajectory (core/optimization/trajectory.h).
ExecutablePlan FromTrajectory(const Trajectory& trajectory, std::string task_id = "");

/// "" if the plan fits the scenario's robot, else what is wrong (every problem, '; '-separated, the
/// first few of each kind): sizes, finiteness, dt, joint range, velocity and torque limits (relative
/// slack `tolerance`). Accelerations are not checked: the planner's limit is on 0.1 s window means
/// and a contact landing exceeds it per interval (docs/ARCHITECTURE.md, "Acceleration limits").
std::string CheckPlanLimits(const ExecutablePlan& plan, const Scenario& scenario, double tolerance = 1e-6);

/// The setpoint at plan time t (time field = t).
JointCommand CommandAt(const ExecutablePlan& plan, double t);

/// The plan's feedback law at interval k (0 ≤ k < T) from the measured state (q, q̇), reference
/// x[k]: clamp(u[k] + K[k] ([q; q̇] − [q[k]; q̇[k]]), ±limit). k = T: the law of the last interval
/// around the final state x_T (the hold after the plan).
Eigen::VectorXd LawTorque(const ExecutablePlan& plan, int k, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                          const Eigen::VectorXd& limit);

struct ExecutionReport {
  bool completed = false;        ///< the whole plan ran without a fault (and was not stopped)
  int fault_flags = 0;           ///< fault:: bits
  std::string message;
  double duration = 0.0;         ///< robot time executed [s] (plan + settle, or until the fault's hold ended)
  Eigen::VectorXd rms_torque;    ///< per joint, applied τ over the plan's duration [N·m]
  double max_torque_ratio = 0.0; ///< max |τ_applied|/τ_lim over the execution
  double max_tracking_error = 0.0;  ///< max |q − q_plan(t)| while executing [rad]
  double final_error = 0.0;      ///< max |q_end − q_T| [rad]
  int ticks = 0;                 ///< servo periods run
  bool stopped = false;          ///< ended by the stop condition
  /// How the torque was made: "feedback law" (the plan's, per control interval), "feedback law + joint PD"
  /// (ExecutionOptions::servo_pd) or "feed-forward + joint PD" (a plan without a law, or --no-feedback-law).
  std::string control;
};

/// Called after every servo period with the state the torque was computed for (its tau_measured
/// is the torque applied in that period), the servo's setpoint, mode and faults.
using TickCallback = std::function<void(const RobotState&, const JointCommand&, ServoMode, int faults)>;

struct ExecutionOptions {
  double settle_seconds = 0.5;  ///< hold the final state (or the fault's hold) this long [s]
  /// Fault injection (tests, demos): no new setpoint is sent during plan time
  /// [dropout_start, dropout_start + dropout_duration), as if the command stream stalled.
  double dropout_start = std::numeric_limits<double>::infinity();
  double dropout_duration = 0.0;
  /// Refuse to start when the robot is farther than this from the plan's first state [rad] (0: the
  /// servo's tracking_error_limit).
  double start_tolerance = 0.0;
  /// Execute a plan with a feedback law by that law (true), or by the servo's PD around the
  /// interpolated states alone (false: the plan's K ignored).
  bool feedback_law = true;
  /// With the law: the servo's joint PD on top of it while executing (default off: the law alone).
  bool servo_pd = false;
};

/// Runs `plan` on `robot` (already at its first state) through `servo` (Reset here; with the plan's
/// law its pd_while_executing is set from ExecutionOptions::servo_pd). The stop
/// condition is checked every period; when it fires the robot is left holding and the report says
/// stopped.
ExecutionReport ExecutePlan(RobotInterface& robot, JointTorqueServo& servo, const ExecutablePlan& plan,
                            const ExecutionOptions& options, const TickCallback& on_tick = {},
                            const StopCondition& stop = {});
inline ExecutionReport ExecutePlan(RobotInterface& robot, JointTorqueServo& servo, const ExecutablePlan& plan,
                                   double settle_seconds, const TickCallback& on_tick = {},
                                   const StopCondition& stop = {}) {
  ExecutionOptions o;
  o.settle_seconds = settle_seconds;
  return ExecutePlan(robot, servo, plan, o, on_tick, stop);
}

}  // namespace insat::robot
