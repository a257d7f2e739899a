#pragma once
// Linearization of one control interval x' = f(x, u, θ) (ContactDynamics::Step) by finite
// differences of the full interval rollout (n substeps with the virtual contact forces), the
// multi-step analogue of mjd_transitionFD. Every perturbed rollout restarts from the nominal
// DynamicsMemory, so the differences see only the perturbation.
//
//   δx' ≈ A δx + B δu + C δθ       (SCvx's convexification, paper Sec. V-B)
//
// At a saturated torque (u at its ctrlrange bound, where MuJoCo clamps) the control column is a
// one-sided difference pointing into the range.
//
// Columns of C for pairs that MuJoCo did not report within the detection range during the
// nominal interval are exactly zero (their virtual force is cut off) and are not computed.

#include <span>
#include <vector>

#include <Eigen/Core>

#include "core/dynamics/contact_dynamics.h"

namespace insat {

struct LinearizationOptions {
  double epsilon = 1e-6;   ///< perturbation (relative to max(1, |value|) for θ)
  bool centered = false;   ///< central differences (2× the rollouts, O(ε²) error)
  /// LinearizeAlong only: one MuJoCo substep differenced at the interval's middle and composed over
  /// the interval's S substeps, instead of the whole interval differenced (a seventh of the rollouts
  /// for the Gen3; within 1 % on a freely falling arm). For the cold seed's TV-LQR round only: a
  /// plan's law from it is fragile where the whole-interval one is robust (docs/BENCHMARKS.md,
  /// "Nineteenth session").
  bool composed_substep = false;
  /// Randomized smoothing ("bundled" Jacobians, Suh, Pang & Tedrake 2022): [A B] fitted by least
  /// squares to this many antithetic pairs of rollouts at (x ± δx, u ± δu), δ ~ N(0, diag(bundle_scale²)),
  /// instead of finite differences of size `epsilon`: the Jacobian of the interval averaged over
  /// perturbations of that size, not at one side of a kink of MuJoCo's contact dynamics (the
  /// one-interval defects of SCvx's steps, docs/BENCHMARKS.md "Twenty-fourth session"). 0: finite
  /// differences (the default). C stays a finite difference. 2·bundle_samples + 1 rollouts; with
  /// fewer pairs than 2N + N the fit is under-determined, so LinearizeInterval requires at least that.
  int bundle_samples = 0;
  /// σ of each perturbation: 2N state entries then N torques (required with bundle_samples > 0).
  Eigen::VectorXd bundle_scale;
  /// Seed of the perturbations (the same seed, the same Jacobians: a plan never depends on threads).
  unsigned long long bundle_seed = 0;
};

struct IntervalJacobians {
  Eigen::MatrixXd A;       ///< ∂x'/∂x: 2N × 2N
  Eigen::MatrixXd B;       ///< ∂x'/∂u: 2N × N
  Eigen::MatrixXd C;       ///< ∂x'/∂θ: 2N × 3P, columns (k_p, b_p, μ_p) for p = 0..P−1
  Eigen::VectorXd x_next;  ///< f(x, u, θ) at the nominal point
  int rollouts = 0;        ///< interval rollouts spent (cost measure)
};

/// Linearizes one interval at (x, u, θ, memory). `memory` is not modified. `nominal_report`
/// (optional) receives the nominal interval's report.
void LinearizeInterval(ContactDynamics& dynamics, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                       std::span<const VirtualContactParameters> theta, const DynamicsMemory& memory,
                       const LinearizationOptions& options, IntervalJacobians& out,
                       IntervalReport* nominal_report = nullptr);

/// Linearizes every interval i of a trajectory (states x_0..x_T, torques u_0..u_{T−1}) with the
/// virtual forces off, each from `dynamics`' initial memory (meant for the free-space dynamics,
/// which carry no contact memory). `out` gets T Jacobians; returns the interval rollouts spent.
/// With options.composed_substep: from one MuJoCo step's Jacobians (A_s, B_s) at the interval's
/// middle (S/2 substeps from x_i with u_i), by LinearizeInterval on a one-substep copy, composed over
/// the interval's S substeps of constant torque, A = A_s^S and B = Σ_{k<S} A_s^k B_s: the interval's
/// Jacobian to second order in its state's change, at (S/2 + 3N + 1)/S of the whole interval's
/// rollouts. Then C has no columns, x_next is not computed, `rollouts` counts substeps, and the
/// return value is the substep rollouts / S, rounded up.
int LinearizeAlong(ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x, const std::vector<Eigen::VectorXd>& u,
                   const LinearizationOptions& options, std::vector<IntervalJacobians>& out);

/// Time-varying LQR tracking gains K_i (u_i = u_ref,i + K_i (x_i − x_ref,i)) on the linearization
/// J_0..J_{T−1}: the backward Riccati recursion with Q = diag(1/position_scale², 1/velocity_scale²)
/// on the state error, R = diag(1/u_lim²) on the torque, and Q as the terminal cost.
std::vector<Eigen::MatrixXd> TrackingGains(const std::vector<IntervalJacobians>& J, double position_scale,
                                           double velocity_scale, const Eigen::VectorXd& torque_limit);

/// The torque that alone gives each joint j its acceleration limit at rest in q: M_jj(q)·q̈_lim,j [N·m]
/// (the one place this is computed: AccelerationTorqueUnits, SCvx's AccelerationTrustScale).
Eigen::VectorXd AccelerationLimitTorques(const mjModel& model, const Eigen::VectorXd& q, const JointLimits& limits);

/// AccelerationLimitTorques times `scale` (> 0), capped at u_lim,j. As TrackingGains' torque_limit, the torque units of a law that
/// corrects a state error within the acceleration limits: with u_lim a light joint's correction is
/// nearly deadbeat (joint_7 of the Gen3 reaches 8 rad/s² with 0.3 N·m of its 9), which a perturbed
/// replay sees as an acceleration and a deceleration past the limit on consecutive intervals.
Eigen::VectorXd AccelerationTorqueUnits(const Scenario& scenario, const Eigen::VectorXd& q, double scale);

/// A tracking law with memory of its last torque: u_i = u_ref,i + K_x,i (x_i − x_ref,i) + K_u,i (u_{i−1} −
/// u_ref,i−1), where u_{i−1} is the torque applied in the interval before (δu_{−1} = 0). The LQR of
/// TrackingGains on the state [δx; δu_{i−1}] whose cost also charges the torque step,
///   δxᵀQδx + δuᵀRδu + (δu_i − δu_{i−1})ᵀ S (δu_i − δu_{i−1}),   S = step_weight · R,
/// so that a correction is spread over several intervals instead of one (a light joint's TV-LQR
/// response is nearly deadbeat: an acceleration and a deceleration on consecutive intervals).
/// step_weight 0 gives TrackingGains' K_x and K_u = 0.
struct MemoryTrackingGains {
  std::vector<Eigen::MatrixXd> state;     ///< K_x,i: N × 2N
  std::vector<Eigen::MatrixXd> previous;  ///< K_u,i: N × N
};
MemoryTrackingGains TrackingGainsWithMemory(const std::vector<IntervalJacobians>& J, double position_scale, double velocity_scale,
                                            const Eigen::VectorXd& torque_limit, double step_weight);

/// TrackingGains along a trajectory (states x_0..x_T, torques u_0..u_{T−1}) of `dynamics` linearized
/// by LinearizeAlong — normally the free-space dynamics (MakeFreeSpaceDynamics): gains from finite
/// differences across MuJoCo's contacts destabilize braced motions (docs/ARCHITECTURE.md, "Cold
/// seed"). The feedback law of a plan (Trajectory::feedback). `rollouts`: interval rollouts spent.
std::vector<Eigen::MatrixXd> TrackingGainsAlong(ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x,
                                                const std::vector<Eigen::VectorXd>& u, const LinearizationOptions& options,
                                                double position_scale, double velocity_scale, int* rollouts = nullptr);

}  // namespace insat
