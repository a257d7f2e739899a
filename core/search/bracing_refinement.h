#pragma once
// Bracing refinement of a validated plan: let the surfaces it already touches carry load.
//
// A plan found by INSAT with few SCvx iterations touches surfaces (sliding a payload on a board,
// resting the forearm on a wall) but its torques there are still close to the free-space ones,
// M(q) q̈ + C(q, q̇) q̇ + G(q): the surface is touched, not leaned on, and executing the same
// trajectory in free space needs about the same torque (the paper's Table I comparison). Where
// the replay touches a surface, the torques that realize the same motion with the surfaces
// carrying what they can are those of Eq. 2 with Ω = J_cᵀ f:
//     u_brace = M(q) q̈ + C(q, q̇) q̇ + G(q) − J_cᵀ f,   f in the friction cones,
//     f kinetic friction against the slip where q̇ slides a contact point,
// minimum effort (core/dynamics/static_torque.h: BraceRequiredTorque, the cold seed's bracing QP). The
// refinement walks the plan's contact phases (maximal runs of intervals touching a surface) in
// time order and, for each, tries the feed-forward u + α (u_brace − u_free) for α in `blend`
// (largest first), tracking the plan's states with time-varying LQR gains from the free-space
// linearization (as the seed's LQR round: gains through MuJoCo's contacts destabilize braced
// rollouts). A candidate is kept only if its realized torques validate (ValidateTrajectory: plain
// MuJoCo, open loop, every limit, the goal held) with lower effort Σ dt ‖u/u_lim‖² (Eq. 8's
// torque term) than the plan so far; a kept candidate becomes the plan the next ones start from
// (its realized torques and states). The tracking law has memory of its last torque and charges the
// torque step (step_weight), and u_brace is averaged over brace_smoothing within a phase: a law that
// corrects within one control interval and a u_brace that jumps between intervals make the realized
// torques, the refined plan's feed-forward, chatter (docs/BENCHMARKS.md, "Fifteenth session"). The
// result is never worse than the input and is validated like any plan. Deterministic: no threads,
// no randomness. A candidate test (the planner: the perturbed closed-loop replays) may refuse a
// validated candidate; the phase then tries its next α, so that the refinement keeps the most
// braced candidates that pass it instead of a result that fails it as a whole.

#include <functional>
#include <vector>

#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/static_torque.h"
#include "core/optimization/stop_condition.h"
#include "core/optimization/trajectory.h"
#include "core/optimization/trajectory_validator.h"

namespace insat {

struct BracingRefinementOptions {
  std::vector<double> blend{1.0, 0.5, 0.25};  ///< α tried per contact phase, in this order
  double friction_scale = 0.5;   ///< BracingOptions::friction_scale (a margin from slipping in static contacts)
  double force_weight = 5e-9;    ///< BracingOptions::force_weight (contacts carry what lowers the effort)
  bool kinetic_friction = true;  ///< sliding contacts give kinetic friction against the slip only
  double slip_regularization = BracingOptions{}.slip_regularization;  ///< [m/s] ... regularized (BracingOptions)
  double touch_distance = 0.002;  ///< BracingOptions::touch_distance: contacts this close [m] may carry load
  int passes = 3;                 ///< passes over the phases (each moves a kept phase on towards u_brace)
  double ramp_duration = 0.1;     ///< [s] the braced torques ramp in after a touch-down and out before a lift-off
  double tracking_position_scale = 0.01;  ///< [rad] LQR state weight 1/scale² (as ScvxOptions)
  double tracking_velocity_scale = 0.1;   ///< [rad/s]
  /// The candidates' tracking law charges the torque step too (TrackingGainsWithMemory, S = this × R;
  /// 0: the memoryless TV-LQR law). The plan's own law stays memoryless: on the plan's states its
  /// feedback term is zero either way. The planner derives it from the torque-step bound
  /// (InsatOptions::Resolved).
  double step_weight = 0.0;
  /// [s] u_brace averaged over this long within a contact phase: the bracing QP's per-interval
  /// solutions jump between the contacts that can carry the load (0: per interval). The planner
  /// derives it from the torque-step bound (InsatOptions::Resolved).
  double brace_smoothing = 0.0;
  ValidationOptions validation;
  void Validate() const;
};

struct BracingRefinementResult {
  Trajectory trajectory;         ///< the refined plan (the input where nothing was accepted)
  ValidationReport validation;   ///< its validation (the input's replay where nothing was accepted)
  int phases = 0;                ///< contact phases of the input where bracing changes the torque
  int braced_phases = 0;         ///< phase candidates kept (a phase may be kept once per pass)
  int candidates = 0;            ///< candidate trajectories validated
  int candidates_refused = 0;    ///< validated candidates the candidate test refused
  double effort_before = 0.0;    ///< Σ dt ‖u/u_lim‖² of the input
  double effort_after = 0.0;     ///< ... of the result
  double seconds = 0.0;
  bool stopped = false;          ///< `stop` ended it early (the result is still validated)
};

/// A test of a validated, lower-effort candidate: sets v.feasible = false (and v.message) to refuse
/// it; it may give v.replay another feedback law, which the kept candidate then carries.
using RefinementCandidateTest = std::function<void(ValidationReport& v)>;

/// Refines `plan` (a validated replay from plan.state(0) in `dynamics`, virtual forces off) towards
/// `target`. Throws std::invalid_argument if the plan does not validate to begin with. With `test`,
/// a candidate is kept only if it passes it too.
BracingRefinementResult RefineBracing(ContactDynamics& dynamics, const Trajectory& plan, const SegmentTarget& target,
                                      const BracingRefinementOptions& options = {}, const StopCondition& stop = {},
                                      const RefinementCandidateTest& test = {});

}  // namespace insat
