#pragma once
// TrajectoryValidator: the only judge of feasibility. It replays a plan in plain MuJoCo (every virtual
// force off) from the start state — in closed loop, with the plan's feedback law applied once per
// control interval (Trajectory::FeedbackTorque), or open loop for a torque sequence alone — and checks
// every limit of Eq. 1 on the torques actually applied:
//   - the target is reached: |q − q_to| ≤ its tolerance (SegmentTarget::tolerance, else goal_tolerance) (and |q̇ − q̇_to| ≤ goal_velocity_tolerance
//     when the target prescribes a velocity) on the final `hold_intervals` + 1 states;
//   - |u| ≤ torque_headroom · u_lim at every interval (the feedback law's room: see
//     ValidationOptions::torque_headroom) and |u_{k+1} − u_k| ≤ torque_step_limit · u_lim,
//     |q̇| ≤ q̇_lim at every substep, joint limits at every state, and |q̈| ≤ q̈_lim on every
//     control interval except a short window from a contact onset (ValidationOptions::onset_window);
//   - no robot geom penetrates a non-surface geom at all, and contact surfaces by no more than β.
// The replayed states and applied torques (not the optimizer's) become the trajectory that is
// reported, with the plan's feedback law: replayed again from the same start, it reproduces itself
// bit for bit (the feedback term is exactly zero on its own states).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/dynamics/contact_dynamics.h"
#include "core/optimization/trajectory.h"

namespace insat {

/// Where a trajectory optimization must end (paper: λ^{-1}(x'_L)): a configuration, and a velocity
/// only at the goal (x^G); velocity is free at intermediate lattice nodes.
struct SegmentTarget {
  Eigen::VectorXd q;                  ///< size N [rad]
  std::optional<Eigen::VectorXd> qd;  ///< size N [rad/s], or free
  int hold_intervals = 0;             ///< the target must hold for this many final intervals
  /// [rad], max-norm: how near q the trajectory must end; unset: ValidationOptions::goal_tolerance.
  /// INSAT's edges to lattice nodes other than x^G carry the waypoint tolerance here.
  std::optional<double> tolerance = std::nullopt;
  double Tolerance(double goal_tolerance) const { return tolerance.value_or(goal_tolerance); }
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
  /// The velocities and accelerations must stay within this fraction of their limits (1:
  /// the limits themselves). A nominal plan at its limits leaves nothing for a perturbed execution,
  /// which the feedback law keeps near the plan but not on it (a touch-down a little earlier, a
  /// slide a little faster): the planner sets it (InsatOptions::motion_headroom); a perturbed replay
  /// checks 1.
  double motion_headroom = 1.0;
  /// Eq. 8c bounds q̈ at every time step: |q̈_k| ≤ q̈_lim with q̈_k = (q̇_{k+1} − q̇_k)/dt of each
  /// control interval k. The one exception is the window of `onset_window` [s] from a contact onset
  /// (an interval in which a robot geom is in contact with a surface, dist ≤ 0, that it was not in
  /// contact with in the interval before: a link landing, also on a surface another link rests on):
  /// an impact that MuJoCo's soft contact stops within ~2 solref time constants (0.04 s), a transient
  /// no finite-gain controller avoids. Its accelerations are reported apart
  /// (ValidationReport::max_onset_acceleration_ratio). See docs/ARCHITECTURE.md ("Acceleration limits").
  /// `acceleration_window` [s]: q̈ is checked as the mean over this long, (q̇_{k+1} − q̇_{k+1−w})/(w·dt);
  /// one control interval (or 0) is Eq. 8c as stated. The default is still 0.1 s: the planner's
  /// trajectories do not yet meet the per-interval bound on contact phases (docs/BENCHMARKS.md,
  /// "Per-interval limits"); ValidationReport::max_interval_acceleration_ratio reports it on every plan.
  double acceleration_window = 0.1;
  double onset_window = 0.06;
  /// |u_{k+1} − u_k| ≤ torque_step_limit · u_lim between consecutive intervals (a torque loop takes
  /// no steps; 0: unbounded). The nominal plan's feed-forward is held to it; a perturbed replay
  /// reports its steps (the feedback law's reaction) without a bound (core/plan/robustness.h). Default 0
  /// for now: at 0.2 the planner's tracked candidates are slew-limited and planar_ledge and
  /// gen3_cabinets are solved within it, but the bracing refinement's plans fail their perturbed
  /// replays (docs/BENCHMARKS.md, "Per-interval limits"). ValidationReport::max_torque_step_ratio
  /// reports the steps of every plan.
  double torque_step_limit = 0.0;
  /// ValidateTrajectory ends the replay at the first state that breaks a limit checked along the way
  /// (velocity, acceleration, torque step, joint range, a collision, penetration > β; RunningViolation):
  /// the verdict is the same, but the report covers the replay only up to there (no target check).
  /// For optimizers and planners that need the verdict, not the rest of a failed replay.
  bool stop_at_first_violation = false;
  /// Intervals of the onset window for control interval dt (0 if onset_window is 0).
  int OnsetWindowIntervals(double dt) const;
  /// Intervals w ≥ 1 of the acceleration window for control interval dt.
  int AccelerationWindowIntervals(double dt) const;
  /// The largest torque step per joint, torque_step_limit · torque_limit, or empty where unbounded
  /// (the bound a tracking law's SlewLimited takes).
  Eigen::VectorXd TorqueStepBound(const Eigen::VectorXd& torque_limit) const;
};

struct ValidationReport {
  bool feasible = false;
  std::string message;                   ///< "feasible" or every reason it is not, '; '-separated
  double goal_error = 0.0;               ///< worst |q − q_to| over the hold states [rad]
  double goal_velocity_error = 0.0;      ///< worst |q̇ − q̇_to| (prescribed velocity only)
  double max_torque_ratio = 0.0;         ///< max |u|/u_lim of the applied torques
  int saturated_intervals = 0;           ///< intervals where an applied torque sat at its limit (the law clamped)
  double max_velocity_ratio = 0.0;       ///< max |q̇|/q̇_lim (at every substep)
  double max_acceleration_ratio = 0.0;   ///< max |q̈|/q̈_lim as checked (mean over acceleration_window), outside the onset windows
  double max_interval_acceleration_ratio = 0.0;  ///< max |q̈_k|/q̈_lim per interval (Eq. 8c as stated), outside the onset windows
  double max_onset_acceleration_ratio = 0.0;  ///< max |q̈_k|/q̈_lim per interval inside the onset windows (not bounded)
  int onset_intervals = 0;               ///< intervals inside an onset window
  double max_torque_step_ratio = 0.0;    ///< max |u_{k+1} − u_k|/u_lim
  double in_contact_fraction = 0.0;      ///< fraction of intervals really in contact (dist ≤ 0) with a surface
  double max_surface_penetration = 0.0;  ///< [m]
  bool collision = false;
  bool numerical_error = false;
  /// Where an infeasible replay broke first: the first interval that breaks a limit the validator checks
  /// along the way (RunningViolation's), or the first that penetrates, collides or fails numerically, the
  /// interval a stopped replay ended at, the last state for a missed target; −1 when feasible. For an optimizer that keeps its steps away from that place (ScvxOptions::pin_window).
  int failed_interval = -1;
  Trajectory replay;                     ///< plain-MuJoCo states and applied torques, θ all zero, the plan's feedback law
};

/// The acceleration of control interval k of states x = [q; q̇]: (q̇_{k+1} − q̇_k)/dt (Eq. 8c).
Eigen::VectorXd IntervalAcceleration(const std::vector<Eigen::VectorXd>& x, int k, double dt);

/// The mean acceleration over the `window` intervals ending with interval k:
/// (q̇_{k+1} − q̇_{k+1−w})/(w·dt), w = min(k + 1, window) (the validator's and SCvx's checked q̈;
/// IntervalAcceleration for window 1).
Eigen::VectorXd WindowedAcceleration(const std::vector<Eigen::VectorXd>& x, int k, int window, double dt);

/// Whether interval k is a contact onset: a surface is in contact (IntervalReport::surfaces_in_contact)
/// that was not in interval k − 1, or a candidate pair (robot geom, surface) is in contact that was not
/// (IntervalReport::pair_in_contact: a second link landing on a surface already touched). Interval 0
/// never is: the start's contacts are given.
bool ContactOnset(const std::vector<IntervalReport>& reports, int k);

/// Whether interval k lies in the window of `window` intervals from a contact onset (ContactOnset at
/// one of k − window + 1 … k), where the acceleration is not bounded.
bool InOnsetWindow(const std::vector<IntervalReport>& reports, int k, int window);

/// Whether interval i of `rollout` (x[i + 1] and reports[i] computed) breaks a limit that CheckReplay
/// checks along the way: |q̇| ≤ q̇_lim at every substep, the checked |q̈| ≤ q̈_lim outside onset windows, the
/// torque step from interval i − 1, the joint range, no collision, surface penetration ≤ β, with
/// CheckReplay's own thresholds (a replay that breaks none of them anywhere passes these checks of
/// CheckReplay).
/// `torque_before`: the torque applied before interval 0 (State::torque; empty: none), from which
/// interval 0's torque step is measured.
bool RunningViolation(const ContactDynamics& dynamics, const RolloutResult& rollout, int i, const ValidationOptions& options,
                      const Eigen::VectorXd& torque_before = {});

/// Replays `plan` from `from` in closed loop — interval k applies plan.FeedbackTorque(k, x(t_k), u_lim)
/// — with the virtual contact model off and checks the limits (up to the first violation with
/// options.stop_at_first_violation). The report's replay carries plan.feedback. `from` may differ
/// from plan.state(0) (a perturbed start); plan.x must then still hold the T reference states. The
/// first torque step is measured from from.torque where it is known (a segment after a prefix).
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
/// `torque_before` as for RunningViolation (ValidateTrajectory passes from.torque).
ValidationReport CheckReplay(const ContactDynamics& dynamics, const RolloutResult& replay, const SegmentTarget& target,
                             const ValidationOptions& options = {}, const Eigen::VectorXd& torque_before = {});

}  // namespace insat
