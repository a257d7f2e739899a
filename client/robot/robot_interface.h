#pragma once
// RobotInterface: the joint-torque robot backend that insat-bridge executes plans on
// (client/robot/README.md). LCM-free; one implementation per robot: SimRobot (sim_robot.h, the
// scenario's MuJoCo model) here, a Kinova Gen3 backend where one is attached (not built, see below).
//
// Contract
//  - Joint order, units and signs are the scenario's: joint i of the robot is joint i of the
//    scenario's model (hinge, rad, rad/s, N·m, positive torque accelerates positive q).
//  - ReadState() returns the latest measured state; `time` is robot time [s], monotonic within an
//    execution, the clock every staleness check uses.
//  - ApplyTorque(τ) commands joint torques τ (size dof(), N·m) for one servo period and returns when
//    that period is over: the sim integrates period() seconds of physics (paced to wall time by its
//    realtime factor); a real robot blocks until its next servo cycle. τ beyond the actuator limits is
//    clamped by the backend, which reports what it actually applied in RobotState::tau_measured.
//  - One thread drives a RobotInterface (it is not thread-safe).
//
// What a real Kinova Gen3 backend needs (KinovaRobot : RobotInterface; not faked here):
//  - Kortex API (C++), a TCP session to the base for configuration (ActuatorConfig, Base) and a UDP
//    session for BaseCyclic (port 10001): low-level servoing, Base::SetServoingMode(LOW_LEVEL_SERVOING)
//    and per actuator ActuatorConfig::SetControlMode(TORQUE) (switched over one joint at a time, with
//    the first torque command equal to the measured torque to avoid a jump).
//  - The 1 kHz cycle: each ApplyTorque sends one BaseCyclic::Refresh(command) with
//    actuators[i].torque_joint = τ_i, position = the measured position (the firmware checks it) and a
//    frame_id incremented every cycle; Refresh returns the feedback (position [deg], velocity [deg/s],
//    torque [N·m]) that ReadState converts to rad, rad/s. Missing the cycle makes the arm fault (the
//    firmware's own watchdog): the loop thread needs real-time priority (SCHED_FIFO) and must not
//    allocate or log.
//  - Actuator torque limits: Gen3 continuous 39 N·m (J1–J4) and 9 N·m (J5–J7); limits() must return
//    those the plan was made with (the scenario file's ctrlrange), the backend clamps to them.
//  - Joint order and sign conventions: Kortex numbers actuators 1..7 base to wrist with the URDF's
//    axis directions; the scenario's gen3 model must be checked joint by joint against them (a
//    unit test on a known pose), angles unwrapped from Kortex's [0, 360) deg to the model's range.
//  - Gravity and payload: the plan's τ_ff comes from the scenario's dynamic model with its payload
//    mass; Kortex torque mode applies τ without its own gravity compensation, so the model (link
//    masses, payload mass, the tool's mass) must match the real arm or tracking degrades. The
//    measured torques include the torque sensors' offsets: calibrate (zero) them before executing.
//  - Safety: the hardware e-stop and Kortex's own protection (joint limits, torque thresholds) stay
//    enabled; on any fault the backend must leave torque mode for position mode (the arm then holds
//    itself) and report it, and on shutdown switch every actuator back to position control.
//  - Contact: the plan braces on real surfaces; their position in the robot's base frame must match
//    the scenario's geometry (calibration), else the predicted contact forces are not the real ones.

#include <string>

#include <Eigen/Core>

#include "core/dynamics/scenario.h"

namespace insat::robot {

/// Measured state of the robot at robot time `time` [s]: q [rad], q̇ [rad/s], τ applied [N·m].
struct RobotState {
  double time = 0.0;
  Eigen::VectorXd q, qd, tau_measured;
};

class RobotInterface {
 public:
  virtual ~RobotInterface() = default;

  virtual std::string name() const = 0;      ///< e.g. "sim (planar_ledge)"
  virtual int dof() const = 0;               ///< joints = actuators
  virtual const JointLimits& limits() const = 0;
  virtual double period() const = 0;         ///< servo period [s] (1 ms at 1 kHz)

  /// The latest measured state.
  virtual RobotState ReadState() const = 0;

  /// Applies τ (size dof(), clamped by the backend to its torque limits) for one servo period and
  /// advances to the next cycle.
  virtual void ApplyTorque(const Eigen::VectorXd& tau) = 0;
};

}  // namespace insat::robot
