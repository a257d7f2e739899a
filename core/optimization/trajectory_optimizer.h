#pragma once
// The trajectory optimizer of paper Sec. V-B (Eq. 8): O(x_from, x_to) for one segment and the
// warm-started O_w over a whole trajectory. Public non-virtual methods check their inputs and call
// the private hooks; implementations: ScvxOptimizer (core/optimization/scvx_optimizer.h).

#include <string>
#include <string_view>
#include <vector>

#include "core/dynamics/scenario.h"
#include "core/optimization/stop_condition.h"
#include "core/optimization/trajectory.h"
#include "core/optimization/trajectory_validator.h"

namespace insat {

enum class OptimizerStatus {
  kConverged,       ///< a validated (plain MuJoCo, virtual forces off) trajectory reaches the target
  kMaxIterations,   ///< the iteration budget ran out without a validated trajectory
  kInfeasible,      ///< converged (no further decrease) without a validated trajectory
  kCancelled,       ///< the stop condition was cancelled
  kTimeout,         ///< the stop condition's deadline passed
  kNumericalError,  ///< MuJoCo or the QP solver failed numerically
  kInvalidInput,    ///< a state or target of the wrong size, non-finite, or outside the limits
};
std::string_view ToString(OptimizerStatus status);

struct OptimizerStats {
  int iterations = 0;          ///< SCvx iterations (QP solves)
  int accepted = 0;            ///< accepted steps
  int rollouts = 0;            ///< whole-trajectory nonlinear rollouts
  int linearized_intervals = 0;
  int interval_rollouts = 0;   ///< single-interval rollouts spent in finite differences
  int qp_iterations = 0;       ///< QP solver iterations, summed
  int qp_fallbacks = 0;        ///< QPs the interior-point backend failed on, solved again by Ipopt
  int rejected_kept = 0;       ///< steps the ratio test rejected whose candidate was kept as the best plan so far (ScvxOptions::judge_rejected_steps)
  int pinned_places = 0;       ///< rejected steps that pinned the place their rollout left the prediction (ScvxOptions::pin_window)
  int iterates_refused = 0;    ///< SCvx's validated iterates, lowest in effort so far, that the iterate test refused (not the warm start)
  double rollout_seconds = 0, linearize_seconds = 0, qp_seconds = 0, wall_seconds = 0;
  double seed_seconds = 0;          ///< building cold seeds (ScvxOptimizer::ColdSeed, the horizon choice's included)
  double qp_lock_wait_seconds = 0;  ///< of qp_seconds, waiting for Ipopt's process-wide lock
  double final_trust_region = 0, final_virtual_weight = 0;
  /// Sums the counts and times of another run (the final_* fields become `other`'s).
  OptimizerStats& operator+=(const OptimizerStats& other);
};

struct OptimizationResult {
  OptimizerStatus status = OptimizerStatus::kInvalidInput;
  std::string message;
  /// kConverged: the validated replay (θ = 0). Otherwise the last iterate, with its θ.
  Trajectory trajectory;
  ValidationReport validation;  ///< of the returned trajectory's torques, virtual forces off
  OptimizerStats stats;
  bool feasible() const { return status == OptimizerStatus::kConverged && validation.feasible; }
};

/// An initial guess for O_w: joint torques and virtual parameters per interval (θ may be empty), and
/// optionally the policy they came from: T+1 reference states and T feedback gains (Trajectory's
/// feedback law), which the optimizer replays in closed loop first.
struct WarmStart {
  std::vector<Eigen::VectorXd> u;
  std::vector<std::vector<VirtualContactParameters>> theta;
  std::vector<Eigen::VectorXd> x;         ///< T+1 reference states, or empty
  FeedbackLaw feedback;                  ///< T gains, or empty
  bool has_policy() const { return !feedback.empty(); }
  /// A plan as a warm start: its torques, virtual parameters, states and feedback law (a policy).
  static WarmStart Of(const Trajectory& plan) { return {plan.u, plan.theta, plan.x, plan.feedback}; }
};

class TrajectoryOptimizer {
 public:
  virtual ~TrajectoryOptimizer() = default;

  /// O(x_from, x_to): one segment from a full state to a target, from no seed.
  OptimizationResult Optimize(const State& from, const SegmentTarget& to, const StopCondition& stop = {});

  /// O_w: the whole trajectory from `from`, warm-started from `seed` (typically a prefix φ_{S→a}
  /// followed by a new segment φ_{a→s'}; the junction carries no constraint of its own).
  OptimizationResult OptimizeWarm(const State& from, const WarmStart& seed, const SegmentTarget& to,
                                  const StopCondition& stop = {});

  /// O_w from a prefix and a segment trajectory (concatenates their controls and parameters, and their
  /// states and feedback laws when both have one: the segment's first state is the prefix's last).
  OptimizationResult OptimizeWarm(const Trajectory& prefix, const Trajectory& segment, const SegmentTarget& to,
                                  const StopCondition& stop = {});

  virtual const Scenario& scenario() const = 0;

 private:
  virtual OptimizationResult DoOptimize(const State& from, const WarmStart* seed, const SegmentTarget& to,
                                        const StopCondition& stop) = 0;
  std::string CheckInputs(const State& from, const SegmentTarget& to) const;
};

}  // namespace insat
