// insat-plan: plan one scenario with INSAT (paper Alg. 1), or with the paper's baseline
// (--planner baseline: RRT-Connect + direct collocation, core/baseline/baseline_planner.h), and write plan.json.
// Exit code 0 only for a validated plan (plain MuJoCo, virtual forces off); otherwise non-zero
// with the reason on stderr.

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "client/parse_vector.h"
#include "client/settings_flags.h"
#include "core/baseline/baseline_planner.h"
#include "core/search/insat_planner.h"
#include "core/settings/plan_json.h"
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
  std::string file, out, start_text, settings_file;
  int threads = 1;
  bool quiet = false;
  app.add_option("scenario", file,
                 "scenario MJCF file, or a name found in --scenario-dir (planar_ledge: DIR/planar_ledge.xml)");
  std::string scenario_dir = DefaultScenarioDirectory().string();
  app.add_option("--scenario-dir", scenario_dir, "where a scenario name that is not a file is looked up")->capture_default_str();
  app.add_option("--threads", threads, "worker threads K (the plan does not depend on K)")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--settings", settings_file,
                 "planner settings from FILE: a JSON object of KEY: VALUE, or a plan.json (its \"options\": plan with exactly "
                 "its settings again); the flags below override it");
  bool list_settings = false;
  app.add_flag("--list-settings", list_settings, "print every planner setting (key, flag, unit, default, allowed values) as markdown and exit");
  nlohmann::json given;
  AddSettingFlags(app, given);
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
  CLI11_PARSE(app, argc, argv);
  if (list_settings) {
    fmt::print("{}", SettingsMarkdown());
    return 0;
  }
  if (file.empty()) {
    fmt::print(stderr, "insat-plan: a scenario file is required (--help)\n");
    return 1;
  }
  // The settings: the defaults, then --settings FILE, then the flags; one check (ApplySettings).
  PlannerConfiguration configuration;
  try {
    if (!settings_file.empty()) ApplySettings(ReadSettingsFile(settings_file), configuration);
    ApplySettings(given, configuration);
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "insat-plan: {}\n", e.what());
    return 1;
  }
  const InsatOptions& options = configuration.options;
  const BaselineOptions& baseline = configuration.baseline;
  const bool use_baseline = configuration.planner == PlannerConfiguration::Planner::kBaseline;
  const double time_limit = configuration.time_limit;

  std::shared_ptr<const Scenario> scenario;
  try {
    const ScenarioLookup lookup = FindScenarioFile(file, {scenario_dir});
    if (!lookup.file) throw std::invalid_argument(fmt::format("scenario '{}' not found (tried {})", file, lookup.Tried()));
    Scenario loaded = Scenario::Load(*lookup.file);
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
    std::shared_ptr<TaskRunner> runner;
    if (use_baseline) {
      threads = 1;  // single-threaded
    } else if (threads > 1) {
      runner = std::make_shared<ThreadPool>(threads);
    }
    planner = MakePlanner(configuration, scenario, runner);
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
  // The progress line: live on a terminal; otherwise (a log) one line at most every 10 s and one
  // whenever the phase changes.
  const bool live = !quiet && isatty(fileno(stderr));
  double last_line = -1e9;
  std::string last_phase;
  auto progress = [&](const PlanProgress& p) {
    if (quiet) return;
    if (live) {
      fmt::print(stderr, "\r\033[K[insat-plan] {:.1f} s  expansions {}  OPEN {}  best h {:.3f} rad  optimizations {}  {}",
                 p.elapsed_seconds, p.expansions, p.open_size, p.best_heuristic, p.optimizations, p.phase);
      std::fflush(stderr);
    } else if (p.elapsed_seconds - last_line >= 10.0 || p.phase != last_phase) {
      last_line = p.elapsed_seconds;
      last_phase = p.phase;
      fmt::print(stderr, "[insat-plan] {:.1f} s  expansions {}  OPEN {}  best h {:.3f} rad  optimizations {}  {}\n", p.elapsed_seconds,
                 p.expansions, p.open_size, p.best_heuristic, p.optimizations, p.phase);
    }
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
  if (!use_baseline && options.heuristic == InsatOptions::Heuristic::kStaticPath) {
    const char* kind = options.static_path_search == InsatOptions::StaticPathSearch::kSampling  ? "sampling"
                       : options.static_path_search == InsatOptions::StaticPathSearch::kLattice ? "lattice"
                                                                                                 : "portfolio";
    fmt::print(stderr, "  static path search ({}): {} expansions and samples ({} lattice checks) in {:.1f} s, {}\n", kind,
               s.static_path_expansions, s.static_path_evaluations, s.static_path_seconds,
               s.static_path_nodes > 0 ? fmt::format("the last search on a path of {} nodes, round {}", s.static_path_nodes, s.static_path_round)
                                       : std::string("no path (Euclidean heuristic used)"));
    if (s.static_path_restarts > 0) {
      fmt::print(stderr, "  handed on to another static path {} time(s) (no better h for {} expansions, or OPEN empty)\n",
                 s.static_path_restarts, options.static_path_stall_expansions);
    }
    if (s.path_successors > 0) {
      fmt::print(stderr, "  shortcut successors onto the static path: {} tried, {} reached\n", s.path_successors, s.path_successors_reached);
    }
  }
  if (result.solved()) {
    fmt::print(stderr,
               "  plan: {:.2f} s, {} intervals, max |u|/u_lim {:.3f}, goal error {:.4f} rad, in contact {:.0f}% of the intervals "
               "(distance <= 0; within 2 mm {:.0f}%)\n",
               result.trajectory.duration(), result.trajectory.intervals(), result.validation.max_torque_ratio,
               result.validation.goal_error, 100.0 * result.validation.in_contact_fraction,
               100.0 * result.trajectory.contact_fraction());
    if (result.robustness.checked) {
      fmt::print(stderr, "  feedback law ({}): {}; feed-forward within {:.3f} of the limits (headroom setting {:.2f})\n",
                 result.feedback_source, result.robustness.message, result.validation.max_torque_ratio, options.torque_headroom);
    }
    if (options.bracing_refinement && !use_baseline) {
      const double after = s.refinement_effort_after;
      fmt::print(stderr, "  bracing refinement: {} braced candidates kept over {} contact phases, effort {:.4f} -> {:.4f} ({:+.1f} %) in {:.1f} s{}\n",
                 s.refinement_braced, s.refinement_phases, s.refinement_effort_before, after,
                 s.refinement_effort_before > 0 ? 100.0 * (after / s.refinement_effort_before - 1.0) : 0.0, s.refinement_seconds,
                 s.refinement_candidates_refused > 0
                     ? fmt::format(" ({} candidates refused by their perturbed replays)", s.refinement_candidates_refused)
                     : std::string());
    }
    if (s.plan_optimization_iterations > 0 && !use_baseline) {
      const double before = s.plan_optimization_effort_before, after = s.plan_optimization_effort_after;
      std::string verdict = "; no validated iterate below the effort it started from: not kept";
      if (!result.unoptimized_trajectory.x.empty()) {
        verdict = "; kept";
      } else if (after < before) {
        verdict = "; not kept: not below the robust plan's effort, or not robust (see the feedback law line)";
      } else if (s.plan_optimization_refused > 0) {
        verdict = fmt::format("; not kept: {} validated iterates below it failed the perturbed replays", s.plan_optimization_refused);
      }
      fmt::print(stderr, "  SCvx on the plan: {} iterations, {} steps accepted, effort {:.4f} -> {:.4f} ({:+.1f} %) in {:.1f} s{}\n",
                 s.plan_optimization_iterations, s.plan_optimization_accepted, before, after,
                 before > 0 ? 100.0 * (after / before - 1.0) : 0.0, s.plan_optimization_seconds, verdict);
    }
  }
  if (!out.empty()) {
    std::ofstream f(out);
    if (!f) {
      fmt::print(stderr, "insat-plan: cannot write {}\n", out);
      return 1;
    }
    nlohmann::json j = PlanToJson(result, *scenario, configuration);
    if (use_baseline) j["planner"] = "baseline";  // its settings are in "options" with INSAT's (unused)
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
    PlannerConfiguration as_searched = configuration;
    as_searched.options.bracing_refinement = false;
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
    nlohmann::json j = PlanToJson(fragile, *scenario, configuration);
    j["fragile"] = true;
    f << j.dump(1) << "\n";
    fmt::print(stderr, "  wrote {} (the last plan that reached the goal but failed its perturbed replays: not a plan)\n", out_fragile);
  }
  return ExitCode(result.status);
}
