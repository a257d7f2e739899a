#pragma once
// Inverse-dynamics trajectory optimization of a plan on MuJoCo's timestep grid (issue 18's departure,
// after MuJoCo MPC's direct optimizer and Drake's IDTO; the paper's O stays SCvx). The joint positions
// at every MuJoCo step are the decision variables, with one torque per control interval (the plan's
// zero-order hold):
//   min  Σ_k dt ‖ū_k / u_lim‖²  +  w Σ_s h ‖(ID(q_s, v_s, a_s) − ū_k(s)) / u_lim‖²   (Eq. 8's effort; Eq. 8b as a penalty)
//   v_s = (q_s − q_{s−1}) / h,  a_s = (v_{s+1} − v_s) / h     (MuJoCo's Euler step exactly, h its timestep)
//   ID = mj_inverse with the scenario's own soft contacts: the contact forces follow from the motion,
//        so bracing is lower inverse-dynamics torque; no virtual forces, no rollout (shooting's
//        open-loop instability and its jumps where MuJoCo's contact set changes do not propagate).
//   s.t. |ū_k| ≤ torque_fraction·u_lim (box), the joint range and |q_s − q_s⁰| ≤ tube (the plan it
//        starts from), |v_s| ≤ velocity_fraction·q̇_lim at every step, the mean q̈ over
//        acceleration_window control intervals ≤ acceleration_fraction·q̈_lim (linear rows),
//        q_0 = x^S, and the plan's last hold intervals fixed where the plan settles (Eq. 8c's limits).
// The second term is the dynamics as a weighted penalty, so the problem is a nonlinear least squares
// and Gauss–Newton is its Hessian. Gradients: ∂ID/∂(q, v, a) by forward differences of mj_inverse.
// Why the fine grid: on the control grid (20 ms) mj_inverse misses a plan's own torques by up to 75×
// a limit (MuJoCo's contacts are stiff in the normal acceleration); on the timestep grid it reproduces
// them to 0.05 % of a limit on average (insat-scvx-probe --inverse-dynamics-check; docs/BENCHMARKS.md).
// Why it is not in the planner: MuJoCo's contact force jumps where a contact appears, so the objective is
// discontinuous (at 1e-11 rad); smoothed (contact_smoothing), its forces at shallow penetration are not
// the scenario's, where these plans rest (docs/BENCHMARKS.md, "Twenty-sixth session").
// The optimized trajectory is a reference, not a plan: the caller gives it a law and validates it.
//
// Diagnostics: INSAT_IPOPT_PRINT (Ipopt's print level), INSAT_ID_GRADIENT_CHECK (the gradient against
// centred differences of the objective along one direction, at steps 1e-2 … 1e-8, before solving),
// INSAT_ID_TRACE (how far the knots moved).
//
// Threading: an InverseDynamicsOptimizer owns its mjData; use one per thread. Its Ipopt solves hold
// the process's one Ipopt lock (core/qp/ipopt_lock.h).

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"
#include "core/optimization/stop_condition.h"
#include "core/optimization/trajectory.h"

namespace insat {

/// ID(q, v, a) [N·m], whichever model computes it.
using InverseDynamicsFunction = std::function<Eigen::VectorXd(const Eigen::VectorXd&, const Eigen::VectorXd&, const Eigen::VectorXd&)>;

/// The transcription's stencil: for u_k = ID(q_k, v_k, a_k) with v_k = (q_k − q_{k−1})/Δ and
/// a_k = (v_{k+1} − v_k)/Δ (at k = 0, v_0 is given: `first`), D[d] = ∂u_k/∂q_{k−1+d}, d = 0, 1, 2, from
/// forward differences of `id` in q, v and a (step `epsilon`, 3N evaluations around u0 = ID(q, v, a)).
/// One place for DirectCollocation's (Δ = the control interval) and InverseDynamicsOptimizer's (Δ = MuJoCo's step).
void InverseDynamicsStencil(const InverseDynamicsFunction& id, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                            const Eigen::VectorXd& a, const Eigen::VectorXd& u0, double epsilon, double delta, bool first,
                            std::vector<Eigen::MatrixXd>& D);

struct InverseDynamicsOptions {
  double consistency_weight = 1e3;  ///< w: the dynamics' penalty weight (per unit of (ID − ū)/u_lim squared, per second)
  double tube = 0.02;               ///< |q_s − q_s⁰| ≤ tube [rad]
  double torque_fraction = 0.95;    ///< of u_lim: the rest is left to the feedback law
  double velocity_fraction = 0.95;
  double acceleration_fraction = 0.95;
  int acceleration_window = 5;      ///< control intervals the mean q̈ is bounded over (1: per interval)
  int max_iterations = 100;         ///< Ipopt iterations
  double max_seconds = 600.0;       ///< Ipopt's max_cpu_time
  double finite_difference_step = 1e-6;
  int print_level = 0;              ///< Ipopt print level (INSAT_IPOPT_PRINT overrides)
  /// solimp d0 of every geom and pair in the inverse dynamics' model (0: the scenario's own). MuJoCo's
  /// contact force jumps where a contact appears (its impedance at zero penetration, d0 = 0.9 by
  /// default), which makes the objective discontinuous at 1e-11 rad; a small d0 lets a new contact
  /// start at zero force.
  double contact_smoothing = 0.0;
  /// Steps where the (smoothed) inverse dynamics misses the plan's own torques by more than this
  /// fraction of a limit at the start — where the smoothing changes the contact forces: at onsets and
  /// in shallow contact, about 40 % of the Gen3 plans' steps at 0.05 — are frozen with freeze_window
  /// steps on each side: their positions and their intervals' torques stay the plan's (which the
  /// scenario's contacts validated), their dynamics terms are dropped. 0: none frozen.
  double freeze_mismatch = 0.0;
  int freeze_window = 10;
  void Validate() const;
};

struct InverseDynamicsResult {
  std::string ipopt_status;            ///< Ipopt's return status in words
  int iterations = 0;
  double seconds = 0.0;
  std::vector<Eigen::VectorXd> q;      ///< N + 1 positions on the timestep grid (N = T·substeps)
  Trajectory reference;                ///< the control grid: x_k = (q_{kS}, v_{kS}), u_k = ū_k, the input plan's law
  double effort_before = 0.0, effort_after = 0.0;            ///< Σ dt ‖ū/u_lim‖²
  double consistency_before = 0.0, consistency_after = 0.0;  ///< max_s |ID_s − ū_k(s)|/u_lim over the steps not frozen
  int frozen_steps = 0;                                      ///< InverseDynamicsOptions::freeze_mismatch's
};

class InverseDynamicsOptimizer {
 public:
  explicit InverseDynamicsOptimizer(std::shared_ptr<const Scenario> scenario);
  ~InverseDynamicsOptimizer();
  InverseDynamicsOptimizer(const InverseDynamicsOptimizer&) = delete;
  InverseDynamicsOptimizer& operator=(const InverseDynamicsOptimizer&) = delete;

  /// Optimizes `plan` (from the scenario's start; its torques replayed open loop in plain MuJoCo give
  /// the initial positions), its last `hold` intervals (≥ 1) fixed: their positions and torques are the plan's.
  InverseDynamicsResult Optimize(const Trajectory& plan, int hold, const InverseDynamicsOptions& options,
                                 const StopCondition& stop = {});
  /// The same from given positions on the timestep grid (N + 1; a previous result's q) and the
  /// plan's torques: a second pass, e.g. in the scenario's own contacts after a smoothed one.
  InverseDynamicsResult Optimize(const Trajectory& plan, const std::vector<Eigen::VectorXd>& positions, int hold,
                                 const InverseDynamicsOptions& options, const StopCondition& stop = {});

  /// ID(q, v, a) [N·m] with the scenario's soft contacts (mj_inverse), smoothed as the last Optimize's options say.
  Eigen::VectorXd InverseDynamics(const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& a);
  /// The plan's torques replayed open loop from the start: N + 1 positions on the timestep grid (and,
  /// if asked, MuJoCo's velocities there).
  std::vector<Eigen::VectorXd> ReplayPositions(const Trajectory& plan, std::vector<Eigen::VectorXd>* velocities = nullptr) const;
  int substeps(const Trajectory& plan) const;
  const Scenario& scenario() const { return *scenario_; }

 private:
  /// The inverse dynamics' model: the scenario's, its contacts smoothed (InverseDynamicsOptions::contact_smoothing).
  void SmoothContacts(double d0);
  std::shared_ptr<const Scenario> scenario_;
  MjModelPtr model_;
  MjDataPtr data_;
};

}  // namespace insat
