#pragma once
// Robustness of a plan: its feedback law replayed in closed loop in plain MuJoCo (virtual forces off)
// under the perturbations a real arm has (issue: plans that hold up outside the planner's own
// floating point). The arms are open-loop unstable — a plan's torque sequence alone, started 1e-9
// rad away, ends radians off its goal — so a plan is a policy (Trajectory::feedback) and counts as
// feasible only if that policy meets every limit and reaches the goal from
//   - the start offset by ±start_offset per joint, in several sign patterns (along the surfaces a
//     start rests on: in the null space of its contacts' distance gradients);
//   - the payload's mass ±payload_mass_change (without a payload body: the arm's last body, the
//     load at its tip);
//   - every friction coefficient ±friction_change;
//   - the plan read back from its own plan.json text (docs/plan-format.md), as another program would.
// Every replay is judged by the TrajectoryValidator with the nominal options, except that the law
// may use the whole torque limit (it clamps at ±u_lim; the headroom bounds only the feed-forward,
// which the nominal replay checks).

#include <memory>
#include <string>
#include <vector>

#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/scenario.h"
#include "core/optimization/trajectory.h"
#include "core/optimization/trajectory_validator.h"

namespace insat {

struct RobustnessOptions {
  bool enabled = true;             ///< off: no perturbed replays (the nominal validation alone)
  double start_offset = 1e-3;      ///< [rad] per joint (0: not perturbed)
  /// Sign patterns of the offset, the first of: all +, all −, alternating + − …, alternating − + …
  int start_patterns = 4;
  double payload_mass_change = 0.05;  ///< relative, both signs (0: not perturbed)
  double friction_change = 0.2;       ///< relative, both signs (0: not perturbed)
  bool plan_file = true;              ///< replay the plan read back from its plan.json text
  /// End at the first replay that fails (the verdict is the same; the report then lists the replays up
  /// to it). The planner's default: a search that reaches the goal often judges many fragile plans.
  bool stop_at_first_failure = true;
  void Validate() const;              ///< throws std::invalid_argument naming the setting
};

/// One perturbed closed-loop replay.
struct PerturbedReplay {
  std::string name;              ///< e.g. "start +1e-3 rad (+ − + −)", "payload ×0.95", "friction ×1.2", "plan.json"
  bool feasible = false;
  std::string message;           ///< the validator's verdict
  double goal_error = 0.0;       ///< worst |q − q_goal| over the hold states [rad]
  double goal_velocity_error = 0.0;  ///< [rad/s]
  double max_torque_ratio = 0.0; ///< max |u|/u_lim applied
  int saturated_intervals = 0;   ///< intervals where the law's torque was clamped at a limit
  double max_torque_step_ratio = 0.0;  ///< max |u_{k+1} − u_k|/u_lim applied (reported, not bounded here)
  int failed_interval = -1;      ///< ValidationReport::failed_interval: where it broke first (−1: feasible)
};

struct RobustnessReport {
  bool checked = false;          ///< replays were run (RobustnessOptions::enabled)
  bool robust = false;           ///< every replay feasible (true when not checked)
  std::vector<PerturbedReplay> replays;
  std::string message;           ///< "robust under N perturbed replays", or which broke it and why
  double seconds = 0.0;
};

/// The body a payload perturbation scales: the payload body, or without one the arm's last body.
int PerturbedLoadBody(const Scenario& scenario);

/// A start q moved by `offset` along the surfaces it rests on: `offset` projected into the null space
/// of the gradients of q's surface contacts (SurfaceContactGradients, core/dynamics/surface_contacts.h) and scaled back to its
/// max-norm, so that every contact keeps its distance to first order; q + offset without contacts.
/// Clamped to the joint range.
Eigen::VectorXd OffsetAlongSurfaces(const std::shared_ptr<const Scenario>& scenario, const Eigen::VectorXd& q,
                                    const Eigen::VectorXd& offset);

/// Replays `plan` (a validated plan from plan.state(0) in `scenario`, with its feedback law) under
/// the perturbations of `options`, each judged by ValidateTrajectory towards `target` with
/// `validation` (torque_headroom set to 1 there). Deterministic and serial.
RobustnessReport CheckRobustness(const std::shared_ptr<const Scenario>& scenario, const Trajectory& plan, const SegmentTarget& target,
                                 const ValidationOptions& validation, const RobustnessOptions& options = {},
                                 const ContactDynamicsOptions& dynamics_options = {});

}  // namespace insat
