#pragma once
// JointTorqueServo: joint-level torque servoing in the manner of Kinova's low-level torque mode,
//   τ = τ_ff + Kp (q_des − q) + Kd (q̇_des − q̇),   clamped to the torque limits,
// with the bridge's safety layer:
//  - stale command: robot time − command time > stale_timeout (50 ms) → HOLDING at the position
//    measured when it went stale, FAULT_STALE_COMMAND;
//  - tracking error: max_i |q_i − q_des,i| > tracking_error_limit (0.2 rad) → HOLDING at the
//    measured position, FAULT_TRACKING_ERROR;
//  - a command whose τ_ff exceeds the torque limits → HOLDING, FAULT_TORQUE_LIMIT;
//  - a non-finite measured state → FAULT (zero torque), FAULT_INVALID_STATE.
// Holding is PD on the hold position with q̇_des = 0 and the last good command's τ_ff (near the hold
// position that command's feed-forward carries gravity and contact loads). A fault latches: later
// commands are ignored until Reset(). Modes and fault bits are those of lcmtypes/robot_status_t.lcm.

#include <cstdint>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "client/robot/robot_interface.h"

namespace insat::robot {

/// A setpoint for the servo, stamped with the robot time it was produced for.
struct JointCommand {
  double time = 0.0;        ///< robot time [s]
  Eigen::VectorXd q_des;    ///< [rad]
  Eigen::VectorXd qd_des;   ///< [rad/s]
  Eigen::VectorXd tau_ff;   ///< [N·m]
};

/// robot_status_t modes.
enum class ServoMode : std::int8_t { kIdle = 0, kExecuting = 1, kHolding = 2, kFault = 3 };
const char* ToString(ServoMode mode);

/// robot_status_t fault bits.
namespace fault {
inline constexpr int kStaleCommand = 1, kTrackingError = 2, kTorqueLimit = 4, kPlanRefused = 8,
                     kInvalidState = 16;
}
/// "stale command|tracking error" (or "none").
std::string FaultNames(int fault_flags);

struct ServoOptions {
  /// Per-joint gains (size N); empty: defaults from the torque limits, Kp = τ_lim / full_torque_error,
  /// Kd = damping_time · Kp (the whole torque at 0.05 rad of error, 0.06 s derivative time).
  Eigen::VectorXd kp, kd;
  double full_torque_error = 0.05;     ///< [rad] for default Kp
  double damping_time = 0.06;          ///< [s] for default Kd
  double stale_timeout = 0.05;         ///< [s] robot time
  double tracking_error_limit = 0.2;   ///< [rad], max-norm
  double torque_tolerance = 1e-6;      ///< relative slack on |τ_ff| ≤ τ_lim
  /// The PD terms while EXECUTING (τ = τ_ff + Kp(...) + Kd(...)). Off: τ = τ_ff, for a τ_ff that is
  /// already the output of a feedback law (a plan's, client/robot/plan_execution.h); the PD still
  /// holds the robot after a fault, and the safety checks run either way.
  bool pd_while_executing = true;
  void Validate(int dof) const;        ///< throws std::invalid_argument
};

class JointTorqueServo {
 public:
  JointTorqueServo(const JointLimits& limits, const ServoOptions& options = {});

  /// Back to IDLE, faults cleared, no command.
  void Reset();
  /// A new setpoint (sizes must be N: else std::invalid_argument). IDLE → EXECUTING; ignored while
  /// HOLDING or in FAULT.
  void SetCommand(const JointCommand& command);
  /// Torque to apply for `state` (size N, within the limits). Runs the safety checks first.
  Eigen::VectorXd Compute(const RobotState& state);

  ServoMode mode() const { return mode_; }
  int faults() const { return faults_; }
  const std::string& fault_message() const { return fault_message_; }  ///< "" when healthy
  /// The setpoint in effect (the hold setpoint while HOLDING); empty vectors before any command.
  const JointCommand& active_command() const { return active_; }
  /// max |q − q_des| of the last Compute (rad).
  double last_tracking_error() const { return last_tracking_error_; }
  const Eigen::VectorXd& kp() const { return kp_; }
  const Eigen::VectorXd& kd() const { return kd_; }
  const ServoOptions& options() const { return options_; }
  /// ServoOptions::pd_while_executing, for the next plan.
  void set_pd_while_executing(bool on) { options_.pd_while_executing = on; }

 private:
  void EnterHold(const RobotState& state, int fault, std::string message);

  JointLimits limits_;
  ServoOptions options_;
  Eigen::VectorXd kp_, kd_;
  ServoMode mode_ = ServoMode::kIdle;
  int faults_ = 0;
  std::string fault_message_;
  bool has_command_ = false;
  JointCommand active_;
  double last_tracking_error_ = 0.0;
};

}  // namespace insat::robot
