// insat-scvx-probe: one SCvx solve (or one computed-torque reference run) with the settings on the
// command line, for the sensitivity studies in docs/BENCHMARKS.md (scripts/bench-horizons).

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <Eigen/Eigenvalues>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/search/bracing_refinement.h"
#include "core/dynamics/linearization.h"
#include "core/dynamics/mujoco_support.h"
#include "core/settings/plan_json.h"
#include "core/plan/robustness.h"
#include "core/search/insat_planner.h"
#include "core/plan/trajectory_json.h"
#include "core/optimization/inverse_dynamics_optimizer.h"
#include "core/optimization/scvx_optimizer.h"
#include "core/dynamics/static_torque.h"
#include "core/optimization/trajectory_validator.h"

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

// How one control interval of a plan responds to a torque change of ε·u_lim (alternating signs per
// joint) for ε from 1e-9 to 1e-2: |Δx_next|∞/ε is constant where the dynamics are smooth; a jump marks
// a discontinuity (MuJoCo's contact set or forces switching). Prints MuJoCo's contacts after each step.
// The plan's nominal replay (its torques open loop, as its nominal closed-loop replay) from the
// scenario's start up to interval `at`: the state there, `memory` the solver's memory there.
Eigen::VectorXd ReplayTo(ContactDynamics& dynamics, const Scenario& scenario, const Trajectory& plan, int at, DynamicsMemory& memory) {
  if (at < 0 || at >= plan.intervals()) throw std::invalid_argument(fmt::format("--at-interval must be in [0, {})", plan.intervals()));
  Eigen::VectorXd x = StackState(scenario.start()), next;
  for (int i = 0; i < at; ++i) {
    dynamics.Step(x, plan.u[static_cast<size_t>(i)], {}, memory, next);
    x = next;
  }
  return x;
}

void ContactSensitivity(const std::shared_ptr<const Scenario>& scenario, const Trajectory& plan, int at) {
  ContactDynamics dynamics(scenario);
  const mjModel& m = dynamics.model();
  const int n = scenario->dof();
  DynamicsMemory memory = dynamics.InitialMemory();
  Eigen::VectorXd x = ReplayTo(dynamics, *scenario, plan, at, memory), next;
  fmt::print("interval {} of {} (t = {:.3f} s), x drifted {:.3g} rad from the plan's state there\n", at, plan.intervals(),
             at * dynamics.control_interval(), (x - plan.x[static_cast<size_t>(at)]).head(n).cwiseAbs().maxCoeff());
  Eigen::VectorXd pattern(n);
  for (int j = 0; j < n; ++j) pattern[j] = (j % 2 == 0 ? 1.0 : -1.0) * scenario->limits().torque[j];
  const auto contacts = [&]() {
    const mjData& d = dynamics.data();
    std::string text;
    for (int c = 0; c < d.ncon; ++c) {
      if (d.contact[c].exclude != 0 || d.contact[c].efc_address < 0) continue;  // within the detection gap: no force
      mjtNum wrench[6];
      mj_contactForce(&m, &d, c, wrench);
      text += fmt::format(" [{}–{} d {:.2e} f {:.4g}]", ObjectName(m, mjOBJ_GEOM, d.contact[c].geom1),
                          ObjectName(m, mjOBJ_GEOM, d.contact[c].geom2), d.contact[c].dist, wrench[0]);
    }
    return text;
  };
  DynamicsMemory base_memory = memory;
  Eigen::VectorXd base;
  dynamics.Step(x, plan.u[static_cast<size_t>(at)], {}, base_memory, base);
  fmt::print("  ε 0: contacts with force:{}\n", contacts());
  for (const double eps : {1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2}) {
    DynamicsMemory mem = memory;
    dynamics.Step(x, plan.u[static_cast<size_t>(at)] + eps * pattern, {}, mem, next);
    fmt::print("  ε {:g}: |Δq| {:.3g} rad, |Δq̇| {:.3g} rad/s, |Δq̇|/ε {:.4g};{}\n", eps, (next - base).head(n).cwiseAbs().maxCoeff(),
               (next - base).tail(n).cwiseAbs().maxCoeff(), (next - base).tail(n).cwiseAbs().maxCoeff() / eps, contacts());
  }
}

// The plan's feedback law in closed loop, interval by interval from `at` (`span` intervals): the
// interval linearized by finite differences in the scenario's contacts and in free space
// (MakeFreeSpaceDynamics, where the law's gains come from), and the eigenvalues of A + B K_i. A real
// eigenvalue at or below −1 is a mode that flips sign every interval: the law's correction
// overshoots (a light joint's response in contact); its eigenvector's largest joint is named.
void ClosedLoopModes(const std::shared_ptr<const Scenario>& scenario, const Trajectory& plan, int at, int span) {
  ContactDynamics dynamics(scenario);
  auto free_space = MakeFreeSpaceDynamics(dynamics);
  const int n = scenario->dof();
  if (plan.feedback.size() != plan.u.size()) throw std::invalid_argument("--closed-loop: the plan has no feedback law");
  DynamicsMemory memory = dynamics.InitialMemory();
  Eigen::VectorXd x = ReplayTo(dynamics, *scenario, plan, at, memory), next;
  const auto describe = [&](const IntervalJacobians& J, const Eigen::MatrixXd& K) {
    Eigen::EigenSolver<Eigen::MatrixXd> eig(J.A + J.B * K);
    double radius = 0.0, most_negative = 0.0;
    int joint = -1;
    for (int k = 0; k < eig.eigenvalues().size(); ++k) {
      const std::complex<double> l = eig.eigenvalues()[k];
      radius = std::max(radius, std::abs(l));
      if (std::abs(l.imag()) < 1e-9 && l.real() < most_negative) {
        most_negative = l.real();
        eig.eigenvectors().col(k).head(n).cwiseAbs().maxCoeff(&joint);
      }
    }
    return fmt::format("radius {:.3f}, most negative real {:+.3f}{}", radius, most_negative,
                       joint >= 0 ? fmt::format(" ({})", scenario->joint_names()[static_cast<size_t>(joint)]) : "");
  };
  for (int i = at; i < std::min(plan.intervals(), at + span); ++i) {
    const auto k = static_cast<size_t>(i);
    IntervalJacobians in_contact, in_free_space;
    LinearizeInterval(dynamics, x, plan.u[k], {}, memory, LinearizationOptions{}, in_contact);
    LinearizeInterval(*free_space, x, plan.u[k], {}, free_space->InitialMemory(), LinearizationOptions{}, in_free_space);
    fmt::print("interval {:4d} (t {:.2f} s): in contact {} | free space {}\n", i, i * dynamics.control_interval(),
               describe(in_contact, *plan.feedback[k]), describe(in_free_space, *plan.feedback[k]));
    dynamics.Step(x, plan.u[k], {}, memory, next);
    x = next;
  }
}

// The input plan.json with its trajectory replaced by `trajectory`, written to `path` (nothing where
// `path` is empty).
// Writes `plan` (plan.json) with its trajectory replaced by `trajectory` and every figure of the
// trajectory (effort, limits, contacts, headroom, robustness) written again from `validation` and
// `verdict`, so that none is the input plan's; its statistics and options stay the input's, and its
// message says what replaced it.
void WriteReplacedPlan(const Scenario& scenario, const nlohmann::json& plan, const Trajectory& trajectory,
                       const ValidationReport& validation, const PlanVerdict* verdict, const std::string& what,
                       const std::string& path) {
  if (path.empty()) return;
  PlanResult result;
  result.trajectory = trajectory;
  result.validation = validation;
  if (verdict != nullptr) {
    result.robustness = verdict->report;
    result.feedback_source = verdict->source;
  }
  const nlohmann::json figures = PlanToJson(result, scenario, InsatOptions::Defaults());
  nlohmann::json out = plan;
  out.erase("robustness");
  for (const char* key : {"dt", "t", "q", "qd", "u", "feedback", "contact", "max_torque_ratio", "goal_error", "contact_fraction",
                          "in_contact_fraction", "max_velocity_ratio", "max_acceleration_ratio", "max_interval_acceleration_ratio",
                          "max_onset_acceleration_ratio", "onset_intervals", "max_torque_step_ratio", "effort", "torque_headroom_kept",
                          "feedback_source", "robustness"}) {
    if (figures.contains(key)) out[key] = figures.at(key);
  }
  out["message"] = what + " (insat-scvx-probe; the statistics and options are the input plan's): " + plan.value("message", std::string());
  std::ofstream(path) << out.dump() << "\n";
  fmt::print("wrote {}\n", path);
}

// How many of a plan's last intervals are its final approach and set-down: from 0.2 s before the onset
// of its last contact phase (plan.json's "contact") where it ends in contact, else its goal hold.
int FinalApproachIntervals(const nlohmann::json& plan, const Trajectory& trajectory, int hold) {
  std::vector<bool> touching;
  for (const auto& surfaces : plan.at("contact")) touching.push_back(!surfaces.empty());
  const int T = trajectory.intervals();
  if (static_cast<int>(touching.size()) != T || !touching.back()) return hold;
  int onset = T - 1;
  while (onset > 0 && touching[onset - 1]) --onset;
  const int before = static_cast<int>(std::lround(0.2 / trajectory.dt));
  return std::max(hold, T - std::max(1, onset - before));
}

// The inverse-dynamics optimizer on the timestep grid from a plan: the plan with its states and torques
// replaced by the optimized reference's (its law kept).
Trajectory InverseDynamicsOptimized(const std::shared_ptr<const Scenario>& scenario, const Trajectory& plan, int hold,
                                    const InverseDynamicsOptions& options, int restore_iterations) {
  InverseDynamicsOptimizer optimizer(scenario);
  InverseDynamicsResult r = optimizer.Optimize(plan, hold, options);
  auto report = [&] {
    fmt::print("inverse-dynamics optimizer ({} steps frozen, tube {} rad, w {}, {} iterations, {:.1f} s, Ipopt: {}): effort {:.4f} -> {:.4f} ({:+.1f} %), "
             "max |ID - u|/u_lim {:.3g} -> {:.3g}\n",
             r.frozen_steps, options.tube, options.consistency_weight, r.iterations, r.seconds, r.ipopt_status, r.effort_before, r.effort_after,
             100.0 * (r.effort_after / r.effort_before - 1.0), r.consistency_before, r.consistency_after);
  };
  report();
  if (restore_iterations > 0) {  // a second pass in the scenario's own contacts
    InverseDynamicsOptions real = options;
    real.contact_smoothing = 0.0;
    real.max_iterations = restore_iterations;
    r = optimizer.Optimize(r.reference, r.q, hold, real);
    report();
  }
  return r.reference;
}

// How well the contact-implicit inverse dynamics reproduces a plan's own torques: the plan's torques
// replayed open loop in plain MuJoCo, substep by substep, and ID(q, v, a) (InverseDynamicsOptimizer::InverseDynamics)
// evaluated on its positions with the transcription's differences, once on MuJoCo's timestep grid (v_s =
// (q_s − q_{s−1})/h, a_s = (v_{s+1} − v_s)/h: its Euler step exactly) and once on the control grid.
void InverseDynamicsCheck(const std::shared_ptr<const Scenario>& scenario, const Trajectory& plan) {
  const mjModel& m = scenario->model();
  const JointLimits& lim = scenario->limits();
  InverseDynamicsOptimizer contact(scenario);
  const int substeps = contact.substeps(plan);
  std::vector<Eigen::VectorXd> v;
  const std::vector<Eigen::VectorXd> q = contact.ReplayPositions(plan, &v);
  const double h = m.opt.timestep;
  for (const int stride : {1, substeps}) {
    const double dt = h * stride;
    double worst = 0.0, sum = 0.0, id_effort = 0.0, velocity_gap = 0.0;
    int worst_at = -1, count = 0;
    for (size_t s = stride; s + stride < q.size(); s += stride) {
      const Eigen::VectorXd vs = (q[s] - q[s - stride]) / dt;
      const Eigen::VectorXd a = ((q[s + stride] - q[s]) / dt - vs) / dt;
      const Eigen::VectorXd& u = plan.u[s / substeps];
      const Eigen::VectorXd id = contact.InverseDynamics(q[s], vs, a);
      const double e = (id - u).cwiseQuotient(lim.torque).cwiseAbs().maxCoeff();
      if (e > worst) worst = e, worst_at = static_cast<int>(s);
      sum += e;
      ++count;
      id_effort += dt * id.cwiseQuotient(lim.torque).squaredNorm();
      velocity_gap = std::max(velocity_gap, (vs - v[s]).cwiseAbs().maxCoeff());
    }
    fmt::print("inverse dynamics on the {} grid ({:.3f} s, {} points): |ID − u|/u_lim mean {:.3g}, max {:.3g} at t = {:.3f} s; "
               "effort of the ID torques {:.4f} (the plan's {:.4f}); max |v_s − q̇_s| {:.3g} rad/s\n",
               stride == 1 ? "MuJoCo timestep" : "control", dt, count, sum / std::max(1, count), worst, worst_at * h, id_effort,
               EffortCost(plan, lim), velocity_gap);
  }
}

int Probe(int argc, char** argv);

}  // namespace

// Bad settings or files end with their message and exit code 1, not an abort.
int main(int argc, char** argv) {
  try {
    return Probe(argc, argv);
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-scvx-probe: {}\n", e.what());
    return 1;
  }
}

namespace {

int Probe(int argc, char** argv) {
  CLI::App app{"One SCvx solve from the scenario's start (or --start) to its goal, with the settings given."};
  std::string file, backend = "ipopt", start_text;
  int intervals = 0, iterations = 50, hold = 5;
  double state_trust = -1.0, computed_torque = 0.0;
  bool first_feasible = false;
  double seed_force_weight = -1.0;
  std::string target_text;
  app.add_option("scenario", file, "scenario MJCF file")->required()->check(CLI::ExistingFile);
  app.add_option("--intervals", intervals, "control intervals before the hold (0: automatic)")->capture_default_str();
  app.add_option("--iterations", iterations, "SCvx iterations")->capture_default_str();
  app.add_option("--backend", backend, "QP backend: ipopt or ipm")->check(CLI::IsMember({"ipopt", "ipm"}))->capture_default_str();
  double state_trust_velocity = -1.0;
  app.add_option("--state-trust-velocity", state_trust_velocity, "ScvxOptions::state_trust_velocity [rad/s per unit r] (-1: as --state-trust gives)");
  app.add_option("--state-trust", state_trust, "ScvxOptions::state_trust_position [rad per unit r]; velocity is 10x (-1: the option's)")->capture_default_str();
  app.add_option("--hold", hold, "goal hold intervals")->capture_default_str();
  app.add_option("--start", start_text, "start configuration, space-separated (default: the keyframe)");
  app.add_option("--computed-torque", computed_torque, "instead of SCvx: a computed-torque descent over this many seconds");
  app.add_option("--target", target_text, "end at this configuration with free velocity and no hold (a planner edge)");
  app.add_option("--seed-force-weight", seed_force_weight, "ScvxOptions::seed_force_weight (default: the option's)");
  app.add_flag("--first-feasible", first_feasible, "stop at the first validated iterate (as the planner does)");
  std::string chain_file;
  app.add_option("--chain", chain_file,
                 "planner edges along a path: a file of configurations, one a line; each edge starts from the previous "
                 "edge's final state (the first line, at rest, is the start), free end velocity, no hold; it stops after an "
                 "edge that failed on more than missing its target")
      ->check(CLI::ExistingFile);
  double seed_frequency = -1.0, seed_friction = -1.0;
  app.add_option("--seed-frequency", seed_frequency, "ScvxOptions::seed_tracking_frequency (default: the option's)");
  app.add_option("--seed-friction-scale", seed_friction, "ScvxOptions::seed_friction_scale (default: the option's)");
  double slip_regularization = -1.0;
  app.add_option("--slip-regularization", slip_regularization,
                 "ScvxOptions::seed_slip_regularization and BracingRefinementOptions::slip_regularization [m/s], s0 of the "
                 "regularized Coulomb friction of the braced feed-forward (default 0: Coulomb's switch; the planner's under a torque-step bound: 0.003)");
  double tracking_scale = -1.0;
  app.add_option("--tracking-scale", tracking_scale,
                 "ScvxOptions::tracking_position_scale [rad]; the velocity scale is 10x (default: the options')");
  double successors = 0.0;
  app.add_option("--successors", successors,
                 "instead of one solve: the 2N raw lattice edges from the start, q ± STEP·e_j (free end velocity, no "
                 "hold, no projection), one line each and how many validate");
  int kinetic = -1;
  app.add_option("--seed-kinetic-friction", kinetic, "ScvxOptions::seed_kinetic_friction, 0 or 1 (default: the option's)");
  double bracing_fraction = -1.0;
  app.add_option("--seed-bracing-fraction", bracing_fraction, "ScvxOptions::seed_bracing_fraction (default: the option's)");
  int seed_lqr_rounds = -1;
  app.add_option("--seed-lqr-rounds", seed_lqr_rounds, "ScvxOptions::seed_lqr_rounds (default: the option's)");
  double seed_smoothing = -1.0;
  app.add_option("--seed-smoothing", seed_smoothing, "ScvxOptions::seed_smoothing [s] (default: the option's; the planner's under a torque-step bound: 0.1)");
  double goal_penalty = -1.0;
  app.add_option("--goal-penalty", goal_penalty, "ScvxOptions::goal_penalty (default: the option's)");
  int plan_pinned_iterations = -1;
  app.add_option("--plan-pinned-iterations", plan_pinned_iterations,
                 "with --optimize-plan: InsatOptions::plan_pinned_iterations, the pinned pass after the first (default: the option's)");
  int plan_free_space_iterations = -1;
  app.add_option("--plan-free-space-iterations", plan_free_space_iterations,
                 "with --optimize-plan: InsatOptions::plan_free_space_iterations, the free-space pass after the pinned one (default: the option's)");
  int plan_iterations = -1;
  app.add_option("--plan-iterations", plan_iterations, "with --optimize-plan: InsatOptions::plan_iterations (default: the option's)");
  double fd_epsilon = -1.0;
  app.add_option("--fd-epsilon", fd_epsilon,
                 "with --optimize-plan: SCvx's finite-difference step (ScvxOptions::linearization.epsilon, default 1e-6), "
                 "central differences when given: a secant across MuJoCo's contact switching at the trust region's scale");
  double linearization_smoothing = -1.0;
  app.add_option("--linearization-smoothing", linearization_smoothing,
                 "with --optimize-plan: ScvxOptions::linearization_smoothing, σ of the bundled (randomized-smoothing) "
                 "linearization as a fraction of the trust region (default 0: finite differences)");
  int pin_window = -1;
  app.add_option("--pin-window", pin_window,
                 "with --optimize-plan: ScvxOptions::pin_window, intervals a rejected step pins before where its rollout "
                 "left the prediction (default 0: off)");
  int feasible_path = -1;
  app.add_option("--feasible-path", feasible_path,
                 "with --optimize-plan: ScvxOptions::feasible_path, 0 or 1 (a step is taken only to a kept plan; refused ones "
                 "pin where they broke; default: the planner's)");
  int bundle_samples = 0;
  app.add_option("--bundle-samples", bundle_samples,
                 "with --linearization-smoothing: antithetic pairs an interval (LinearizationOptions::bundle_samples; "
                 "default: one per state and torque)");
  bool acceleration_trust = false;
  app.add_flag("--acceleration-trust", acceleration_trust,
               "with --optimize-plan: ScvxOptions::acceleration_scaled_trust_region (each joint's trust region by the torque that reaches its acceleration limit)");
  double limit_screen = -1.0;
  app.add_option("--limit-screen", limit_screen,
                 "with --optimize-plan: ScvxOptions::limit_screen (velocity/acceleration rows enter the QP where the nominal is at "
                 "least this fraction of the limit; default: the option's)");
  double theta_trust = -1.0;
  app.add_option("--theta-trust", theta_trust,
                 "with --optimize-plan: ScvxOptions::theta_trust_scale times this (0: the virtual parameters stay as they are; "
                 "default: the option's)");
  double free_space_trust = -1.0;
  app.add_option("--free-space-trust", free_space_trust,
                 "with --optimize-plan: InsatOptions::plan_free_space_trust (the free-space pass's trust region far from every "
                 "contact, as a multiple of r; default: the option's)");
  double goal_backoff = -1.0;
  app.add_option("--goal-backoff", goal_backoff,
                 "with --optimize-plan: InsatOptions::plan_goal_backoff, the free-space pass's goal_band_backoff (its QP's goal rows this fraction inside the merit's band; "
                 "default: the option's)");
  double limit_backoff = -1.0;
  app.add_option("--limit-backoff", limit_backoff,
                 "with --optimize-plan: InsatOptions::plan_limit_backoff, the free-space pass's limit_backoff (its QP's velocity and acceleration rows this fraction inside the "
                 "merit's; default: the option's)");
  double free_space_distance = -1.0;
  app.add_option("--free-space-distance", free_space_distance,
                 "with --optimize-plan: ScvxOptions::free_space_distance [m], every pass (default: the option's)");
  double contact_trust = -1.0;
  app.add_option("--contact-trust", contact_trust,
                 "with --optimize-plan: ScvxOptions::contact_trust_scale of the first two passes (the trust region near contacts as a multiple of r; the free-space pass keeps 0; "
                 "default: the option's)");
  int free_space_margin = -1;
  app.add_option("--free-space-margin", free_space_margin,
                 "with --optimize-plan: ScvxOptions::free_space_trust_margin [intervals], every pass (default: the option's)");
  bool judge_rejected = false;
  app.add_flag("--judge-rejected", judge_rejected, "with --optimize-plan: ScvxOptions::judge_rejected_steps (a rejected step's candidate judged as a plan)");
  double contact_smoothing = -1.0;
  app.add_option("--contact-smoothing", contact_smoothing, "ScvxOptions::contact_smoothing, solimp d0 of SCvx's rollouts (default: the option's)");
  double goal_band = -1.0;
  app.add_option("--goal-band", goal_band, "ScvxOptions::goal_band, a fraction of the goal tolerances (default: the option's)");
  int free_gains = -1;
  app.add_option("--free-space-gains", free_gains, "ScvxOptions::free_space_tracking_gains, 0 or 1 (default: the option's)");
  double trust_region = -1.0;
  app.add_option("--trust-region", trust_region, "ScvxOptions::trust_region_initial [fraction of each torque limit] (default: the option's)");
  double goal_tolerance = -1.0;
  app.add_option("--goal-tolerance", goal_tolerance, "ValidationOptions::goal_tolerance [rad] (default: the option's; with --chain: the edges before the goal's)");
  std::string replay_file;
  app.add_option("--replay-plan", replay_file,
                 "instead of optimizing: replay plan.json's torques from the start in plain MuJoCo (a fresh "
                 "ContactDynamics, virtual forces off) and validate them against the goal, held --hold intervals")
      ->check(CLI::ExistingFile);
  std::string refine_file;
  app.add_option("--refine-plan", refine_file,
                 "instead of a cold solve: plan.json's torques as the warm start of O_w from the start to the goal "
                 "(held --hold intervals), --iterations SCvx iterations; prints the effort before and after")
      ->check(CLI::ExistingFile);
  std::string brace_file;
  app.add_option("--refine-bracing", brace_file,
                 "instead of optimizing: RefineBracing on plan.json (from the start to the goal, held --hold "
                 "intervals); --out writes the refined plan's q, qd, u and contact as plan.json fields")
      ->check(CLI::ExistingFile);
  double refine_ramp = -1.0;
  app.add_option("--refine-ramp", refine_ramp, "with --refine-bracing: BracingRefinementOptions::ramp_duration [s] (default: the option's)");
  int refine_passes = -1;
  double refine_step_weight = -1.0, refine_brace_smoothing = -1.0;
  app.add_option("--refine-step-weight", refine_step_weight,
                 "with --refine-bracing: BracingRefinementOptions::step_weight (the tracking law's cost on the torque step; default: the option's)");
  app.add_option("--refine-brace-smoothing", refine_brace_smoothing,
                 "with --refine-bracing: BracingRefinementOptions::brace_smoothing [s] (default: the option's)");
  double refine_motion_headroom = 0.0;
  app.add_option("--refine-motion-headroom", refine_motion_headroom,
                 "with --refine-bracing: the refinement's candidates within this fraction of the velocity and acceleration limits "
                 "(ValidationOptions::motion_headroom; default: the option's)");
  double torque_step_limit = -1.0, acceleration_window = -1.0;
  app.add_option("--acceleration-window", acceleration_window,
                 "ValidationOptions::acceleration_window [s] (one control interval or 0: Eq. 8c per interval; default: the option's)");
  double torque_headroom = -1.0, motion_headroom = -1.0;
  app.add_option("--torque-headroom", torque_headroom, "ValidationOptions::torque_headroom (default: the option's, 1; the planner's is 0.95)");
  app.add_option("--motion-headroom", motion_headroom, "ValidationOptions::motion_headroom (default: the option's, 1); with --optimize-plan: InsatOptions::plan_motion_headroom "
                 "(default 0.95)");
  app.add_option("--torque-step-limit", torque_step_limit, "ValidationOptions::torque_step_limit (default: the option's)");
  app.add_option("--refine-passes", refine_passes, "with --refine-bracing: BracingRefinementOptions::passes (default: the option's)");
  std::string out_file;
  app.add_option("--out", out_file, "with --refine-bracing, --refine-plan or --optimize-plan: write the refined or optimized plan (the input plan.json with its trajectory replaced)");
  std::string optimize_file;
  app.add_option("--optimize-plan", optimize_file,
                 "SCvx on a whole plan.json exactly as the planner's last step runs it (OptimizeWholePlan with the default "
                 "settings: its states, law and virtual parameters as the warm start, each lower iterate kept only if robust "
                 "under the perturbed replays); with --out, write the optimized plan");
  double id_tube = -1.0;
  InverseDynamicsOptions id_options;
  app.add_option("--inverse-dynamics", id_tube,
                 "with --optimize-plan: first the inverse-dynamics optimizer on MuJoCo's timestep grid (InverseDynamicsOptimizer) "
                 "from the plan, within this tube [rad]; its reference (states, torques) with the plan's law is SCvx's warm start "
                 "(--plan-iterations 0 --plan-pinned-iterations 0: only validated and judged)");
  app.add_option("--id-iterations", id_options.max_iterations, "with --inverse-dynamics: Ipopt's iteration limit")->capture_default_str();
  app.add_option("--id-weight", id_options.consistency_weight, "with --inverse-dynamics: the dynamics' penalty weight w")->capture_default_str();
  app.add_option("--id-smoothing", id_options.contact_smoothing, "with --inverse-dynamics: solimp d0 of its model (0: the scenario's)")->capture_default_str();
  app.add_option("--id-freeze", id_options.freeze_mismatch, "with --inverse-dynamics: InverseDynamicsOptions::freeze_mismatch")->capture_default_str();
  app.add_option("--id-freeze-window", id_options.freeze_window, "with --inverse-dynamics: InverseDynamicsOptions::freeze_window [steps]")->capture_default_str();
  int id_tail = 0;
  app.add_option("--id-fixed-tail", id_tail, "with --inverse-dynamics: the plan's last intervals kept as they are (0: its goal hold; -1: from 0.2 s "
                 "before the onset of its last contact phase, where the plan ends in contact)")->capture_default_str();
  int id_restore = 0;
  app.add_option("--id-restore-iterations", id_restore, "with --inverse-dynamics: a second pass of this many iterations in the scenario's own contacts")->capture_default_str();
  double id_motion_fraction = id_options.velocity_fraction;
  app.add_option("--id-motion-fraction", id_motion_fraction,
                 "with --inverse-dynamics: the fraction of the velocity and acceleration limits its rows allow")->capture_default_str();
  app.add_option("--id-window", id_options.acceleration_window, "with --inverse-dynamics: the q̈ rows' window [control intervals]")->capture_default_str();
  std::string id_check_file;
  app.add_option("--inverse-dynamics-check", id_check_file,
                 "instead of optimizing: how well the contact-implicit inverse dynamics (mj_inverse with the scenario's contacts) "
                 "reproduces plan.json's own torques, on MuJoCo's timestep grid and on the control grid")
      ->check(CLI::ExistingFile);
  std::string sensitivity_file;
  int sensitivity_interval = 0;
  app.add_option("--contact-sensitivity", sensitivity_file,
                 "instead of optimizing: one interval of plan.json (--at-interval) stepped with its torque changed by ε·u_lim "
                 "(ε = 1e-9 … 1e-2): the response per ε and MuJoCo's contacts (where SCvx's linear model breaks)")
      ->check(CLI::ExistingFile);
  app.add_option("--at-interval", sensitivity_interval, "with --contact-sensitivity or --closed-loop: the (first) interval");
  std::string closed_loop_file;
  int closed_loop_span = 20;
  app.add_option("--closed-loop", closed_loop_file,
                 "instead of optimizing: the eigenvalues of plan.json's law in closed loop (A + B K per interval, linearized in "
                 "contact and in free space) from --at-interval on, --span intervals");
  app.add_option("--span", closed_loop_span, "with --closed-loop: how many intervals")->capture_default_str();
  std::string robustness_file;
  app.add_option("--robustness", robustness_file,
                 "instead of optimizing: plan.json's torques open loop, its feedback law (if it has one) and a TV-LQR law "
                 "along the plan (free-space linearization, --tracking-scale), each replayed in closed loop under the "
                 "perturbations of core/plan/robustness.h towards the goal held --hold intervals")
      ->check(CLI::ExistingFile);
  std::string law_file;
  app.add_option("--law-replay", law_file,
                 "instead of optimizing: replay plan.json with its feedback law from the start (offset by --law-offset per "
                 "joint), its feed-forward averaged over --ff-smoothing intervals and its gains scaled by --law-scale; "
                 "prints the verdict and, per joint, the largest per-interval acceleration and how often it alternates in sign")
      ->check(CLI::ExistingFile);
  int ff_smoothing = 1;
  app.add_option("--ff-smoothing", ff_smoothing, "with --law-replay: moving average of the feed-forward over this many intervals (1: none)");
  double law_scale = 1.0, law_offset = 0.0;
  app.add_option("--law-scale", law_scale, "with --law-replay: the gains K scaled by this");
  app.add_option("--law-offset", law_offset, "with --law-replay: the start offset per joint [rad] (all +)");
  double law_torque_scale = 0.0;
  app.add_option("--law-torque-scale", law_torque_scale,
                 "with --law-replay or --robustness: a TV-LQR law along the plan (free space, --tracking-scale) whose torque "
                 "cost is in units of M_jj(q_0) a_lim,j times this (capped at u_lim,j) instead of u_lim,j: a law that "
                 "corrects an error within the acceleration limit (0: not tried)");
  bool dump = false;
  app.add_flag("--dump", dump, "print the returned iterate's plain-MuJoCo replay per interval (q, windowed acceleration, torque, contact)");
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
  // The limits given on the command line, over the validation options they change.
  auto apply_limits = [&](ValidationOptions& v) {
    if (goal_tolerance > 0) v.goal_tolerance = goal_tolerance;
    if (torque_step_limit >= 0) v.torque_step_limit = torque_step_limit;
    if (acceleration_window >= 0) v.acceleration_window = acceleration_window;
    if (torque_headroom > 0) v.torque_headroom = torque_headroom;
    if (motion_headroom > 0) v.motion_headroom = motion_headroom;
  };
  // EXPERIMENT (docs/BENCHMARKS.md, fifteenth session): TV-LQR whose torque cost is in units of the
  // torque that accelerates each joint at its acceleration limit.
  auto acceleration_scaled_law = [&](const Trajectory& plan, double c) {
    const Eigen::VectorXd unit = AccelerationTorqueUnits(*scenario, plan.x.front().head(scenario->dof()), c);
    fmt::print("acceleration-scaled law: torque units [{}] N.m\n", fmt::join(unit, " "));
    ContactDynamics dynamics(scenario);
    std::vector<IntervalJacobians> jac;
    LinearizeAlong(*MakeFreeSpaceDynamics(dynamics), plan.x, plan.u, LinearizationOptions{}, jac);
    const double scale = tracking_scale > 0 ? tracking_scale : ScvxOptions{}.tracking_position_scale;
    return ShareGains(TrackingGains(jac, scale, 10.0 * scale, unit));
  };
  if (!replay_file.empty()) {
    std::ifstream in(replay_file);
    const nlohmann::json plan = nlohmann::json::parse(in);
    const std::vector<Eigen::VectorXd> u = ReadTrajectoryJson(plan, scenario->dof()).u;
    ContactDynamics dynamics(scenario);
    ValidationOptions checks;
    apply_limits(checks);
    const ValidationReport v =
        ValidateTrajectory(dynamics, scenario->start(), u, {scenario->goal().q, scenario->goal().qd, hold}, checks);
    fmt::print("replay of {} ({} intervals, {:.2f} s): {} | goal error {:.4f} rad, max |u|/u_lim {:.3f}, |qd|/lim {:.3f}, "
               "checked |qdd|/lim {:.3f}, per interval {:.3f} outside and {:.3f} inside {} onset-window intervals, "
               "max torque step {:.3f}, penetration {:.4f} m, collision {}\n",
               replay_file, u.size(), u.size() * dynamics.control_interval(), v.message, v.goal_error, v.max_torque_ratio,
               v.max_velocity_ratio, v.max_acceleration_ratio, v.max_interval_acceleration_ratio,
               v.max_onset_acceleration_ratio, v.onset_intervals, v.max_torque_step_ratio, v.max_surface_penetration,
               v.collision ? "yes" : "no");
    return v.feasible ? 0 : 1;
  }
  if (!law_file.empty()) {
    std::ifstream in(law_file);
    Trajectory plan = ReadTrajectoryJson(nlohmann::json::parse(in), scenario->dof());
    const int n = scenario->dof();
    const int T = plan.intervals();
    AverageWithin(plan.u, 0, T, ff_smoothing / 2);
    if (law_torque_scale > 0) plan.feedback = acceleration_scaled_law(plan, law_torque_scale);
    if (law_scale != 1.0) {
      std::vector<Eigen::MatrixXd> gains;
      for (const auto& K : plan.feedback) gains.push_back(law_scale * *K);
      plan.feedback = ShareGains(gains);
    }
    State from = plan.state(0);
    from.q.array() += law_offset;
    ContactDynamics dynamics(scenario);
    ValidationOptions checks;
    apply_limits(checks);
    checks.stop_at_first_violation = false;
    const ValidationReport v = ValidateTrajectory(dynamics, from, plan, {scenario->goal().q, scenario->goal().qd, hold}, checks);
    fmt::print("law replay of {} (smoothing {}, gains x{}, offset {}): {} | per-interval |qdd|/lim {:.3f} outside, {:.3f} inside onset "
               "windows, max torque step {:.3f}, goal error {:.4f}\n",
               law_file, ff_smoothing, law_scale, law_offset, v.message, v.max_interval_acceleration_ratio,
               v.max_onset_acceleration_ratio, v.max_torque_step_ratio, v.goal_error);
    const Trajectory& r = v.replay;
    const JointLimits& lim = scenario->limits();
    for (int j = 0; j < n; ++j) {
      double largest = 0.0;
      int alternations = 0;
      double previous = 0.0;
      for (int k = 0; k + 1 < static_cast<int>(r.x.size()); ++k) {
        const double a = IntervalAcceleration(r.x, k, r.dt)[j] / lim.acceleration[j];
        largest = std::max(largest, std::abs(a));
        if (k > 0 && a * previous < 0 && std::abs(a) > 0.25 && std::abs(previous) > 0.25) ++alternations;
        previous = a;
      }
      fmt::print("  {:10s} per-interval |qdd|/lim {:.2f}, sign alternations above 0.25 of the limit {}\n",
                 scenario->joint_names()[static_cast<size_t>(j)], largest, alternations);
    }
    if (dump) {
      for (int k = 0; k + 1 < static_cast<int>(r.x.size()); ++k) {
        const Eigen::VectorXd a = IntervalAcceleration(r.x, k, r.dt).cwiseQuotient(lim.acceleration);
        std::string row;
        for (int j = 0; j < n; ++j) row += fmt::format(" {:6.2f}", a[j]);
        fmt::print("  {:4d} {:6.2f} qdd/lim[{} ] contact {}\n", k, k * r.dt, row, k < static_cast<int>(r.contact.size()) ? int(r.contact[k]) : -1);
      }
    }
    return v.feasible ? 0 : 1;
  }
  if (!robustness_file.empty()) {
    std::ifstream in(robustness_file);
    Trajectory plan = ReadTrajectoryJson(nlohmann::json::parse(in), scenario->dof());
    const SegmentTarget goal{scenario->goal().q, scenario->goal().qd, hold};
    auto print = [&](const std::string& law, const Trajectory& p) {
      RobustnessOptions all;
      all.stop_at_first_failure = false;  // every replay, for the table
      const RobustnessReport r = CheckRobustness(scenario, p, goal, ValidationOptions{}, all);
      fmt::print("{}: {} ({:.2f} s)\n", law, r.message, r.seconds);
      for (const PerturbedReplay& x : r.replays) {
        fmt::print("  {:34s} {:4s} goal error {:9.2e} rad, max |u|/u_lim {:.3f}, saturated {:4d} | {}\n", x.name,
                   x.feasible ? "OK" : "FAIL", x.goal_error, x.max_torque_ratio, x.saturated_intervals, x.message);
      }
    };
    Trajectory open_loop = plan;
    open_loop.feedback.clear();
    print("open loop (the torques u alone)", open_loop);
    if (plan.has_feedback()) print("the plan's own feedback law", plan);
    const double scale = tracking_scale > 0 ? tracking_scale : ScvxOptions{}.tracking_position_scale;
    ContactDynamics dynamics(scenario);
    plan.feedback = ShareGains(TrackingGainsAlong(*MakeFreeSpaceDynamics(dynamics), plan.x, plan.u, LinearizationOptions{}, scale, 10.0 * scale));
    print(fmt::format("TV-LQR along the plan (free space, {} rad, {} rad/s)", scale, 10.0 * scale), plan);
    if (law_torque_scale > 0) {
      plan.feedback = acceleration_scaled_law(plan, law_torque_scale);
      print(fmt::format("TV-LQR along the plan, torque in units of {} M_jj a_lim,j", law_torque_scale), plan);
    }
    return 0;
  }
  if (!sensitivity_file.empty()) {
    std::ifstream in(sensitivity_file);
    ContactSensitivity(scenario, ReadTrajectoryJson(nlohmann::json::parse(in), scenario->dof()), sensitivity_interval);
    return 0;
  }
  if (!id_check_file.empty()) {
    std::ifstream in(id_check_file);
    InverseDynamicsCheck(scenario, ReadTrajectoryJson(nlohmann::json::parse(in), scenario->dof()));
    return 0;
  }
  if (!closed_loop_file.empty()) {
    std::ifstream in(closed_loop_file);
    ClosedLoopModes(scenario, ReadTrajectoryJson(nlohmann::json::parse(in), scenario->dof()), sensitivity_interval, closed_loop_span);
    return 0;
  }
  if (!optimize_file.empty()) {
    std::ifstream in(optimize_file);
    const nlohmann::json plan = nlohmann::json::parse(in);
    Trajectory before = ReadTrajectoryJson(plan, scenario->dof());
    before.cost.effort = EffortCost(before, scenario->limits());
    const SegmentTarget to{scenario->goal().q, scenario->goal().qd, hold};
    InsatOptions settings = InsatOptions::Defaults().Resolved();
    if (backend == "ipopt") settings.whole.qp_backend = ScvxOptions::QpBackend::kIpopt;  // --backend (the planner's: ipm)
    if (tracking_scale > 0) {  // SCvx's candidates only: the plan's laws (JudgePlan) keep the segment optimizer's scales
      settings.whole.tracking_position_scale = tracking_scale;
      settings.whole.tracking_velocity_scale = 10.0 * tracking_scale;
    }
    if (goal_band >= 0) settings.whole.goal_band = goal_band;
    if (contact_smoothing >= 0) settings.whole.contact_smoothing = contact_smoothing;
    if (judge_rejected) settings.whole.judge_rejected_steps = true;
    if (limit_screen >= 0) settings.whole.limit_screen = limit_screen;
    if (free_space_trust > 0) settings.plan_free_space_trust = free_space_trust;
    if (goal_backoff >= 0) settings.plan_goal_backoff = goal_backoff;
    if (limit_backoff >= 0) settings.plan_limit_backoff = limit_backoff;
    if (free_space_distance >= 0) settings.whole.free_space_distance = free_space_distance;
    if (contact_trust >= 0) settings.whole.contact_trust_scale = contact_trust;
    if (free_space_margin >= 0) settings.whole.free_space_trust_margin = free_space_margin;
    if (theta_trust >= 0) {
      VirtualContactParameters& t = settings.whole.theta_trust_scale;
      t = {theta_trust * t.k, theta_trust * t.b, theta_trust * t.mu};
    }
    if (acceleration_trust) settings.whole.acceleration_scaled_trust_region = true;
    if (fd_epsilon > 0) {
      settings.whole.linearization.epsilon = fd_epsilon;
      settings.whole.linearization.centered = true;
    }
    if (linearization_smoothing >= 0) settings.whole.linearization_smoothing = linearization_smoothing;
    settings.whole.linearization.bundle_samples = bundle_samples;
    if (pin_window >= 0) settings.whole.pin_window = pin_window;
    if (feasible_path >= 0) settings.whole.feasible_path = feasible_path != 0;
    if (motion_headroom > 0) settings.plan_motion_headroom = motion_headroom;
    if (plan_iterations >= 0) settings.plan_iterations = plan_iterations;
    if (plan_pinned_iterations >= 0) settings.plan_pinned_iterations = plan_pinned_iterations;
    if (plan_free_space_iterations >= 0) settings.plan_free_space_iterations = plan_free_space_iterations;
    if (goal_penalty > 0) settings.whole.goal_penalty = goal_penalty;
    Trajectory start_plan = before;
    if (id_tube > 0) {
      id_options.tube = id_tube;
      id_options.velocity_fraction = id_options.acceleration_fraction = id_motion_fraction;
      const int tail = id_tail > 0 ? id_tail : id_tail < 0 ? FinalApproachIntervals(plan, before, hold) : hold;
      fmt::print("inverse-dynamics optimizer: the last {} intervals kept\n", tail);
      start_plan = InverseDynamicsOptimized(scenario, before, tail, id_options, id_restore);
    }
    const WholePlanOptimization whole = OptimizeWholePlan(scenario, start_plan, to, settings, StopCondition::AfterSeconds(3600));
    const OptimizationResult& r = whole.result;
    fmt::print("optimize {} ({} intervals, effort {:.4f}): {} SCvx its ({} accepted, {} rejected kept, {} pinned, {:.1f} s): {} effort {:.4f} ({:+.1f} %), max |u|/u_lim {:.3f} | {}\n",
               optimize_file, before.intervals(), before.cost.effort, r.stats.iterations, r.stats.accepted, r.stats.rejected_kept, r.stats.pinned_places, r.stats.wall_seconds,
               r.feasible() ? "validated" : "NOT validated", r.trajectory.cost.effort,
               100.0 * (r.trajectory.cost.effort / before.cost.effort - 1.0), r.validation.max_torque_ratio, r.message);
    if (r.feasible()) {
      WriteReplacedPlan(*scenario, plan, r.trajectory, r.validation, whole.verdict ? &*whole.verdict : nullptr,
                        id_tube > 0 ? "the inverse-dynamics optimizer, then SCvx on the plan" : "SCvx on the plan", out_file);
    }
    return r.feasible() ? 0 : 1;
  }
  ScvxOptions options;
  options.intervals = intervals;
  options.max_iterations = iterations;
  options.stop_at_first_feasible = first_feasible;
  if (seed_force_weight >= 0) options.seed_force_weight = seed_force_weight;
  options.qp_backend = backend == "ipm" ? ScvxOptions::QpBackend::kInteriorPoint : ScvxOptions::QpBackend::kIpopt;
  if (state_trust >= 0) {
    options.state_trust_position = state_trust;
    options.state_trust_velocity = 10.0 * state_trust;
  }
  if (state_trust_velocity >= 0) options.state_trust_velocity = state_trust_velocity;
  if (seed_frequency > 0) options.seed_tracking_frequency = seed_frequency;
  if (seed_friction > 0) options.seed_friction_scale = seed_friction;
  if (slip_regularization >= 0) options.seed_slip_regularization = slip_regularization;
  if (tracking_scale > 0) {
    options.tracking_position_scale = tracking_scale;
    options.tracking_velocity_scale = 10.0 * tracking_scale;
  }
  if (kinetic >= 0) options.seed_kinetic_friction = kinetic != 0;
  if (bracing_fraction > 0) options.seed_bracing_fraction = bracing_fraction;
  if (seed_lqr_rounds >= 0) options.seed_lqr_rounds = seed_lqr_rounds;
  if (seed_smoothing >= 0) options.seed_smoothing = seed_smoothing;
  if (trust_region > 0) options.trust_region_initial = trust_region;
  if (goal_penalty > 0) options.goal_penalty = goal_penalty;
  if (goal_band >= 0) options.goal_band = goal_band;
  if (free_gains >= 0) options.free_space_tracking_gains = free_gains != 0;
  apply_limits(options.validation);
  ScvxOptimizer optimizer(scenario, options);
  if (successors > 0) {
    // Every edge twice: the seed alone (0 iterations) and SCvx (--iterations), for what SCvx adds
    // (issue 18: edges rescued, effort Σ dt‖u/u_lim‖² lowered on the edges both validate).
    const State from = scenario->start();  // the keyframe, or --start
    ScvxOptions seed_only = options;
    seed_only.max_iterations = 0;
    ScvxOptimizer seed_optimizer(scenario, seed_only);
    int validated = 0, seed_validated = 0, rescued = 0, both = 0, lost = 0;
    double ratio_sum = 0.0, seconds = 0.0;
    for (int j = 0; j < scenario->dof(); ++j) {
      for (const double sign : {+1.0, -1.0}) {
        SegmentTarget to{from.q, std::nullopt, 0};
        to.q[j] += sign * successors;
        const OptimizationResult s = seed_optimizer.Optimize(from, to, StopCondition::AfterSeconds(600));
        const OptimizationResult r = optimizer.Optimize(from, to, StopCondition::AfterSeconds(600));
        seconds += r.stats.wall_seconds;
        validated += r.feasible() ? 1 : 0;
        seed_validated += s.feasible() ? 1 : 0;
        rescued += r.feasible() && !s.feasible() ? 1 : 0;
        lost += s.feasible() && !r.feasible() ? 1 : 0;
        const double e_seed = s.feasible() ? s.validation.replay.cost.effort : NAN;
        const double e_scvx = r.feasible() ? r.validation.replay.cost.effort : NAN;
        if (s.feasible() && r.feasible()) {
          ++both;
          ratio_sum += e_scvx / e_seed;
        }
        fmt::print("{}{} {:+.3f}: T={} seed {} effort {:.4f} | SCvx {} effort {:.4f}, {} its, {} accepted, {:.1f} s | {}\n",
                   scenario->joint_names()[static_cast<size_t>(j)], sign > 0 ? "+" : "-", sign * successors,
                   r.trajectory.intervals(), s.feasible() ? "OK  " : "FAIL", e_seed, r.feasible() ? "OK  " : "FAIL", e_scvx,
                   r.stats.iterations, r.stats.accepted, r.stats.wall_seconds, r.validation.message);
      }
    }
    fmt::print("{} of {} edges validated with SCvx, {} with the seed alone ({} rescued, {} lost); effort on the {} both "
               "validate: {:+.1f} % (mean ratio); SCvx {:.1f} s\n",
               validated, 2 * scenario->dof(), seed_validated, rescued, lost, both,
               both > 0 ? 100.0 * (ratio_sum / both - 1.0) : 0.0, seconds);
    return 0;
  }
  if (!chain_file.empty()) {
    std::ifstream in(chain_file);
    std::vector<Eigen::VectorXd> path;
    for (std::string line; std::getline(in, line);) {
      std::istringstream ls(line);
      Eigen::VectorXd q(scenario->dof());
      bool ok = true;
      for (int j = 0; j < scenario->dof() && ok; ++j) ok = static_cast<bool>(ls >> q[j]);
      if (ok) path.push_back(q);
    }
    if (path.size() < 2) {
      fmt::print(stderr, "--chain needs at least two configurations\n");
      return 1;
    }
    State from{path.front(), Eigen::VectorXd::Zero(scenario->dof())};
    int failures = 0;
    double seconds = 0.0;
    for (size_t k = 1; k < path.size(); ++k) {
      const bool last = k + 1 == path.size();
      // The edge to x^G is held to the validation's own goal tolerance (--goal-tolerance is for waypoints).
      const SegmentTarget to = last && (path[k] - scenario->goal().q).norm() < 1e-6
                                   ? SegmentTarget{scenario->goal().q, scenario->goal().qd, hold, ValidationOptions{}.goal_tolerance}
                                   : SegmentTarget{path[k], std::nullopt, 0};
      const OptimizationResult r = optimizer.Optimize(from, to, StopCondition::AfterSeconds(600));
      seconds += r.stats.wall_seconds;
      const State end = r.validation.replay.x.empty() ? from : r.validation.replay.final_state();
      fmt::print("edge {:2d}->{:2d} T={} {} {} its {:.2f} s | end |qd| {:.2f} | {}\n", k - 1, k, r.trajectory.intervals(),
                 r.feasible() ? "OK  " : "FAIL", r.stats.iterations, r.stats.wall_seconds, end.qd.cwiseAbs().maxCoeff(),
                 r.validation.message);
      failures += r.feasible() ? 0 : 1;
      // The next edge starts where this one's replay ended, also after a failure that only missed the
      // target; after any other failure (a limit, a collision) the chain stops: its end is no state the
      // planner would ever continue from.
      const ValidationReport& v = r.validation;
      if (!r.feasible() && (v.replay.x.empty() || v.collision || v.numerical_error || v.max_velocity_ratio > 1.0 ||
                            v.max_acceleration_ratio > 1.0 || v.max_torque_ratio > 1.0 ||
                            v.max_surface_penetration > optimizer.dynamics().options().surface_band)) {
        fmt::print("chain stopped: edge {}->{} failed on more than the target\n", k - 1, k);
        break;
      }
      from = end;
    }
    fmt::print("{} edges, {} failed, {:.1f} s\n", path.size() - 1, failures, seconds);
    return failures == 0 ? 0 : 1;
  }
  if (!brace_file.empty()) {
    std::ifstream in(brace_file);
    nlohmann::json plan = nlohmann::json::parse(in);
    ContactDynamics dynamics(scenario);
    Trajectory t;
    t.dt = dynamics.control_interval();
    t.u = ReadTrajectoryJson(plan, scenario->dof()).u;
    const SegmentTarget to{scenario->goal().q, scenario->goal().qd, hold};
    const RolloutResult replay = Rollout(dynamics, StackState(scenario->start()), t.u);
    t.x = replay.x;
    for (const auto& report : replay.reports) t.contact.push_back(report.surfaces_touched);
    BracingRefinementOptions ro;
    ro.validation = options.validation;
    if (refine_ramp >= 0) ro.ramp_duration = refine_ramp;
    if (refine_passes > 0) ro.passes = refine_passes;
    if (refine_step_weight >= 0) ro.step_weight = refine_step_weight;
    if (refine_brace_smoothing >= 0) ro.brace_smoothing = refine_brace_smoothing;
    if (refine_motion_headroom > 0) ro.validation.motion_headroom = refine_motion_headroom;
    ro.slip_regularization = options.seed_slip_regularization;
    if (tracking_scale > 0) {  // the candidates' tracking gains, as SCvx's
      ro.tracking_position_scale = tracking_scale;
      ro.tracking_velocity_scale = 10.0 * tracking_scale;
    }
    const BracingRefinementResult r = RefineBracing(dynamics, t, to, ro);
    fmt::print("refine-bracing {}: {} contact phases, {} braced ({} candidates validated), effort {:.4f} -> {:.4f} "
               "({:+.1f} %), contact {:.2f} -> {:.2f}, {:.1f} s | {}\n",
               brace_file, r.phases, r.braced_phases, r.candidates, r.effort_before, r.effort_after,
               100.0 * (r.effort_after / r.effort_before - 1.0), t.contact_fraction(), r.trajectory.contact_fraction(),
               r.seconds, r.validation.message);
    if (!out_file.empty()) {
      const Trajectory& rt = r.trajectory;
      nlohmann::json q = nlohmann::json::array(), qd = nlohmann::json::array(), u = nlohmann::json::array(), c = nlohmann::json::array();
      const int n = scenario->dof();
      for (const auto& x : rt.x) {
        q.push_back(std::vector<double>(x.data(), x.data() + n));
        qd.push_back(std::vector<double>(x.data() + n, x.data() + 2 * n));
      }
      for (const auto& ui : rt.u) u.push_back(std::vector<double>(ui.data(), ui.data() + n));
      for (const auto b : rt.contact) c.push_back(SurfaceNames(*scenario, b));
      plan["q"] = q;
      plan["qd"] = qd;
      plan["u"] = u;
      plan["contact"] = c;
      plan["effort"] = r.effort_after;
      plan["contact_fraction"] = rt.contact_fraction();
      plan["max_torque_ratio"] = r.validation.max_torque_ratio;
      plan["goal_error"] = r.validation.goal_error;
      std::ofstream(out_file) << plan.dump(1) << "\n";
      fmt::print("wrote {}\n", out_file);
    }
    return r.validation.feasible ? 0 : 1;
  }
  if (!refine_file.empty()) {
    std::ifstream in(refine_file);
    const nlohmann::json plan = nlohmann::json::parse(in);
    WarmStart warm;
    warm.u = ReadTrajectoryJson(plan, scenario->dof()).u;
    const SegmentTarget to{scenario->goal().q, scenario->goal().qd, hold};
    const ValidationReport before = ValidateTrajectory(optimizer.dynamics(), scenario->start(), warm.u, to, options.validation);
    const OptimizationResult r = optimizer.OptimizeWarm(scenario->start(), warm, to, StopCondition::AfterSeconds(3600));
    const Trajectory& after = r.validation.replay;
    fmt::print("refine {} ({} intervals): before: {} effort {:.4f}, contact {:.2f}, max |u|/u_lim {:.3f}\n", refine_file,
               warm.u.size(), before.feasible ? "validated" : "NOT validated", before.replay.cost.effort,
               before.replay.contact_fraction(), before.max_torque_ratio);
    fmt::print("after {} SCvx its ({} accepted, {:.1f} s): {} effort {:.4f}, contact {:.2f}, max |u|/u_lim {:.3f} | {}\n",
               r.stats.iterations, r.stats.accepted, r.stats.wall_seconds, r.feasible() ? "validated" : "NOT validated",
               after.cost.effort, after.contact_fraction(), r.validation.max_torque_ratio, r.validation.message);
    if (r.feasible()) WriteReplacedPlan(*scenario, plan, after, r.validation, nullptr, "SCvx warm-started from the plan's torques", out_file);
    return r.feasible() ? 0 : 1;
  }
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
  if (dump) {
    const Trajectory& replay = r.validation.replay;
    const JointLimits& lim = scenario->limits();
    const int n = scenario->dof();
    for (size_t i = 0; i + 1 < replay.x.size(); ++i) {
      const Eigen::VectorXd acc =
          IntervalAcceleration(replay.x, static_cast<int>(i), replay.dt).cwiseAbs().cwiseQuotient(lim.acceleration);
      std::string q, qd;
      for (int j = 0; j < n; ++j) {
        q += fmt::format(" {:6.3f}", replay.x[i + 1][j]);
        qd += fmt::format(" {:6.2f}", replay.x[i + 1][n + j]);
      }
      fmt::print("  {:3d} q[{} ] qd[{} ] acc/lim {:.2f} u/lim {:.2f} contact {}\n", i, q, qd, acc.maxCoeff(),
                 replay.u[i].cwiseAbs().cwiseQuotient(lim.torque).maxCoeff(), i < replay.contact.size() ? int(replay.contact[i]) : -1);
    }
  }
  return r.feasible() ? 0 : 1;
}

}  // namespace
