#pragma once
// Static torque feasibility of a configuration (paper Sec. V-A: "every newly generated node is
// checked to not violate joint angle limits and joint torque limits by calculating the gravity
// compensation"). G(q) includes the payload, whatever mass the scenario's model gives it.

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "core/qp/convex_qp.h"
#include "core/dynamics/scenario.h"

namespace insat {

/// Gravity torque G(q) [N·m], size N: the joint torques that hold q at rest in free space
/// (Eq. 2 with q̇ = q̈ = 0 and no contact). Uses `data` as scratch.
Eigen::VectorXd GravityTorque(const mjModel& model, mjData& data, const Eigen::VectorXd& q);

/// Free-space inverse dynamics M(q) q̈ + C(q, q̇) q̇ + G(q) [N·m] (Eq. 2 with no contact), by RNE.
/// Leaves `data` at (q, q̇) with the joint-space inertia M(q) in data.qM (mj_fullM reads it).
Eigen::VectorXd InverseDynamics(const mjModel& model, mjData& data, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                const Eigen::VectorXd& qdd);

/// mj_inverse: the generalized force [N·m] that gives q̈ at (q, q̇) with the model's own contacts and
/// constraints, those it enables (a copy with them disabled: free space), passive forces included.
/// Uses `data` as scratch.
Eigen::VectorXd MujocoInverseDynamics(const mjModel& model, mjData& data, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                      const Eigen::VectorXd& qdd);

struct StaticTorqueCheck {
  Eigen::VectorXd gravity;  ///< G(q) [N·m]
  Eigen::VectorXd margin;   ///< τ_lim − |G(q)| per joint [N·m]; negative where the limit is exceeded
  bool feasible = false;    ///< every margin ≥ 0
  int worst_joint = -1;     ///< joint with the largest |G_j| / τ_lim_j
  double worst_ratio = 0.0; ///< that ratio (> 1: infeasible)
};

/// Free-space static torque check at q against the scenario's torque limits.
StaticTorqueCheck CheckStaticTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q);

/// Options of the bracing check.
struct BracingOptions {
  double touch_distance = 0.002;  ///< robot–surface contacts with dist ≤ this [m] may carry load
  int pyramid_edges = 4;          ///< edges of the linearized friction cone (inscribed), 4 or more, even
  double violation_weight = 1e4;  ///< cost per N·m of torque beyond a limit (the check's exact penalty)
  double friction_scale = 1.0;    ///< cone half-width μ·scale: < 1 keeps a margin from slipping
  double force_weight = 5e-9;     ///< w_f [1/N²] on the squared edge forces (default: a 1e-8 regularizing Hessian): larger lets the contacts carry
                                  ///< only what the torques cannot (a feed-forward for motion, not a check)
  /// [m/s] s₀ of the regularized Coulomb friction BraceRequiredTorque gives a sliding contact (with a
  /// joint velocity): at slip speed s its friction is kinetic by the fraction φ = s/√(s² + s₀²) and
  /// static (a cone) by the rest, so the force goes over from sticking to sliding continuously as a
  /// motion starts from rest (MuJoCo's friction is regularized too: a contact creeps under a force
  /// below μ·f_n). 0 (the default): Coulomb's switch, kinetic above kStickingSpeed. Under the switch
  /// a braced feed-forward starting from rest steps by up to 0.6 of a limit in one control interval
  /// where its contact points pass 1 mm/s; the planner regularizes its seeds under a torque-step
  /// bound (InsatOptions::Resolved; docs/BENCHMARKS.md, "Twenty-seventh session").
  double slip_regularization = 0.0;
};

/// [m/s] Under Coulomb's switch (BracingOptions::slip_regularization 0) a contact point slower than
/// this sticks.
inline constexpr double kStickingSpeed = 1e-3;

/// The bracing (contact-supported) static torque check of paper Sec. V-A: the minimum-effort joint
/// torques u = G(q) − J_cᵀ f with contact forces f inside the (linearized) friction cones of the
/// robot's contacts with the contact surfaces at q, and whether |u| ≤ τ_lim is achievable.
struct BracingTorqueCheck {
  StaticTorqueCheck free_space;    ///< G(q) alone, as CheckStaticTorque
  Eigen::VectorXd torque;          ///< the best u [N·m] (= G(q) without contacts)
  Eigen::VectorXd margin;          ///< τ_lim − |u| [N·m]
  bool feasible = false;           ///< |u| ≤ τ_lim with admissible contact forces
  int contacts = 0;                ///< robot–surface contacts that could carry load
  double normal_force = 0.0;       ///< Σ normal force of the best f [N]
  double worst_ratio = 0.0;        ///< max |u_j| / τ_lim,j
  std::string message;             ///< solver trouble, if any
};

/// Solves the bracing check with `solver` (an InteriorPointQpSolver if null). Uses `data` as scratch.
BracingTorqueCheck CheckBracingTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q,
                                      const BracingOptions& options = {}, ConvexQpSolver* solver = nullptr);

/// The same QP for any required generalized force τ_req at q (Eq. 2 solved for u with Ω = J_cᵀ f):
/// u = τ_req − J_cᵀ f, minimum effort, f in the friction cones. With τ_req = G(q) this is the
/// bracing check; with inverse-dynamics torques M q̈ + C q̇ + G it is a contact-aware feed-forward.
/// `free_space` is left empty. With a joint velocity `qd` (a reference's), a contact whose point
/// slides tangentially at speed s > 0 gets the regularized Coulomb friction of
/// BracingOptions::slip_regularization: a cone of half-width μ·(1 − φ) around the direction
/// n − μ·φ·v̂_t (φ of full μ opposing the slip), so that the feed-forward pays for the friction a
/// sliding motion meets instead of counting on friction that helps it, and does so continuously in s.
BracingTorqueCheck BraceRequiredTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q,
                                       const Eigen::VectorXd& required, const BracingOptions& options = {},
                                       ConvexQpSolver* solver = nullptr, const Eigen::VectorXd* qd = nullptr);

/// The kinetic fraction φ = s/√(s² + s₀²) of the regularized Coulomb friction at slip speed s
/// (BracingOptions::slip_regularization s₀; s₀ = 0: Coulomb's switch, 1 above kStickingSpeed, else 0).
double KineticFrictionFraction(double slip_speed, double slip_regularization);

}  // namespace insat
