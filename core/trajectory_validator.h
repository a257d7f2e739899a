#pragma once
// TrajectoryValidator: the only judge of feasibility. It replays a plan in plain MuJoCo (every virtual
// force off) from the start state — in closed loop, with the plan's feedback law applied once per
// control interval (Trajectory::FeedbackTorque), or open loop for a torque sequence alone — and checks
// every limit of Eq. 1 on the torques actually applied:
//   - the target is reached: |q − q_to| ≤ goal_tolerance (and |q̇ − q̇_to| ≤ goal_velocity_tolerance
//     when the target prescribes a velocity) on the final `hold_intervals` + 1 states;
//   - |u| ≤ torque_headroom · u_lim at every interval (the feedback law's room: see
//     ValidationOptions::torque_headroom), |q̇| ≤ q̇_lim and joint limits at every state, and the
//     mean acceleration over a short window (ValidationOptions::acceleration_window) ≤ q̈_lim;
//   - no robot geom penetrates a non-surface geom at all, and contact surfaces by no more than β.
// The replayed states and applied torques (not the optimizer's) become the trajectory that is
// reported, with the plan's feedback law: replayed again from the same start, it reproduces itself
// bit for bit (the feedback term is exactly zero on its own states).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/contact_dynamics.h"
#include "core/trajectory.h"

namespace insat {

/// Where a trajectory optimization must end (paper: λ^{-1}(x'_L)): a configuration, and a velocity
/// only at the goal (x^G); velocity is free at intermediate lattice nodes.
struct SegmentTarget {
  Eigen::VectorXd q;                  ///< size N [rad]
  std::optional<Eigen::VectorXd> qd;  ///< size N [rad/s], or free
  int hold_intervals = 0;             ///< the target must hold for this many final intervals
};

struct ValidationOptions {
  double goal_tolerance = 0.02;           ///< [rad], max-norm
  double goal_velocity_tolerance = 0.1;   ///< [rad/s], max-norm (prescribed velocity only)
  double limit_tolerance = 1e-9;          ///< relative slack on every limit (rounding only)
  /// The applied torques must stay within this fraction of each limit (1: the limit itself). On a
  /// nominal replay the applied torques are the plan's feed-forward: the rest of the limit is left to
  /// the feedback law, which needs it when the real arm is not the model (a perturbed start, payload,
  /// friction). The planner sets it (InsatOptions::Defaults: 0.9); a perturbed replay checks 1, since
  /// there the law may use the whole limit (it clamps at ±u_lim).
  double torque_headroom = 1.0;
  /// The velocities and (windowed) accelerations must stay within this fraction of their limits (1:
  /// the limits themselves). A nominal plan at its limits leaves nothing for a perturbed execution,
  /// which the feedback law keeps near the plan but not on it (a touch-down a little earlier, a
  /// slide a little faster): the planner sets it (InsatOptions::motion_headroom); a perturbed replay
  /// checks 1.
  double motion_headroom = 1.0;
  /// |q̈| ≤ q̈_lim is checked on the mean acceleration over windows of this length [s] (at least one
  /// control interval): (q̇_i − q̇_{i−k}) / (k·dt). The limit bounds the commanded motion; a contact
  /// onset in MuJoCo's soft contact decelerates a link within ~2 solref time constants (0.04 s), a
  /// transient no finite-gain controller avoids. See docs/ARCHITECTURE.md ("Acceleration limits").
  double acceleration_window = 0.1;
  /// ValidateTrajectory ends the replay at the first state that breaks a limit checked along the way
  /// (velocity, windowed acceleration, joint range, a collision, penetration > β; RunningViolation):
  /// the verdict is the same, but the report covers the replay only up to there (no target check).
  /// For optimizers and planners that need the verdict, not the rest of a failed replay.
  bool stop_at_first_violation = false;
  /// Intervals k of the acceleration window for control interval dt.
  int AccelerationWindowIntervals(double dt) const;
};

struct ValidationReport {
  bool feasible = false;
  std::string message;                   ///< "feasible" or every reason it is not, '; '-separated
  double goal_error = 0.0;               ///< worst |q − q_to| over the hold states [rad]
  double goal_velocity_error = 0.0;      ///< worst |q̇ − q̇_to| (prescribed velocity only)
  double max_torque_ratio = 0.0;         ///< max |u|/u_lim of the applied torques
  int saturated_intervals = 0;           ///< intervals where an applied torque sat at its limit (the law clamped)
  double max_velocity_ratio = 0.0;       ///< max |q̇|/q̇_lim
  double max_acceleration_ratio = 0.0;   ///< max |q̈|/q̈_lim (windowed mean q̈)
  double max_surface_penetration = 0.0;  ///< [m]
  bool collision = false;
  bool numerical_error = false;
  Trajectory replay;                     ///< plain-MuJoCo states and applied torques, θ all zero, the plan's feedback law
};

/// Mean acceleration over the window ending at state i of states x = [q; q̇]:
/// (q̇_i − q̇_{i−k}) / (k·dt) with k = min(i, window) (the validator's and SCvx's q̈, i ≥ 1).
Eigen::VectorXd WindowedAcceleration(const std::vector<Eigen::VectorXd>& x, int i, int window, double dt);

/// Whether state i of `x` (i ≥ 1) or the interval that reached it (`report`) breaks a limit that
/// CheckReplay checks at every state: |q̇| ≤ q̇_lim, the windowed |q̈| ≤ q̈_lim, the joint range, no
/// collision, surface penetration ≤ β, with CheckReplay's own thresholds (a replay that breaks none
/// of them anywhere passes these checks of CheckReplay).
bool RunningViolation(const ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x, int i, const IntervalReport& report,
                      const ValidationOptions& options);

/// Replays `plan` from `from` in closed loop — interval k applies plan.FeedbackTorque(k, x(t_k), u_lim)
/// — with the virtual contact model off and checks the limits (up to the first violation with
/// options.stop_at_first_violation). The report's replay carries plan.feedback. `from` may differ
/// from plan.state(0) (a perturbed start); plan.x must then still hold the T reference states.
ValidationReport ValidateTrajectory(ContactDynamics& dynamics, const State& from, const Trajectory& plan,
                                    const SegmentTarget& target, const ValidationOptions& options = {});

/// Replays the torque sequence `u` open loop from `from` (a plan without feedback law).
ValidationReport ValidateTrajectory(ContactDynamics& dynamics, const State& from, const std::vector<Eigen::VectorXd>& u,
                                    const SegmentTarget& target, const ValidationOptions& options = {});

/// ValidateTrajectory's checks on a replay already computed: `replay` must be a plain-MuJoCo rollout
/// (virtual contact model off) of dynamics from the plan's start, its `u` the torques it applied
/// (ValidateTrajectory is exactly this on its own replay). For an optimizer that has just rolled out
/// a candidate in plain MuJoCo: a candidate it rejects needs no second replay; one it accepts is
/// still replayed by ValidateTrajectory. A replay whose stop test ended it
/// (RolloutResult::stopped_interval) is reported infeasible, its target unchecked. The report's
/// replay has no feedback law: the caller attaches the one that made `replay`.
ValidationReport CheckReplay(const ContactDynamics& dynamics, const RolloutResult& replay, const SegmentTarget& target,
                             const ValidationOptions& options = {});

}  // namespace insat
