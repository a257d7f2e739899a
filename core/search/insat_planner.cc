#include "core/search/insat_planner.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <optional>
#include <queue>
#include <set>
#include <stdexcept>
#include <tuple>

#include <fmt/format.h>

#include "core/dynamics/mujoco_support.h"

namespace insat {

namespace {
using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

double EffortCost(const Trajectory& trajectory, const JointLimits& limits) {
  double J = 0.0;
  for (const auto& u : trajectory.u) J += trajectory.dt * u.cwiseQuotient(limits.torque).squaredNorm();
  return J;
}

std::string StaticPathRound::Name() const {
  const std::string name = search == InsatOptions::StaticPathSearch::kSampling ? fmt::format("sampled path (seed {})", seed)
                                                                                : fmt::format("lattice path (contact cost {:g})", contact_cost);
  return coarse ? name + ", coarse lattice" : name;
}

std::vector<StaticPathRound> StaticPathRounds(const InsatOptions& options) {
  using Search = InsatOptions::StaticPathSearch;
  std::vector<StaticPathRound> rounds;
  if (options.heuristic != InsatOptions::Heuristic::kStaticPath) return rounds;
  const Search search = options.static_path_search;
  if (search == Search::kLattice || search == Search::kPortfolio) {
    rounds.push_back({Search::kLattice, false, options.static_path_contact_cost, 0, options.static_path_successors});
  }
  if (search == Search::kPortfolio && options.static_path_free_space_cost != options.static_path_contact_cost) {
    rounds.push_back({Search::kLattice, false, options.static_path_free_space_cost, 0, options.static_path_successors});
  }
  if (search == Search::kSampling || search == Search::kPortfolio) {
    // The portfolio's sampled paths take their shortcut successors: a sampled path's steps turn many
    // joints together, which single-joint lattice steps only approximate.
    const bool shortcuts = options.static_path_successors || search == Search::kPortfolio;
    for (int k = 0; k <= options.static_path_restarts; ++k) {
      rounds.push_back({Search::kSampling, false, 0.0, options.static_rrt.seed + static_cast<std::uint64_t>(k), shortcuts});
    }
  }
  if (search == Search::kPortfolio && options.coarse_lattice_factor > 1.0) {
    const size_t fine = rounds.size();
    for (size_t r = 0; r < fine; ++r) {
      StaticPathRound coarse = rounds[r];
      coarse.coarse = true;
      rounds.push_back(coarse);
    }
  }
  return rounds;
}

InsatOptions InsatOptions::Defaults() {
  InsatOptions o;
  for (ScvxOptions* s : {&o.segment, &o.whole}) {
    s->qp_backend = ScvxOptions::QpBackend::kInteriorPoint;
    s->stop_at_first_feasible = true;
    s->validation.stop_at_first_violation = true;  // the search needs verdicts, not whole failed replays
  }
  // Budgets in iterations, never in seconds: a plan must not depend on timing or the thread count.
  // 0: the braced cold seed, tracked, is the edge. SCvx rescues edges the seed cannot make (4 of 9
  // on gen3_cabinets' first edges) but 8 iterations cost 4–15 s an edge against the seed's ~0.3 s,
  // and the search makes thousands (docs/BENCHMARKS.md, "Twelfth session"); it runs on the found plan
  // instead (plan_iterations).
  o.segment.max_iterations = 0;
  o.segment.horizon_retries = 0;
  o.whole.max_iterations = 0;
  return o;
}

InsatOptions InsatOptions::Resolved() const {
  InsatOptions o = *this;
  const double delta = o.lattice.resolution;
  if (o.max_segment_distance == 0.0) o.max_segment_distance = 2.5 * delta;
  if (o.waypoint_tolerance == 0.0) o.waypoint_tolerance = 0.25 * delta;
  if (o.lattice.max_projection_distance == 0.0) o.lattice.max_projection_distance = 0.5 * delta;
  // The headroom binds every trajectory the planner validates (O, O_w, the refinement via segment's).
  for (ScvxOptions* s : {&o.segment, &o.whole}) {
    s->validation.torque_headroom = o.torque_headroom;
    s->validation.motion_headroom = o.motion_headroom;
    s->validation.onset_window = o.onset_window;
    s->validation.acceleration_window = o.acceleration_window;
    s->validation.torque_step_limit = o.torque_step_limit;
    s->seed_smoothing = o.seed_smoothing;
  }
  // Under a torque-step bound b the refinement tracks with a law that charges the torque step, a step
  // of b/2 costing as much as a whole limit's torque (S = (2/b)² R), and averages u_brace over its ramp:
  // its realized torques, the refined plan's feed-forward, then step by a fraction of b instead of
  // being clamped at it (docs/BENCHMARKS.md, "Fifteenth session"). Unbounded: the memoryless law.
  // (The cold seeds' seed_smoothing is not derived from the bound: see InsatOptions::seed_smoothing.)
  // And the cold seeds' braced feed-forward meets regularized Coulomb friction (s₀ = 3 mm/s): under
  // Coulomb's switch it steps by up to 0.6 of a limit where a motion from rest starts to slide, which
  // the slew-limited tracking cannot follow (every first edge of gen3_shelf_to_table failed so;
  // docs/BENCHMARKS.md, "Twenty-seventh session").
  if (o.torque_step_limit > 0.0) {
    if (o.refinement.step_weight == 0.0) o.refinement.step_weight = std::pow(2.0 / o.torque_step_limit, 2);
    if (o.refinement.brace_smoothing == 0.0) o.refinement.brace_smoothing = o.refinement.ramp_duration;
    for (ScvxOptions* s : {&o.segment, &o.whole}) {
      if (s->seed_slip_regularization == 0.0) s->seed_slip_regularization = kSeedSlipRegularizationUnderStepBound;
    }
  }
  return o;
}

void InsatOptions::Validate() const {
  if (!(epsilon >= 0.0) || !std::isfinite(epsilon)) throw std::invalid_argument(fmt::format("InsatOptions: epsilon must be >= 0 (got {})", epsilon));
  if (!(static_path_epsilon >= 1.0) || !(static_path_inflation >= 1.0) || static_path_max_expansions < 1 ||
      !(static_path_contact_cost >= 0.0)) {
    throw std::invalid_argument("InsatOptions: static_path_epsilon and static_path_inflation must be >= 1, max expansions >= 1, contact cost >= 0");
  }
  lattice.Validate();
  static_rrt.Validate();
  if (!(max_segment_distance >= 0.0)) throw std::invalid_argument("InsatOptions: max_segment_distance must be >= 0");
  if (!(reopen_margin >= 0.0 && reopen_margin < 1.0)) throw std::invalid_argument("InsatOptions: reopen_margin must be in [0, 1)");
  if (goal_hold_intervals < 0) throw std::invalid_argument("InsatOptions: goal_hold_intervals must be >= 0");
  if (!(waypoint_tolerance >= 0.0) || !(waypoint_tolerance < 0.5 * lattice.resolution)) {
    throw std::invalid_argument(fmt::format("InsatOptions: waypoint_tolerance must be in [0, resolution/2) = [0, {:g}) (got {:g})",
                                            0.5 * lattice.resolution, waypoint_tolerance));
  }
  if (static_path_restarts < 0 || static_path_stall_expansions < 1) {
    throw std::invalid_argument("InsatOptions: static_path_restarts must be >= 0 and static_path_stall_expansions >= 1");
  }
  if (!(coarse_lattice_factor >= 1.0) || !std::isfinite(coarse_lattice_factor) ||
      !(coarse_lattice_factor * lattice.resolution <= 3.2)) {
    throw std::invalid_argument(fmt::format("InsatOptions: coarse_lattice_factor must be >= 1 with factor × resolution <= 3.2 (got {:g})",
                                            coarse_lattice_factor));
  }
  if (max_segment_attempts < 0) throw std::invalid_argument("InsatOptions: max_segment_attempts must be >= 0");
  if (plan_iterations < 0) throw std::invalid_argument("InsatOptions: plan_iterations must be >= 0");
  if (!(plan_motion_headroom > 0.0 && plan_motion_headroom <= 1.0)) {
    throw std::invalid_argument(fmt::format("InsatOptions: plan_motion_headroom must be in (0, 1] (got {})", plan_motion_headroom));
  }
  if (!(torque_headroom > 0.0 && torque_headroom <= 1.0)) {
    throw std::invalid_argument(fmt::format("InsatOptions: torque_headroom must be in (0, 1] (got {})", torque_headroom));
  }
  if (!(onset_window >= 0.0 && onset_window <= 0.1)) {
    throw std::invalid_argument(fmt::format("InsatOptions: onset_window must be in [0, 0.1] s (got {})", onset_window));
  }
  if (!(acceleration_window >= 0.0 && acceleration_window <= 0.2)) {
    throw std::invalid_argument(fmt::format("InsatOptions: acceleration_window must be in [0, 0.2] s (got {})", acceleration_window));
  }
  if (!(seed_smoothing >= 0.0 && seed_smoothing <= 1.0)) {
    throw std::invalid_argument(fmt::format("InsatOptions: seed_smoothing must be in [0, 1] s (got {})", seed_smoothing));
  }
  if (!(torque_step_limit >= 0.0 && torque_step_limit <= 2.0)) {
    throw std::invalid_argument(fmt::format("InsatOptions: torque_step_limit must be in [0, 2] (got {})", torque_step_limit));
  }
  if (!(motion_headroom > 0.0 && motion_headroom <= 1.0)) {
    throw std::invalid_argument(fmt::format("InsatOptions: motion_headroom must be in (0, 1] (got {})", motion_headroom));
  }
  robustness.Validate();
  if (max_expansions < 0) throw std::invalid_argument("InsatOptions: max_expansions must be >= 0");
  if (greedy_interleave < 0) throw std::invalid_argument(fmt::format("InsatOptions: greedy_interleave must be >= 0 (got {})", greedy_interleave));
  segment.Validate();
  whole.Validate();
}

namespace {
// The lattice's options with the nodes held within the planner's torque headroom.
LatticeOptions LatticeFor(const InsatOptions& options) {
  LatticeOptions lattice = options.lattice;
  lattice.torque_fraction = options.torque_headroom;
  return lattice;
}
}  // namespace

// A worker's private state: its own mjModel copy, scratch data and optimizers.
struct InsatPlanner::Worker {
  std::shared_ptr<const mjModel> model;
  MjDataPtr scratch;
  std::unique_ptr<ScvxOptimizer> segment;  // O
  std::unique_ptr<ScvxOptimizer> whole;    // O_w
};

// A node of the search: a lattice cell reached with one full-D trajectory φ_{S→s}.
struct InsatPlanner::Node {
  Lattice::Cell cell;
  Eigen::VectorXd q;
  int parent = -1;
  double g = kInf, h = 0.0, key = kInf;
  std::shared_ptr<const Trajectory> trajectory;  // null at the start
  std::int64_t trajectory_serial = 0;            // names `trajectory` in the attempt memo (0: the start)
  bool closed = false;
};

// One successor's outcome: its lattice check, then its ancestor walk's result.
struct InsatPlanner::Edge {
  LatticeConfiguration configuration;
  bool goal = false;
  bool found = false;
  SegmentTarget target;
  std::vector<int> walk;         // the ancestors to try, farthest first
  std::shared_ptr<const Trajectory> trajectory;  // the whole validated trajectory start → s'
  ValidationReport validation;
  int segment_runs = 0, whole_runs = 0, succeeded = 0;
  double seconds = 0.0;          // in the walk's attempts (speculative ones included)
  OptimizerStats optimizer;      // their O and O_w runs, summed (the time split)
  double whole_seconds = 0.0;    // in O_w
  double lattice_seconds = 0.0;  // in Lattice::Evaluate
  std::string error;             // an exception caught on a worker
  std::string last_failure;      // diagnostics: why the walk's last failed optimization failed
};

// One attempt of a walk, computed on a worker.
struct InsatPlanner::Attempt {
  int successor = 0, rank = 0;   // the edge and the ancestor's place in its walk
  bool ran = false, found = false;
  bool reused = false;           // taken from the memo, not run
  std::shared_ptr<const Trajectory> trajectory;  // found: start → s' (shared with the memo and the node)
  ValidationReport validation;
  int segment_runs = 0, whole_runs = 0, succeeded = 0;
  double seconds = 0.0;
  OptimizerStats optimizer;      // O's and O_w's stats, summed
  double whole_seconds = 0.0;    // O_w's wall time
  std::string error;
  std::string failure;           // diagnostics: why it failed (validation message)
};

InsatPlanner::InsatPlanner(std::shared_ptr<const Scenario> scenario, const InsatOptions& options,
                           std::shared_ptr<TaskRunner> runner)
    : scenario_(std::move(scenario)),
      options_((options.Validate(), options.Resolved())),
      lattice_(scenario_, LatticeFor(options_)),
      runner_(runner ? std::move(runner) : std::make_shared<SerialRunner>()) {
  if (options_.static_path_search == InsatOptions::StaticPathSearch::kPortfolio && options_.coarse_lattice_factor > 1.0) {
    LatticeOptions coarse = LatticeFor(options_);
    coarse.resolution *= options_.coarse_lattice_factor;
    coarse.max_projection_distance *= options_.coarse_lattice_factor;
    coarse_lattice_ = std::make_unique<Lattice>(scenario_, coarse);
  }
  const int K = runner_->workers();
  if (K < 1) throw std::invalid_argument("InsatPlanner: the task runner has no workers");
  for (int k = 0; k < K; ++k) {
    auto w = std::make_unique<Worker>();
    MjModelPtr copy = CopyModel(scenario_->model());
    w->model = std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{});
    w->scratch = MakeData(*w->model);
    w->segment = std::make_unique<ScvxOptimizer>(scenario_, w->model, options_.segment);
    w->whole = std::make_unique<ScvxOptimizer>(scenario_, w->model, options_.whole);
    workers_.push_back(std::move(w));
  }
}

InsatPlanner::~InsatPlanner() = default;

StaticPath InsatPlanner::SearchStaticPath(const StaticPathRound& round, mjData& scratch, const StopCondition& stop,
                                          PlanStats& stats, bool trace) const {
  StaticPath path;
  if (round.search == InsatOptions::StaticPathSearch::kSampling) {
    StaticRrtOptions sampling = options_.static_rrt;
    sampling.spacing = std::max(LatticeOf(round).options().resolution, sampling.step);  // path nodes one lattice step apart
    sampling.seed = round.seed;
    path = FindStaticPathRrt(LatticeOf(round), scratch, sampling, [&] { return stop.ShouldStop(); });
  } else {
    path = FindStaticPath(LatticeOf(round), scratch, options_.static_path_epsilon, options_.static_path_max_expansions,
                          [&] { return stop.ShouldStop(); }, round.contact_cost, options_.static_path_direction);
  }
  stats.static_path_expansions += path.expansions;
  stats.static_path_seconds += path.seconds;
  stats.static_path_evaluations += path.evaluations;
  if (trace) {
    fmt::print(stderr, "[insat] {}: {} nodes, {} expansions, {:.1f} s\n", round.Name(), path.q.size(), path.expansions, path.seconds);
    for (size_t k = 0; k < path.q.size(); ++k) {
      std::string qs;
      for (Eigen::Index j = 0; j < path.q[k].size(); ++j) qs += fmt::format(" {:.3f}", path.q[k][j]);
      fmt::print(stderr, "[insat] static path {:2d} q=[{} ] cost-to-go {:.3f}\n", k, qs, path.cost_to_go[k]);
    }
  }
  return path;
}

int InsatPlanner::threads() const { return runner_->workers(); }

InsatPlanner::Attempt InsatPlanner::TryAncestor(Worker& worker, int a, const SegmentTarget& target, const StopCondition& stop) {
  const auto t0 = Clock::now();
  Attempt attempt;
  attempt.ran = true;
  const Node& ancestor = nodes_[static_cast<size_t>(a)];
  const State from = ancestor.trajectory ? ancestor.trajectory->final_state() : scenario_->start();
  // A validated result: its trajectory, shared from here on (edge, memo, node), and its report
  // without the replay, which is that same trajectory.
  auto keep = [&](OptimizationResult& r) {
    ++attempt.succeeded;
    attempt.found = true;
    attempt.trajectory = std::make_shared<const Trajectory>(std::move(r.trajectory));
    attempt.validation = std::move(r.validation);
    attempt.validation.replay = Trajectory{};
  };
  ++attempt.segment_runs;
  OptimizationResult phi = worker.segment->Optimize(from, target, stop);  // φ = O(x_a, x_s')
  attempt.optimizer = phi.stats;
  if (!phi.feasible()) {
    attempt.failure = "O: " + (phi.validation.message.empty() ? phi.message : phi.validation.message);
  } else if (!ancestor.trajectory) {  // a is the start: φ is the whole trajectory
    keep(phi);
  } else {
    ++attempt.succeeded;
    ++attempt.whole_runs;
    OptimizationResult whole = worker.whole->OptimizeWarm(*ancestor.trajectory, phi.trajectory, target, stop);
    attempt.optimizer += whole.stats;
    attempt.whole_seconds = whole.stats.wall_seconds;
    if (whole.feasible()) {
      keep(whole);
    } else {
      attempt.failure = "O_w: " + (whole.validation.message.empty() ? whole.message : whole.validation.message);
    }
  }
  attempt.seconds = Since(t0);
  return attempt;
}

BracingRefinementResult InsatPlanner::Refine(const Trajectory& plan, const SegmentTarget& goal, const StopCondition& stop,
                                             const RefinementCandidateTest& test) {
  BracingRefinementOptions refinement = options_.refinement;
  refinement.validation = options_.segment.validation;  // x^G's tolerance
  // The workers are idle between expansions: the coordinator uses the first one's dynamics.
  return RefineBracing(workers_.front()->whole->dynamics(), plan, goal, refinement, stop, test);
}

std::optional<PlanVerdict> InsatPlanner::RefineThroughRobustCandidates(PlanResult& result, const SegmentTarget& goal,
                                                                       const StopCondition& stop, ContactDynamics& free_space) {
  const bool trace = std::getenv("INSAT_PLAN_TRACE") != nullptr;  // diagnostics
  std::optional<PlanVerdict> verdict;  // the last kept candidate's: the result's, if any was kept
  const RefinementCandidateTest robust_only = [&](ValidationReport& v) {
    PlanVerdict candidate = JudgePlan(scenario_, free_space, v.replay, goal, options_);
    if (trace) fmt::print(stderr, "[insat]   refinement candidate (effort {:.4f}): {}\n", v.replay.cost.effort, candidate.report.message);
    if (candidate.report.robust) {
      v.replay.feedback = candidate.law;  // the candidate carries the law it is robust with
      verdict = std::move(candidate);
    } else {
      v.feasible = false;
      v.message = candidate.report.message;
    }
  };
  BracingRefinementResult again;
  try {
    again = Refine(result.search_trajectory, goal, stop, robust_only);
  } catch (const std::exception& e) {
    if (trace) fmt::print(stderr, "[insat] refinement through robust candidates skipped: {}\n", e.what());
    return std::nullopt;
  }
  PlanStats& stats = result.stats;
  stats.refinement_seconds += again.seconds;
  stats.refinement_candidates_refused += again.candidates_refused;
  if (!verdict || again.braced_phases == 0) return std::nullopt;
  stats.refinement_braced = again.braced_phases;
  stats.refinement_effort_after = again.trajectory.cost.effort;
  result.trajectory = std::move(again.trajectory);
  result.validation = std::move(again.validation);
  return verdict;
}

std::string InsatPlanner::RefinePlan(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop) {
  BracingRefinementResult refined;
  try {
    refined = Refine(result.trajectory, goal, stop);
  } catch (const std::exception& e) {
    return e.what();  // the search's plan stays: it is validated
  }
  PlanStats& stats = result.stats;
  stats.refinement_phases = refined.phases;
  stats.refinement_braced = refined.braced_phases;
  stats.refinement_effort_before = refined.effort_before;
  stats.refinement_effort_after = refined.trajectory.cost.effort;
  stats.refinement_seconds += refined.seconds;  // summed over the goal reaches
  result.search_trajectory = std::move(result.trajectory);
  result.search_validation = std::move(result.validation);
  result.trajectory = std::move(refined.trajectory);
  result.validation = std::move(refined.validation);
  return {};
}

PlanVerdict JudgePlan(const std::shared_ptr<const Scenario>& scenario, ContactDynamics& free_space, const Trajectory& plan,
                      const SegmentTarget& goal, const InsatOptions& options) {
  const ScvxOptions& tracking = options.segment;
  const FeedbackLaw along = ShareGains(TrackingGainsAlong(free_space, plan.x, plan.u, tracking.linearization,
                                                          tracking.tracking_position_scale, tracking.tracking_velocity_scale));
  Trajectory judged = plan;
  PlanVerdict first;
  for (const auto& [law, source] : {std::pair{&along, "lqr-along-plan"}, std::pair{&plan.feedback, "optimizer"}}) {
    if (law->empty()) continue;
    judged.feedback = *law;
    RobustnessReport report = CheckRobustness(scenario, judged, goal, options.segment.validation, options.robustness);
    if (report.robust) return PlanVerdict{std::move(report), *law, source};
    if (first.report.replays.empty()) first = PlanVerdict{std::move(report), *law, source};
  }
  return first;
}

WholePlanOptimization OptimizeWholePlan(std::shared_ptr<const Scenario> scenario, const Trajectory& plan, const SegmentTarget& goal,
                                        const InsatOptions& options, const StopCondition& stop) {
  ScvxOptions polish = options.whole;  // the settings' (the edges' tolerances travel in their targets)
  polish.max_iterations = options.plan_iterations;
  polish.stop_at_first_feasible = false;  // the lowest-effort validated iterate, not the first
  polish.validation.motion_headroom = std::min(polish.validation.motion_headroom, options.plan_motion_headroom);
  ScvxOptimizer optimizer(scenario, polish);
  // An iterate is kept only as a plan: robust under the perturbed replays too. Lowering the effort
  // leans the plan on its surfaces and its limits, where the replays break it; kept on effort alone,
  // the lowest iterate failed them and SCvx's plan was thrown away whole (docs/BENCHMARKS.md,
  // "Eighteenth session").
  const std::unique_ptr<ContactDynamics> free_space = MakeFreeSpaceDynamics(optimizer.dynamics());
  WholePlanOptimization out;
  if (options.robustness.enabled) {
    optimizer.set_iterate_test([&](ValidationReport& v) {
      PlanVerdict verdict = JudgePlan(scenario, *free_space, v.replay, goal, options);
      if (verdict.report.robust) {
        v.replay.feedback = verdict.law;  // the plan carries the law it is robust with
        // Each iterate that passes becomes SCvx's best (the test runs only on a lower one), so the
        // last verdict is the returned plan's.
        out.verdict = std::move(verdict);
      } else {
        v.feasible = false;
        v.message = verdict.report.message;
        for (const PerturbedReplay& replay : verdict.report.replays) {
          if (!replay.feasible) {
            v.failed_interval = replay.failed_interval;  // where the first broken replay broke
            break;
          }
        }
      }
    });
  }
  out.result = optimizer.OptimizeWarm(scenario->start(), WarmStart::Of(plan), goal, stop);
  // A further pass from the plan so far, with its law: its plan replaces it where no higher in effort.
  const auto further_pass = [&](const ScvxOptions& pass) {
    if (!out.result.feasible() || pass.max_iterations == 0 || stop.ShouldStop()) return;
    optimizer.set_options(pass);
    OptimizationResult next = optimizer.OptimizeWarm(scenario->start(), WarmStart::Of(out.result.trajectory), goal, stop);
    OptimizerStats all = out.result.stats;
    all += next.stats;
    if (next.feasible() && next.trajectory.cost.effort <= out.result.trajectory.cost.effort) out.result = std::move(next);
    out.result.stats = all;
  };
  // The pinned pass (InsatOptions::plan_pinned_iterations).
  ScvxOptions pinned = polish;
  pinned.max_iterations = options.plan_pinned_iterations;
  pinned.pin_window = options.plan_pin_window;
  pinned.feasible_path = true;
  further_pass(pinned);
  // The free-space pass (InsatOptions::plan_free_space_iterations): the contact phases as they are.
  ScvxOptions free_space_pass = polish;
  free_space_pass.max_iterations = options.plan_free_space_iterations;
  free_space_pass.contact_trust_scale = 0.0;
  free_space_pass.free_space_trust_scale = options.plan_free_space_trust;
  free_space_pass.goal_band_backoff = options.plan_goal_backoff;
  free_space_pass.limit_backoff = options.plan_limit_backoff;
  free_space_pass.free_space_interval_acceleration = true;
  further_pass(free_space_pass);
  if (!out.result.feasible()) out.verdict.reset();
  return out;
}

std::optional<PlanVerdict> InsatPlanner::OptimizePlan(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop) {
  if (options_.plan_iterations == 0) return std::nullopt;
  WholePlanOptimization whole = OptimizeWholePlan(scenario_, result.trajectory, goal, options_, stop);
  OptimizationResult& optimized = whole.result;
  PlanStats& stats = result.stats;
  stats.plan_optimization_iterations = optimized.stats.iterations;
  stats.plan_optimization_accepted = optimized.stats.accepted;
  stats.plan_optimization_refused = optimized.stats.iterates_refused;
  stats.plan_optimization_effort_before = result.trajectory.cost.effort;
  stats.plan_optimization_seconds += optimized.stats.wall_seconds;  // summed over the goal reaches
  stats.plan_optimization_effort_after = optimized.feasible() ? optimized.trajectory.cost.effort : stats.plan_optimization_effort_before;
  if (!optimized.feasible() || !(optimized.trajectory.cost.effort < result.trajectory.cost.effort)) return std::nullopt;
  result.unoptimized_trajectory = std::move(result.trajectory);
  result.unoptimized_validation = std::move(result.validation);
  result.trajectory = std::move(optimized.trajectory);
  result.validation = std::move(optimized.validation);
  return std::move(whole.verdict);
}

bool InsatPlanner::MakeRobust(PlanResult& result, const SegmentTarget& goal, const StopCondition& stop, std::string& note) {
  ContactDynamics& dynamics = workers_.front()->whole->dynamics();  // the workers are idle between expansions
  const bool trace = std::getenv("INSAT_PLAN_TRACE") != nullptr;  // diagnostics
  const std::unique_ptr<ContactDynamics> free_space = MakeFreeSpaceDynamics(dynamics);
  double seconds = 0.0;  // in the replays and the laws' linearizations (not in SCvx)
  auto judge = [&](Trajectory& plan, const char* name) {
    const auto t_judge = Clock::now();
    PlanVerdict verdict = JudgePlan(scenario_, *free_space, plan, goal, options_);
    if (trace) {
      fmt::print(stderr, "[insat] robustness of the {} plan (effort {:.4f}) with the {} law: {}\n", name, plan.cost.effort,
                 verdict.source, verdict.report.message);
    }
    seconds += Since(t_judge);
    return verdict;
  };
  auto keep = [&](PlanVerdict verdict) {
    result.robustness = std::move(verdict.report);
    result.trajectory.feedback = std::move(verdict.law);
    result.feedback_source = std::move(verdict.source);
    result.validation.replay.feedback = result.trajectory.feedback;
    result.stats.robustness_seconds += seconds;
  };

  // (1) The refined plan, then the search's: the first robust form of the search's plan.
  const bool refined = !result.search_trajectory.x.empty();
  PlanVerdict fragile;  // the first form's first replays: what a fragile plan reports, with that law
  std::optional<PlanVerdict> robust;
  bool search_kept = false;
  {
    PlanVerdict v = judge(result.trajectory, refined ? "refined" : "search's");
    if (v.report.robust) {
      robust = std::move(v);
    } else {
      fragile = std::move(v);
    }
  }
  // (1b) A fragile refined plan: the refinement again from the search's plan, keeping only candidates
  // that are robust too (each judged as a plan is), so that the most braced robust form replaces the
  // all-or-nothing choice between the refined plan and the search's. Only where the refined plan is
  // fragile: elsewhere nothing changes. (Measured on gen3_cabinets: the refined plan 2.288 failed
  // its replays and the search's 3.720 was kept, Table I −2.4 %: docs/BENCHMARKS.md, "Twentieth session".)
  if (!robust && refined && options_.robustness.enabled) {
    robust = RefineThroughRobustCandidates(result, goal, stop, *free_space);
    if (robust) note = "; the refined plan failed its perturbed replays, its refinement through robust candidates only is kept";
  }
  if (!robust && refined) {
    PlanVerdict v = judge(result.search_trajectory, "search's");
    if (v.report.robust) {
      robust = std::move(v);
      search_kept = true;
    }
  }
  if (!robust) {  // fragile: the plan keeps the law its reported replays ran
    keep(std::move(fragile));
    return false;
  }
  // (2) SCvx on the robust form (plan_iterations), only now that one exists: each fragile goal reach
  // would pay for its iterations (docs/BENCHMARKS.md, "Seventeenth session"). Its plan, robust by its
  // iterate test, replaces the robust form where it is lower in effort. (From the fragile refined plan,
  // where the search's is the robust one, SCvx found no robust iterate on hyper9_tube_step and
  // planar_ledge; from the search's, −6.7 % on hyper9_tube_step: "Eighteenth session".)
  if (search_kept) {
    note = "; the refined plan failed its perturbed replays, the search's plan is kept";
    result.trajectory = std::move(result.search_trajectory);
    result.validation = std::move(result.search_validation);
  }
  result.trajectory.feedback = robust->law;
  std::optional<PlanVerdict> optimized = OptimizePlan(result, goal, stop);
  if (!result.unoptimized_trajectory.x.empty()) {
    // Judged already by SCvx's iterate test, with the law it carries (the same JudgePlan); judged
    // here only where that test did not run (robustness off).
    PlanVerdict v = optimized ? std::move(*optimized) : judge(result.trajectory, "optimized");
    if (v.report.robust) {
      keep(std::move(v));
      return true;
    }
    result.trajectory = std::move(result.unoptimized_trajectory);  // back to the robust form
    result.validation = std::move(result.unoptimized_validation);
    result.unoptimized_trajectory = Trajectory{};
    result.unoptimized_validation = ValidationReport{};
    note += "; the optimized plan failed its perturbed replays";
  }
  keep(std::move(*robust));
  return true;
}

PlanResult InsatPlanner::Plan(const StopCondition& stop, const ProgressCallback& progress) {
  const auto t_start = Clock::now();
  PlanResult result;
  PlanStats& stats = result.stats;
  stats.threads = threads();
  double worker_wall = 0.0;  // time the coordinator spent waiting on the workers
  auto finish = [&](PlanStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    if (status != PlanStatus::kSolved && stats.fragile_plans > 0) {
      result.message += fmt::format("; {} plan(s) reached the goal but failed their perturbed closed-loop replays (the last: {})",
                                    stats.fragile_plans, result.robustness.message);
    }
    stats.wall_seconds = Since(t_start);
    stats.search_seconds = std::max(0.0, stats.wall_seconds - worker_wall);
    if (progress) {
      progress({stats.expansions, stats.open_size, stats.optimizations, stats.best_heuristic, stats.wall_seconds, "done"});
    }
    return result;
  };

  const bool trace = std::getenv("INSAT_PLAN_TRACE") != nullptr;  // diagnostics: one line per expansion/edge
  mjData& scratch = *workers_.front()->scratch;  // the coordinator's own use is between expansions
  const State& xs = scenario_->start();
  const State& xg = scenario_->goal();
  // Start and goal must be valid nodes: limits, no collision, within β of a surface, static torque.
  try {
    scenario_->ValidateState(xs, "start");
  } catch (const std::exception& e) {
    return finish(PlanStatus::kInvalidStart, e.what());
  }
  try {
    scenario_->ValidateState(xg, "goal");
  } catch (const std::exception& e) {
    return finish(PlanStatus::kInvalidGoal, e.what());
  }
  const LatticeConfiguration start_cfg = lattice_.Evaluate(xs.q, scratch);
  if (!start_cfg.valid() || start_cfg.projected) {
    return finish(PlanStatus::kInvalidStart,
                  fmt::format("start: {}", start_cfg.projected ? "penetrates a contact surface deeper than beta" : start_cfg.reason));
  }
  const LatticeConfiguration goal_cfg = lattice_.Evaluate(xg.q, scratch);
  if (!goal_cfg.valid() || goal_cfg.projected) {
    return finish(PlanStatus::kInvalidGoal,
                  fmt::format("goal: {}", goal_cfg.projected ? "penetrates a contact surface deeper than beta" : goal_cfg.reason));
  }

  // The attempt memo (reuse_attempts): (the ancestor's trajectory serial, x^G or not, the target q,
  // bit for bit) → the attempt's outcome. Serials are never reused, so it outlives the rounds (the
  // start's attempts hold in every round).
  using AttemptKey = std::tuple<std::int64_t, bool, double, std::vector<double>>;  // (+ the waypoint tolerance)
  // Goal trajectories that failed their perturbed replays: a memo answer that is one of them is no
  // edge to x^G (the ancestor walk goes on past it).
  std::set<std::shared_ptr<const Trajectory>> fragile;  // kept alive: the pointers stay unique
  std::map<AttemptKey, Attempt> memo;
  std::int64_t trajectory_serials = 0;
  double waypoint_tolerance = options_.waypoint_tolerance;  // the current round's lattice's
  auto memo_key = [&](int a, const Edge& edge) {
    const Eigen::VectorXd& q = edge.target.q;
    return AttemptKey{nodes_[static_cast<size_t>(a)].trajectory_serial, edge.goal, edge.target.tolerance.value_or(0.0),
                      std::vector<double>(q.data(), q.data() + q.size())};
  };

  // Rounds (StaticPathRounds): one search per static path, taking turns. A round whose static search
  // finds no path is dead at once; a round hands on to the next live one (in order, round robin) when
  // its best h has not improved for its patience (static_path_stall_expansions, doubled at every
  // hand-on), and resumes where it stopped when its turn comes again: no round's work is lost, and
  // every round gets unbounded time in the end. Counted in expansions: no timing or thread count
  // enters. With no round (the Euclidean heuristic) or no static path at all, one Euclidean search.
  const std::vector<StaticPathRound> rounds = StaticPathRounds(options_);
  using Entry = std::tuple<double, std::int64_t, int>;  // (key, insertion order, node)
  using GreedyEntry = std::tuple<double, std::int64_t, int, double>;  // (h, insertion order, node, its key then)
  struct RoundSearch {
    StaticPath path;
    bool searched = false, alive = false, started = false;
    std::vector<Node> nodes;  // swapped into nodes_ for the round's turn
    // OPEN; the insertion order breaks ties deterministically.
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
    // The same entries ordered by h alone: every greedy_interleave-th expansion pops the live node of
    // lowest h from here instead (InsatOptions::greedy_interleave).
    std::priority_queue<GreedyEntry, std::vector<GreedyEntry>, std::greater<GreedyEntry>> greedy;
    std::int64_t pushes = 0;
    std::map<Lattice::Cell, std::vector<int>> cells;  // a cell's copies (the last is the current one)
    int expansions = 0, improved_at = 0, patience = 0;
    double best_h = kInf;
  };
  const bool euclidean_only = rounds.empty();
  std::vector<RoundSearch> searches(euclidean_only ? 1 : rounds.size());
  for (RoundSearch& R : searches) R.patience = options_.static_path_stall_expansions;
  std::vector<std::string> no_static_path;  // why the rounds found no path
  bool lattice_exhausted = false;
  // Round r's static search (once); false when it found no path. `stopped`: the stop condition hit.
  bool stopped = false;
  auto search_round = [&](size_t r) {
    RoundSearch& R = searches[r];
    if (R.searched) return R.alive;
    R.searched = true;
    if (progress) {
      progress({stats.expansions, stats.open_size, stats.optimizations, stats.best_heuristic, Since(t_start),
                fmt::format("static path search: {}, round {} of {}", rounds[r].Name(), r + 1, rounds.size())});
    }
    R.path = SearchStaticPath(rounds[r], scratch, stop, stats, trace);
    R.alive = R.path.outcome == StaticPath::Outcome::kFound;
    if (R.path.outcome == StaticPath::Outcome::kStopped) {
      stopped = true;
      R.searched = false;  // not a verdict
    } else if (!R.alive) {
      lattice_exhausted = lattice_exhausted || R.path.outcome == StaticPath::Outcome::kExhausted;
      no_static_path.push_back(fmt::format("{}: {} after {} {}", rounds[r].Name(),
                                           R.path.outcome == StaticPath::Outcome::kExhausted ? "exhausted" : "budget spent",
                                           R.path.expansions, rounds[r].search == InsatOptions::StaticPathSearch::kSampling ? "samples" : "expansions"));
    }
    return R.alive;
  };
  // The next live round after `r` in round-robin order (searching static paths as it goes); `r`
  // itself if it is the only one alive; searches.size() when none is.
  auto next_live = [&](size_t r) {
    const size_t n = searches.size();
    for (size_t k = 1; k <= n; ++k) {
      const size_t c = (r + k) % n;
      if (euclidean_only ? searches[c].alive : search_round(c)) return c;
      if (stopped) return n;
    }
    return n;
  };
  size_t current = 0;
  if (euclidean_only) {
    searches[0].alive = true;
  } else {
    current = next_live(searches.size() - 1);  // the first live round from round 1 on
    if (stopped) {
      if (stop.cancelled()) return finish(PlanStatus::kCancelled, "cancelled during the static path search");
      return finish(PlanStatus::kTimeout, "time limit reached during the static path search");
    }
    if (current == searches.size()) {
      if (lattice_exhausted && options_.static_path_search == InsatOptions::StaticPathSearch::kLattice) {
        return finish(PlanStatus::kNoPath, fmt::format("no statically feasible lattice path from start to goal ({} nodes searched)",
                                                       searches[0].path.expansions));
      }
      // No static path: the paper's Euclidean heuristic, one search.
      searches.assign(1, RoundSearch{});
      searches[0].alive = true;
      current = 0;
    }
  }
  // On static paths (the rounds), or one Euclidean search (no rounds, or none found a path).
  const bool on_path = !euclidean_only && searches.size() == rounds.size();
  for (;;) {  // one turn of the round `current`
    RoundSearch& R = searches[current];
    std::swap(nodes_, R.nodes);  // nodes_ is this round's graph during its turn (TryAncestor reads it)
    const StaticPath& static_path = R.path;
    if (on_path) stats.static_path_nodes = static_cast<int>(static_path.q.size());
    stats.static_path_round = on_path ? static_cast<int>(current) + 1 : 0;
    const bool path_successors = on_path && rounds[current].path_successors;
    // The round's lattice, and the distances derived from its δ.
    const bool coarse = on_path && rounds[current].coarse;
    const Lattice& lattice = on_path ? LatticeOf(rounds[current]) : lattice_;
    const double scale = coarse ? options_.coarse_lattice_factor : 1.0;
    const double max_segment_distance = scale * options_.max_segment_distance;
    waypoint_tolerance = scale * options_.waypoint_tolerance;
    auto heuristic = [&](const Eigen::VectorXd& q) {
      return on_path ? static_path.Heuristic(q, options_.static_path_inflation) : lattice.Heuristic(q);
    };
    auto& open = R.open;
    auto& greedy = R.greedy;
    auto& cells = R.cells;
    auto push = [&](int id) {
      Node& node = nodes_[static_cast<size_t>(id)];
      node.key = node.g + options_.epsilon * node.h;
      if (options_.greedy_interleave > 0) greedy.emplace(node.h, R.pushes, id, node.key);
      open.emplace(node.key, R.pushes++, id);
    };
    if (!R.started) {
      R.started = true;
      Node start;
      start.cell = lattice.CellOf(xs.q);
      start.q = xs.q;
      start.g = 0.0;
      start.h = heuristic(xs.q);
      nodes_.push_back(std::move(start));
      cells[nodes_[0].cell].push_back(0);
      push(0);
      R.best_h = nodes_[0].h;
    }
    stats.best_heuristic = R.best_h;
    R.improved_at = R.expansions;  // a fresh patience for this turn
    // The live OPEN size: entries of nodes neither closed nor superseded.
    auto open_size = [&] {
      int count = 0;
      for (const Node& n : nodes_) count += (!n.closed && std::isfinite(n.g)) ? 1 : 0;
      return count;
    };
    auto phase = [&] {
      return on_path ? fmt::format("search on the {}, round {} of {}", rounds[current].Name(), current + 1, rounds.size())
                     : std::string("search on the Euclidean heuristic");
    };
    // Where the search stands, for an answer that is not a plan: its round, its best h.
    auto where = [&] {
      std::string w = on_path ? fmt::format("searching on the {}, round {} of {}", rounds[current].Name(), current + 1, rounds.size())
                              : std::string("Euclidean heuristic");
      w += fmt::format("; best h {:.3f} rad, not lowered for {} expansions of this round", R.best_h, R.expansions - R.improved_at);
      if (!no_static_path.empty()) {
        w += "; no static path from";
        for (size_t k = 0; k < no_static_path.size(); ++k) w += (k ? ", " : " ") + no_static_path[k];
      }
      return w;
    };
    size_t next = current;  // the round whose turn is next

    while (true) {
      if (stop.cancelled()) return finish(PlanStatus::kCancelled, "cancelled");
      if (stop.timed_out()) {
        return finish(PlanStatus::kTimeout, fmt::format("time limit reached after {} expansions ({})", stats.expansions, where()));
      }
      if (options_.max_expansions > 0 && stats.expansions >= options_.max_expansions) {
        return finish(PlanStatus::kNoPath, fmt::format("expansion limit {} reached ({})", options_.max_expansions, where()));
      }
      if (on_path && R.expansions - R.improved_at >= R.patience) {
        // The search stalled on this static path: the next live round's turn (this one resumes
        // later with twice the patience); alone, it goes on.
        next = next_live(current);
        if (stopped) continue;  // the checks above end it
        if (next != current) {
          R.patience *= 2;
          break;
        }
        R.improved_at = R.expansions;
      }
      // Pops the queue's best live entry (its node open, with the key it was pushed with; both queues
      // hold every entry); -1 when none is left. `key_of`: the key an entry was pushed with.
      auto pop_live = [&](auto& queue, auto key_of) {
        while (!queue.empty()) {
          const int id = std::get<2>(queue.top());
          const double key = key_of(queue.top());
          queue.pop();
          const Node& node = nodes_[static_cast<size_t>(id)];
          if (!node.closed && key == node.key) return id;
        }
        return -1;
      };
      const int k = options_.greedy_interleave;
      const int s = k > 0 && R.expansions % k == k - 1 ? pop_live(greedy, [](const GreedyEntry& e) { return std::get<3>(e); })
                                                        : pop_live(open, [](const Entry& e) { return std::get<0>(e); });
      if (s < 0) {
        stats.open_size = 0;
        // This round is done; another round's shortcut successors leave the lattice along its path.
        R.alive = false;
        if (on_path) {
          next = next_live(current);
          if (stopped) continue;
          if (next < searches.size() && next != current) break;
        }
        return finish(PlanStatus::kNoPath,
                      fmt::format("OPEN is empty after {} expansions: no dynamically feasible path on this lattice ({})",
                                  stats.expansions, where()));
      }
      nodes_[static_cast<size_t>(s)].closed = true;
      ++stats.expansions;
      ++R.expansions;
      if (trace) {
        const Node& e = nodes_[static_cast<size_t>(s)];
        std::string qs;
        for (Eigen::Index j = 0; j < e.q.size(); ++j) qs += fmt::format(" {:.3f}", e.q[j]);
        fmt::print(stderr, "[insat] expand #{} node {} q=[{} ] g={:.4f} h={:.4f} key={:.4f} T={}\n", stats.expansions, s, qs, e.g,
                   e.h, e.key, e.trajectory ? e.trajectory->intervals() : 0);
      }

      std::vector<int> ancestors;  // start … s
      for (int a = s; a >= 0; a = nodes_[static_cast<size_t>(a)].parent) ancestors.push_back(a);
      std::reverse(ancestors.begin(), ancestors.end());
      std::vector<Eigen::VectorXd> successors = lattice.Successors(nodes_[static_cast<size_t>(s)].q);
      int path_successor = -1;  // its index in `successors`
      if (path_successors) {
        // The experience-graph shortcut: the path's node after the one nearest s.
        const Eigen::VectorXd& q_s = nodes_[static_cast<size_t>(s)].q;
        const size_t nearest = static_path.Nearest(q_s);
        if (nearest + 1 < static_path.q.size()) {
          const Eigen::VectorXd& next = static_path.q[nearest + 1];
          if ((next - q_s).cwiseAbs().maxCoeff() <= max_segment_distance) {
            path_successor = static_cast<int>(successors.size());
            successors.push_back(next);
          }
        }
      }
      const int n_successors = static_cast<int>(successors.size());
      std::vector<Edge> edges(successors.size());
      const auto t_run = Clock::now();
      // (1) The successors' lattice checks (projection, static torque).
      runner_->Run(n_successors, [&](int j, int w) {
        Edge& edge = edges[static_cast<size_t>(j)];
        try {
          const auto t_lattice = Clock::now();
          edge.configuration = lattice.Evaluate(successors[static_cast<size_t>(j)], *workers_[static_cast<size_t>(w)]->scratch);
          edge.lattice_seconds = Since(t_lattice);
        } catch (const std::exception& e) {
          edge.error = e.what();
        } catch (...) {
          edge.error = "unknown exception";
        }
      });
      // (2) GenerateTrajectory's ancestor walks: the ancestors from the start towards s, farthest
      // first (Alg. 1), skipping those farther than max_segment_distance from s'; with
      // max_segment_attempts, the farthest (attempts − 1) and s itself. One task per attempt, handed
      // out rank by rank.
      size_t longest_walk = 0;
      for (Edge& edge : edges) {
        const LatticeConfiguration& cfg = edge.configuration;
        if (!edge.error.empty() || !cfg.valid()) continue;
        edge.goal = lattice.NearGoal(cfg.q);
        // Edges to x^G are held to the validation's goal tolerance, edges to other lattice nodes to
        // the round's waypoint tolerance.
        edge.target = edge.goal ? SegmentTarget{xg.q, xg.qd, options_.goal_hold_intervals, std::nullopt}
                                : SegmentTarget{cfg.q, std::nullopt, 0, waypoint_tolerance};
        for (const int a : ancestors) {
          if ((nodes_[static_cast<size_t>(a)].q - edge.target.q).cwiseAbs().maxCoeff() <= max_segment_distance) {
            edge.walk.push_back(a);
          }
        }
        if (options_.max_segment_attempts > 0 && static_cast<int>(edge.walk.size()) > options_.max_segment_attempts) {
          const int parent = edge.walk.back();
          edge.walk.resize(static_cast<size_t>(options_.max_segment_attempts - 1));
          edge.walk.push_back(parent);
        }
        longest_walk = std::max(longest_walk, edge.walk.size());
      }
      std::vector<Attempt> attempts;
      for (size_t rank = 0; rank < longest_walk; ++rank) {
        for (int j = 0; j < n_successors; ++j) {
          if (rank < edges[static_cast<size_t>(j)].walk.size()) {
            Attempt a;
            a.successor = j;
            a.rank = static_cast<int>(rank);
            attempts.push_back(std::move(a));
          }
        }
      }
      // Per successor, the rank of the farthest ancestor that succeeded so far; the first successor
      // (in order) that reached the goal. Successors after it cannot change the result — unless the
      // search goes on past a goal edge whose plan fails its perturbed replays (search_on_fragile):
      // then every successor is run, or which of them ran would depend on the threads' timing (the
      // fold goes on to the successors after a fragile goal edge).
      std::vector<std::atomic<int>> first_success(successors.size());
      for (auto& f : first_success) f.store(std::numeric_limits<int>::max());
      std::atomic<int> first_goal{std::numeric_limits<int>::max()};
      const bool goal_may_not_end = options_.robustness.enabled && options_.search_on_fragile;
      auto lower_to = [](std::atomic<int>& value, int v) {
        int current = value.load();
        while (v < current && !value.compare_exchange_weak(current, v)) {
        }
      };
      // Attempts made before (reuse_attempts) take the memo's outcome, as if run here first.
      if (options_.reuse_attempts) {
        for (Attempt& attempt : attempts) {
          const Edge& edge = edges[static_cast<size_t>(attempt.successor)];
          const auto it = memo.find(memo_key(edge.walk[static_cast<size_t>(attempt.rank)], edge));
          if (it == memo.end()) continue;
          const int j = attempt.successor, rank = attempt.rank;
          attempt = it->second;
          attempt.successor = j;
          attempt.rank = rank;
          attempt.reused = true;
          if (attempt.found && edge.goal && fragile.count(attempt.trajectory) > 0) {
            // A plan to the goal that failed its perturbed replays is no edge to the goal: the walk
            // goes on to the next ancestor. (Taken as found, it would end every later walk to x^G
            // through this ancestor with the same fragile plan, and no nearer ancestor would be tried.)
            attempt.found = false;
            attempt.trajectory.reset();
            attempt.failure = "its plan to the goal failed its perturbed replays before";
            ++stats.fragile_passed;
          }
          if (attempt.found) {
            lower_to(first_success[static_cast<size_t>(j)], rank);
            if (edge.goal && !goal_may_not_end) lower_to(first_goal, j);
          }
        }
      }
      runner_->Run(static_cast<int>(attempts.size()), [&](int t, int w) {
        Attempt& attempt = attempts[static_cast<size_t>(t)];
        const int j = attempt.successor;
        if (attempt.reused || j > first_goal.load() || first_success[static_cast<size_t>(j)].load() < attempt.rank || stop.ShouldStop()) return;
        const Edge& edge = edges[static_cast<size_t>(j)];
        try {
          Attempt done = TryAncestor(*workers_[static_cast<size_t>(w)], edge.walk[static_cast<size_t>(attempt.rank)], edge.target, stop);
          done.successor = j;
          done.rank = attempt.rank;
          attempt = std::move(done);
          if (attempt.found) {
            lower_to(first_success[static_cast<size_t>(j)], attempt.rank);
            if (edge.goal && !goal_may_not_end) lower_to(first_goal, j);
          }
        } catch (const std::exception& e) {
          attempt.ran = true;
          attempt.error = e.what();
        } catch (...) {
          attempt.ran = true;
          attempt.error = "unknown exception";
        }
      });
      worker_wall += Since(t_run);
      // Each walk's result: its farthest successful ancestor. The attempts up to it are the sequential
      // walk's; those beyond it that ran anyway are speculative.
      for (Attempt& attempt : attempts) {
        if (!attempt.ran) continue;
        Edge& edge = edges[static_cast<size_t>(attempt.successor)];
        const int best = first_success[static_cast<size_t>(attempt.successor)].load();
        edge.seconds += attempt.seconds;
        edge.optimizer += attempt.optimizer;
        edge.whole_seconds += attempt.whole_seconds;
        if (!attempt.error.empty()) {
          if (edge.error.empty()) edge.error = attempt.error;
          continue;
        }
        if (attempt.rank > best) {
          if (!attempt.reused) stats.speculative_optimizations += attempt.segment_runs + attempt.whole_runs;
          continue;
        }
        if (attempt.reused) {
          stats.optimizations_reused += attempt.segment_runs + attempt.whole_runs;
        } else if (options_.reuse_attempts && !stop.ShouldStop()) {
          // Only the sequential walk's attempts are kept: the memo is the same for any thread count.
          Attempt& kept = memo[memo_key(edge.walk[static_cast<size_t>(attempt.rank)], edge)];
          kept = attempt;  // the trajectory is shared, not copied
          kept.seconds = kept.whole_seconds = 0.0;
          kept.optimizer = OptimizerStats{};
        }
        edge.segment_runs += attempt.segment_runs;
        edge.whole_runs += attempt.whole_runs;
        edge.succeeded += attempt.succeeded;
        if (!attempt.failure.empty()) edge.last_failure = attempt.failure;
        if (attempt.rank == best) {
          edge.found = true;
          edge.trajectory = std::move(attempt.trajectory);
          edge.validation = std::move(attempt.validation);
        }
      }

      if (path_successor >= 0) {
        ++stats.path_successors;
        stats.path_successors_reached += edges[static_cast<size_t>(path_successor)].found ? 1 : 0;
      }
      // Fold the results back in the fixed successor order.
      for (Edge& edge : edges) {
        ++stats.generated;
        stats.lattice_seconds += edge.lattice_seconds;
        if (!edge.error.empty()) return finish(PlanStatus::kInternalError, "a worker failed: " + edge.error);
        const LatticeConfiguration& cfg = edge.configuration;
        if (trace) {
          fmt::print(stderr, "    edge: {}{}{} runs {}+{} ok {} {:.2f}s {}\n", cfg.valid() ? "valid" : cfg.reason,
                     cfg.projected ? " projected" : "", cfg.in_contact ? " contact" : "", edge.segment_runs, edge.whole_runs,
                     edge.succeeded, edge.seconds, edge.found ? "FOUND" : "- " + edge.last_failure);
        }
        if (!cfg.valid()) {
          ++stats.pruned;
          continue;
        }
        stats.projected += cfg.projected ? 1 : 0;
        stats.contact_nodes += cfg.in_contact ? 1 : 0;
        stats.optimizations += edge.segment_runs + edge.whole_runs;
        stats.segment_optimizations += edge.segment_runs;
        stats.whole_optimizations += edge.whole_runs;
        stats.optimizations_succeeded += edge.succeeded;
        stats.optimization_seconds += edge.seconds;
        stats.seed_seconds += edge.optimizer.seed_seconds;
        stats.rollout_seconds += edge.optimizer.rollout_seconds;
        stats.linearize_seconds += edge.optimizer.linearize_seconds;
        stats.qp_seconds += edge.optimizer.qp_seconds;
        stats.whole_optimization_seconds += edge.whole_seconds;
        if (!edge.found) {
          ++stats.edges_without_trajectory;
          continue;
        }
        if (edge.goal) {
          result.trajectory = *edge.trajectory;
          result.validation = std::move(edge.validation);
          result.validation.replay = result.trajectory;  // kept once, as the trajectory (TryAncestor)
          R.best_h = stats.best_heuristic = 0.0;
          stats.open_size = open_size();
          std::string message = "validated plan from start to goal (virtual forces off)";
          // (A memo answer found fragile before never comes here: its walk went on past it.)
          if (options_.bracing_refinement) {
            if (std::string skipped = RefinePlan(result, edge.target, stop); !skipped.empty()) {
              message += "; bracing refinement skipped: " + skipped;
            }
          }
          std::string note;
          if (MakeRobust(result, edge.target, stop, note)) {
            return finish(PlanStatus::kSolved, message + note + "; " + result.robustness.message);
          }
          fragile.insert(edge.trajectory);
          // Not a plan: it holds only without the perturbations a real arm has.
          ++stats.fragile_plans;
          if (!result.trajectory.x.empty()) {
            result.fragile_trajectory = std::move(result.trajectory);
            result.fragile_validation = std::move(result.validation);
            result.fragile_validation.replay = Trajectory{};  // kept once, as fragile_trajectory
          }
          result.trajectory = Trajectory{};
          result.validation = ValidationReport{};
          result.search_trajectory = Trajectory{};
          result.search_validation = ValidationReport{};
          result.unoptimized_trajectory = Trajectory{};
          result.unoptimized_validation = ValidationReport{};
          if (!options_.search_on_fragile) return finish(PlanStatus::kNoPath, "the plan found is not robust");
          if (trace) fmt::print(stderr, "[insat] goal reached by a fragile plan: {}\n", result.robustness.message);
          continue;
        }
        const double cost = EffortCost(*edge.trajectory, scenario_->limits());
        const Lattice::Cell cell = lattice.CellOf(cfg.q);
        std::vector<int>& copies = cells[cell];
        int id = -1;
        if (copies.empty()) {
          id = static_cast<int>(nodes_.size());
          nodes_.emplace_back();
        } else {
          Node& current = nodes_[static_cast<size_t>(copies.back())];
          if (!current.closed) {
            if (cost < current.g) id = copies.back();
          } else {
            double best = kInf;
            for (const int c : copies) best = std::min(best, nodes_[static_cast<size_t>(c)].g);
            if (cost < (1.0 - options_.reopen_margin) * best) {  // a fresh copy with g = ∞ (Alg. 1)
              id = static_cast<int>(nodes_.size());
              nodes_.emplace_back();
              ++stats.reopened;
            }
          }
        }
        if (id < 0) continue;
        Node& node = nodes_[static_cast<size_t>(id)];
        if (copies.empty() || copies.back() != id) copies.push_back(id);
        node.cell = cell;
        node.q = cfg.q;
        node.parent = s;
        node.g = cost;
        node.h = heuristic(cfg.q);
        node.trajectory = std::move(edge.trajectory);
        node.trajectory_serial = ++trajectory_serials;
        if (node.h < R.best_h) {
          R.best_h = stats.best_heuristic = node.h;
          R.improved_at = R.expansions;
        }
        push(id);
      }
      stats.open_size = open_size();
      if (progress) {
        progress({stats.expansions, stats.open_size, stats.optimizations, stats.best_heuristic, Since(t_start), phase()});
      }
    }
    std::swap(nodes_, R.nodes);
    if (trace) {
      fmt::print(stderr, "[insat] round {} hands on to round {} ({}) after {} expansions\n", current + 1, next + 1, rounds[next].Name(),
                 stats.expansions);
    }
    ++stats.static_path_restarts;
    current = next;
  }
}

}  // namespace insat
