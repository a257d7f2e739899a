#pragma once
// INSAT (paper Alg. 1): weighted A* over the low-dimensional lattice (core/search/lattice.h), interleaved
// with full-dimensional trajectory optimization (core/optimization/scvx_optimizer.h).
//
//   Key(s) = g(s) + ε·h(s), g(s) = J_total of the validated trajectory φ_{S→s} stored at s.
//   Expanding s, every successor s' gets GenerateTrajectory(s, s'): for the ancestors a of s from the
//   start towards s (farthest first), φ = O(x_a, q_s'); the first feasible φ is joined to the prefix
//   φ_{S→a} by the warm-started O_w(φ_{S→a}, φ) over the whole trajectory start → s'. If that whole
//   trajectory validates (plain MuJoCo, virtual forces off) and is cheaper than g(s'), s' stores it.
//   A CLOSED cell reached again gets a fresh copy (Alg. 1: a lattice cell may be revisited with
//   another full-D state).
//   The search ends when a successor within one lattice step of q_goal reaches x^G: the returned
//   plan is always a validated trajectory from x^S to x^G.
//
// Departures from the paper, all options (see docs/ARCHITECTURE.md, "Planner"):
//  - the ancestor walk skips ancestors farther than max_segment_distance from s' (joint max-norm):
//    long segments across several lattice steps seldom succeed and cost the most;
//  - a CLOSED cell is re-opened only when the new trajectory is cheaper than every copy of the cell
//    (reopen_margin), which keeps back-and-forth moves from multiplying copies;
//  - O and O_w stop at their first validated iterate (ScvxOptions::stop_at_first_feasible): the
//    search needs feasibility; effort is what the weighted-A* key then compares;
//  - optional: edges to lattice nodes other than the goal validate within waypoint_tolerance of the
//    node (the edge to x^G within the goal tolerance, always), and at most max_segment_attempts
//    ancestors are tried per successor;
//  - optional: the experience-graph heuristic of a static path (lattice or sampling search), and
//    shortcut successors onto that path (static_path_successors).
//
// Parallelism (multithreaded INSAT, PINSAT): the coordinator (the thread calling Plan) alone owns
// OPEN/CLOSED. An expansion's work runs on a TaskRunner's workers, each with its own mjModel copy,
// mjData and optimizers: first the lattice checks of the 2N successors, then the attempts of their
// ancestor walks, one task per (successor, ancestor) — beyond the paper, the ancestors of one walk
// are tried speculatively in parallel. The attempts are handed out rank by rank (every successor's
// farthest ancestor, then every successor's next one, ...); an attempt is skipped once a farther
// ancestor of the same successor succeeded, and the fold keeps, per successor, the farthest ancestor
// that succeeded — exactly what the sequential walk finds, since every attempt depends only on the
// ancestor's stored trajectory and the target. The results are folded in the fixed successor order,
// so the plan is bit-identical for any number of threads; attempts that a sequential walk would not
// have made are counted apart (PlanStats::speculative_optimizations). No exception leaves a worker:
// a task that throws reports kInternalError.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/search/bracing_refinement.h"
#include "core/search/lattice.h"
#include "core/plan/plan_result.h"
#include "core/plan/planner.h"
#include "core/plan/robustness.h"
#include "core/dynamics/scenario.h"
#include "core/optimization/scvx_optimizer.h"
#include "core/search/static_rrt.h"
#include "core/optimization/stop_condition.h"
#include "core/search/task_runner.h"
#include "core/optimization/trajectory.h"
#include "core/optimization/trajectory_validator.h"

namespace insat {


struct InsatOptions {
  double epsilon = 5.0;               ///< ε of Key = g + ε·h (g: Σ dt‖u/u_lim‖², h: rad)
  /// Every this-th expansion takes the open node of lowest h instead of lowest Key (0: never; 2:
  /// alternate). Weighted A* alone, deep on a static path whose next node cannot be reached from its
  /// own node, exhausts every node of lower Key first, back to the start (g small there), before it
  /// tries a node a step off the path (h larger by inflation·δ): 190 expansions on hyper9_tube_step's
  /// tube mouth. The greedy turns try the frontier's sidesteps meanwhile (alternation of the two
  /// orders as in Röger and Helmert, ICAPS 2010; docs/BENCHMARKS.md, "Sixteenth session").
  int greedy_interleave = 2;
  LatticeOptions lattice;             ///< δ, β, projection, bracing check
  double max_segment_distance = 0.0;  ///< [rad] max-norm; ancestors farther from s' are skipped (0: 2.5·δ)
  double reopen_margin = 1e-6;        ///< re-open a CLOSED cell when J_new < (1 − margin)·min J of its copies
  int goal_hold_intervals = 5;        ///< the goal segment holds x^G this many intervals
  /// [rad] max-norm: an edge to a lattice node other than the goal validates when its replay ends
  /// within this of the node (0: δ/4, Resolved()). Lattice nodes are waypoints of the search, not
  /// part of the problem: the node keeps the state the validated trajectory really reached, and the
  /// edge to x^G is always held to ValidationOptions::goal_tolerance. Use < δ/2.
  double waypoint_tolerance = 0.0;
  /// At most this many ancestors are tried per successor (0: all within max_segment_distance): the
  /// farthest (max_segment_attempts − 1) of them, then the expanded node itself.
  int max_segment_attempts = 0;
  ScvxOptions segment;                ///< O (one segment)
  ScvxOptions whole;                  ///< O_w (the whole trajectory, warm-started)
  int max_expansions = 0;             ///< 0: unlimited
  /// h(s): kEuclidean is the paper's ‖q − q_goal‖. kStaticPath first searches the lattice with the
  /// static checks alone (FindStaticPath, no dynamics) and uses the experience-graph heuristic of
  /// that path, min_k (inflation·‖q − p_k‖ + cost-to-go_k): it leads the search around obstacles that
  /// the straight line to the goal runs into. If no static path is found within the budget, kEuclidean.
  enum class Heuristic { kEuclidean, kStaticPath };
  Heuristic heuristic = Heuristic::kStaticPath;
  double static_path_epsilon = 5.0;        ///< ε of the static search
  /// kBackward searches from the goal (FindStaticPath): for goals in a narrow passage.
  SearchDirection static_path_direction = SearchDirection::kForward;
  /// The lattice static search's budget: the Gen3 paths take 1 700–9 700 expansions; planar_ledge at
  /// δ = 0.3 takes 215 000 (its sampled paths solve it sooner: docs/BENCHMARKS.md, "Portfolio").
  int static_path_max_expansions = 100000;
  double static_path_contact_cost = 0.0;  ///< [rad] added per static step in contact (FindStaticPath)
  double static_path_inflation = 10.0;     ///< ≥ 1: cost per rad off the path (how strongly it attracts)
  /// How the static path is searched: kLattice, FindStaticPath over INSAT's own lattice (weighted A*,
  /// the options above); kSampling, FindStaticPathRrt (core/search/static_rrt.h: a bidirectional RRT with
  /// constrained straight steps), for long arms whose way to the goal needs many joints turning
  /// together (a narrow passage); kPortfolio, the default, all of them (StaticPathRounds): the
  /// lattice path, the lattice path that prefers free space (static_path_free_space_cost), then
  /// sampled paths, one per seed (static_path_restarts + 1 of them, with shortcut successors). Each
  /// path has its own search (a round); the rounds take turns (InsatPlanner::Plan): a round whose
  /// static search finds no path is dropped, a round hands on when its best h has not improved for
  /// its patience (static_path_stall_expansions, doubled each time it hands on) and resumes where it
  /// stopped on its next turn. Counted in expansions, never in seconds: the plan does not depend on
  /// timing or threads.
  enum class StaticPathSearch { kLattice, kSampling, kPortfolio };
  StaticPathSearch static_path_search = StaticPathSearch::kPortfolio;
  /// kPortfolio: the contact cost of its second lattice path [rad per step in contact] (the first has
  /// static_path_contact_cost).
  double static_path_free_space_cost = 1.0;
  /// kPortfolio: its rounds again on a lattice this many times coarser (δ, the waypoint tolerance,
  /// the projection bound and max_segment_distance scaled by it; 1: no coarse rounds). A coarser step leaves a cell where a
  /// contact projection pushes every δ step back into it (planar_ledge at δ = 0.2 and its ledge's
  /// face), and needs fewer expansions on long ways; a finer one threads narrow passages (the Gen3
  /// cabinets). Which a task needs is not known before: the portfolio searches both.
  double coarse_lattice_factor = 1.5;
  StaticRrtOptions static_rrt;             ///< kSampling's options
  /// Experience-graph shortcut successors (Phillips et al., RSS 2012): every expansion also gets, as
  /// one more successor, the static path's node after the path node nearest it (when within
  /// max_segment_distance): the search can take the path's coordinated steps, which single-joint
  /// lattice steps only approximate. Only with a static path found. Off: the lattice's successors.
  bool static_path_successors = false;
  /// Memo of the ancestor walks' attempts: O(x_a, q_s') and O_w depend only on the ancestor's stored
  /// trajectory, the target and whether it is x^G, so an attempt made again from a later expansion
  /// (siblings share ancestors and reach the same projected targets) takes the earlier result instead
  /// of optimizing again. Bit-identical plans either way; only the sequential walk's attempts are kept
  /// (not the speculative ones), so what is reused does not depend on the thread count.
  bool reuse_attempts = true;
  /// The sampled rounds (kSampling, kPortfolio) are this many + 1, seeds static_rrt.seed, +1, …: a
  /// sampled path is one of many; where one of its edges cannot be made dynamically (a touch-down
  /// from a hold near the torque limit), another path may avoid it.
  int static_path_restarts = 2;
  /// A round's first patience [expansions without a lower best h] before it hands on to the next
  /// round; doubled at each hand-on.
  int static_path_stall_expansions = 120;
  /// After the search: RefineBracing on the plan (core/search/bracing_refinement.h), which lets the surfaces
  /// the plan touches carry load where that validates with lower effort. Off: the search's own plan.
  bool bracing_refinement = true;
  BracingRefinementOptions refinement;     ///< its validation options are the segment optimizer's
  /// Then SCvx (O_w, warm-started from the refined plan, the virtual forces at their final weight) for
  /// this many iterations on the whole plan, keeping the validated iterate of lowest effort Σ dt‖u/u_lim‖²
  /// (Eq. 8's objective). 0: the refined plan as it is. On the edges of the search SCvx rarely rescues
  /// what the seed cannot make and costs 10× its time (docs/BENCHMARKS.md), so there it is off
  /// (segment.max_iterations, whole.max_iterations); on the plan it lowers the effort.
  int plan_iterations = 8;
  /// ... whose iterates keep their velocities and accelerations within this fraction of the limits
  /// (ValidationOptions::motion_headroom of that run): minimizing effort drives a plan onto its
  /// acceleration limits, where a 0.001 rad start offset breaks them (planar_ledge: 1.001× at joint2).
  double plan_motion_headroom = 0.95;
  /// Then SCvx once more from that plan for this many iterations, its trust region pinned where a step
  /// goes wrong (ScvxOptions::pin_window = plan_pin_window) and its steps only to kept plans
  /// (ScvxOptions::feasible_path): where the first pass's global trust region has shrunk to nothing
  /// on one contact transition, the second keeps stepping elsewhere (docs/BENCHMARKS.md, "Twenty-fifth
  /// session"). 0: one pass.
  int plan_pinned_iterations = 8;
  int plan_pin_window = 5;
  /// Then SCvx once more for this many iterations with the contact phases kept as they are and the
  /// free-space phases between them (every candidate pair beyond ScvxOptions::free_space_distance)
  /// stepped in a trust region plan_free_space_trust times r (ScvxOptions::contact_trust_scale 0,
  /// free_space_trust_scale): the braced plans carry most of their effort through their swings, whose
  /// gravity load only steps larger than the contacts allow can lower, and the two passes before stall
  /// on the contacts (docs/BENCHMARKS.md, "Twenty-ninth session"). Its QP aims inside the goal band and
  /// the motion limits (plan_goal_backoff, plan_limit_backoff; the merit counts the bounds themselves)
  /// and every limit row where its trust region is widened, each interval's own q̈ among them
  /// (ScvxOptions::free_space_interval_acceleration). 0: no such pass.
  int plan_free_space_iterations = 12;
  double plan_free_space_trust = 3.0;
  double plan_goal_backoff = 0.2;     ///< ScvxOptions::goal_band_backoff of that pass
  double plan_limit_backoff = 0.03;   ///< ScvxOptions::limit_backoff of that pass
  /// The feed-forward of every trajectory the planner makes stays within this fraction of each torque
  /// limit (ValidationOptions::torque_headroom of O, O_w and the refinement, and the lattice nodes'
  /// static check, LatticeOptions::torque_fraction, set from here): the rest is the feedback law's,
  /// which needs it wherever the real arm is not the model. In (0, 1]. Why 0.95: docs/BENCHMARKS.md
  /// ("Headroom").
  double torque_headroom = 0.95;
  /// The velocities and accelerations of every trajectory the planner validates stay within
  /// this fraction of their limits (ValidationOptions::motion_headroom of O, O_w and the refinement):
  /// a perturbed execution deviates a little, and a nominal at its limits may break them. In (0, 1].
  /// Default 1 (the perturbed replays decide): 0.95 kept no gen3_shelf_to_table plan from failing its
  /// perturbed replays and kept hyper9_tube_step's search from reaching the goal (docs/BENCHMARKS.md).
  double motion_headroom = 1.0;
  /// Eq. 8c's exception (ValidationOptions::onset_window of O, O_w and the refinement): the
  /// acceleration is not bounded within this long [s] from a contact onset. In [0, 0.1].
  double onset_window = ValidationOptions{}.onset_window;
  /// The acceleration is checked as its mean over this long [s] (ValidationOptions::acceleration_window
  /// of O, O_w and the refinement; one control interval: Eq. 8c as stated). In [0, 0.2].
  double acceleration_window = ValidationOptions{}.acceleration_window;
  /// The largest torque step between intervals, a fraction of each limit (ValidationOptions::
  /// torque_step_limit of O, O_w and the refinement; the tracked torques are slew-limited to it).
  /// In [0, 2]; 0: unbounded (the default for now: ValidationOptions::torque_step_limit says why).
  double torque_step_limit = ValidationOptions{}.torque_step_limit;
  /// [s] the cold seeds' feed-forward averaged over this long (ScvxOptions::seed_smoothing of O and O_w;
  /// 0: none, the default: it restores gen3_shelf_to_table's first edges under a torque-step bound but
  /// moves gen3_cabinets' search off its braced plan, docs/BENCHMARKS.md "Under the torque-step bound").
  double seed_smoothing = 0.0;
  /// [m/s] ScvxOptions::seed_slip_regularization of O and O_w under a torque-step bound (Resolved(); 0,
  /// Coulomb's switch, without one: the default plans are made so).
  static constexpr double kSeedSlipRegularizationUnderStepBound = 0.003;
  /// The plan found is replayed in closed loop under these perturbations (core/plan/robustness.h) with its
  /// feedback law: TV-LQR along the plan (free-space linearization, the segment optimizer's tracking
  /// scales), or where that fails, the optimizer's own tracking gains. A plan that fails every
  /// perturbation replay with both laws is not solved.
  RobustnessOptions robustness;
  /// A plan that reached x^G but failed its perturbed replays: search on for another (true), or end
  /// there with kNoPath naming the perturbation that broke it (false).
  bool search_on_fragile = true;
  /// Defaults for planning: the interior-point QP backend (thread-safe), first-feasible stops, short
  /// iteration budgets, no horizon retries for O_w.
  static InsatOptions Defaults();
  /// These options with every derived value resolved — the one place where "0: derived" is decided:
  /// max_segment_distance 0 → 2.5·δ, waypoint_tolerance 0 → δ/4, lattice.max_projection_distance
  /// 0 → δ/2 (a bound on how far a contact projection may move a successor), and the headrooms, the onset
  /// window and the torque step limit carried into O's and O_w's validation options, the seed smoothing
  /// into O's and O_w's, and under a torque
  /// step limit b the refinement's step_weight (2/b)² and brace_smoothing its ramp_duration (where 0).
  /// InsatPlanner plans with Resolved().
  InsatOptions Resolved() const;
  void Validate() const;
};


/// One round of the search (InsatOptions::StaticPathSearch): how its static path is searched.
struct StaticPathRound {
  InsatOptions::StaticPathSearch search = InsatOptions::StaticPathSearch::kLattice;  ///< kLattice or kSampling
  bool coarse = false;         ///< on the coarse lattice (δ·coarse_lattice_factor), not INSAT's own
  double contact_cost = 0.0;   ///< kLattice: FindStaticPath's contact cost
  std::uint64_t seed = 1;      ///< kSampling: the sampler's seed
  bool path_successors = false;  ///< the search on this path takes its shortcut successors
  std::string Name() const;    ///< "lattice path (contact cost 0)", "sampled path (seed 2), coarse lattice"
};

/// The rounds of a search, in order: none for the Euclidean heuristic; one lattice path; the
/// sampled paths of static_path_restarts + 1 seeds; or the portfolio (lattice, lattice preferring
/// free space, then the sampled ones; then all of them again on the coarse lattice, unless
/// coarse_lattice_factor is 1).
std::vector<StaticPathRound> StaticPathRounds(const InsatOptions& options);

struct PlanVerdict;

class InsatPlanner final : public Planner {
 public:
  using ProgressCallback = Planner::ProgressCallback;

  /// `runner` executes the successors' trajectory generation (null: serially on the caller's thread).
  /// The planner creates one worker (own mjModel copy, optimizers, scratch) per runner worker.
  InsatPlanner(std::shared_ptr<const Scenario> scenario, const InsatOptions& options = InsatOptions::Defaults(),
               std::shared_ptr<TaskRunner> runner = nullptr);
  ~InsatPlanner();
  InsatPlanner(const InsatPlanner&) = delete;
  InsatPlanner& operator=(const InsatPlanner&) = delete;

  PlanResult Plan(const StopCondition& stop = {}, const ProgressCallback& progress = {}) override;

  const Lattice& lattice() const { return lattice_; }
  int threads() const;

 private:
  struct Worker;
  struct Node;
  struct Edge;
  struct Attempt;
  /// One step of GenerateTrajectory's ancestor walk: φ = O(x_a, x_s') from ancestor a, then, unless a
  /// is the start, O_w(φ_{S→a}, φ) over the whole trajectory; both held to the target's tolerance
  /// (SegmentTarget::tolerance: the waypoint tolerance, or unset at x^G).
  Attempt TryAncestor(Worker& worker, int ancestor, const SegmentTarget& target, const StopCondition& stop);
  /// RefineBracing on a solved result (its search plan kept in search_trajectory); returns why it was
  /// skipped, or nothing.
  std::string RefinePlan(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop);
  /// RefineBracing on `plan` with the planner's refinement options (x^G's tolerance); throws what it throws.
  BracingRefinementResult Refine(const Trajectory& plan, const SegmentTarget& goal, const StopCondition& stop,
                                 const RefinementCandidateTest& test = {});
  /// Where the refined plan failed its perturbed replays: the refinement again from the search's plan
  /// (result.search_trajectory), keeping only candidates that are robust (JudgePlan on each, with
  /// `free_space`). When it braced a phase, its plan replaces result.trajectory and its verdict is
  /// returned; else nothing changes but the statistics.
  std::optional<PlanVerdict> RefineThroughRobustCandidates(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop,
                                                           ContactDynamics& free_space);
  /// plan_iterations of SCvx (O_w, OptimizeWholePlan) on a solved result's whole plan; its plan replaces
  /// the result's where its effort is lower, the plan it started from then kept in unoptimized_trajectory.
  /// Returns the verdict of the perturbed replays on the plan that replaced it (its iterate test's), if any.
  std::optional<PlanVerdict> OptimizePlan(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop);
  /// The feedback law and the perturbed closed-loop replays of a solved result: tries the refined
  /// plan, then (where it is fragile) RefineThroughRobustCandidates, then the search's, each with TV-LQR along it and then with the optimizer's own gains, and
  /// keeps the first that is robust; only then runs OptimizePlan on that robust form, whose plan
  /// replaces it where it is lower in effort and robust too. False: no form is robust
  /// (result.robustness says why; SCvx did not run).
  bool MakeRobust(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop, std::string& note);
  /// The static path of one round (its search's statistics added to `stats`).
  StaticPath SearchStaticPath(const StaticPathRound& round, mjData& scratch, const StopCondition& stop, PlanStats& stats,
                              bool trace) const;
  const Lattice& LatticeOf(const StaticPathRound& round) const { return round.coarse ? *coarse_lattice_ : lattice_; }

  std::shared_ptr<const Scenario> scenario_;
  InsatOptions options_;
  Lattice lattice_;
  std::unique_ptr<Lattice> coarse_lattice_;  // the portfolio's coarse rounds' (coarse_lattice_factor > 1)
  std::shared_ptr<TaskRunner> runner_;
  std::vector<std::unique_ptr<Worker>> workers_;
  std::vector<Node> nodes_;  // the search graph (coordinator only; workers read it during an expansion)
};

/// A plan's perturbed replays (InsatOptions::robustness) under the laws the planner gives a plan, in
/// order: TV-LQR along it (`free_space` dynamics linearized along the plan, the segment optimizer's
/// tracking scales), then the plan's own law. The verdict of the first law under which it is robust,
/// else of the first law tried.
struct PlanVerdict {
  RobustnessReport report;
  FeedbackLaw law;
  std::string source;  ///< "lqr-along-plan" or "optimizer"
};
PlanVerdict JudgePlan(const std::shared_ptr<const Scenario>& scenario, ContactDynamics& free_space, const Trajectory& plan,
                      const SegmentTarget& goal, const InsatOptions& options);

/// What OptimizeWholePlan gives: SCvx's result, and the verdict of the perturbed replays on its plan
/// (the iterate test's: the plan carries its law). No verdict where InsatOptions::robustness is off
/// or no iterate passed the test.
struct WholePlanOptimization {
  OptimizationResult result;
  std::optional<PlanVerdict> verdict;
};

/// SCvx on a whole plan from the start to x^G (InsatPlanner's last step, InsatOptions::plan_iterations):
/// O_w warm-started from the plan (its torques, virtual parameters, states and law), the iterate of
/// lowest effort that is robust (JudgePlan, where InsatOptions::robustness is enabled) kept, with the law
/// it is robust with.
/// `options` resolved (InsatOptions::Resolved).
WholePlanOptimization OptimizeWholePlan(std::shared_ptr<const Scenario> scenario, const Trajectory& plan, const SegmentTarget& goal,
                                        const InsatOptions& options, const StopCondition& stop);

/// Effort J_total of a trajectory (Eq. 8's effort term): Σ dt ‖u/u_lim‖².
double EffortCost(const Trajectory& trajectory, const JointLimits& limits);

}  // namespace insat
