// insat-scvx-probe: one SCvx solve (or one computed-torque reference run) with the settings on the
// command line, for the sensitivity studies in docs/BENCHMARKS.md (scripts/bench-horizons).

#include <cmath>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "core/scvx_optimizer.h"
#include "core/static_torque.h"

using namespace insat;

namespace {

// A slow smoothstep from the start to the goal tracked with computed-torque PD,
// u = G(q) + M(q)(kp (q_ref − q) − kd q̇), clamped to the limits; then the validator's verdict.
ValidationReport ComputedTorqueDescent(const std::shared_ptr<const Scenario>& scenario, double seconds, int hold) {
  ContactDynamics dynamics(scenario);
  const mjModel& m = scenario->model();
  MjDataPtr d = MakeData(m);
  const int n = scenario->dof();
  const double kp = 100.0, kd = 20.0;
  const int intervals = static_cast<int>(std::ceil(seconds / dynamics.control_interval())) + hold + 20;  // + 0.4 s to settle
  Eigen::VectorXd x = StackState(scenario->start()), next;
  DynamicsMemory memory = dynamics.InitialMemory();
  std::vector<Eigen::VectorXd> u;
  std::vector<mjtNum> mass(static_cast<size_t>(n) * n);
  for (int i = 0; i < intervals; ++i) {
    const double s = std::min(1.0, i * dynamics.control_interval() / seconds);
    const Eigen::VectorXd q_ref = scenario->start().q + (scenario->goal().q - scenario->start().q) * (s * s * (3 - 2 * s));
    const Eigen::VectorXd q = x.head(n), qd = x.tail(n);
    const Eigen::VectorXd g = GravityTorque(m, *d, q);
    mj_crb(&m, d.get());  // GravityTorque left the com quantities of q in d
    mj_fullM(&m, mass.data(), d->qM);
    const Eigen::Map<const Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(mass.data(), n, n);
    u.push_back((g + M * (kp * (q_ref - q) - kd * qd)).cwiseMax(-scenario->limits().torque).cwiseMin(scenario->limits().torque));
    dynamics.Step(x, u.back(), {}, memory, next);
    x = next;
  }
  return ValidateTrajectory(dynamics, scenario->start(), u, {scenario->goal().q, scenario->goal().qd, hold});
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"One SCvx solve from the scenario's start (or --start) to its goal, with the settings given."};
  std::string file, backend = "ipopt", start_text;
  int intervals = 0, iterations = 50, hold = 5;
  double state_trust = 0.0, computed_torque = 0.0;
  bool first_feasible = false;
  double seed_force_weight = -1.0;
  std::string target_text;
  app.add_option("scenario", file, "scenario MJCF file")->required()->check(CLI::ExistingFile);
  app.add_option("--intervals", intervals, "control intervals before the hold (0: automatic)")->capture_default_str();
  app.add_option("--iterations", iterations, "SCvx iterations")->capture_default_str();
  app.add_option("--backend", backend, "QP backend: ipopt or ipm")->check(CLI::IsMember({"ipopt", "ipm"}))->capture_default_str();
  app.add_option("--state-trust", state_trust, "state trust region (position; velocity is 10x)")->capture_default_str();
  app.add_option("--hold", hold, "goal hold intervals")->capture_default_str();
  app.add_option("--start", start_text, "start configuration, space-separated (default: the keyframe)");
  app.add_option("--computed-torque", computed_torque, "instead of SCvx: a computed-torque descent over this many seconds");
  app.add_option("--target", target_text, "end at this configuration with free velocity and no hold (a planner edge)");
  app.add_option("--seed-force-weight", seed_force_weight, "ScvxOptions::seed_force_weight (default: the option's)");
  app.add_flag("--first-feasible", first_feasible, "stop at the first validated iterate (as the planner does)");
  CLI11_PARSE(app, argc, argv);

  Scenario loaded = Scenario::Load(file);
  if (!start_text.empty()) {
    std::istringstream in(start_text);
    State start{Eigen::VectorXd::Zero(loaded.dof()), Eigen::VectorXd::Zero(loaded.dof())};
    for (int j = 0; j < loaded.dof(); ++j) in >> start.q[j];
    loaded = loaded.WithStartGoal(start, std::nullopt);
  }
  auto scenario = std::make_shared<const Scenario>(std::move(loaded));
  if (computed_torque > 0) {
    const ValidationReport v = ComputedTorqueDescent(scenario, computed_torque, hold);
    fmt::print("computed-torque descent {:.1f} s: {} | max acceleration {:.2f}x limit, velocity {:.2f}x, penetration {:.4f} m\n",
               computed_torque, v.message, v.max_acceleration_ratio, v.max_velocity_ratio, v.max_surface_penetration);
    return v.feasible ? 0 : 1;
  }
  ScvxOptions options;
  options.intervals = intervals;
  options.max_iterations = iterations;
  options.stop_at_first_feasible = first_feasible;
  if (seed_force_weight >= 0) options.seed_force_weight = seed_force_weight;
  options.qp_backend = backend == "ipm" ? ScvxOptions::QpBackend::kInteriorPoint : ScvxOptions::QpBackend::kIpopt;
  options.state_trust_position = state_trust;
  options.state_trust_velocity = 10.0 * state_trust;
  ScvxOptimizer optimizer(scenario, options);
  SegmentTarget target{scenario->goal().q, scenario->goal().qd, hold};
  if (!target_text.empty()) {
    std::istringstream in(target_text);
    target = {Eigen::VectorXd::Zero(scenario->dof()), std::nullopt, 0};
    for (int j = 0; j < scenario->dof(); ++j) in >> target.q[j];
  }
  const OptimizationResult r =
      optimizer.Optimize(scenario->start(), target, StopCondition::AfterSeconds(600));
  fmt::print("{} T={} {} | {} SCvx its, {} accepted, {} QP fallbacks, {:.2f} s | contact fraction {:.2f} | {}\n",
             scenario->name(), r.trajectory.intervals(), ToString(r.status), r.stats.iterations, r.stats.accepted,
             r.stats.qp_fallbacks, r.stats.wall_seconds, r.trajectory.contact_fraction(), r.validation.message);
  return r.feasible() ? 0 : 1;
}
