// insat-bench-trajopt: wall time per SCvx solve and its split between rollouts, linearization and
// the QP (Ipopt), SCvx iterations and final cost, on the problems of the trajectory optimization
// tests and one planar_ledge segment. Driven by scripts/bench-trajopt.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "core/optimization/scvx_optimizer.h"

using namespace insat;

namespace {
void RunWith(ScvxOptions::QpBackend backend, const std::string& label, const std::string& file, int intervals,
             const State* from, const SegmentTarget* to) {
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(file));
  ScvxOptions options;
  options.intervals = intervals;
  options.qp_backend = backend;
  ScvxOptimizer optimizer(scenario, options);
  const State start = from ? *from : scenario->start();
  const SegmentTarget target = to ? *to : SegmentTarget{scenario->goal().q, scenario->goal().qd, 5};
  const OptimizationResult r = optimizer.Optimize(start, target, StopCondition::AfterSeconds(300));
  const OptimizerStats& s = r.stats;
  fmt::print("{:<6} {:<34} T={:<4} {:<15} wall {:6.2f} s | rollouts {:5.2f} s ({:2.0f}%) linearize {:5.2f} s ({:2.0f}%) QP {:5.2f} s "
             "({:2.0f}%, {} QP its) | SCvx its {:2d} accepted {:2d} | effort {:.4f} goal err {:.4f} | {}\n",
             backend == ScvxOptions::QpBackend::kIpopt ? "ipopt" : "ipm", label, r.trajectory.intervals(), ToString(r.status), s.wall_seconds, s.rollout_seconds,
             100 * s.rollout_seconds / s.wall_seconds, s.linearize_seconds, 100 * s.linearize_seconds / s.wall_seconds,
             s.qp_seconds, 100 * s.qp_seconds / s.wall_seconds, s.qp_iterations, s.iterations, s.accepted,
             r.trajectory.cost.effort, r.validation.goal_error, r.validation.message);
}
// Both QP backends on the same problem, back to back (a ratio in one run).
void Run(const std::string& label, const std::string& file, int intervals, const State* from, const SegmentTarget* to) {
  RunWith(ScvxOptions::QpBackend::kIpopt, label, file, intervals, from, to);
  RunWith(ScvxOptions::QpBackend::kInteriorPoint, label, file, intervals, from, to);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the SCvx trajectory optimizer (see scripts/bench-trajopt)."};
  std::string root = ".";
  app.add_option("--root", root, "repository root")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  const std::string models = root + "/tests/models/", scenarios = root + "/configs/scenarios/";
  Run("pendulum swing-up (test 1)", models + "pendulum.xml", 150, nullptr, nullptr);
  Run("bracing arm, board (test 2)", models + "brace_arm.xml", 40, nullptr, nullptr);
  Run("bracing arm, board, auto horizon", models + "brace_arm.xml", 0, nullptr, nullptr);
  Run("bracing arm, free space (test 2)", models + "brace_arm_free.xml", 40, nullptr, nullptr);
  // One lattice edge of planar_ledge: the start with joint 1 moved by one resolution step (0.2 rad).
  auto ledge = Scenario::Load(scenarios + "planar_ledge.xml");
  SegmentTarget step{ledge.start().q, std::nullopt, 0};
  step.q[0] -= 0.2;
  Run("planar_ledge segment (q1 -0.2 rad)", scenarios + "planar_ledge.xml", 0, nullptr, &step);
  return 0;
}
