#pragma once
// SimRobot: a RobotInterface over a scenario's MuJoCo model, the same physics the plan was validated
// in (plain MuJoCo, no virtual contact forces), at the servo rate.
//
//  - Own model copy with opt.timestep = 1/rate, own mjData. By default (rate 0) the scenario's own
//    timestep (the planner's interval is 10 × 2 ms: a 500 Hz servo), so that a plan executes in the
//    very physics it was validated in; another rate integrates the same model more finely or coarsely.
//  - ApplyTorque clamps τ to the actuator ctrlrange (= the scenario's torque limits), sets ctrl
//    (motor i drives joint i, gear 1) and takes one mj_step; tau_measured is the clamped τ.
//  - realtime_factor: 1 paces the steps to wall time (sleep_until), 2 runs twice as fast, 0 runs as
//    fast as possible. When pacing falls behind by more than 0.1 s the schedule restarts from now
//    (counted in overruns()), it never bursts to catch up.
//  - SetDisturbance: a generalized joint force added every step (qfrc_applied), for tests and demos
//    of the bridge's safety (a push on the arm).

#include <chrono>
#include <memory>

#include "client/robot/robot_interface.h"
#include "core/dynamics/mujoco_support.h"

namespace insat::robot {

struct SimRobotOptions {
  double rate = 0.0;             ///< servo rate [Hz]; the MuJoCo timestep is 1/rate (0: the scenario's timestep)
  double realtime_factor = 1.0;  ///< 1: real time, k: k × faster, 0: as fast as possible
  void Validate() const;         ///< throws std::invalid_argument
};

class SimRobot final : public RobotInterface {
 public:
  /// Starts at the scenario's start state.
  explicit SimRobot(std::shared_ptr<const Scenario> scenario, const SimRobotOptions& options = {});

  std::string name() const override;
  int dof() const override { return scenario_->dof(); }
  const JointLimits& limits() const override { return scenario_->limits(); }
  double period() const override { return model_->opt.timestep; }
  RobotState ReadState() const override;
  void ApplyTorque(const Eigen::VectorXd& tau) override;

  /// Puts the robot at `x` (robot time 0, applied torque 0, disturbance kept) and restarts pacing.
  /// Throws ScenarioError if x is outside the joint limits or not finite.
  void Reset(const State& x);
  /// Generalized joint force [N·m] added every step until changed (zero: none).
  void SetDisturbance(const Eigen::VectorXd& qfrc);

  const Scenario& scenario() const { return *scenario_; }
  const mjModel& model() const { return *model_; }
  const mjData& data() const { return *data_; }
  const SimRobotOptions& options() const { return options_; }
  int overruns() const { return overruns_; }

 private:
  using Clock = std::chrono::steady_clock;
  void Pace();

  std::shared_ptr<const Scenario> scenario_;
  SimRobotOptions options_;
  MjModelPtr model_;
  MjDataPtr data_;
  Eigen::VectorXd tau_applied_, disturbance_;
  Clock::time_point pace_origin_;
  double pace_origin_sim_time_ = 0.0;
  int overruns_ = 0;
};

}  // namespace insat::robot
