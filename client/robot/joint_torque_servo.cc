#include "client/robot/joint_torque_servo.h"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace insat::robot {

const char* ToString(ServoMode mode) {
  switch (mode) {
    case ServoMode::kIdle: return "IDLE";
    case ServoMode::kExecuting: return "EXECUTING";
    case ServoMode::kHolding: return "HOLDING";
    case ServoMode::kFault: return "FAULT";
  }
  return "?";
}

std::string FaultNames(int f) {
  if (f == 0) return "none";
  std::string s;
  auto add = [&](int bit, const char* name) {
    if (!(f & bit)) return;
    if (!s.empty()) s += "|";
    s += name;
  };
  add(fault::kStaleCommand, "stale command");
  add(fault::kTrackingError, "tracking error");
  add(fault::kTorqueLimit, "torque limit");
  add(fault::kPlanRefused, "plan refused");
  add(fault::kInvalidState, "invalid state");
  return s;
}

void ServoOptions::Validate(int dof) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (kp.size() != 0 && kp.size() != dof) throw std::invalid_argument("servo: kp must have one gain per joint");
  if (kd.size() != 0 && kd.size() != dof) throw std::invalid_argument("servo: kd must have one gain per joint");
  if (kp.size() && !((kp.array() >= 0).all() && kp.allFinite())) throw std::invalid_argument("servo: kp must be >= 0");
  if (kd.size() && !((kd.array() >= 0).all() && kd.allFinite())) throw std::invalid_argument("servo: kd must be >= 0");
  if (!positive(full_torque_error) || !(std::isfinite(damping_time) && damping_time >= 0)) {
    throw std::invalid_argument("servo: full_torque_error must be > 0 and damping_time >= 0");
  }
  if (!positive(stale_timeout)) throw std::invalid_argument("servo: stale_timeout must be > 0");
  if (!positive(tracking_error_limit)) throw std::invalid_argument("servo: tracking_error_limit must be > 0");
  if (!(std::isfinite(torque_tolerance) && torque_tolerance >= 0)) throw std::invalid_argument("servo: torque_tolerance must be >= 0");
}

JointTorqueServo::JointTorqueServo(const JointLimits& limits, const ServoOptions& options)
    : limits_(limits), options_(options) {
  const int n = static_cast<int>(limits_.torque.size());
  if (n == 0) throw std::invalid_argument("servo: no joints");
  options_.Validate(n);
  kp_ = options_.kp.size() ? options_.kp : Eigen::VectorXd(limits_.torque / options_.full_torque_error);
  kd_ = options_.kd.size() ? options_.kd : Eigen::VectorXd(options_.damping_time * kp_);
  Reset();
}

void JointTorqueServo::Reset() {
  mode_ = ServoMode::kIdle;
  faults_ = 0;
  fault_message_.clear();
  has_command_ = false;
  active_ = {};
  last_tracking_error_ = 0.0;
}

void JointTorqueServo::SetCommand(const JointCommand& c) {
  const int n = static_cast<int>(limits_.torque.size());
  if (c.q_des.size() != n || c.qd_des.size() != n || c.tau_ff.size() != n) {
    throw std::invalid_argument(fmt::format("servo: command sizes {}/{}/{}, the robot has {} joints", c.q_des.size(),
                                            c.qd_des.size(), c.tau_ff.size(), n));
  }
  if (mode_ == ServoMode::kHolding || mode_ == ServoMode::kFault) return;
  active_ = c;
  has_command_ = true;
  mode_ = ServoMode::kExecuting;
}

void JointTorqueServo::EnterHold(const RobotState& state, int fault, std::string message) {
  faults_ |= fault;
  fault_message_ = std::move(message);
  mode_ = ServoMode::kHolding;
  active_.q_des = state.q;
  active_.qd_des = Eigen::VectorXd::Zero(state.q.size());
  active_.time = state.time;
  // τ_ff: the last good command's (clamped to the limits).
  if (active_.tau_ff.size() != state.q.size()) active_.tau_ff = Eigen::VectorXd::Zero(state.q.size());
  active_.tau_ff = active_.tau_ff.cwiseMax(-limits_.torque).cwiseMin(limits_.torque);
}

Eigen::VectorXd JointTorqueServo::Compute(const RobotState& s) {
  const int n = static_cast<int>(limits_.torque.size());
  if (s.q.size() != n || s.qd.size() != n || !s.q.allFinite() || !s.qd.allFinite() || !std::isfinite(s.time)) {
    if (mode_ != ServoMode::kFault) {
      faults_ |= fault::kInvalidState;
      fault_message_ = fmt::format("invalid robot state at t = {:.3f} s (non-finite or wrong size): zero torque", s.time);
      mode_ = ServoMode::kFault;
    }
    last_tracking_error_ = 0.0;
    return Eigen::VectorXd::Zero(n);
  }
  if (mode_ == ServoMode::kFault) return Eigen::VectorXd::Zero(n);
  if (mode_ == ServoMode::kIdle || !has_command_) {
    // No command yet: hold where the robot is, no feed-forward (a backend starts in IDLE only at rest).
    last_tracking_error_ = 0.0;
    return Eigen::VectorXd::Zero(n);
  }
  if (mode_ == ServoMode::kExecuting) {
    const double age = s.time - active_.time;
    Eigen::Index joint = 0;
    const double error = (s.q - active_.q_des).cwiseAbs().maxCoeff(&joint);
    if (age > options_.stale_timeout) {
      EnterHold(s, fault::kStaleCommand,
                fmt::format("stale command: the last setpoint is {:.0f} ms old at t = {:.3f} s (limit {:.0f} ms): holding",
                            age * 1e3, s.time, options_.stale_timeout * 1e3));
    } else if (error > options_.tracking_error_limit) {
      EnterHold(s, fault::kTrackingError,
                fmt::format("tracking error {:.3f} rad on joint {} at t = {:.3f} s (limit {:.3f} rad): holding", error,
                            joint + 1, s.time, options_.tracking_error_limit));
    } else {
      Eigen::Index j = 0;
      const Eigen::ArrayXd ratio = active_.tau_ff.cwiseAbs().array() / limits_.torque.array();
      if (ratio.maxCoeff(&j) > 1.0 + options_.torque_tolerance) {
        const double tau_j = active_.tau_ff[j];
        EnterHold(s, fault::kTorqueLimit,
                  fmt::format("commanded feed-forward {:.3f} N·m on joint {} exceeds its limit {:.3f} N·m at t = {:.3f} s: holding",
                              tau_j, j + 1, limits_.torque[j], s.time));
      }
    }
  }
  last_tracking_error_ = (s.q - active_.q_des).cwiseAbs().maxCoeff();
  if (mode_ == ServoMode::kExecuting && !options_.pd_while_executing) {
    return active_.tau_ff.cwiseMax(-limits_.torque).cwiseMin(limits_.torque);
  }
  Eigen::VectorXd tau = active_.tau_ff + kp_.cwiseProduct(active_.q_des - s.q) + kd_.cwiseProduct(active_.qd_des - s.qd);
  return tau.cwiseMax(-limits_.torque).cwiseMin(limits_.torque);
}

}  // namespace insat::robot
