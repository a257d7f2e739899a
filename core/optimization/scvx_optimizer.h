#pragma once
// Contact-implicit trajectory optimization by successive convexification (SCvx), after Önol, Long
// and Padır, ICRA 2019 (the paper's [12]), over MuJoCo rollouts with the virtual contact model.
//
// Decision variables: joint torques u_i (size N) and virtual parameters θ_i,p = (k, b, μ) ≥ 0 for
// every control interval i and candidate pair p (per interval: the virtual force can act where it
// helps and vanish elsewhere). Each iteration
//   1. rolls out the nonlinear dynamics x_{i+1} = f(x_i, u_i, θ_i) (ContactDynamics),
//   2. linearizes every interval (core/dynamics/linearization.h),
//   3. solves the convex subproblem in the deltas inside a box trust region with Ipopt:
//        min  Σ dt‖(u+δu)/u_lim‖² + w Σ dt·(θ+δθ) + λ_goal Σ(|goal error| − band)⁺ + λ_lim Σ slack
//        s.t. δx_0 = 0, δx_{i+1} = A_i δx_i + B_i δu_i + C_i δθ_i,  |u+δu| ≤ u_lim,  θ+δθ ≥ 0,
//             velocity / acceleration / joint-range limits and torque steps softened by L1 slacks,
//             |δu_j| ≤ r·u_lim,j, |δq| ≤ r·s_q, |δq̇| ≤ r·s_q̇, |δθ| ≤ r·scale (trust region),
//   4. accepts or rejects by ρ = actual / predicted decrease of the merit (the same penalized cost
//      evaluated on the nonlinear rollout), growing or shrinking r (CITO's ρ0/ρ1/ρ2 = 0/0.25/0.9,
//      ×3.2, ÷2; its trust region is one over states and controls too, but r0 = 100 N·m is
//      2.5–11× our limits: here r is a fraction of each limit, r0 = 0.08).
// The weight w on θ rises geometrically with every accepted step (the homotopy that starts relaxed,
// with large virtual forces, and drives them to zero).
//
// Two departures from open-loop shooting, both because the arms are open-loop unstable (a link held
// above the horizontal diverges; 1e-4 N·m grows ~1000× in a second) and MuJoCo contact is not smooth:
//  - candidate rollouts track the QP's predicted states with time-varying LQR gains (by default from
//    the free-space dynamics linearized along the iterate: free_space_tracking_gains; the cold seed's
//    first rollout tracks its interpolation with M(q)-scaled PD gains);
//    the realized torques replace the candidate's;
//  - after every accepted step, the iterate's states are tracked in plain MuJoCo (θ = 0) with the same
//    gains, and the realized torques are handed to the TrajectoryValidator, which replays them open
//    loop with every virtual force off. Only such a validated trajectory is ever called feasible.
//
// Threading: an ScvxOptimizer owns its ContactDynamics (hence its mjData) and QP solver; use one per
// thread. Results are deterministic: the same problem gives bit-identical trajectories.

#include <functional>
#include <limits>
#include <memory>

#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/static_torque.h"
#include "core/qp/convex_qp.h"
#include "core/dynamics/linearization.h"
#include "core/optimization/trajectory_optimizer.h"

namespace insat {

struct ScvxOptions {
  // Horizon: T = intervals, or chosen from the joint distance and the velocity limits.
  int intervals = 0;                      ///< 0: automatic
  double speed_fraction = 0.35;           ///< automatic: duration = max_j |Δq_j| / (fraction · q̇_lim,j)
  /// automatic: and at least long enough that the minimum-jerk seed peaks at this fraction of q̈_lim (0: off)
  double acceleration_fraction = 0.7;
  double min_duration = 0.4;              ///< [s] automatic horizon bounds (before the hold)
  double max_duration = 4.0;             ///< (SegmentTarget::hold_intervals are added to the horizon)
  int horizon_retries = 2;                ///< automatic horizon only: solve again this many times ...
  double horizon_growth = 2.0;            ///< ... with the horizon lengthened by this factor each time
  double torque_horizon_growth = 1.25;    ///< automatic: lengthen the first horizon by this factor until
                                          ///< the cold seed fits the torque limits (up to max_duration
  double torque_horizon_max_factor = 3.0; ///< and to this multiple of the velocity-based horizon)
  double seed_torque_fraction = 0.9;      ///< "fits": feed-forward ≤ this fraction of every limit (the rest
                                          ///< is for feedback); else the horizon with the smallest peak

  // SCvx (published CITO settings).
  int max_iterations = 50;
  /// The trust region r is a fraction of each joint's torque limit: |δu_j| ≤ r·u_lim,j (one unit for
  /// arms whose limits differ 4× between joints and 20× between arms). r0 = 0.08 is 3 N·m on the
  /// Gen3's 39 N·m joints: CITO's r0 = 100 N·m is 2.5–11× the limits, and on the measured edges every
  /// iteration above ~1.5 N·m was rejected (docs/BENCHMARKS.md, "SCvx that accepts its steps").
  double trust_region_initial = 0.08;
  double trust_region_min = 1e-5;
  /// Each joint's share of the trust region in proportion to the torque that reaches its acceleration
  /// limit, M_jj(q_0) q̈_lim,j / u_lim,j, normalized to 1 for the joint with the largest such share
  /// (and at most 1): |δu_j| ≤ r·s_j·u_lim,j. A light joint (the Gen3's wrist: 0.28 of its 9 N·m reach
  /// its 8 rad/s² at gen3_cabinets' start, the shoulder 11 of 39 N·m) then takes steps its acceleration
  /// limit allows, and does not collapse r for the joints that carry the load. Off: s_j = 1.
  bool acceleration_scaled_trust_region = false;
  double rho0 = 0.0, rho1 = 0.25, rho2 = 0.9;
  double trust_expand = 3.2, trust_shrink = 2.0;
  double convergence_tolerance = 1e-4;    ///< stop when the predicted decrease < tol · (1 + J)

  // Virtual contact homotopy.
  VirtualContactParameters initial_virtual{10.0, 1.0, 0.5};  ///< relaxed start (k [N], b [N·s/m], μ)
  VirtualContactParameters virtual_weight{1.0, 1.0, 10.0};   ///< relative weights of k, b, μ in the penalty
  double virtual_weight_initial = 1e-3;   ///< w at the first iteration
  double virtual_weight_growth = 1.6;     ///< w ← w·growth on every accepted step
  double virtual_weight_max = 1e2;
  VirtualContactParameters theta_trust_scale{40.0, 4.0, 2.0};  ///< trust region of θ per unit r
  /// |δq| ≤ r·this [rad per unit r]: the predicted states stay where the linearization holds (without
  /// it the QP predicted |δq| of 1–3 rad from one step, and the tracked candidate chased them with
  /// full-limit torques); 0: no state trust region.
  double state_trust_position = 0.4;
  double state_trust_velocity = 4.0;      ///< |δq̇| ≤ r·this [rad/s per unit r]
  /// The trust region of an interval far from every contact (every candidate pair beyond
  /// free_space_distance in the nominal rollout within free_space_trust_margin intervals of it) is this
  /// multiple of r, on its torques and its states, and all its limit rows are in the QP (limit_screen
  /// does not apply there): where no contact switches, the linearization holds much further than across
  /// MuJoCo's contacts, and the braced plans' free-space swings carry most of their effort (gravity held
  /// through a swing), which only steps larger than the contacts allow can lower. 1: one r.
  double free_space_trust_scale = 1.0;
  int free_space_trust_margin = 5;        ///< [intervals]
  double free_space_distance = 0.02;      ///< [m] "far": every candidate pair's MuJoCo distance beyond this
  /// ... and the trust region of the other intervals (near a contact) is this multiple of r: 0 keeps the
  /// contact phases as they are (their torques and states), so that the steps go to the free-space
  /// phases between them, and the candidates then track with a warm start's own law (Trajectory::
  /// feedback), which its robustness was judged with. 1: one r.
  double contact_trust_scale = 1.0;

  // Exact penalties (per unit of violation; limits are normalized by the limit itself).
  double goal_penalty = 300.0;            ///< per rad (and per rad/s at a goal velocity)
  /// The goal penalty counts the error beyond this fraction of the validator's goal tolerances: a
  /// trajectory that already meets the target spends its steps on effort, not on the last 0.01 rad.
  double goal_band = 0.5;
  /// The QP aims this fraction of the goal band inside it (its rows at (1 − back-off)·band), while the
  /// merit and the predicted decrease count the error beyond the band itself: a QP that spends the whole
  /// band on effort leaves every goal dimension at the band's edge, where the rollout's 1e-4 rad off
  /// the linear model costs goal_penalty per dimension and rejects a step that lowered the effort
  /// (docs/BENCHMARKS.md, "Twenty-ninth session"). 0: the QP's band is the merit's.
  double goal_band_backoff = 0.0;
  /// The same for the velocity and acceleration rows: the QP's at (1 − back-off) of the motion headroom,
  /// the merit's at the headroom. Effort pulls a plan onto its acceleration rows, where the rollout's
  /// 0.951 of a 0.950 bound rejected the step (docs/BENCHMARKS.md, "Twenty-ninth session"). 0: none.
  double limit_backoff = 0.0;
  /// Where the trust region is widened (free_space_trust_scale), the q̈ of every control interval is a
  /// hard row of the QP too, at most the larger of the backed-off headroom and the nominal's own: the
  /// windowed rows alone (Eq. 8c as the validator checks it, the mean over acceleration_window) let a
  /// large step put its accelerations in spikes one window apart (gen3_shelf_to_table's swing: 5.1× the
  /// limit per interval, 0.95 as the 0.1 s mean; docs/BENCHMARKS.md, "Twenty-ninth session"). Off: none.
  bool free_space_interval_acceleration = false;
  double limit_penalty = 300.0;
  /// Velocity/acceleration rows enter the QP only where the nominal is ≥ this fraction of the limit
  /// (joint-range rows within the outer (1 − fraction)/2 of the range); the merit counts all.
  double limit_screen = 0.5;

  // Candidate rollouts track the QP's predicted states with time-varying LQR gains (Q = diag of
  // 1/scale², R = diag of 1/u_lim²): see scvx_optimizer.cc on open-loop instability.
  /// These gains are also the plan's feedback law (Trajectory::feedback; the planner's "lqr-along-plan"
  /// law uses the same scales): 0.05 rad made the candidates' steps follow the QP better and validated 8
  /// of the 14 first Gen3 edges' seeds, not 5, but the planar_ledge plans it made failed their perturbed
  /// replays (docs/BENCHMARKS.md, "SCvx that accepts its steps"), so the law stays stiff.
  double tracking_position_scale = 0.01;  ///< [rad]
  double tracking_velocity_scale = 0.1;   ///< [rad/s]
  /// SCvx candidates (and their validation) track with gains from the free-space linearization (contact
  /// disabled) instead of the contact one, whose finite differences across MuJoCo's contacts give gains
  /// that destabilize braced rollouts (see scvx_optimizer.cc). Costs a second linearization per step.
  bool free_space_tracking_gains = true;
  double seed_tracking_frequency = 10.0;  ///< [rad/s] PD bandwidth of the cold seed's rollout
  /// Cold seed that did not validate: rounds of re-tracking its reference with time-varying LQR gains
  /// (tracking_*_scale) on the free-space dynamics linearized along the previous rollout (0: the PD
  /// rollout alone).
  int seed_lqr_rounds = 1;
  /// ... with the free-space linearization's cheap form (LinearizationOptions::composed_substep: one
  /// substep's Jacobian composed over the interval, a seventh of the rollouts): these gains only track
  /// the seed's reference. The SCvx iterates' gains and every plan's "lqr-along-plan" law keep the
  /// whole interval differenced.
  bool seed_gains_composed = true;
  /// Cold seed: where the free-space inverse-dynamics torque exceeds this fraction of a limit, the
  /// feed-forward is the bracing one (core/dynamics/static_torque.h: BraceRequiredTorque) at q_ref.
  double seed_bracing_fraction = 1.0;
  /// ... with friction cones narrowed by this factor: a seed at the edge of its cones slides.
  double seed_friction_scale = 0.5;
  /// ... and a cost on contact force (BracingOptions::force_weight), so that the surfaces carry only
  /// what the torques cannot: forces pressed harder than needed lock a sliding or pivoting motion.
  double seed_force_weight = 5e-9;
  /// ... and where the reference slides a contact point, kinetic friction against the slip instead of
  /// a cone (BraceRequiredTorque with q̇_ref): the feed-forward pays for the friction it meets.
  bool seed_kinetic_friction = true;
  /// ... regularized: kinetic by the fraction s/√(s² + s₀²) at slip speed s, so that a seed starting
  /// from rest goes over from sticking to sliding continuously (BracingOptions::slip_regularization s₀
  /// [m/s]; 0, the default: Coulomb's switch). The planner's under a torque-step bound: 3 mm/s
  /// (InsatOptions::Resolved): the switch steps a seed from rest by up to 0.6 of a limit in one
  /// interval, which the slew-limited tracking cannot follow (3 of gen3_shelf_to_table's 14 first edges
  /// validate under the bound with the switch, 9 regularized; docs/BENCHMARKS.md, "Twenty-seventh session").
  double seed_slip_regularization = BracingOptions{}.slip_regularization;
  /// [s] the cold seed's feed-forward averaged over this long (a centred moving average; 0: none). The
  /// bracing QP's per-interval solutions jump between the contacts that can carry the load; under a
  /// torque-step bound the slew-limited tracking cannot follow the jumps and lags (with Coulomb's
  /// switch in the seed every first edge of gen3_shelf_to_table failed so; 4 of 14 validated with
  /// 0.1 s; the largest jump was the switch itself: seed_slip_regularization). The planner's is
  /// InsatOptions::seed_smoothing.
  double seed_smoothing = 0.0;

  /// SCvx's own rollouts and linearizations (not the validation, which is plain MuJoCo) on a model whose
  /// contacts are soft at first touch: every geom's and pair's solimp d0 (MuJoCo's impedance at zero
  /// penetration, 0.9 by default) set to this, rising to its dmax over its width. MuJoCo's box–box contact
  /// sets change from interval to interval (a payload resting on a shelf: 2, 3, 4 points), and a point
  /// that appears carries force at once; SCvx's linear model breaks there at any step size
  /// (docs/BENCHMARKS.md, "Twenty-third session"). 0: off (the scenario's contacts).
  double contact_smoothing = 0.0;
  /// The smoothing is a homotopy: each accepted step keeps this fraction of what is left of it (d0 moves
  /// back towards the scenario's), and below 5 % the scenario's own contacts are used.
  double contact_smoothing_restore = 0.5;
  /// A step the ratio test rejects is still judged as a plan when its effort is below the best validated
  /// one's: its merit may have risen on the goal band or the motion headroom's penalty (half the goal
  /// tolerance, 0.95 of a limit) while the validator, which checks the tolerance and the limits, accepts
  /// it. The iterate SCvx continues from is unchanged (the step stays rejected); a candidate kept before
  /// any iterate validated counts as the feasible plan found, so a cold start may then stop at
  /// stationarity instead of tightening the homotopy (a warm start that validates has one already).
  /// Off: only accepted iterates are judged.
  bool judge_rejected_steps = false;

  /// Solver of the convex subproblems. Ipopt (MUMPS) serializes on a process-wide lock; the
  /// interior-point solver of core/qp/interior_point_qp_solver.h is thread-safe (a QP it fails on is
  /// solved again by Ipopt, counted in OptimizerStats::qp_fallbacks).
  enum class QpBackend { kIpopt, kInteriorPoint };
  QpBackend qp_backend = QpBackend::kIpopt;

  bool stop_at_first_feasible = false;    ///< return the first validated iterate (planner speed)
  LinearizationOptions linearization;
  /// SCvx's linearization smoothed at the step's scale (LinearizationOptions::bundle_samples, randomized
  /// smoothing): σ = this fraction of the trust region, per coordinate r·u_lim,j on the torques and
  /// r·state_trust_position / r·state_trust_velocity on the states, with linearization.bundle_samples
  /// antithetic pairs an interval (0 there: one per state and torque), seeded by the interval and the
  /// step. 0: finite differences (the default).
  double linearization_smoothing = 0.0;
  /// A rejected step pins the place where it went wrong: the first state at which its rollout leaves the
  /// QP's predicted states by more than `pin_departure` [rad] or at which its goal and limit penalties
  /// rise by a tenth of their whole rise (a limit crossed, the goal band left). That state and the
  /// `pin_window` intervals before it get their trust region (states and torques) scaled by `pin_shrink`
  /// (again at each rejection there), and r itself is kept. SCvx's steps on the plans are bounded by
  /// whichever contact transition lies nearest its margin (docs/BENCHMARKS.md, "Twenty-fourth
  /// session"), and a global r shrinks every interval's step for one place's sake. A place pinned below
  /// `pin_floor`, or a rejection with no such place, shrinks r as before. 0 intervals: off (the default;
  /// the planner's second pass on the plan sets it, InsatOptions::plan_pinned_iterations).
  /// From a validated iterate on (a warm start that is a plan), a step the ratio test accepts is taken
  /// only if its candidate is kept — validated, lower in effort, and passed by the iterate test (the
  /// planner's perturbed replays) — so that SCvx descends from plan to plan. A step refused so pins the
  /// place where its candidate broke (ValidationReport::failed_interval) as a rejected step does, or
  /// shrinks r without pin_window. The goal band is widened to the warm start's own goal errors where
  /// they exceed it: the plan meets the validator's tolerance, and its merit would otherwise be mostly a
  /// goal penalty the steps spend themselves on (gen3_cabinets' plan: 12.4 of 14.7). Off: SCvx continues
  /// from accepted steps whatever they validate to.
  bool feasible_path = false;
  int pin_window = 0;
  double pin_departure = 0.01;
  double pin_shrink = 0.25;
  double pin_floor = 1e-3;
  ValidationOptions validation;
  void Validate() const;
};

class ScvxOptimizer final : public TrajectoryOptimizer {
 public:
  ScvxOptimizer(std::shared_ptr<const Scenario> scenario, std::shared_ptr<const mjModel> model,
                const ScvxOptions& options = {}, const ContactDynamicsOptions& dynamics_options = {});
  explicit ScvxOptimizer(std::shared_ptr<const Scenario> scenario, const ScvxOptions& options = {},
                         const ContactDynamicsOptions& dynamics_options = {});
  ~ScvxOptimizer() override;

  const Scenario& scenario() const override { return dynamics_.scenario(); }
  ContactDynamics& dynamics() { return dynamics_; }
  const ScvxOptions& options() const { return options_; }
  void set_options(const ScvxOptions& options);
  /// A further test of a validated iterate before it may be kept (the planner's perturbed replays of
  /// its plan, OptimizeWholePlan): it may replace the report (feasible false: not kept, with the
  /// reason). Run only on an iterate that would be kept, the lowest in effort so far. Empty: none.
  using IterateTest = std::function<void(ValidationReport&)>;
  void set_iterate_test(IterateTest test) { iterate_test_ = std::move(test); }

  /// Number of intervals the automatic horizon gives for a segment (excluding the hold).
  int HorizonIntervals(const Eigen::VectorXd& q_from, const Eigen::VectorXd& q_to) const;

  /// The cold seed (no contact schedule, no template): a minimum-jerk joint-space interpolation to the
  /// target, its inverse-dynamics torques (feed-forward, clamped to the limits; braced on the surfaces
  /// within reach where free space would need more than seed_bracing_fraction of a limit), and
  /// PD gains M(q)·(ω², 2ω) (ω = seed_tracking_frequency, critically damped)
  /// with which the first rollout tracks it; open-loop, the interpolation would diverge.
  struct Seed {
    std::vector<Eigen::VectorXd> u;      ///< T feed-forward torques
    std::vector<Eigen::VectorXd> x_ref;  ///< T+1 reference states
    std::vector<Eigen::MatrixXd> gains;  ///< T gains K_i (u_i += K_i (x_i − x_ref,i))
    double peak_torque_ratio = 0.0;      ///< max |u_ff|/u_lim before clamping (> 1: too fast)
  };
  /// `abandon_at`: stop at the first knot whose peak_torque_ratio reaches it (the seed is then
  /// incomplete, its u cut after that knot): a horizon candidate that cannot beat the best one so far.
  Seed ColdSeed(const State& from, const SegmentTarget& to, int intervals,
                double abandon_at = std::numeric_limits<double>::infinity());

 private:
  OptimizationResult DoOptimize(const State& from, const WarmStart* seed, const SegmentTarget& to,
                                const StopCondition& stop) override;
  OptimizationResult SolveWithHorizon(const State& from, const WarmStart* seed, const SegmentTarget& to,
                                      const StopCondition& stop, int move_intervals, Seed* precomputed = nullptr);
  class Solve;  // one SolveWithHorizon call: its state and named parts (scvx_optimizer.cc)
  ContactDynamics dynamics_;
  std::unique_ptr<ContactDynamics> free_dynamics_;  ///< the same model with contact disabled (seed LQR gains)
  std::unique_ptr<ContactDynamics> smooth_dynamics_;  ///< ScvxOptions::contact_smoothing's model, when on
  double smooth_level_ = 0.0;                          ///< ... at this level of the homotopy
  /// The dynamics of SCvx's rollouts and linearizations at `level` of the contact smoothing (1: every
  /// solimp d0 at contact_smoothing, 0: the scenario's own model, dynamics_).
  ContactDynamics& OptimizationDynamics(double level);
  ScvxOptions options_;
  IterateTest iterate_test_;
  std::unique_ptr<ConvexQpSolver> qp_solver_;
  std::unique_ptr<ConvexQpSolver> fallback_qp_solver_;  // Ipopt, created on the first interior-point failure
  MjDataPtr scratch_;
};

/// ScvxOptions::acceleration_scaled_trust_region's shares at configuration q: s_j ∝ M_jj(q) q̈_lim,j / u_lim,j
/// (the torque that reaches joint j's acceleration limit, in units of its torque limit), the largest 1.
Eigen::VectorXd AccelerationTrustScale(const mjModel& model, const Eigen::VectorXd& q, const JointLimits& limits);

}  // namespace insat
