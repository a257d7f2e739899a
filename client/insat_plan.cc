// insat-plan: plan one scenario with INSAT (paper Alg. 1), or with the paper's baseline
// (--planner baseline: RRT-Connect + direct collocation, core/baseline_planner.h), and write plan.json.
// Exit code 0 only for a validated plan (plain MuJoCo, virtual forces off); otherwise non-zero
// with the reason on stderr.

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "client/parse_vector.h"
#include "core/baseline_planner.h"
#include "core/insat_planner.h"
#include "core/plan_json.h"
#include "workers/thread_pool.h"

using namespace insat;

namespace {
std::atomic<bool> g_interrupted{false};
void OnSignal(int) { g_interrupted.store(true); }

int ExitCode(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSolved: return 0;
    case PlanStatus::kNoPath: return 2;
    case PlanStatus::kTimeout: return 3;
    case PlanStatus::kCancelled: return 4;
    case PlanStatus::kInvalidStart:
    case PlanStatus::kInvalidGoal: return 5;
    case PlanStatus::kInternalError: return 6;
  }
  return 6;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Plan a scenario with INSAT (interleaved search and trajectory optimization) and write plan.json.\n"
               "Exit codes: 0 validated plan, 1 bad input, 2 no path, 3 time limit, 4 cancelled (Ctrl-C),\n"
               "5 invalid start or goal, 6 internal error."};
  std::string file, out, start_text;
  InsatOptions options = InsatOptions::Defaults();
  int threads = 1;
  double time_limit = 600.0;
  bool quiet = false;
  app.add_option("scenario", file, "scenario MJCF file (configs/scenarios/*.xml)")->required()->check(CLI::ExistingFile);
  app.add_option("--threads", threads, "worker threads K (the plan does not depend on K)")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--eps", options.epsilon, "heuristic weight epsilon of Key = g + eps*h")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--resolution", options.lattice.resolution, "lattice resolution delta [rad]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--time-limit", time_limit, "planning time limit [s]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--max-expansions", options.max_expansions, "stop after this many expansions (0: no limit)")->capture_default_str();
  app.add_flag("--pair-successors", options.lattice.neighbour_pair_successors,
               "also the successors q +- delta (e_j - e_j+1) of neighbouring joints (a long arm's translation in a narrow passage)");
  app.add_option("--max-projection", options.lattice.max_projection_distance,
                 "a contact projection may move a successor at most this far [rad, max-norm] (0: no bound)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--segment-iterations", options.segment.max_iterations, "SCvx iteration budget of one segment O")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--whole-iterations", options.whole.max_iterations, "SCvx iteration budget of the warm-started O_w")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--max-segment", options.max_segment_distance, "skip ancestors farther than this from a successor [rad, max-norm] (0: 2.5 x resolution)")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--waypoint-tolerance", options.waypoint_tolerance, "an edge to a non-goal lattice node validates within this of it [rad, max-norm] (0: the goal tolerance)")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--max-attempts", options.max_segment_attempts, "ancestors tried per successor (0: all within --max-segment)")->check(CLI::NonNegativeNumber)->capture_default_str();
  std::string heuristic = "euclidean";
  app.add_option("--heuristic", heuristic, "euclidean (the paper's) or static-path (a static lattice search first; experience-graph heuristic)")
      ->check(CLI::IsMember({"euclidean", "static-path"}))->capture_default_str();
  app.add_option("--static-eps", options.static_path_epsilon, "epsilon of the static path search")->check(CLI::Range(1.0, 1e6))->capture_default_str();
  std::string static_direction = "forward";
  app.add_option("--static-direction", static_direction,
                 "static path search from the start (forward) or from the goal (backward: for goals in a narrow passage)")
      ->check(CLI::IsMember({"forward", "backward"}))
      ->capture_default_str();
  app.add_option("--static-expansions", options.static_path_max_expansions, "budget of the static path search")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--static-contact-cost", options.static_path_contact_cost,
                 "static path search: added per step that ends in contact [rad] (0: path length alone; > 0 prefers free space)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  std::string static_search = "lattice";
  app.add_option("--static-search", static_search,
                 "how the static path is searched: lattice (weighted A* on INSAT's lattice) or sampling (a bidirectional RRT "
                 "with constrained straight steps, for long arms in narrow passages)")
      ->check(CLI::IsMember({"lattice", "sampling"}))
      ->capture_default_str();
  app.add_option("--static-samples", options.static_rrt.max_samples, "sampling static search: its budget of samples")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--static-step", options.static_rrt.step, "sampling static search: max-norm of one step [rad]")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--static-snap", options.static_rrt.snap_distance,
                 "sampling static search: a free-space step over the torque limit is put down on a surface this near [m] (0: never)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--static-torque-ratio", options.static_rrt.max_torque_ratio,
                 "sampling static search: its nodes' static torque at most this fraction of a limit")
      ->check(CLI::Range(0.01, 1.0))->capture_default_str();
  app.add_option("--static-seed", options.static_rrt.seed, "sampling static search: the seed of its samples")->capture_default_str();
  app.add_option("--static-restarts", options.static_path_restarts,
                 "sampling static search: when the search's best h has not improved for --static-stall expansions, "
                 "sample another static path (the next seed) and search afresh, at most this many times")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--static-stall", options.static_path_stall_expansions, "see --static-restarts [expansions]")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_flag("--path-successors", options.static_path_successors,
               "experience-graph shortcut successors: each expansion also tries the static path's next node");
  app.add_option("--static-inflation", options.static_path_inflation, "experience-graph inflation: cost per rad off the static path")->check(CLI::Range(1.0, 1e6))->capture_default_str();
  bool no_reuse = false;
  app.add_flag("--no-reuse-attempts", no_reuse,
               "run every ancestor-walk attempt even where an identical one ran before (default: take the earlier "
               "result; the plan is the same, for measuring the memo)");
  bool full_replays = false;
  app.add_flag("--full-replays", full_replays,
               "replay every failing candidate to its end (default: stop a validation replay at its first violated "
               "limit; the verdicts and so the plan are the same, for measuring)");
  bool no_refinement = false;
  app.add_flag("--no-bracing-refinement", no_refinement,
               "keep the search's plan as it is (default: RefineBracing lets the surfaces it touches carry load where "
               "that validates with lower effort)");
  app.add_option("--torque-headroom", options.torque_headroom,
                 "the planned feed-forward stays within this fraction of each torque limit; the rest is the feedback law's")
      ->check(CLI::Range(0.05, 1.0))->capture_default_str();
  app.add_option("--motion-headroom", options.motion_headroom,
                 "the planned velocities and accelerations stay within this fraction of their limits; the rest is for "
                 "a perturbed execution")
      ->check(CLI::Range(0.05, 1.0))->capture_default_str();
  bool no_robustness = false, stop_on_fragile = false;
  app.add_flag("--no-robustness", no_robustness,
               "do not replay the plan found under perturbations (default: its feedback law in closed loop from a start "
               "offset, with payload mass and friction changed, and read back from plan.json; a plan that fails is not solved)");
  app.add_option("--robust-start-offset", options.robustness.start_offset, "perturbed replays: start offset per joint [rad] (0: none)")
      ->check(CLI::Range(0.0, 0.1))->capture_default_str();
  app.add_option("--robust-payload", options.robustness.payload_mass_change, "perturbed replays: payload mass change, relative, ± (0: none)")
      ->check(CLI::Range(0.0, 0.99))->capture_default_str();
  app.add_option("--robust-friction", options.robustness.friction_change, "perturbed replays: friction change, relative, ± (0: none)")
      ->check(CLI::Range(0.0, 0.99))->capture_default_str();
  app.add_flag("--stop-on-fragile", stop_on_fragile,
               "end with no_path when the plan found fails its perturbed replays (default: search on for another)");
  app.add_option("--out", out, "write plan.json here (docs/plan-format.md)");
  std::string out_fragile;
  app.add_option("--out-fragile", out_fragile,
                 "diagnostics: when no plan is solved but one reached the goal and failed its perturbed replays, write "
                 "the last such plan (with its law and replays) as plan.json here, \"fragile\": true");
  std::string out_unrefined;
  app.add_option("--out-unrefined", out_unrefined,
                 "also write the search's own plan, before the bracing refinement, as plan.json here");
  app.add_option("--start", start_text, "start configuration q (space-separated, at rest) instead of the 'start' keyframe");
  app.add_flag("--quiet", quiet, "no progress line");
  std::string planner_name = "insat", endpoint_contact = "refuse";
  BaselineOptions baseline;
  app.add_option("--planner", planner_name, "insat, or baseline (the paper's RRT-Connect + direct collocation, contact as collision)")
      ->check(CLI::IsMember({"insat", "baseline"}))->capture_default_str();
  app.add_option("--baseline-torque-scale", baseline.torque_limit_scale, "baseline: scale the torque limits (1: real; inf: none); the result reports max |u|/u_lim against the real ones")
      ->capture_default_str();  // > 0 or inf (BaselineOptions::Validate checks it)
  app.add_option("--baseline-rrt-time", baseline.rrt_time, "baseline: RRT-Connect time [s]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--baseline-endpoint-contact", endpoint_contact, "baseline: refuse a start/goal in contact, or allow it to rest on a contact surface")
      ->check(CLI::IsMember({"refuse", "allow"}))->capture_default_str();
  app.add_option("--baseline-rrt-range", baseline.rrt_range, "baseline: RRT-Connect range [rad] (0: OMPL's default)")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--baseline-seed", baseline.seed, "baseline: random seed of RRT-Connect")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  const bool use_baseline = planner_name == "baseline";
  if (endpoint_contact == "allow") baseline.endpoint_contact = BaselineOptions::EndpointContact::kAllowResting;
  if (heuristic == "static-path") options.heuristic = InsatOptions::Heuristic::kStaticPath;
  if (static_direction == "backward") options.static_path_direction = SearchDirection::kBackward;
  if (static_search == "sampling") options.static_path_search = InsatOptions::StaticPathSearch::kSampling;
  if (no_refinement) options.bracing_refinement = false;
  if (no_robustness) options.robustness.enabled = false;
  if (stop_on_fragile) options.search_on_fragile = false;
  if (no_reuse) options.reuse_attempts = false;
  if (full_replays) {
    for (ScvxOptions* o : {&options.segment, &options.whole}) o->validation.stop_at_first_violation = false;
  }

  std::shared_ptr<const Scenario> scenario;
  try {
    Scenario loaded = Scenario::Load(file);
    if (!start_text.empty()) {
      const std::vector<double> q = ParseVector(start_text, "--start");
      if (static_cast<int>(q.size()) != loaded.dof()) {
        throw std::invalid_argument(fmt::format("--start needs {} numbers, got {}", loaded.dof(), q.size()));
      }
      State start{Eigen::Map<const Eigen::VectorXd>(q.data(), loaded.dof()), Eigen::VectorXd::Zero(loaded.dof())};
      loaded = loaded.WithStartGoal(start, std::nullopt);
    }
    scenario = std::make_shared<const Scenario>(std::move(loaded));
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-plan: {}\n", e.what());
    return 1;
  }
  std::unique_ptr<Planner> planner;
  try {
    if (use_baseline) {
      threads = 1;
      planner = std::make_unique<BaselinePlanner>(scenario, baseline);
    } else {
      std::shared_ptr<TaskRunner> runner;
      if (threads > 1) runner = std::make_shared<ThreadPool>(threads);
      planner = std::make_unique<InsatPlanner>(scenario, options, runner);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-plan: {}\n", e.what());
    return 1;
  }

  const StopCondition stop = StopCondition::AfterSeconds(time_limit);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::atomic<bool> done{false};
  std::thread watcher([&] {  // Ctrl-C cancels the planner (it returns kCancelled within a second)
    while (!done.load()) {
      if (g_interrupted.load()) stop.Cancel();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  const bool live = !quiet && isatty(fileno(stderr));
  auto progress = [&](const PlanProgress& p) {
    if (!live) return;
    fmt::print(stderr, "\r\033[K[insat-plan] {:.1f} s  expansions {}  OPEN {}  best h {:.3f} rad  optimizations {}",
               p.elapsed_seconds, p.expansions, p.open_size, p.best_heuristic, p.optimizations);
    std::fflush(stderr);
  };
  if (use_baseline) {
    fmt::print(stderr, "insat-plan: {} ({} DoF), baseline (RRT-Connect {} s + direct collocation), torque limit scale {}, time limit {} s\n",
               scenario->name(), scenario->dof(), baseline.rrt_time, baseline.torque_limit_scale, time_limit);
  } else {
    fmt::print(stderr, "insat-plan: {} ({} DoF), {} thread{}, eps {}, resolution {} rad, time limit {} s\n",
               scenario->name(), scenario->dof(), threads, threads > 1 ? "s" : "", options.epsilon,
               options.lattice.resolution, time_limit);
  }
  const PlanResult result = planner->Plan(stop, progress);
  done.store(true);
  watcher.join();
  if (live) fmt::print(stderr, "\n");

  const PlanStats& s = result.stats;
  fmt::print(stderr, "insat-plan: {}: {}\n", ToString(result.status), result.message);
  fmt::print(stderr,
             "  {:.2f} s wall ({:.2f} s in optimization and {:.2f} s in successor checks over {} thread(s), {:.2f} s search); "
             "{} expansions, {} successors ({} pruned, {} projected onto a surface), {} optimizations ({} succeeded)\n",
             s.wall_seconds, s.optimization_seconds, s.lattice_seconds, s.threads, s.search_seconds, s.expansions, s.generated, s.pruned,
             s.projected, s.optimizations, s.optimizations_succeeded);
  if (s.optimizations_reused > 0) {
    fmt::print(stderr, "  of the optimizations, {} reused from identical earlier attempts (not run again)\n", s.optimizations_reused);
  }
  if (!use_baseline && s.optimization_seconds > 0.0) {
    fmt::print(stderr, "  of the optimization: {:.2f} s in O_w; {:.2f} s cold seeds, {:.2f} s rollouts and validations, {:.2f} s linearizations, {:.2f} s QPs\n",
               s.whole_optimization_seconds, s.seed_seconds, s.rollout_seconds, s.linearize_seconds, s.qp_seconds);
  }
  if (options.heuristic == InsatOptions::Heuristic::kStaticPath) {
    const bool sampling = options.static_path_search == InsatOptions::StaticPathSearch::kSampling;
    fmt::print(stderr, "  static path search ({}): {} {} ({} lattice checks) in {:.1f} s, {}\n", sampling ? "sampling" : "lattice",
               s.static_path_expansions, sampling ? "samples" : "expansions", s.static_path_evaluations, s.static_path_seconds,
               s.static_path_nodes > 0 ? fmt::format("path of {} nodes", s.static_path_nodes) : std::string("no path (Euclidean heuristic used)"));
    if (s.static_path_restarts > 0) {
      fmt::print(stderr, "  static path restarts: {} (no better h for {} expansions on the path before)\n", s.static_path_restarts,
                 options.static_path_stall_expansions);
    }
    if (options.static_path_successors) {
      fmt::print(stderr, "  shortcut successors onto the static path: {} tried, {} reached\n", s.path_successors, s.path_successors_reached);
    }
  }
  if (result.solved()) {
    fmt::print(stderr, "  plan: {:.2f} s, {} intervals, max |u|/u_lim {:.3f}, goal error {:.4f} rad, in contact {:.0f}% of the time\n",
               result.trajectory.duration(), result.trajectory.intervals(), result.validation.max_torque_ratio,
               result.validation.goal_error, 100.0 * result.trajectory.contact_fraction());
    if (result.robustness.checked) {
      fmt::print(stderr, "  feedback law ({}): {}; feed-forward within {:.3f} of the limits (headroom setting {:.2f})\n",
                 result.feedback_source, result.robustness.message, result.validation.max_torque_ratio, options.torque_headroom);
    }
    if (options.bracing_refinement && !use_baseline) {
      const double after = result.trajectory.cost.effort;
      fmt::print(stderr, "  bracing refinement: {} braced candidates kept over {} contact phases, effort {:.4f} -> {:.4f} ({:+.1f} %) in {:.1f} s\n",
                 s.refinement_braced, s.refinement_phases, s.refinement_effort_before, after,
                 s.refinement_effort_before > 0 ? 100.0 * (after / s.refinement_effort_before - 1.0) : 0.0, s.refinement_seconds);
    }
  }
  if (!out.empty()) {
    std::ofstream f(out);
    if (!f) {
      fmt::print(stderr, "insat-plan: cannot write {}\n", out);
      return 1;
    }
    nlohmann::json j = PlanToJson(result, *scenario, options);
    if (use_baseline) {
      j["planner"] = "baseline";
      j["options"] = {{"rrt_time", baseline.rrt_time}, {"collision_margin", baseline.collision_margin},
                      {"torque_limit_scale", std::isfinite(baseline.torque_limit_scale) ? nlohmann::json(baseline.torque_limit_scale) : nlohmann::json("inf")},
                      {"endpoint_contact", endpoint_contact}, {"seed", baseline.seed}};
    }
    f << j.dump(1) << "\n";
    fmt::print(stderr, "  wrote {}\n", out);
  }
  if (!out_unrefined.empty() && !use_baseline) {
    std::ofstream f(out_unrefined);
    if (!f) {
      fmt::print(stderr, "insat-plan: cannot write {}\n", out_unrefined);
      return 1;
    }
    PlanResult unrefined = result;
    unrefined.robustness = RobustnessReport{};  // its perturbed replays were not run (unless it is the plan)
    if (!result.search_trajectory.u.empty()) {
      unrefined.trajectory = result.search_trajectory;
      unrefined.validation = result.search_validation;
    }
    InsatOptions as_searched = options;
    as_searched.bracing_refinement = false;
    f << PlanToJson(unrefined, *scenario, as_searched).dump(1) << "\n";
    fmt::print(stderr, "  wrote {} (the search's plan before the bracing refinement)\n", out_unrefined);
  }
  if (!out_fragile.empty() && !result.solved() && !result.fragile_trajectory.x.empty()) {
    std::ofstream f(out_fragile);
    if (!f) {
      fmt::print(stderr, "insat-plan: cannot write {}\n", out_fragile);
      return 1;
    }
    PlanResult fragile = result;
    fragile.trajectory = result.fragile_trajectory;
    fragile.validation = result.fragile_validation;
    nlohmann::json j = PlanToJson(fragile, *scenario, options);
    j["fragile"] = true;
    f << j.dump(1) << "\n";
    fmt::print(stderr, "  wrote {} (the last plan that reached the goal but failed its perturbed replays: not a plan)\n", out_fragile);
  }
  return ExitCode(result.status);
}
