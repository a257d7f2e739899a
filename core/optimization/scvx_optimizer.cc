#include "core/optimization/scvx_optimizer.h"

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/static_torque.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "core/qp/interior_point_qp_solver.h"
#include "core/qp/ipopt_qp_solver.h"

namespace insat {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

constexpr double kVirtualZero = 1e-9;
const bool kTrace = std::getenv("INSAT_SCVX_TRACE") != nullptr;  // diagnostics, read once
// ... and the same step scaled down (TraceScaledSteps): how the rollout's gap to the prediction and
// the merit's terms shrink with the step, i.e. whether the linear model holds for small steps.
const bool kTraceScaling = std::getenv("INSAT_SCVX_TRACE_SCALING") != nullptr;
// Diagnostics, read once: every step's multiple-shooting defects (Solve::TraceDefects).
const bool kTraceDefects = std::getenv("INSAT_SCVX_TRACE_DEFECTS") != nullptr;

// Seconds an Ipopt solver has waited for the process-wide lock since it was made (0 for others).
double LockWait(const ConvexQpSolver* solver) {
  const auto* ipopt = dynamic_cast<const IpoptQpSolver*>(solver);
  return ipopt ? ipopt->lock_wait_seconds() : 0.0;
}

// Writes a QP as text (diagnostics: INSAT_QP_DUMP=dir).
void DumpQp(const ConvexQp& qp, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return;
  std::fprintf(f, "%d %d %zu\n", qp.num_variables(), qp.num_constraints(), qp.constraint_entries.size());
  for (int i = 0; i < qp.num_variables(); ++i) {
    std::fprintf(f, "%.17g %.17g %.17g %.17g\n", qp.hessian_diagonal[i], qp.gradient[i], qp.lower[i], qp.upper[i]);
  }
  for (int j = 0; j < qp.num_constraints(); ++j) std::fprintf(f, "%.17g %.17g\n", qp.constraint_lower[j], qp.constraint_upper[j]);
  for (const auto& t : qp.constraint_entries) std::fprintf(f, "%d %d %.17g\n", t.row(), t.col(), t.value());
  std::fclose(f);
}  // θ below this after a step is exactly zero

double Weighted(const VirtualContactParameters& w, const VirtualContactParameters& p) {
  return w.k * p.k + w.b * p.b + w.mu * p.mu;
}

double& Field(VirtualContactParameters& p, int k) { return k == 0 ? p.k : k == 1 ? p.b : p.mu; }
double Field(const VirtualContactParameters& p, int k) { return k == 0 ? p.k : k == 1 ? p.b : p.mu; }

// One SCvx iterate: controls, virtual parameters, and their nonlinear rollout.
struct Iterate {
  std::vector<Eigen::VectorXd> u;
  std::vector<std::vector<VirtualContactParameters>> theta;
  RolloutResult rollout;
  double merit = std::numeric_limits<double>::infinity();
  CostBreakdown cost;
  std::vector<double> state_penalty;  // the merit's goal and limit penalties at each state 0..T
};

}  // namespace

Eigen::VectorXd AccelerationTrustScale(const mjModel& m, const Eigen::VectorXd& q, const JointLimits& lim) {
  const Eigen::VectorXd share = AccelerationLimitTorques(m, q, lim).cwiseQuotient(lim.torque);
  return (share / share.maxCoeff()).cwiseMin(1.0);
}

void ScvxOptions::Validate() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("ScvxOptions: ") + what);
  };
  require(intervals >= 0, "intervals must be >= 0");
  require(contact_smoothing >= 0 && contact_smoothing < 0.9999, "contact_smoothing must be in [0, 0.9999)");
  require(contact_smoothing_restore >= 0 && contact_smoothing_restore < 1, "contact_smoothing_restore must be in [0, 1)");
  require(speed_fraction > 0 && speed_fraction <= 1, "speed_fraction must be in (0, 1]");
  require(min_duration > 0 && max_duration >= min_duration, "need 0 < min_duration <= max_duration");
  require(horizon_retries >= 0 && horizon_growth > 1, "need horizon_retries >= 0 and horizon_growth > 1");
  require(max_iterations >= 0, "max_iterations must be >= 0 (0: the seed alone)");
  require(seed_smoothing >= 0 && seed_smoothing <= 1, "seed_smoothing must be in [0, 1] s");
  require(trust_region_initial > trust_region_min && trust_region_min > 0, "need trust_region_initial > trust_region_min > 0");
  require(rho0 <= rho1 && rho1 <= rho2 && rho2 < 1, "need rho0 <= rho1 <= rho2 < 1");
  require(trust_expand > 1 && trust_shrink > 1, "trust_expand and trust_shrink must be > 1");
  require(virtual_weight_initial > 0 && virtual_weight_growth >= 1 && virtual_weight_max >= virtual_weight_initial,
          "virtual weight schedule must be positive and non-decreasing");
  require(initial_virtual.k >= 0 && initial_virtual.b >= 0 && initial_virtual.mu >= 0, "initial_virtual must be >= 0");
  require(goal_penalty > 0 && limit_penalty > 0, "penalties must be > 0");
  require(goal_band >= 0 && goal_band < 1, "goal_band must be in [0, 1)");
  require(state_trust_position >= 0 && state_trust_velocity >= 0, "state trust regions must be >= 0");
  require(free_space_trust_scale >= 1.0 && std::isfinite(free_space_trust_scale), "free_space_trust_scale must be finite and >= 1");
  require(free_space_trust_margin >= 0, "free_space_trust_margin must be >= 0");
  require(free_space_distance >= 0.0, "free_space_distance must be >= 0");
  require(contact_trust_scale >= 0.0 && contact_trust_scale <= 1.0, "contact_trust_scale must be in [0, 1]");
  require(limit_backoff >= 0.0 && limit_backoff < 1.0, "limit_backoff must be in [0, 1)");
  require(goal_band_backoff >= 0.0 && goal_band_backoff < 1.0, "goal_band_backoff must be in [0, 1)");
  require(tracking_position_scale > 0 && tracking_velocity_scale > 0, "tracking scales must be > 0");
  require(limit_screen >= 0 && limit_screen < 1, "limit_screen must be in [0, 1)");
  require(linearization_smoothing >= 0, "linearization_smoothing must be >= 0");
  require(pin_window >= 0, "pin_window must be >= 0");
  require(pin_departure > 0 && pin_shrink > 0 && pin_shrink < 1 && pin_floor > 0 && pin_floor < 1,
          "need pin_departure > 0 and pin_shrink, pin_floor in (0, 1)");
  require(linearization_smoothing == 0 || (state_trust_position > 0 && state_trust_velocity > 0),
          "linearization_smoothing needs the state trust regions (its scale on the states)");
}

ScvxOptimizer::ScvxOptimizer(std::shared_ptr<const Scenario> scenario, const ScvxOptions& options,
                             const ContactDynamicsOptions& dynamics_options)
    : ScvxOptimizer(scenario, scenario->shared_model(), options, dynamics_options) {}

ScvxOptimizer::ScvxOptimizer(std::shared_ptr<const Scenario> scenario, std::shared_ptr<const mjModel> model,
                             const ScvxOptions& options, const ContactDynamicsOptions& dynamics_options)
    : dynamics_(std::move(scenario), std::move(model), dynamics_options),
      options_(options),
      qp_solver_(options.qp_backend == ScvxOptions::QpBackend::kIpopt
                     ? std::unique_ptr<ConvexQpSolver>(std::make_unique<IpoptQpSolver>())
                     : std::unique_ptr<ConvexQpSolver>(std::make_unique<InteriorPointQpSolver>())),
      scratch_(MakeData(dynamics_.model())) {
  options_.Validate();
}

ScvxOptimizer::~ScvxOptimizer() = default;

ContactDynamics& ScvxOptimizer::OptimizationDynamics(double level) {
  if (level <= 0.0 || options_.contact_smoothing <= 0.0) return dynamics_;
  if (!smooth_dynamics_ || smooth_level_ != level) {
    const mjModel& real = dynamics_.model();
    MjModelPtr copy = CopyModel(real);
    const double d0 = options_.contact_smoothing;
    for (int g = 0; g < copy->ngeom; ++g) {
      copy->geom_solimp[mjNIMP * g] = real.geom_solimp[mjNIMP * g] + level * (d0 - real.geom_solimp[mjNIMP * g]);
    }
    for (int p = 0; p < copy->npair; ++p) {
      copy->pair_solimp[mjNIMP * p] = real.pair_solimp[mjNIMP * p] + level * (d0 - real.pair_solimp[mjNIMP * p]);
    }
    smooth_dynamics_ = std::make_unique<ContactDynamics>(dynamics_.shared_scenario(),
                                                         std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{}),
                                                         dynamics_.options());
    smooth_level_ = level;
  }
  return *smooth_dynamics_;
}

void ScvxOptimizer::set_options(const ScvxOptions& options) {
  options.Validate();
  if (options.qp_backend != options_.qp_backend) {
    if (options.qp_backend == ScvxOptions::QpBackend::kIpopt) {
      qp_solver_ = std::make_unique<IpoptQpSolver>();
    } else {
      qp_solver_ = std::make_unique<InteriorPointQpSolver>();
    }
  }
  options_ = options;
}

int ScvxOptimizer::HorizonIntervals(const Eigen::VectorXd& q_from, const Eigen::VectorXd& q_to) const {
  if (options_.intervals > 0) return options_.intervals;
  const Eigen::VectorXd& vlim = scenario().limits().velocity;
  const Eigen::VectorXd& alim = scenario().limits().acceleration;
  const Eigen::VectorXd distance = (q_to - q_from).cwiseAbs();
  // The minimum-jerk seed's peak acceleration is (10/√3)·|Δq|/D²: D ≥ √(5.774·|Δq| / (fraction·q̈_lim)).
  const double velocity_bound = distance.cwiseQuotient(options_.speed_fraction * vlim).maxCoeff();
  const double acceleration_bound =
      options_.acceleration_fraction > 0
          ? (10.0 / std::sqrt(3.0) * distance).cwiseQuotient(options_.acceleration_fraction * alim).cwiseSqrt().maxCoeff()
          : 0.0;
  const double duration =
      std::clamp(std::max(velocity_bound, acceleration_bound), options_.min_duration, options_.max_duration);
  return std::max(1, static_cast<int>(std::ceil(duration / dynamics_.control_interval() - 1e-9)));
}

ScvxOptimizer::Seed ScvxOptimizer::ColdSeed(const State& from, const SegmentTarget& to, int intervals, double abandon_at) {
  // Quintic (minimum-jerk) interpolation from (q0, v0, a=0) to (q1, v1, a=0), then the hold.
  const int n = scenario().dof();
  const mjModel& m = dynamics_.model();
  mjData& d = *scratch_;
  const double dt = dynamics_.control_interval();
  const int move = std::max(1, intervals - to.hold_intervals);
  const double D = move * dt;
  const Eigen::VectorXd v1 = to.qd.value_or(Eigen::VectorXd::Zero(n));
  const Eigen::VectorXd dp = to.q - from.q;
  const Eigen::VectorXd c3 = (20 * dp - (8 * v1 + 12 * from.qd) * D) / (2 * std::pow(D, 3));
  const Eigen::VectorXd c4 = (-30 * dp + (14 * v1 + 16 * from.qd) * D) / (2 * std::pow(D, 4));
  const Eigen::VectorXd c5 = (12 * dp - 6 * (v1 + from.qd) * D) / (2 * std::pow(D, 5));
  // The feed-forward's bound: the torque limits less the headroom left to the feedback law.
  const Eigen::VectorXd ulim = options_.validation.torque_headroom * scenario().limits().torque;
  const double w = options_.seed_tracking_frequency;
  Seed seed;
  seed.u.resize(intervals);
  seed.gains.resize(intervals);
  seed.x_ref.resize(intervals + 1);
  std::vector<mjtNum> mass(static_cast<size_t>(n) * n);
  for (int i = 0; i <= intervals; ++i) {
    const double t = std::min(i * dt, D);
    Eigen::VectorXd q = from.q + from.qd * t + c3 * std::pow(t, 3) + c4 * std::pow(t, 4) + c5 * std::pow(t, 5);
    Eigen::VectorXd qd = from.qd + 3 * c3 * t * t + 4 * c4 * std::pow(t, 3) + 5 * c5 * std::pow(t, 4);
    Eigen::VectorXd qdd = 6 * c3 * t + 12 * c4 * t * t + 20 * c5 * std::pow(t, 3);
    if (i * dt >= D) {
      q = to.q;
      qd = v1;
      qdd.setZero();
    }
    seed.x_ref[i].resize(2 * n);
    seed.x_ref[i] << q, qd;
    if (i == intervals) break;
    seed.u[i] = InverseDynamics(m, d, q, qd, qdd);  // M(q) q̈ + C(q, q̇) q̇ + G(q), no contact (Eq. 2 with Ω = 0)
    mj_fullM(&m, mass.data(), d.qM);
    if ((seed.u[i].cwiseAbs().array() > options_.seed_bracing_fraction * ulim.array()).any()) {
      // Beyond a limit in free space: let the surfaces within reach of q_ref carry what they can
      // (Eq. 2 with Ω = J_cᵀ f, f in the friction cones; where q̇_ref slides a contact point, f is
      // kinetic friction against the slip, seed_kinetic_friction). The remaining torque presses the
      // arm onto the surface, where MuJoCo's contact supplies f.
      BracingOptions bracing;
      bracing.friction_scale = options_.seed_friction_scale;
      bracing.force_weight = options_.seed_force_weight;
      bracing.slip_regularization = options_.seed_slip_regularization;
      const BracingTorqueCheck braced = BraceRequiredTorque(scenario(), d, q, seed.u[i], bracing, nullptr,
                                                              options_.seed_kinetic_friction ? &qd : nullptr);
      if (braced.contacts > 0 && braced.message.empty()) seed.u[i] = braced.torque;
    }
    seed.peak_torque_ratio = std::max(seed.peak_torque_ratio, seed.u[i].cwiseAbs().cwiseQuotient(ulim).maxCoeff());
    if (seed.peak_torque_ratio >= abandon_at) {
      seed.u.resize(i + 1);  // the knots computed
      return seed;
    }
    seed.u[i] = seed.u[i].cwiseMax(-ulim).cwiseMin(ulim);
    // u_fb = M(q) (ω² (q_ref − q) + 2ω (q̇_ref − q̇)): the full mass matrix, since a diagonal one
    // overestimates the inertia of coupled directions and makes the sampled PD oscillate.
    const Eigen::Map<const Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(mass.data(), n, n);
    seed.gains[i].resize(n, 2 * n);
    seed.gains[i] << -w * w * M, -2.0 * w * M;
  }
  AverageWithin(seed.u, 0, intervals, static_cast<int>(std::lround(options_.seed_smoothing / dt)) / 2);
  return seed;
}

OptimizationResult ScvxOptimizer::DoOptimize(const State& from, const WarmStart* seed, const SegmentTarget& to,
                                             const StopCondition& stop) {
  const int automatic = HorizonIntervals(from.q, to.q);
  if (seed != nullptr || options_.intervals > 0) return SolveWithHorizon(from, seed, to, stop, automatic);
  // Automatic horizon: the velocity-limit estimate ignores the torque limits, which can make it too
  // short for a torque-limited arm (it must then slam into a surface or give up); lengthen it and
  // solve again while nothing feasible was found.
  OptimizationResult result;
  OptimizerStats total;
  // The first horizon is the shortest (in steps of torque_horizon_growth, up to max_duration) whose
  // cold seed needs no more torque than the limits allow, braced where the surfaces can help: a
  // seed that must be clamped cannot be tracked and wastes a whole solve.
  double factor = 1.0, best_factor = 1.0, best_peak = std::numeric_limits<double>::infinity();
  Seed best_seed;
  const int longest = std::min(static_cast<int>(std::ceil(options_.torque_horizon_max_factor * automatic)),
                               std::max(automatic, static_cast<int>(std::ceil(options_.max_duration / dynamics_.control_interval()))));
  const auto t_seeds = Clock::now();
  for (int intervals = automatic; intervals <= longest; intervals = static_cast<int>(std::ceil(factor * automatic - 1e-9))) {
    // A candidate whose peak reaches the best one's cannot be chosen (nor fit: best_peak is above
    // seed_torque_fraction, or the loop would have ended): its seed stops there.
    Seed candidate = ColdSeed(from, to, intervals + to.hold_intervals, best_peak);
    const double peak = candidate.peak_torque_ratio;
    if (peak < best_peak) {
      best_peak = peak;
      best_factor = factor;
      best_seed = std::move(candidate);
    }
    if (peak <= options_.seed_torque_fraction) break;
    factor *= options_.torque_horizon_growth;
  }
  total.seed_seconds += Since(t_seeds);
  factor = best_factor;
  for (int attempt = 0; attempt <= options_.horizon_retries; ++attempt, factor *= options_.horizon_growth) {
    const int intervals = std::max(1, static_cast<int>(std::ceil(factor * automatic - 1e-9)));
    result = SolveWithHorizon(from, nullptr, to, stop, intervals, attempt == 0 ? &best_seed : nullptr);
    total += result.stats;
    if (result.feasible() || result.status == OptimizerStatus::kCancelled ||
        result.status == OptimizerStatus::kTimeout || result.status == OptimizerStatus::kInvalidInput) {
      break;
    }
  }
  result.stats = total;
  return result;
}

// One solve at one horizon: SolveWithHorizon's state, and its parts in the order of the algorithm in
// the header: the seed (InitialIterate), the merit of a rolled-out iterate (Evaluate, Reweigh), the
// validated plain-MuJoCo form of an iterate (Consider, ConsiderPolicy, TryValidate), the
// linearization and the tracking gains (Linearize), the convex subproblem (Subproblem), the step and
// its ratio test (Candidate, UpdateTrustRegion), and the homotopy (TightenHomotopy, AdvanceHomotopy).
class ScvxOptimizer::Solve {
 public:
  Solve(ScvxOptimizer& optimizer, const State& from, const WarmStart* seed, const SegmentTarget& to,
        const StopCondition& stop);

  /// Builds the first iterate (the warm start's controls, or the cold seed over move_intervals plus
  /// the hold) and runs SCvx on it.
  OptimizationResult Run(int move_intervals, Seed* precomputed);

 private:
  // The variable layout of the convex subproblem (one linearization's active pairs).
  struct Layout {
    int n = 0, nx = 0, T = 0, Pa = 0, goal_states = 0, goal_dims = 0;
    int base_th = 0, base_x = 0, base_sv = 0, base_sa = 0, base_sq = 0, base_st = 0, base_ep = 0, base_em = 0, nvar = 0;
    Layout(int n_, int T_, int Pa_, int goal_states_, int goal_dims_);
    int u(int i, int j) const { return i * n + j; }
    int theta(int i, int a, int k) const { return base_th + (i * Pa + a) * kVirtualParametersPerPair + k; }
    int state(int i, int r) const { return base_x + (i - 1) * nx + r; }  // state i = 1..T
  };

  // 1. the seed
  void InitialIterate(int move_intervals, Seed* precomputed);
  // The merit J (Eq. 8 with exact penalties) of an iterate, rolled out (tracking x_ref with `gains`
  // where given).
  void Evaluate(Iterate& it, const std::vector<Eigen::VectorXd>* x_ref = nullptr,
                const std::vector<Eigen::MatrixXd>* gains = nullptr, bool validation_only = false);
  void Reweigh(Iterate& it) const;
  // The validated (θ = 0) forms of an iterate.
  bool KeepIfBetter(ValidationReport v);
  bool Consider(const std::vector<Eigen::VectorXd>& plan_u, const std::vector<Eigen::MatrixXd>* gains,
                const RolloutResult* plain = nullptr);
  bool ConsiderPolicy(const WarmStart& w);
  bool TryValidate(const Iterate& it);
  OptimizationResult Finish(OptimizerStatus status, std::string message);
  // The cold seed's rounds of re-tracking with free-space LQR gains; true: stop (validated).
  bool SeedLqrRounds();
  void FreeSpaceTrackingGains(const Iterate& it, std::vector<Eigen::MatrixXd>& K, bool composed = false);
  // 2. linearize every interval around the nominal rollout; false: stopped on the way.
  // ScvxOptions::linearization, smoothed at the trust region's scale when linearization_smoothing > 0.
  LinearizationOptions LinearizationAtStep() const;
  bool Linearize();
  // 3. the convex subproblem in the deltas.
  ConvexQp Subproblem(const Layout& layout) const;
  // The linear model's merit at the QP's solution: its objective, with the goal and limit penalties
  // counted beyond the merit's own bounds (the QP's rows are ScvxOptions::goal_band_backoff and
  // limit_backoff inside them).
  double ModelMerit(const Layout& layout, const QpSolution& sol) const;
  // Each interval's multiple of the trust region: ScvxOptions::free_space_trust_scale where every candidate
  // pair stays beyond free_space_distance in the current rollout within free_space_trust_margin intervals,
  // else contact_trust_scale (all 1 where both are 1).
  std::vector<double> FreeSpaceReach() const;
  // The QP, by the chosen backend; Ipopt where the interior-point method fails, or returns a point above
  // the objective at δ = 0 while `zero_feasible` (δ = 0 within every row: NominalFeasibleInQp).
  QpSolution SolveSubproblem(const ConvexQp& qp, bool zero_feasible);
  bool NominalFeasibleInQp() const;  // the current iterate within every limit and the goal band
  // 4. the step applied (the candidate and the predicted states it tracks), and the ratio test.
  Iterate Candidate(const Layout& layout, const QpSolution& sol, std::vector<Eigen::VectorXd>& x_ref) const;
  bool UpdateTrustRegion(double rho);  // false: the step is rejected
  // ScvxOptions::pin_window: pins the place where `cand`'s rollout leaves the predicted states x_ref;
  // false: no place to pin (none departs, or it is pinned down to the floor already).
  bool PinDeparture(const Iterate& cand, const std::vector<Eigen::VectorXd>& x_ref);
  // Scales the trust region of state `at` and the pin_window intervals before it by pin_shrink;
  // false: pinned down to the floor there already (nothing changed).
  bool Pin(int at);
  // ScvxOptions::feasible_path: the goal band widened to `plan`'s own goal errors, so that a validated
  // warm start's merit charges no goal penalty and a step only what it adds; true if it widened.
  bool WidenGoalBandTo(const Iterate& plan);
  void TraceStep(const Iterate& cand, const std::vector<Eigen::VectorXd>& x_ref, double predicted, double actual,
                 double rho, int qp_iterations) const;
  void TraceScaledSteps(const Layout& layout, const QpSolution& sol);
  void TraceDefects(const Iterate& planned, const std::vector<Eigen::VectorXd>& x_ref);
  void TraceWorstDefect(const Iterate& planned, const std::vector<Eigen::VectorXd>& x_ref, int worst);
  double GoalPenalty(const Iterate& it) const;
  // The homotopy on the virtual forces.
  void TightenHomotopy();
  void AdvanceHomotopy();

  ScvxOptimizer& o_;
  const ScvxOptions& opt_;
  const State& from_;
  const WarmStart* seed_;
  const SegmentTarget& to_;
  const StopCondition& stop_;
  const Clock::time_point t_start_;
  OptimizationResult result_;
  OptimizerStats& stats_;

  int n_ = 0, P_ = 0, nx_ = 0, T_ = 0;  // joints, candidate pairs, state size, intervals
  double dt_ = 0.0;                      // control interval
  int first_goal_state_ = 0;             // the goal penalty is on states first_goal_state_..T
  double smoothing_level_ = 0.0;         // the contact smoothing homotopy (ScvxOptions::contact_smoothing): 1 → 0
  int acceleration_window_ = 1;          // intervals of the checked mean acceleration (ValidationOptions)
  int onset_window_ = 0;                 // intervals of a contact onset's window, where q̈ is not bounded
  const JointLimits& lim_;
  // Every torque the optimizer plans (feed-forward, tracked, the QP's) stays within the headroom
  // (ValidationOptions::torque_headroom): the rest of each limit is the plan's feedback law's.
  Eigen::VectorXd ulim_ff_;
  Eigen::VectorXd max_step_;  // the largest step a tracked torque takes between intervals (empty: unbounded)
  Eigen::VectorXd trust_scale_;  // each joint's share s_j of the trust region (ScvxOptions::acceleration_scaled_trust_region)
  int goal_dims_ = 0, goal_states_ = 0;
  Eigen::VectorXd target_x_;
  Eigen::VectorXd goal_band_;  // the goal penalty's dead band per state dimension (ScvxOptions::goal_band)

  Iterate cur_;
  Seed cold_seed_;
  double weight_ = 0.0, radius_ = 0.0;
  // Each state's (1..T) and interval's (0..T−1) share of the trust region (ScvxOptions::pin_window):
  // 1 but where a rejected step's rollout left its prediction.
  std::vector<double> pin_;
  int last_failed_interval_ = -1;  // where the last candidate not kept broke (ValidationReport::failed_interval)

  bool have_feasible_ = false;
  ValidationReport best_validation_;
  const std::vector<Eigen::MatrixXd>* validation_gains_ = nullptr;

  std::vector<IntervalJacobians> jac_;
  std::vector<Eigen::MatrixXd> gains_;           // the tracking gains K_i of the candidate rollouts
  std::vector<Eigen::MatrixXd> seed_gains_;      // the cold seed's LQR round
  std::vector<Eigen::MatrixXd> seed_law_gains_;  // a warm start's own law, as tracking gains
  std::vector<int> active_;  // candidate pairs reported within range somewhere in the nominal rollout
};

// A QP row's bound backed off inside the merit's `bound` by the fraction `backoff`, but never tighter
// than the nominal's |value| where that is within the bound: a row the nominal already uses beyond the
// back-off may stay where it is, not grow (ScvxOptions::goal_band_backoff, limit_backoff).
static double BackedOff(double bound, double value, double backoff) {
  return std::max((1.0 - backoff) * bound, std::min(value, bound));
}

ScvxOptimizer::Solve::Layout::Layout(int n_, int T_, int Pa_, int goal_states_, int goal_dims_)
    : n(n_), nx(2 * n_), T(T_), Pa(Pa_), goal_states(goal_states_), goal_dims(goal_dims_) {
  base_th = T * n;
  base_x = base_th + T * Pa * kVirtualParametersPerPair;
  base_sv = base_x + T * nx;
  base_sa = base_sv + T * n;
  base_sq = base_sa + T * n;
  base_st = base_sq + T * n;  // torque-step slacks, one per interval and joint
  base_ep = base_st + T * n;
  base_em = base_ep + goal_states * goal_dims;
  nvar = base_em + goal_states * goal_dims;
}

ScvxOptimizer::Solve::Solve(ScvxOptimizer& optimizer, const State& from, const WarmStart* seed, const SegmentTarget& to,
                            const StopCondition& stop)
    : o_(optimizer),
      opt_(optimizer.options_),
      from_(from),
      seed_(seed),
      to_(to),
      stop_(stop),
      t_start_(Clock::now()),
      stats_(result_.stats),
      lim_(optimizer.scenario().limits()) {
  n_ = optimizer.scenario().dof();
  P_ = optimizer.dynamics_.num_pairs();
  nx_ = 2 * n_;
  dt_ = optimizer.dynamics_.control_interval();
  acceleration_window_ = opt_.validation.AccelerationWindowIntervals(dt_);
  onset_window_ = opt_.validation.OnsetWindowIntervals(dt_);
  ulim_ff_ = opt_.validation.torque_headroom * lim_.torque;
  smoothing_level_ = opt_.contact_smoothing > 0.0 ? 1.0 : 0.0;
  max_step_ = opt_.validation.TorqueStepBound(lim_.torque);
  trust_scale_ = opt_.acceleration_scaled_trust_region ? AccelerationTrustScale(optimizer.dynamics_.model(), from.q, lim_)
                                                       : Eigen::VectorXd::Ones(n_);
}

void ScvxOptimizer::Solve::InitialIterate(int move_intervals, Seed* precomputed) {
  if (seed_) {
    cur_.u = seed_->u;
    cur_.theta.assign(seed_->u.size(), std::vector<VirtualContactParameters>(P_));
    for (size_t i = 0; i < seed_->theta.size(); ++i) {
      if (static_cast<int>(seed_->theta[i].size()) == P_) cur_.theta[i] = seed_->theta[i];
    }
    for (auto& ui : cur_.u) ui = ui.cwiseMax(-ulim_ff_).cwiseMin(ulim_ff_);
  } else {
    const int T = move_intervals + to_.hold_intervals;
    if (precomputed != nullptr && static_cast<int>(precomputed->u.size()) == T) {
      cold_seed_ = std::move(*precomputed);  // DoOptimize built it while choosing the horizon
    } else {
      const auto t_seed = Clock::now();
      cold_seed_ = o_.ColdSeed(from_, to_, T);
      stats_.seed_seconds += Since(t_seed);
    }
    cur_.u = cold_seed_.u;
    cur_.theta.assign(T, std::vector<VirtualContactParameters>(P_, opt_.initial_virtual));
  }
  T_ = static_cast<int>(cur_.u.size());
  first_goal_state_ = std::max(1, T_ - to_.hold_intervals);
  goal_dims_ = to_.qd ? nx_ : n_;
  goal_states_ = T_ - first_goal_state_ + 1;
  target_x_.resize(nx_);
  target_x_ << to_.q, to_.qd.value_or(Eigen::VectorXd::Zero(n_));
  goal_band_.resize(nx_);
  goal_band_ << Eigen::VectorXd::Constant(n_, opt_.goal_band * to_.Tolerance(opt_.validation.goal_tolerance)),
      Eigen::VectorXd::Constant(n_, opt_.goal_band * opt_.validation.goal_velocity_tolerance);
  weight_ = seed_ ? opt_.virtual_weight_max : opt_.virtual_weight_initial;
  radius_ = seed_ ? opt_.trust_region_initial / 10.0 : opt_.trust_region_initial;
  pin_.assign(static_cast<size_t>(T_) + 1, 1.0);
  jac_.resize(T_);
  gains_.resize(T_);
  seed_gains_.resize(T_);
}

// Rolls out an iterate. With a reference (x_ref, gains) the torques track the QP's predicted
// states, u_i = clamp(u_i + K_i (x_i − x_ref,i)), and the realized torques replace it.u: the
// arms are open-loop unstable (a held link above the horizontal diverges), so an open-loop
// shooting rollout amplifies a 1e-4 N·m change ~1000× over a second and the ratio test would
// reject every useful step. The realized u is an ordinary open-loop torque sequence.
// A plain (θ = 0) candidate tracked only to be validated may end at its first violation
// (ValidationOptions::stop_at_first_violation: CheckReplay then rejects it; its merit is not needed).
void ScvxOptimizer::Solve::Evaluate(Iterate& it, const std::vector<Eigen::VectorXd>* x_ref,
                                    const std::vector<Eigen::MatrixXd>* gains, bool validation_only) {
  const auto t0 = Clock::now();
  const int n = n_, T = T_;
  // A plain-MuJoCo candidate (validation_only) runs in the scenario's own contacts.
  ContactDynamics& dynamics = validation_only ? o_.dynamics_ : o_.OptimizationDynamics(smoothing_level_);
  if (x_ref == nullptr) {
    it.rollout = Rollout(dynamics, StackState(from_), it.u, it.theta, /*record_memory=*/true);
  } else {
    RolloutStopTest stop_test;
    if (validation_only && opt_.validation.stop_at_first_violation) {
      stop_test = [&](const RolloutResult& r, int i) { return RunningViolation(dynamics, r, i, opt_.validation, from_.torque); };
    }
    // The tracked torques slew-limited (ValidationOptions::torque_step_limit): a feedback term
    // reacting to a contact transition would otherwise step by a large part of a limit.
    // The first step is from the torque that reached `from` (a prefix's last), where known.
    Eigen::VectorXd previous = from_.torque.size() == n ? from_.torque : Eigen::VectorXd();
    it.rollout = Rollout(
        dynamics, StackState(from_), T,
        [&](int i, const Eigen::VectorXd& x) -> Eigen::VectorXd {
          const auto k = static_cast<size_t>(i);
          const Eigen::VectorXd tracked = i == 0 ? it.u[k] : Eigen::VectorXd(it.u[k] + (*gains)[k] * (x - (*x_ref)[k]));
          return previous = SlewLimited(tracked, previous, max_step_).cwiseMax(-ulim_ff_).cwiseMin(ulim_ff_);
        },
        it.theta, /*record_memory=*/true, stop_test);
    for (size_t i = 0; i < it.rollout.u.size(); ++i) it.u[i] = it.rollout.u[i];
  }
  stats_.rollout_seconds += Since(t0);
  ++stats_.rollouts;
  CostBreakdown c;
  if (it.rollout.numerical_error_interval >= 0 || it.rollout.stopped_interval >= 0) {
    it.merit = std::numeric_limits<double>::infinity();
    it.cost = c;
    return;
  }
  for (int i = 0; i < T; ++i) {
    c.effort += dt_ * it.u[i].cwiseQuotient(lim_.torque).squaredNorm();
    c.effort_raw += dt_ * it.u[i].squaredNorm();
    c.max_torque_ratio = std::max(c.max_torque_ratio, it.u[i].cwiseAbs().cwiseQuotient(lim_.torque).maxCoeff());
    for (const auto& p : it.theta[i]) c.virtual_penalty += dt_ * weight_ * Weighted(opt_.virtual_weight, p);
    c.max_virtual_force = std::max(c.max_virtual_force, it.rollout.reports[i].max_virtual_force);
    c.max_penetration = std::max(c.max_penetration, it.rollout.reports[i].max_surface_penetration);
  }
  it.state_penalty.assign(static_cast<size_t>(T) + 1, 0.0);
  double goal_l1 = 0.0;
  for (int i = first_goal_state_; i <= T; ++i) {
    const Eigen::VectorXd e = (it.rollout.x[i] - target_x_).head(goal_dims_).cwiseAbs();
    const double excess = (e - goal_band_.head(goal_dims_)).cwiseMax(0.0).sum();
    goal_l1 += excess;
    it.state_penalty[i] += opt_.goal_penalty * excess;
    c.goal_error = std::max(c.goal_error, e.head(n).maxCoeff());
  }
  double violation = 0.0;
  // The validator's limits (CheckReplay): state i's velocity and range, interval i − 1's
  // acceleration outside onset windows (Eq. 8c) and its torque step.
  const double step_limit = opt_.validation.torque_step_limit;
  for (int i = 1; i <= T; ++i) {
    const double violation_before = violation;
    const auto q = it.rollout.x[i].head(n), qd = it.rollout.x[i].tail(n);
    violation += (qd.cwiseAbs().cwiseQuotient(lim_.velocity).array() - opt_.validation.motion_headroom).max(0.0).sum();
    if (!InOnsetWindow(it.rollout.reports, i - 1, onset_window_)) {
      const Eigen::VectorXd qdd = WindowedAcceleration(it.rollout.x, i - 1, acceleration_window_, dt_);
      violation += (qdd.cwiseAbs().cwiseQuotient(lim_.acceleration).array() - opt_.validation.motion_headroom).max(0.0).sum();
    }
    const Eigen::VectorXd* before = i >= 2 ? &it.u[i - 2] : (from_.torque.size() == n ? &from_.torque : nullptr);
    if (step_limit > 0 && before != nullptr) {  // in the QP's units: (|Δu|/(s·u_lim) − 1)⁺
      violation += ((it.u[i - 1] - *before).cwiseAbs().cwiseQuotient(step_limit * lim_.torque).array() - 1.0).max(0.0).sum();
    }
    violation += (q - lim_.q_max).array().max(0.0).sum() + (lim_.q_min - q).array().max(0.0).sum();
    it.state_penalty[i] += opt_.limit_penalty * (violation - violation_before);
  }
  c.constraint_violation = violation;
  c.total = c.effort + c.virtual_penalty + opt_.goal_penalty * goal_l1 + opt_.limit_penalty * violation;
  it.merit = c.total;
  it.cost = c;
}

// The merit at a new homotopy weight: only the virtual penalty changes, no rollout needed.
void ScvxOptimizer::Solve::Reweigh(Iterate& it) const {
  if (!std::isfinite(it.merit)) return;
  double penalty = 0.0;
  for (int i = 0; i < T_; ++i) {
    for (const auto& p : it.theta[i]) penalty += dt_ * weight_ * Weighted(opt_.virtual_weight, p);
  }
  it.cost.total += penalty - it.cost.virtual_penalty;
  it.cost.virtual_penalty = penalty;
  it.merit = it.cost.total;
}

// The candidate plan of an iterate: its states tracked in plain MuJoCo (θ = 0) with the current
// stabilizing gains, so that the gap between the virtual-force dynamics and the real ones (and
// MuJoCo's contact discontinuities) is closed by feedback. The plan is a policy: the realized
// torques as feed-forward, the realized states as reference and the same gains as its feedback law
// (Trajectory::feedback). Its nominal closed-loop replay applies no correction (the state is the
// reference at every interval), so it reproduces the tracked rollout bit for bit; the validator
// replays it, and the perturbed replays of the final plan (core/plan/robustness.h) use the law.
bool ScvxOptimizer::Solve::KeepIfBetter(ValidationReport v) {
  const bool lower = v.feasible && (!have_feasible_ || v.replay.cost.effort < best_validation_.replay.cost.effort);
  if (lower && o_.iterate_test_) {
    o_.iterate_test_(v);
    if (!v.feasible && stats_.iterations > 0) ++stats_.iterates_refused;  // SCvx's iterates, not the warm start
    if (kTrace) fmt::print(stderr, "    iterate test (effort {:.4f}): {}\n", v.replay.cost.effort, v.feasible ? "passed" : v.message);
  }
  if (lower && v.feasible) {
    best_validation_ = std::move(v);
    have_feasible_ = true;
    return true;
  }
  if (!v.feasible) last_failed_interval_ = v.failed_interval;
  if (!have_feasible_) best_validation_ = std::move(v);  // keep the latest reason for failure
  return false;
}

// Feed-forward `plan_u` with the feedback law `gains` around its own plain-MuJoCo rollout.
// `plain`: that rollout from `from`, if the caller has it (a tracked candidate). The validator's
// checks run on it first; only a candidate they accept is replayed (the replay is the judge; it
// reproduces the rollout bit for bit, so a rejected candidate would be rejected again). Without
// `plain` the reference is the open-loop replay itself, which is then the closed-loop one too.
bool ScvxOptimizer::Solve::Consider(const std::vector<Eigen::VectorXd>& plan_u, const std::vector<Eigen::MatrixXd>* gains,
                                    const RolloutResult* plain) {
  const auto t0 = Clock::now();
  ValidationReport v;
  if (plain != nullptr) v = CheckReplay(o_.dynamics_, *plain, to_, opt_.validation, from_.torque);
  if (plain == nullptr || v.feasible) {
    v = ValidateTrajectory(o_.dynamics_, from_, plan_u, to_, opt_.validation);
    ++stats_.rollouts;
  }
  if (gains != nullptr && v.feasible) v.replay.feedback = ShareGains(*gains);
  stats_.rollout_seconds += Since(t0);
  if (kTrace) {
    fmt::print(stderr, "    validation ({}): {}\n", plain != nullptr ? "tracked in plain MuJoCo" : "open loop",
               v.feasible ? fmt::format("feasible, effort {:.4f}", v.replay.cost.effort) : v.message);
  }
  return KeepIfBetter(std::move(v));
}

// A warm start that carries its own policy (O_w: the prefix's and the segment's feedback laws around
// their states, one after the other): replayed in closed loop as it is. The junction is where the
// segment, validated from the prefix's final state with fresh solver memory, meets the prefix's
// running memory: the law corrects the difference, which an open-loop replay would amplify.
bool ScvxOptimizer::Solve::ConsiderPolicy(const WarmStart& w) {
  const auto t0 = Clock::now();
  Trajectory policy;
  policy.dt = dt_;
  policy.u = w.u;
  policy.x = w.x;
  policy.feedback = w.feedback;
  ValidationReport v = ValidateTrajectory(o_.dynamics_, from_, policy, to_, opt_.validation);
  ++stats_.rollouts;
  stats_.rollout_seconds += Since(t0);
  return KeepIfBetter(std::move(v));
}

// Both the iterate's own torques and their tracked form are candidates: the open-loop replay is
// often feasible as it is (stable arms, smooth contact), the tracked form when it is not.
bool ScvxOptimizer::Solve::TryValidate(const Iterate& it) {
  bool found = Consider(it.u, validation_gains_);
  if (validation_gains_ != nullptr) {
    Iterate plain;
    plain.u = it.u;
    plain.theta.assign(T_, {});
    Evaluate(plain, &it.rollout.x, validation_gains_, /*validation_only=*/true);
    if (plain.rollout.numerical_error_interval < 0) found |= Consider(plain.u, validation_gains_, &plain.rollout);
  }
  return found;
}

OptimizationResult ScvxOptimizer::Solve::Finish(OptimizerStatus status, std::string message) {
  if (have_feasible_ && status != OptimizerStatus::kCancelled && status != OptimizerStatus::kTimeout) {
    status = OptimizerStatus::kConverged;
    message = fmt::format("validated after {} SCvx iterations: {}", stats_.iterations, best_validation_.message);
  }
  result_.status = status;
  result_.message = std::move(message);
  if (have_feasible_) {
    result_.trajectory = best_validation_.replay;
  } else {
    result_.trajectory.dt = dt_;
    result_.trajectory.u = cur_.u;
    result_.trajectory.theta = cur_.theta;
    result_.trajectory.x = cur_.rollout.x;
    for (const auto& r : cur_.rollout.reports) result_.trajectory.contact.push_back(r.surfaces_touched);
    result_.trajectory.cost = cur_.cost;
  }
  result_.validation = best_validation_;
  stats_.final_trust_region = radius_;
  stats_.final_virtual_weight = weight_;
  stats_.wall_seconds = Since(t_start_);
  return result_;
}

// Tracking gains from the free-space dynamics (contact disabled) linearized along an iterate.
void ScvxOptimizer::Solve::FreeSpaceTrackingGains(const Iterate& it, std::vector<Eigen::MatrixXd>& K, bool composed) {
  const auto t0 = Clock::now();
  if (!o_.free_dynamics_) o_.free_dynamics_ = MakeFreeSpaceDynamics(o_.dynamics_);
  LinearizationOptions linearization = opt_.linearization;
  linearization.composed_substep = composed;
  K = TrackingGainsAlong(*o_.free_dynamics_, it.rollout.x, it.u, linearization, opt_.tracking_position_scale,
                         opt_.tracking_velocity_scale, &stats_.interval_rollouts);
  stats_.linearized_intervals += T_;
  stats_.linearize_seconds += Since(t0);
}

// A cold seed that did not validate: its PD gains M(q)·(ω², 2ω) scale with the inertia, so a light
// distal joint stalls against the friction of a braced contact (friction does not scale with the
// link's inertia). Time-varying LQR gains (tracking_*_scale) know each joint's own dynamics: track
// the same reference again with them, and keep what is better. They come from the free-space
// dynamics linearized along the rollout: the finite-difference Jacobians across MuJoCo's contacts
// give gains that destabilize the braced rollouts they are meant to hold (measured: merit ×100 or
// a diverging rollout on every gen3_cabinets start edge, where the free-space gains halve the miss).
bool ScvxOptimizer::Solve::SeedLqrRounds() {
  for (int round = 0; !seed_ && !have_feasible_ && round < opt_.seed_lqr_rounds; ++round) {
    if (stop_.ShouldStop()) break;
    FreeSpaceTrackingGains(cur_, seed_gains_, opt_.seed_gains_composed);
    Iterate lqr;
    lqr.u = cold_seed_.u;
    lqr.theta = cur_.theta;
    Evaluate(lqr, &cold_seed_.x_ref, &seed_gains_);
    if (kTrace) std::fprintf(stderr, "scvx: seed LQR round %d merit %.4g (was %.4g)\n", round, lqr.merit, cur_.merit);
    if (!(lqr.merit < cur_.merit)) break;
    cur_ = std::move(lqr);
    validation_gains_ = &seed_gains_;
    if (TryValidate(cur_) && opt_.stop_at_first_feasible) return true;
  }
  return false;
}

LinearizationOptions ScvxOptimizer::Solve::LinearizationAtStep() const {
  LinearizationOptions linearization = opt_.linearization;
  if (opt_.linearization_smoothing <= 0) return linearization;
  const double sigma = opt_.linearization_smoothing * radius_;
  linearization.bundle_scale.resize(nx_ + n_);
  linearization.bundle_scale << Eigen::VectorXd::Constant(n_, sigma * opt_.state_trust_position),
      Eigen::VectorXd::Constant(n_, sigma * opt_.state_trust_velocity), sigma * lim_.torque;
  if (linearization.bundle_samples == 0) linearization.bundle_samples = nx_ + n_;
  return linearization;
}

bool ScvxOptimizer::Solve::Linearize() {
  const auto t0 = Clock::now();
  std::vector<char> in_range(P_, 0);
  ContactDynamics& dynamics = o_.OptimizationDynamics(smoothing_level_);
  LinearizationOptions linearization = LinearizationAtStep();
  for (int i = 0; i < T_; ++i) {
    if (stop_.ShouldStop()) break;
    linearization.bundle_seed = (static_cast<unsigned long long>(stats_.iterations) << 32) + static_cast<unsigned long long>(i);
    LinearizeInterval(dynamics, cur_.rollout.x[i], cur_.u[i], cur_.theta[i], cur_.rollout.memory[i], linearization,
                      jac_[i]);
    stats_.interval_rollouts += jac_[i].rollouts;
    ++stats_.linearized_intervals;
    for (int p = 0; p < P_; ++p) in_range[p] |= cur_.rollout.reports[i].pair_in_range[p];
  }
  stats_.linearize_seconds += Since(t0);
  if (stop_.ShouldStop()) return false;
  active_.clear();
  for (int p = 0; p < P_; ++p) {
    if (in_range[p]) active_.push_back(p);
  }
  if (opt_.contact_trust_scale == 0.0 && static_cast<int>(seed_law_gains_.size()) == T_) {
    // With its contact phases kept as they are, SCvx keeps the warm start's own law too (no gains are
    // derived along the iterate): its perturbed replays passed with it there, and the free-space TV-LQR
    // gains along the iterate, switched in where a free-space phase begins, broke gen3_cabinets' swing
    // (0.07 rad off the prediction at 4.36 s whatever the trust region; docs/BENCHMARKS.md, "Twenty-ninth
    // session").
    gains_ = seed_law_gains_;
  } else if (opt_.free_space_tracking_gains) {
    FreeSpaceTrackingGains(cur_, gains_);
  } else {
    gains_ = TrackingGains(jac_, opt_.tracking_position_scale, opt_.tracking_velocity_scale, lim_.torque);
  }
  validation_gains_ = &gains_;
  return true;
}

double ScvxOptimizer::Solve::ModelMerit(const Layout& L, const QpSolution& sol) const {
  if (opt_.goal_band_backoff == 0.0 && opt_.limit_backoff == 0.0) return sol.objective;
  double limit_correction = 0.0;
  if (opt_.limit_backoff > 0.0) {
    // The velocity and acceleration slacks the QP paid beyond its backed-off rows, replaced by the
    // merit's violation (Evaluate) of the predicted states x̂ = x + δx, where the QP has those rows.
    const int n = n_;
    const auto predicted = [&](int i) -> Eigen::VectorXd {
      return i == 0 ? cur_.rollout.x[0] : Eigen::VectorXd(cur_.rollout.x[i] + sol.z.segment(L.state(i, 0), nx_));
    };
    double slacks = 0.0, violation = 0.0;
    for (int i = 1; i <= T_; ++i) {
      const Eigen::VectorXd xi = predicted(i);
      const int back = std::min(i, acceleration_window_);
      const Eigen::VectorXd xb = predicted(i - back);
      for (int j = 0; j < n; ++j) {
        const int sv = L.base_sv + (i - 1) * n + j, sa = L.base_sa + (i - 1) * n + j;
        slacks += sol.z[sv] + sol.z[sa];
        violation += std::max(0.0, std::abs(xi[n + j]) / lim_.velocity[j] - opt_.validation.motion_headroom) * (sol.z[sv] > 0.0);
        const double acc = (xi[n + j] - xb[n + j]) / (back * dt_);
        violation += std::max(0.0, std::abs(acc) / lim_.acceleration[j] - opt_.validation.motion_headroom) * (sol.z[sa] > 0.0);
      }
    }
    limit_correction = opt_.limit_penalty * (violation - slacks);
  }
  if (opt_.goal_band_backoff == 0.0) return sol.objective + limit_correction;
  double slacks = 0.0, excess = 0.0;
  for (int g = 0; g < goal_states_; ++g) {
    const int i = first_goal_state_ + g;
    for (int r = 0; r < goal_dims_; ++r) {
      slacks += sol.z[L.base_ep + g * goal_dims_ + r] + sol.z[L.base_em + g * goal_dims_ + r];
      const double e = cur_.rollout.x[i][r] + sol.z[L.state(i, r)] - target_x_[r];
      excess += std::max(0.0, std::abs(e) - goal_band_[r]);
    }
  }
  return sol.objective + limit_correction + opt_.goal_penalty * (excess - slacks);
}

std::vector<double> ScvxOptimizer::Solve::FreeSpaceReach() const {
  std::vector<double> reach(static_cast<size_t>(T_), 1.0);
  if (opt_.free_space_trust_scale == 1.0 && opt_.contact_trust_scale == 1.0) return reach;
  std::vector<char> near(static_cast<size_t>(T_), 0);
  for (int i = 0; i < T_; ++i) near[i] = cur_.rollout.reports[i].nearest_pair_distance <= opt_.free_space_distance;
  const int m = opt_.free_space_trust_margin;
  for (int i = 0; i < T_; ++i) {
    bool clear = true;
    for (int k = std::max(0, i - m); k <= std::min(T_ - 1, i + m) && clear; ++k) clear = !near[k];
    reach[i] = clear ? opt_.free_space_trust_scale : opt_.contact_trust_scale;
  }
  if (kTrace) {
    std::string runs;
    for (int i = 0; i < T_; ++i) {
      if (reach[i] == opt_.free_space_trust_scale && (i == 0 || reach[i - 1] != reach[i])) runs += fmt::format(" {:.2f}", i * dt_);
      if (reach[i] == opt_.free_space_trust_scale && (i == T_ - 1 || reach[i + 1] != reach[i])) runs += fmt::format("–{:.2f} s", (i + 1) * dt_);
    }
    fmt::print(stderr, "    free-space intervals (trust x{:.3g}):{}\n", opt_.free_space_trust_scale, runs.empty() ? " none" : runs);
  }
  return reach;
}

ConvexQp ScvxOptimizer::Solve::Subproblem(const Layout& L) const {
  const int n = n_, P = P_, nx = nx_, T = T_, Pa = L.Pa;
  const Iterate& cur = cur_;
  const ScvxOptions& opt = opt_;
  const JointLimits& lim = lim_;
  const double radius = radius_;
  ConvexQp qp;
  qp.hessian_diagonal.setZero(L.nvar);
  qp.gradient.setZero(L.nvar);
  qp.lower.setConstant(L.nvar, -kInfinity);
  qp.upper.setConstant(L.nvar, kInfinity);
  std::vector<double> row_lo, row_hi;
  auto add_row = [&](double lo, double hi) {
    row_lo.push_back(lo);
    row_hi.push_back(hi);
    return static_cast<int>(row_lo.size()) - 1;
  };
  auto& A = qp.constraint_entries;
  A.reserve(static_cast<size_t>(T) * nx * (nx + n + Pa * kVirtualParametersPerPair + 1) + 8 * T * n);

  // The objective: Σ dt‖(u+δu)/u_lim‖² + w Σ dt·(θ+δθ) + the L1 penalties on the slacks; the box on δu
  // and δθ is the trust region (in fractions of each joint's limit, ScvxOptions::trust_region_initial).
  double constant = 0.0;
  const std::vector<double> reach = FreeSpaceReach();
  for (int i = 0; i < T; ++i) {
    for (int j = 0; j < n; ++j) {
      const double w = dt_ / (lim.torque[j] * lim.torque[j]);
      const double u = cur.u[i][j];
      qp.hessian_diagonal[L.u(i, j)] = 2.0 * w;
      qp.gradient[L.u(i, j)] = 2.0 * w * u;
      constant += w * u * u;
      const double box = radius * pin_[i] * reach[i] * trust_scale_[j] * lim.torque[j];
      qp.lower[L.u(i, j)] = std::max(-ulim_ff_[j] - u, -box);
      qp.upper[L.u(i, j)] = std::min(ulim_ff_[j] - u, box);
    }
    for (int p = 0; p < P; ++p) constant += dt_ * weight_ * Weighted(opt.virtual_weight, cur.theta[i][p]);
    for (int a = 0; a < Pa; ++a) {
      const VirtualContactParameters& th = cur.theta[i][active_[a]];
      for (int k = 0; k < kVirtualParametersPerPair; ++k) {
        const int v = L.theta(i, a, k);
        qp.gradient[v] = dt_ * weight_ * Field(opt.virtual_weight, k);
        const double box = radius * Field(opt.theta_trust_scale, k);
        qp.lower[v] = std::max(-Field(th, k), -box);
        qp.upper[v] = box;
      }
    }
  }
  if (opt.state_trust_position > 0) {
    // A trust region on the predicted state deltas too, from the first interval where a contact pair
    // is within detection range on: MuJoCo's contact makes the finite-difference linearization hold
    // only close to the nominal there (measured on the Gen3's braced edges), while in free space it
    // holds far enough for a swing-up that a state box would only slow down.
    int first_near_contact = T + 1;
    for (int i = 0; i < T && first_near_contact > T; ++i) {
      const std::vector<char>& near = cur.rollout.reports[i].pair_in_range;
      if (std::find(near.begin(), near.end(), char{1}) != near.end()) first_near_contact = i + 1;
    }
    for (int i = 1; i <= T; ++i) {
      if (i < first_near_contact && pin_[i] == 1.0) continue;  // a pinned state has its box in free space too
      for (int r = 0; r < nx; ++r) {
        const double box = radius * pin_[i] * reach[i - 1] * (r < n ? opt.state_trust_position : opt.state_trust_velocity);
        qp.lower[L.state(i, r)] = -box;
        qp.upper[L.state(i, r)] = box;
      }
    }
  }
  for (int v = L.base_sv; v < L.base_ep; ++v) {
    qp.lower[v] = 0.0;
    qp.gradient[v] = opt.limit_penalty;
  }
  for (int v = L.base_ep; v < L.nvar; ++v) {
    qp.lower[v] = 0.0;
    qp.gradient[v] = opt.goal_penalty;
  }
  qp.constant = constant;

  // Linearized dynamics: δx_{i+1} − A_i δx_i − B_i δu_i − C_i δθ_i = 0, δx_0 = 0.
  for (int i = 0; i < T; ++i) {
    const IntervalJacobians& J = jac_[i];
    for (int r = 0; r < nx; ++r) {
      const int row = add_row(0.0, 0.0);
      A.emplace_back(row, L.state(i + 1, r), 1.0);
      if (i > 0) {
        for (int c = 0; c < nx; ++c) {
          if (J.A(r, c) != 0.0) A.emplace_back(row, L.state(i, c), -J.A(r, c));
        }
      }
      for (int j = 0; j < n; ++j) {
        if (J.B(r, j) != 0.0) A.emplace_back(row, L.u(i, j), -J.B(r, j));
      }
      for (int a = 0; a < Pa; ++a) {
        for (int k = 0; k < kVirtualParametersPerPair; ++k) {
          const double c = J.C(r, kVirtualParametersPerPair * active_[a] + k);
          if (c != 0.0) A.emplace_back(row, L.theta(i, a, k), -c);
        }
      }
    }
  }
  // Limits, softened by normalized L1 slacks. Rows far from their limit at the nominal (below
  // limit_screen of it) are left out: they cannot bind inside a modest step, the merit still
  // counts any violation, and the QP stays small (MUMPS dominates the solve time).
  for (int i = 1; i <= T; ++i) {
    const Eigen::VectorXd& x = cur.rollout.x[i];
    const int back = std::min(i, acceleration_window_);
    const double window_time = back * dt_;
    const Eigen::VectorXd& x_prev = cur.rollout.x[i - back];
    const bool onset = InOnsetWindow(cur.rollout.reports, i - 1, onset_window_);  // q̈ not bounded there
    // Where the trust region is widened (ScvxOptions::free_space_trust_scale) every row is in: a step
    // there moves the accelerations far from the nominal's (gen3_shelf_to_table's swing: 0.29 → 1.9 of
    // the limit on a row left out at 0.5).
    const double screen = reach[i - 1] > 1.0 ? 0.0 : opt.limit_screen;
    for (int j = 0; j < n; ++j) {
      // (within the motion headroom, as the validator checks them, and the back-off inside it)
      // ScvxOptions::limit_backoff: the rows aim inside the headroom, but never tighter than the nominal
      // where it is within the headroom (a step need not pay effort to move a row the merit accepts).
      const double acc = (x[n + j] - x_prev[n + j]) / window_time;
      const double vh = opt.validation.motion_headroom * lim.velocity[j], ah = opt.validation.motion_headroom * lim.acceleration[j];
      const double vl = BackedOff(vh, std::abs(x[n + j]), opt.limit_backoff), al = BackedOff(ah, std::abs(acc), opt.limit_backoff);
      const int sv = L.base_sv + (i - 1) * n + j, sa = L.base_sa + (i - 1) * n + j, sq = L.base_sq + (i - 1) * n + j;
      // |q̇ + δq̇| ≤ q̇_lim (1 + s)
      if (std::abs(x[n + j]) >= screen * vl) {
        int row = add_row(-kInfinity, vl - x[n + j]);
        A.emplace_back(row, L.state(i, n + j), 1.0);
        A.emplace_back(row, sv, -vl);
        row = add_row(-vl - x[n + j], kInfinity);
        A.emplace_back(row, L.state(i, n + j), 1.0);
        A.emplace_back(row, sv, vl);
      } else {
        qp.upper[sv] = 0.0;
      }
      // |(q̇_i + δq̇_i − q̇_{i−w} − δq̇_{i−w}) / (w·dt)| ≤ q̈_lim (1 + s) outside onset windows (Eq. 8c;
      // w the acceleration window)
      if (!onset && std::abs(acc) >= screen * al) {
        int row = add_row(-kInfinity, al - acc);
        A.emplace_back(row, L.state(i, n + j), 1.0 / window_time);
        if (i > back) A.emplace_back(row, L.state(i - back, n + j), -1.0 / window_time);
        A.emplace_back(row, sa, -al);
        row = add_row(-al - acc, kInfinity);
        A.emplace_back(row, L.state(i, n + j), 1.0 / window_time);
        if (i > back) A.emplace_back(row, L.state(i - back, n + j), -1.0 / window_time);
        A.emplace_back(row, sa, al);
      } else {
        qp.upper[sa] = 0.0;
      }
      // q_min − s ≤ q + δq ≤ q_max + s
      const double range = lim.q_max[j] - lim.q_min[j];
      if (std::min(lim.q_max[j] - x[j], x[j] - lim.q_min[j]) <= (1.0 - screen) * 0.5 * range) {
        int row = add_row(-kInfinity, lim.q_max[j] - x[j]);
        A.emplace_back(row, L.state(i, j), 1.0);
        A.emplace_back(row, sq, -1.0);
        row = add_row(lim.q_min[j] - x[j], kInfinity);
        A.emplace_back(row, L.state(i, j), 1.0);
        A.emplace_back(row, sq, 1.0);
      } else {
        qp.upper[sq] = 0.0;
      }
    }
  }
  // |(q̇_i + δq̇_i − q̇_{i−1} − δq̇_{i−1}) / dt| ≤ max((1 − b)·q̈_lim·headroom, |nominal's|) on every widened
  // interval outside onset windows (ScvxOptions::free_space_interval_acceleration; δ = 0 satisfies it).
  if (opt.free_space_interval_acceleration) {
    for (int i = 1; i <= T; ++i) {
      if (!(reach[i - 1] > 1.0) || InOnsetWindow(cur.rollout.reports, i - 1, onset_window_)) continue;
      const Eigen::VectorXd& x = cur.rollout.x[i];
      const Eigen::VectorXd& x_prev = cur.rollout.x[i - 1];
      for (int j = 0; j < n; ++j) {
        const double acc = (x[n + j] - x_prev[n + j]) / dt_;
        const double bound =
            std::max((1.0 - opt.limit_backoff) * opt.validation.motion_headroom * lim.acceleration[j], std::abs(acc));
        const int row = add_row(-bound - acc, bound - acc);
        A.emplace_back(row, L.state(i, n + j), 1.0 / dt_);
        if (i > 1) A.emplace_back(row, L.state(i - 1, n + j), -1.0 / dt_);
      }
    }
  }
  // Torque steps: |u_i + δu_i − u_{i−1} − δu_{i−1}| ≤ s·u_lim (1 + slack) (ValidationOptions::
  // torque_step_limit), the first from the torque that reached `from` where it is known.
  for (int i = 0; i < T; ++i) {
    const bool has_before = i > 0 || from_.torque.size() == n;
    for (int j = 0; j < n; ++j) {
      const int st = L.base_st + i * n + j;
      const double bound = opt.validation.torque_step_limit * lim.torque[j];
      const double step = has_before ? cur.u[i][j] - (i > 0 ? cur.u[i - 1][j] : from_.torque[j]) : 0.0;
      if (bound <= 0 || !has_before || std::abs(step) < opt.limit_screen * bound) {
        qp.upper[st] = 0.0;
        continue;
      }
      int row = add_row(-kInfinity, bound - step);
      A.emplace_back(row, L.u(i, j), 1.0);
      if (i > 0) A.emplace_back(row, L.u(i - 1, j), -1.0);
      A.emplace_back(row, st, -bound);
      row = add_row(-bound - step, kInfinity);
      A.emplace_back(row, L.u(i, j), 1.0);
      if (i > 0) A.emplace_back(row, L.u(i - 1, j), -1.0);
      A.emplace_back(row, st, bound);
    }
  }
  // Target: x_i + δx_i − x_target − e⁺ + e⁻ ∈ [−band, band] on the goal states (e± ≥ 0 penalized:
  // the exact penalty on the error beyond the band, as the merit counts it).
  for (int g = 0; g < goal_states_; ++g) {
    const int i = first_goal_state_ + g;
    for (int r = 0; r < goal_dims_; ++r) {
      const double rhs = target_x_[r] - cur.rollout.x[i][r];
      const double band = BackedOff(goal_band_[r], std::abs(rhs), opt.goal_band_backoff);  // ScvxOptions::goal_band_backoff
      const int row = add_row(rhs - band, rhs + band);
      A.emplace_back(row, L.state(i, r), 1.0);
      A.emplace_back(row, L.base_ep + g * goal_dims_ + r, -1.0);
      A.emplace_back(row, L.base_em + g * goal_dims_ + r, 1.0);
    }
  }
  qp.constraint_lower = Eigen::Map<Eigen::VectorXd>(row_lo.data(), static_cast<Eigen::Index>(row_lo.size()));
  qp.constraint_upper = Eigen::Map<Eigen::VectorXd>(row_hi.data(), static_cast<Eigen::Index>(row_hi.size()));
  return qp;
}

bool ScvxOptimizer::Solve::NominalFeasibleInQp() const {
  return cur_.cost.constraint_violation == 0.0 && GoalPenalty(cur_) <= 1e-12;
}

QpSolution ScvxOptimizer::Solve::SolveSubproblem(const ConvexQp& qp, bool zero_feasible) {
  const auto t_qp = Clock::now();
  const double wait_before = LockWait(o_.qp_solver_.get()) + LockWait(o_.fallback_qp_solver_.get());
  QpSolution sol = o_.qp_solver_->Solve(qp);
  // A "solution" above the objective at δ = 0, where δ = 0 is feasible, is not the QP's optimum: the
  // interior-point method stalled (measured on planar_ledge's free-space pass, whose backed-off rows
  // bind near the nominal: 14.47 against 14.37 at δ = 0, where Ipopt finds 14.21).
  const bool stalled = zero_feasible && sol.status == QpStatus::kSolved &&
                       sol.objective > qp.constant + 1e-9 * (1.0 + std::abs(qp.constant));
  if ((sol.status != QpStatus::kSolved || stalled) && opt_.qp_backend == ScvxOptions::QpBackend::kInteriorPoint) {
    if (const char* dir = std::getenv("INSAT_QP_DUMP")) DumpQp(qp, fmt::format("{}/qp_{}.txt", dir, stats_.qp_fallbacks));
    // Rare interior-point failures fall back to Ipopt (under its lock) for this one QP.
    if (!o_.fallback_qp_solver_) o_.fallback_qp_solver_ = std::make_unique<IpoptQpSolver>();
    sol = o_.fallback_qp_solver_->Solve(qp);
    ++stats_.qp_fallbacks;
  }
  stats_.qp_seconds += Since(t_qp);
  stats_.qp_iterations += sol.iterations;
  stats_.qp_lock_wait_seconds += LockWait(o_.qp_solver_.get()) + LockWait(o_.fallback_qp_solver_.get()) - wait_before;
  ++stats_.iterations;
  return sol;
}

// The step applied: u + δu (within the feed-forward's limits), θ + δθ (tiny values exactly zero), and
// the QP's predicted states x + δx, which the candidate's rollout tracks.
Iterate ScvxOptimizer::Solve::Candidate(const Layout& L, const QpSolution& sol,
                                                       std::vector<Eigen::VectorXd>& x_ref) const {
  Iterate cand;
  cand.u = cur_.u;
  cand.theta = cur_.theta;
  for (int i = 0; i < T_; ++i) {
    for (int j = 0; j < n_; ++j) {
      cand.u[i][j] = std::clamp(cur_.u[i][j] + sol.z[L.u(i, j)], -ulim_ff_[j], ulim_ff_[j]);
    }
    for (int a = 0; a < L.Pa; ++a) {
      VirtualContactParameters& th = cand.theta[i][active_[a]];
      for (int k = 0; k < kVirtualParametersPerPair; ++k) {
        double v = Field(th, k) + sol.z[L.theta(i, a, k)];
        Field(th, k) = v < kVirtualZero ? 0.0 : v;
      }
    }
  }
  x_ref.assign(T_ + 1, Eigen::VectorXd());
  x_ref[0] = cur_.rollout.x[0];
  for (int i = 1; i <= T_; ++i) x_ref[i] = cur_.rollout.x[i] + sol.z.segment(L.state(i, 0), nx_);
  return cand;
}

// What a multiple-shooting merit would see of a step: each interval stepped on its own from the
// predicted state x̂_i with the QP's torques and virtual forces (SCvx's own model, the nominal
// rollout's solver memory of that interval), and its defect d_i = f(x̂_i, û_i, θ̂_i) − x̂_{i+1}: the
// linear model's error of one interval, not propagated through the tracking law as the single-
// shooting candidate's rollout propagates it.
void ScvxOptimizer::Solve::TraceDefects(const Iterate& planned, const std::vector<Eigen::VectorXd>& x_ref) {
  ContactDynamics& dynamics = o_.OptimizationDynamics(smoothing_level_);
  const int n = n_;
  double max_q = 0.0, max_qd = 0.0, sum_q = 0.0;
  int worst = -1, over_1e4 = 0, over_1e3 = 0;
  Eigen::VectorXd next;
  for (int i = 0; i < T_; ++i) {
    const auto k = static_cast<size_t>(i);
    DynamicsMemory memory = k < cur_.rollout.memory.size() ? cur_.rollout.memory[k] : dynamics.InitialMemory();
    dynamics.Step(x_ref[k], planned.u[k], planned.theta[k], memory, next);
    const Eigen::VectorXd d = next - x_ref[k + 1];
    const double dq = d.head(n).cwiseAbs().maxCoeff();
    sum_q += d.head(n).cwiseAbs().sum();
    if (dq > max_q) {
      max_q = dq;
      worst = i;
    }
    max_qd = std::max(max_qd, d.tail(n).cwiseAbs().maxCoeff());
    over_1e4 += dq > 1e-4 ? 1 : 0;
    over_1e3 += dq > 1e-3 ? 1 : 0;
  }
  if (worst >= 0) TraceWorstDefect(planned, x_ref, worst);
  double planned_effort = 0.0;
  for (int i = 0; i < T_; ++i) planned_effort += dt_ * planned.u[static_cast<size_t>(i)].cwiseQuotient(lim_.torque).squaredNorm();
  fmt::print(stderr,
             "    defects (multiple shooting): max |d_q| {:.3g} rad at interval {} (t {:.2f} s), max |d_qd| {:.3g} rad/s, "
             "Σ|d_q| {:.3g} rad; intervals over 1e-4 rad {}, over 1e-3 rad {} of {}; the QP's torques' effort {:.5g} (current {:.5g})\n",
             max_q, worst, worst * dt_, max_qd, sum_q, over_1e4, over_1e3, T_, planned_effort, cur_.cost.effort);
}

// The worst interval of TraceDefects: how far the QP moved its state and torque there, and what one step
// of SCvx's model from the predicted state gives against one from the current iterate's (the contacts it
// meets, their penetration), with x̂_k and û_k in full to rerun that step by hand.
void ScvxOptimizer::Solve::TraceWorstDefect(const Iterate& planned, const std::vector<Eigen::VectorXd>& x_ref, int worst) {
  ContactDynamics& dynamics = o_.OptimizationDynamics(smoothing_level_);
  const int n = n_;
  const auto k = static_cast<size_t>(worst);
  auto step = [&](const Eigen::VectorXd& x, const Eigen::VectorXd& u, IntervalReport* report) {
    DynamicsMemory memory = k < cur_.rollout.memory.size() ? cur_.rollout.memory[k] : dynamics.InitialMemory();
    Eigen::VectorXd next;
    dynamics.Step(x, u, planned.theta[k], memory, next, report);
    return next;
  };
  const Eigen::VectorXd from_current = step(cur_.rollout.x[k], cur_.u[k], nullptr);
  IntervalReport report;
  const Eigen::VectorXd from_planned = step(x_ref[k], planned.u[k], &report);
  std::string pairs;
  for (size_t p = 0; p < report.pair_in_contact.size(); ++p) {
    if (!report.pair_in_contact[p]) continue;
    const ContactPair& c = dynamics.scenario().contact_pairs()[p];
    pairs += fmt::format(" {}–{}", mj_id2name(&dynamics.model(), mjOBJ_GEOM, c.robot_geom),
                         mj_id2name(&dynamics.model(), mjOBJ_GEOM, c.surface_geom));
  }
  const Eigen::VectorXd dx = x_ref[k] - cur_.rollout.x[k];
  fmt::print(stderr,
             "    worst interval {}: the QP moved x_k by {:.3g} rad, {:.3g} rad/s and u_k by {:.3g} N·m; one step from x̂_k "
             "with û_k lands {:.3g} rad/s from the current iterate's next state (predicted {:.3g}); in contact:{}; "
             "penetration {:.4g} m\n      x̂_k [{:.17g}]\n      û_k [{:.17g}]\n",
             worst, dx.head(n).cwiseAbs().maxCoeff(), dx.tail(n).cwiseAbs().maxCoeff(), (planned.u[k] - cur_.u[k]).cwiseAbs().maxCoeff(),
             (from_planned - from_current).tail(n).cwiseAbs().maxCoeff(),
             (x_ref[k + 1] - cur_.rollout.x[k + 1]).tail(n).cwiseAbs().maxCoeff(), pairs.empty() ? " none" : pairs,
             report.max_surface_penetration, fmt::join(x_ref[k], " "), fmt::join(planned.u[k], " "));
}

bool ScvxOptimizer::Solve::PinDeparture(const Iterate& cand, const std::vector<Eigen::VectorXd>& x_ref) {
  // The first state where the rollout leaves the prediction, or where the penalties rose by a tenth
  // of what they rose in all (a limit crossed, the goal band left), whichever comes first.
  const auto states = static_cast<size_t>(T_) + 1;
  if (cand.state_penalty.size() != states || cur_.state_penalty.size() != states || x_ref.size() < states) return false;
  double rise = 0.0;
  for (int i = 0; i <= T_; ++i) rise += std::max(0.0, cand.state_penalty[i] - cur_.state_penalty[i]);
  int departure = -1;
  for (int i = 1; i <= T_ && departure < 0; ++i) {
    const bool left = (cand.rollout.x[i] - x_ref[i]).head(n_).cwiseAbs().maxCoeff() > opt_.pin_departure;
    const bool penalized = rise > 0 && cand.state_penalty[i] - cur_.state_penalty[i] > 0.1 * rise;
    if (left || penalized) departure = i;
  }
  return departure >= 0 && Pin(departure);
}

bool ScvxOptimizer::Solve::WidenGoalBandTo(const Iterate& plan) {
  bool widened = false;
  for (int i = first_goal_state_; i <= T_; ++i) {
    const Eigen::VectorXd e = (plan.rollout.x[i] - target_x_).head(goal_dims_).cwiseAbs();
    for (int d = 0; d < goal_dims_; ++d) {
      if (e[d] > goal_band_[d]) {
        goal_band_[d] = e[d];
        widened = true;
      }
    }
  }
  if (widened && kTrace) fmt::print(stderr, "    goal band widened to the plan's own goal errors (max {:.4g})\n", goal_band_.head(n_).maxCoeff());
  return widened;
}

bool ScvxOptimizer::Solve::Pin(int at) {
  at = std::clamp(at, 0, T_);
  if (pin_[at] * opt_.pin_shrink < opt_.pin_floor) return false;
  const int first = std::max(0, at - opt_.pin_window);
  for (int i = first; i <= at; ++i) pin_[i] *= opt_.pin_shrink;  // state i, and interval i (i < T)
  ++stats_.pinned_places;
  if (kTrace) {
    fmt::print(stderr, "    pinned: states and intervals {}..{} ({:.2f}..{:.2f} s) at {:.3g} of the trust region\n", first, at,
               first * dt_, at * dt_, pin_[at]);
  }
  return true;
}

// CITO's ratio test: reject at ρ < ρ0 (and shrink), shrink below ρ1, grow from ρ2.
bool ScvxOptimizer::Solve::UpdateTrustRegion(double rho) {
  if (rho < opt_.rho0) {
    radius_ /= opt_.trust_shrink;
    return false;
  }
  if (rho < opt_.rho1) {
    radius_ /= opt_.trust_shrink;
  } else if (rho >= opt_.rho2) {
    radius_ *= opt_.trust_expand;
  }
  return true;
}

void ScvxOptimizer::Solve::TraceStep(const Iterate& cand, const std::vector<Eigen::VectorXd>& x_ref, double predicted,
                                     double actual, double rho, int qp_iterations) const {
  const Iterate& cur = cur_;
  const int n = n_, T = T_;
  fmt::print(stderr, "scvx it {:3d} r {:9.4g} w {:8.3g} J {:10.5g} pred {:10.4g} act {:10.4g} rho {:7.3f} qp_it {} | eff {:.4g} virt {:.4g} goal {:.4g} viol {:.4g}\n",
             stats_.iterations, radius_, weight_, cur.merit, predicted, actual, rho, qp_iterations, cur.cost.effort,
             cur.cost.virtual_penalty, cur.cost.goal_error, cur.cost.constraint_violation);
  fmt::print(stderr, "    candidate: eff {:.4g} virt {:.4g} goal {:.4g} viol {:.4g} max|u|/lim {:.3f} numerr {}\n", cand.cost.effort,
             cand.cost.virtual_penalty, cand.cost.goal_error, cand.cost.constraint_violation, cand.cost.max_torque_ratio,
             cand.rollout.numerical_error_interval);
  const auto goal_term = [this](const Iterate& it) { return GoalPenalty(it); };
  fmt::print(stderr, "    merit terms, current → candidate: effort {:.4g} → {:.4g}, goal penalty {:.4g} → {:.4g}, limit penalty {:.4g} → {:.4g}\n",
             cur.cost.effort, cand.cost.effort, goal_term(cur), goal_term(cand), opt_.limit_penalty * cur.cost.constraint_violation,
             opt_.limit_penalty * cand.cost.constraint_violation);
  // Where the candidate's rollout leaves the QP's predicted states (the linear model's validity).
  int first_gap = -1;
  double gap = 0.0, predicted_step = 0.0, torque_step = 0.0;
  for (size_t i = 1; i < cand.rollout.x.size(); ++i) {
    const double e = (cand.rollout.x[i] - x_ref[i]).head(n).cwiseAbs().maxCoeff();
    if (first_gap < 0 && e > 0.01) first_gap = static_cast<int>(i);
    gap = std::max(gap, e);
    predicted_step = std::max(predicted_step, (x_ref[i] - cur.rollout.x[i]).head(n).cwiseAbs().maxCoeff());
  }
  for (int i = 0; i < T; ++i) torque_step = std::max(torque_step, (cand.u[i] - cur.u[i]).cwiseAbs().maxCoeff());
  fmt::print(stderr, "    prediction: max |δq| {:.4g} rad, max |δu| {:.4g} N·m; the rollout leaves it by > 0.01 rad at state {} of {}, "
             "by {:.4g} rad at most\n", predicted_step, torque_step, first_gap, T, gap);
  // Where the candidate's goal and limit penalties rose most: that state's velocity and windowed acceleration.
  int worst = -1;
  double rise = 0.0;
  for (int i = 1; i <= T; ++i) {
    const double r = cand.state_penalty[i] - cur.state_penalty[i];
    if (r > rise) rise = r, worst = i;
  }
  if (worst > 0) {
    const auto ratio = [&](const std::vector<Eigen::VectorXd>* xs) {
      const Eigen::VectorXd v = (*xs)[worst].tail(n).cwiseAbs().cwiseQuotient(lim_.velocity);
      const Eigen::VectorXd a = WindowedAcceleration(*xs, worst - 1, acceleration_window_, dt_).cwiseAbs().cwiseQuotient(lim_.acceleration);
      return fmt::format("|q̇|/lim max {:.3f} (joint {}), |q̈|/lim max {:.3f} (joint {})", v.maxCoeff(), [&] { Eigen::Index k; v.maxCoeff(&k); return k + 1; }(),
                         a.maxCoeff(), [&] { Eigen::Index k; a.maxCoeff(&k); return k + 1; }());
    };
    fmt::print(stderr, "    penalty rose most at state {} ({:.2f} s, +{:.4g}): current {}; predicted {}; candidate {}\n", worst, worst * dt_, rise,
               ratio(&cur.rollout.x), ratio(&x_ref), ratio(&cand.rollout.x));
  }
}

// The merit's goal penalty (Evaluate): the rest of the total after the effort, virtual and limit terms.
double ScvxOptimizer::Solve::GoalPenalty(const Iterate& it) const {
  return it.cost.total - it.cost.effort - it.cost.virtual_penalty - opt_.limit_penalty * it.cost.constraint_violation;
}

// Diagnostics (INSAT_SCVX_TRACE_SCALING): the QP's step times α for α = 1, 0.1, 0.01, 0.001, each rolled
// out as a candidate: the predicted states' gap and the merit's change should shrink ∝ α where the
// linear model holds.
void ScvxOptimizer::Solve::TraceScaledSteps(const Layout& layout, const QpSolution& sol) {
  for (const double alpha : {1.0, 0.1, 0.01, 0.001}) {
    QpSolution scaled = sol;
    scaled.z *= alpha;
    std::vector<Eigen::VectorXd> x_ref;
    Iterate cand = Candidate(layout, scaled, x_ref);
    Evaluate(cand, &x_ref, &gains_);
    double gap = 0.0, gap_qd = 0.0, du_tracking = 0.0;
    int first_gap = -1, first_contact_change = -1;
    for (size_t i = 1; i < cand.rollout.x.size(); ++i) {
      const double e = (cand.rollout.x[i] - x_ref[i]).head(n_).cwiseAbs().maxCoeff();
      if (first_gap < 0 && e > 1e-4) first_gap = static_cast<int>(i);
      gap = std::max(gap, e);
      gap_qd = std::max(gap_qd, (cand.rollout.x[i] - x_ref[i]).tail(n_).cwiseAbs().maxCoeff());
    }
    for (size_t i = 0; i < cand.rollout.reports.size() && i < cur_.rollout.reports.size(); ++i) {
      if (cand.rollout.reports[i].pair_in_contact != cur_.rollout.reports[i].pair_in_contact) {
        first_contact_change = static_cast<int>(i);
        break;
      }
    }
    for (int i = 0; i < T_; ++i) {
      Eigen::VectorXd planned(n_);
      for (int j = 0; j < n_; ++j) planned[j] = std::clamp(cur_.u[i][j] + scaled.z[layout.u(i, j)], -ulim_ff_[j], ulim_ff_[j]);
      du_tracking = std::max(du_tracking, (cand.u[i] - planned).cwiseAbs().maxCoeff());
    }
    const auto goal_term = [this](const Iterate& it) { return GoalPenalty(it); };
    fmt::print(stderr, "    step × {:<6g}: gap to prediction {:.3g} rad (> 1e-4 from state {}; contacts differ from interval {}), {:.3g} rad/s; "
               "tracking adds up to {:.3g} N·m; Δmerit {:+.4g} (effort {:+.4g}, goal {:+.4g}, limits {:+.4g})\n", alpha, gap,
               first_gap, first_contact_change, gap_qd, du_tracking, cand.merit - cur_.merit,
               cand.cost.effort - cur_.cost.effort, goal_term(cand) - goal_term(cur_),
               opt_.limit_penalty * (cand.cost.constraint_violation - cur_.cost.constraint_violation));
    if (first_gap > 0) {  // how the gap grows from there: a jump (a discontinuity) or exponentially (instability)
      std::string growth;
      for (const int d : {-8, -4, -2, -1, 0, 1, 2, 4, 8, 16, 32}) {
        const int i = first_gap + d;
        if (i < 1 || i >= static_cast<int>(cand.rollout.x.size())) continue;
        growth += fmt::format(" {}:{:.2g}", i, (cand.rollout.x[i] - x_ref[i]).head(n_).cwiseAbs().maxCoeff());
      }
      const auto& a = cur_.rollout.reports[static_cast<size_t>(first_gap - 1)];
      const auto& b = cand.rollout.reports[static_cast<size_t>(first_gap - 1)];
      fmt::print(stderr, "      gap by state:{}; interval {}: in range {} → {}, touched {:#x} → {:#x}, largest MuJoCo normal force {:.4g} → {:.4g} N, "
                 "virtual {:.3g} → {:.3g} N\n", growth, first_gap - 1, std::count(a.pair_in_range.begin(), a.pair_in_range.end(), 1),
                 std::count(b.pair_in_range.begin(), b.pair_in_range.end(), 1), a.surfaces_touched, b.surfaces_touched,
                 a.max_contact_normal_force, b.max_contact_normal_force, a.max_virtual_force, b.max_virtual_force);
    }
  }
}

// Stationary for this homotopy weight: the virtual forces become much costlier at once.
void ScvxOptimizer::Solve::TightenHomotopy() {
  weight_ = std::min(opt_.virtual_weight_max, weight_ * std::pow(opt_.virtual_weight_growth, 4));
  radius_ = std::max(radius_, opt_.trust_region_initial / 10.0);
  Reweigh(cur_);
}

// The virtual forces become costlier with every accepted step.
void ScvxOptimizer::Solve::AdvanceHomotopy() {
  if (weight_ < opt_.virtual_weight_max) {
    weight_ = std::min(opt_.virtual_weight_max, weight_ * opt_.virtual_weight_growth);
    Reweigh(cur_);
  }
  if (smoothing_level_ > 0.0) {  // the contacts one step nearer the scenario's: the iterate tracked in them
    smoothing_level_ *= opt_.contact_smoothing_restore;
    if (smoothing_level_ < 0.05) smoothing_level_ = 0.0;
    const std::vector<Eigen::VectorXd> states = cur_.rollout.x;
    Evaluate(cur_, &states, &gains_);
    if (kTrace) fmt::print(stderr, "    contact smoothing at level {:.3g}: merit {:.5g}\n", smoothing_level_, cur_.merit);
  }
}

OptimizationResult ScvxOptimizer::Solve::Run(int move_intervals, Seed* precomputed) {
  InitialIterate(move_intervals, precomputed);
  // A warm start with no SCvx iterations (the planner's O_w at --whole-iterations 0) is only
  // validated: its virtual-force rollout is needed only to report a failure.
  const bool validate_only = seed_ != nullptr && opt_.max_iterations == 0;
  const bool seed_policy = seed_ != nullptr && seed_->has_policy();
  if (seed_policy) {
    if (ConsiderPolicy(*seed_) && (validate_only || opt_.stop_at_first_feasible)) return Finish(OptimizerStatus::kConverged, "");
    if (!validate_only) {  // the iterations' candidates track with the warm start's own gains until linearized
      for (const FeedbackGain& K : seed_->feedback) seed_law_gains_.push_back(*K);
      validation_gains_ = &seed_law_gains_;
    }
  } else if (validate_only && Consider(cur_.u, nullptr)) {
    return Finish(OptimizerStatus::kConverged, "");
  }
  if (seed_policy && !validate_only) {
    // A warm start that is a policy (a plan with its law) is its closed-loop rollout: open loop, an
    // unstable arm's plan ends radians off its goal (gen3_cabinets' plan: 6 rad, merit 3e6), and no
    // step of the linearization around it lowers the merit (docs/BENCHMARKS.md, "Eighteenth session").
    Evaluate(cur_, &seed_->x, &seed_law_gains_);
    if (opt_.feasible_path && have_feasible_ && WidenGoalBandTo(cur_)) Evaluate(cur_, &seed_->x, &seed_law_gains_);
  } else {
    Evaluate(cur_);
  }
  if (!seed_) {
    // The interpolation tracked with PD gains, or open loop: whichever has the lower merit (open
    // loop wins on stable, smooth problems; tracking where the open-loop seed diverges).
    Iterate tracked = cur_;
    Evaluate(tracked, &cold_seed_.x_ref, &cold_seed_.gains);
    if (tracked.merit < cur_.merit) cur_ = std::move(tracked);
    validation_gains_ = &cold_seed_.gains;
  }
  if (!std::isfinite(cur_.merit)) {
    return Finish(OptimizerStatus::kNumericalError, "the initial rollout failed numerically");
  }
  if (!validate_only && TryValidate(cur_) && opt_.stop_at_first_feasible) return Finish(OptimizerStatus::kConverged, "");
  if (SeedLqrRounds()) return Finish(OptimizerStatus::kConverged, "");

  int qp_failures = 0;
  bool need_linearization = true;
  while (stats_.iterations < opt_.max_iterations) {
    if (stop_.cancelled()) return Finish(OptimizerStatus::kCancelled, "cancelled");
    if (stop_.timed_out()) return Finish(OptimizerStatus::kTimeout, "time limit reached");
    // 2. linearize every interval around the nominal rollout
    if (need_linearization) {
      if (!Linearize()) continue;  // stopped: reported at the top of the loop
      need_linearization = false;
    }
    // 3. the convex subproblem in the deltas
    const Layout layout(n_, T_, static_cast<int>(active_.size()), goal_states_, goal_dims_);
    const QpSolution sol = SolveSubproblem(Subproblem(layout), NominalFeasibleInQp());
    if (sol.status != QpStatus::kSolved) {
      if (++qp_failures >= 3) {
        return Finish(OptimizerStatus::kNumericalError, fmt::format("the convex subproblem failed: {}", sol.message));
      }
      radius_ /= opt_.trust_shrink;
      continue;
    }
    qp_failures = 0;
    const double predicted = cur_.merit - ModelMerit(layout, sol);
    if (predicted <= opt_.convergence_tolerance * (1.0 + std::abs(cur_.merit)) || radius_ < opt_.trust_region_min) {
      // Stationary for this homotopy weight: tighten the homotopy, or stop.
      if (kTrace) {
        fmt::print(stderr,
                   "[scvx] stationary: merit {:.6g} (effort {:.4g}, virtual {:.4g}, goal error {:.3g}, violation {:.3g}), "
                   "QP objective {:.6g} (predicted {:.3g}), radius {:.3g}, weight {:.3g}\n",
                   cur_.merit, cur_.cost.effort, cur_.cost.virtual_penalty, cur_.cost.goal_error, cur_.cost.constraint_violation,
                   sol.objective, predicted, radius_, weight_);
      }
      if (have_feasible_) return Finish(OptimizerStatus::kConverged, "");
      if (weight_ >= opt_.virtual_weight_max) {
        return Finish(OptimizerStatus::kInfeasible,
                      fmt::format("converged without a feasible trajectory (merit {:.4g}): {}", cur_.merit,
                                  best_validation_.message));
      }
      TightenHomotopy();
      continue;
    }
    // 4. the candidate: apply the step, roll out, and compare the actual with the predicted decrease
    std::vector<Eigen::VectorXd> x_ref;
    Iterate cand = Candidate(layout, sol, x_ref);
    if (kTraceDefects) TraceDefects(cand, x_ref);
    Evaluate(cand, &x_ref, &gains_);
    const double actual = cur_.merit - cand.merit;
    const double rho = std::isfinite(cand.merit) ? actual / predicted : -1.0;
    if (kTrace) TraceStep(cand, x_ref, predicted, actual, rho, sol.iterations);
    if (kTraceScaling) TraceScaledSteps(layout, sol);
    const double radius_before = radius_;
    const bool pinned = rho < opt_.rho0 && opt_.pin_window > 0 && std::isfinite(cand.merit) && PinDeparture(cand, x_ref);
    if (pinned || !UpdateTrustRegion(rho)) {  // a pinned step is rejected with r kept
      if (opt_.judge_rejected_steps && std::isfinite(cand.merit) &&
          (!have_feasible_ || cand.cost.effort < best_validation_.replay.cost.effort)) {
        const bool kept = TryValidate(cand);
        if (kept) ++stats_.rejected_kept;
        if (kTrace) fmt::print(stderr, "    rejected step judged: {}\n", kept ? "kept (validated, lower effort)" : "not kept");
      }
      continue;
    }
    if (opt_.feasible_path && have_feasible_) {
      // Only a step to a kept plan is taken (ScvxOptions::feasible_path).
      last_failed_interval_ = -1;
      if (!TryValidate(cand)) {
        radius_ = radius_before;
        const bool pinned_failure = opt_.pin_window > 0 && last_failed_interval_ >= 0 && Pin(last_failed_interval_);
        if (!pinned_failure) radius_ /= opt_.trust_shrink;
        if (kTrace) fmt::print(stderr, "    step refused: its candidate is not kept ({})\n", pinned_failure ? "pinned" : "r shrunk");
        continue;
      }
      cur_ = std::move(cand);
      ++stats_.accepted;
      need_linearization = true;
      if (opt_.stop_at_first_feasible) return Finish(OptimizerStatus::kConverged, "");
      AdvanceHomotopy();
      continue;
    }
    cur_ = std::move(cand);
    ++stats_.accepted;
    need_linearization = true;
    if (TryValidate(cur_) && opt_.stop_at_first_feasible) return Finish(OptimizerStatus::kConverged, "");
    AdvanceHomotopy();
  }
  return Finish(OptimizerStatus::kMaxIterations,
                fmt::format("no feasible trajectory after {} SCvx iterations: {}", stats_.iterations, best_validation_.message));
}

OptimizationResult ScvxOptimizer::SolveWithHorizon(const State& from, const WarmStart* seed, const SegmentTarget& to,
                                                   const StopCondition& stop, int move_intervals, Seed* precomputed) {
  Solve solve(*this, from, seed, to, stop);
  return solve.Run(move_intervals, precomputed);
}

}  // namespace insat
