#pragma once
// The planner-neutral vocabulary of a planning result, shared by INSAT (core/search/insat_planner.h), the
// paper's baseline (core/baseline/baseline_planner.h), plan.json and the service: PlanStatus, PlanStats,
// PlanProgress, PlanResult.

#include <string>
#include <string_view>

#include "core/plan/robustness.h"
#include "core/optimization/trajectory.h"
#include "core/optimization/trajectory_validator.h"

namespace insat {

enum class PlanStatus { kSolved, kTimeout, kCancelled, kInvalidStart, kInvalidGoal, kNoPath, kInternalError };
std::string_view ToString(PlanStatus status);

struct PlanStats {
  int expansions = 0;
  int generated = 0;           ///< successors generated (2N per expansion)
  int pruned = 0;              ///< of those, not valid lattice nodes (limits, collision, torque)
  int projected = 0;           ///< successors moved onto a contact surface by the projection
  int contact_nodes = 0;       ///< valid successors in contact
  int optimizations = 0;       ///< O and O_w runs
  int optimizations_succeeded = 0;
  int speculative_optimizations = 0;  ///< run in parallel beyond a farther ancestor's success (not in the counts above)
  /// reuse_attempts: of `optimizations`, those answered from the memo of an identical earlier attempt
  /// (not run again; their time is not in the seconds below)
  int optimizations_reused = 0;
  int segment_optimizations = 0, whole_optimizations = 0;
  int edges_without_trajectory = 0;  ///< successors for which GenerateTrajectory found nothing
  int reopened = 0;            ///< fresh copies of CLOSED cells
  int open_size = 0;           ///< |OPEN| at the end
  double best_heuristic = 0.0; ///< smallest h of any node with a trajectory [rad]
  int static_path_expansions = 0;     ///< kStaticPath: expansions of the static search
  int static_path_evaluations = 0;    ///< kStaticPath: its Lattice::Evaluate calls
  int static_path_nodes = 0;          ///< kStaticPath: nodes of the path found (0: none, Euclidean used)
  int static_path_restarts = 0;       ///< rounds handed on: fresh searches on another static path
  int static_path_round = 0;          ///< the round of the last search, 1-based (0: the Euclidean heuristic)
  int path_successors = 0;            ///< static_path_successors: shortcut successors generated
  int path_successors_reached = 0;    ///< ... of those, reached by a validated trajectory
  double static_path_seconds = 0.0;
  int refinement_phases = 0;          ///< bracing_refinement: contact phases of the search's plan
  int refinement_braced = 0;          ///< ... phase candidates kept (RefineBracing's braced_phases)
  double refinement_effort_before = 0.0;  ///< ... Σ dt‖u/u_lim‖² of the search's plan
  double refinement_effort_after = 0.0;   ///< ... of the refined plan (kept only if robust)
  double refinement_seconds = 0.0;    ///< ... summed over every goal reach (fragile ones too)
  /// ... validated candidates refused by their perturbed replays in the refinement through robust
  /// candidates only (run where the refined plan fails its replays; InsatPlanner::MakeRobust)
  int refinement_candidates_refused = 0;
  int plan_optimization_iterations = 0;   ///< plan_iterations: SCvx iterations run on the whole plan
  int plan_optimization_accepted = 0;     ///< ... steps accepted
  int plan_optimization_refused = 0;      ///< ... validated iterates below the kept one that failed the perturbed replays
  double plan_optimization_effort_before = 0.0;  ///< ... Σ dt‖u/u_lim‖² of the plan it started from
  double plan_optimization_effort_after = 0.0;   ///< ... of its best validated iterate (kept only if robust)
  double plan_optimization_seconds = 0.0;  ///< ... summed over every goal reach that ran it
  int fragile_plans = 0;              ///< plans that reached x^G but failed the perturbed replays (robustness), each judged once
  int fragile_passed = 0;             ///< ancestor walks to x^G that passed over such a plan (a memo answer) to the next ancestor
  double robustness_seconds = 0.0;    ///< in the perturbed replays and the feedback laws' linearizations
  double optimization_seconds = 0.0;  ///< in GenerateTrajectory, summed over workers
  /// Of optimization_seconds, in the optimizers' parts (OptimizerStats, summed over O and O_w of every
  /// attempt): cold seeds (inverse dynamics, bracing QPs, the horizon choice), rollouts and plain-MuJoCo
  /// validations, finite-difference linearizations, QP solves. The rest is the optimizers' bookkeeping.
  double seed_seconds = 0.0, rollout_seconds = 0.0, linearize_seconds = 0.0, qp_seconds = 0.0;
  double whole_optimization_seconds = 0.0;  ///< of optimization_seconds, in O_w (the rest in O)
  double lattice_seconds = 0.0;       ///< in successor checks (projection, static torque), summed over workers
  double search_seconds = 0.0;        ///< coordinator time outside the workers
  double wall_seconds = 0.0;
  int threads = 1;
};

/// Live progress, reported by the coordinator after every expansion (and at the end).
struct PlanProgress {
  int expansions = 0, open_size = 0, optimizations = 0;
  double best_heuristic = 0.0, elapsed_seconds = 0.0;
  std::string phase;  ///< what the planner is doing ("search on the sampled path (seed 2), round 3 of 5")
};


struct PlanResult {
  PlanStatus status = PlanStatus::kInternalError;
  std::string message;
  Trajectory trajectory;        ///< kSolved: the validated plan x^S → x^G (virtual forces off)
  ValidationReport validation;  ///< kSolved: its validation
  /// kSolved with InsatOptions::bracing_refinement: the search's own plan before RefineBracing
  /// (validated too; the same as `trajectory` where the refinement kept nothing). Empty otherwise.
  Trajectory search_trajectory;
  ValidationReport search_validation;  ///< ... and its validation
  /// kSolved where InsatOptions::plan_iterations lowered the effort: the plan before those SCvx
  /// iterations (the refined one). Empty otherwise.
  Trajectory unoptimized_trajectory;
  ValidationReport unoptimized_validation;  ///< ... and its validation
  /// kSolved: the plan's perturbed closed-loop replays (InsatOptions::robustness); otherwise, the last
  /// fragile plan's, if one reached x^G.
  RobustnessReport robustness;
  /// Not solved, but a plan reached x^G and failed its perturbed replays: the last such plan, with the
  /// law it was replayed with (diagnostics only: it is no plan; insat-plan --out-fragile writes it).
  Trajectory fragile_trajectory;
  ValidationReport fragile_validation;  ///< ... its nominal closed-loop validation (replay not kept)
  /// Where the plan's feedback law (Trajectory::feedback) comes from: "lqr-along-plan" or "optimizer"
  /// (not solved: the law of fragile_trajectory).
  std::string feedback_source;
  PlanStats stats;
  bool solved() const { return status == PlanStatus::kSolved; }
};

}  // namespace insat
