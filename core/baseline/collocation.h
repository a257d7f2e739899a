#pragma once
// Direct collocation for the baseline (paper Sec. VI: "bi-directional RRT + direct collocation"):
// minimum-effort joint trajectories in free space (no contact of any kind), solved with Ipopt.
//
// Transcription. Knots q_0 … q_K one control interval dt apart. The discretization is MuJoCo's
// semi-implicit Euler (the scenarios' integrator):
//   v_0 = q̇_start,  v_k = (q_k − q_{k−1}) / dt (k ≥ 1),   a_k = (v_{k+1} − v_k) / dt,
//   u_k = ID(q_k, v_k, a_k)   (mj_inverse on a model copy with contacts and constraints disabled:
//                              M(q) q̈ + C(q, q̇) q̇ + G(q) − passive forces; the payload included)
// q_0 = q_start is fixed; q_{K−1} = q_K = q_goal are fixed (the goal is reached at rest). The
// decision variables are q_1 … q_{K−2} (box-bounded by the joint range and by a tube around the
// initial guess, which keeps the optimum near the collision-free RRT path it was seeded with).
//   min  Σ_k dt ‖u_k / u_lim‖²                               (minimum effort, Eq. 8's effort term)
//   s.t. |u_k| ≤ torque_scale · torque_fraction · u_lim       (nonlinear rows, scaled by u_lim)
//        |v_k| ≤ velocity_fraction · q̇_lim,  |a_k| ≤ acceleration_fraction · q̈_lim   (linear rows)
// Gradients: ∂u_k/∂(q, v, a) by forward differences of mj_inverse (3N + 1 evaluations per knot),
// chained through the finite-difference stencils. Hessian: Gauss–Newton of the effort (or L-BFGS).
//
// Threading: a DirectCollocation owns its model copy and mjData; use one per thread. Its Ipopt
// solves hold the process's one Ipopt lock (core/qp/ipopt_lock.h: MUMPS is not thread-safe), the
// same as IpoptQpSolver's.

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"
#include "core/optimization/stop_condition.h"

namespace insat {

struct CollocationOptions {
  double torque_scale = 1.0;           ///< u bounds are scale·u_lim (1: the real limits; +inf: none)
  double torque_fraction = 0.95;       ///< of the (scaled) limit: the rest is left to the tracking feedback
  double velocity_fraction = 0.95;
  /// On the per-interval q̈ (stricter than the validator's windowed q̈). Lower than the others: the
  /// transcription's Euler step differs from MuJoCo's substeps, and the tracking feedback that
  /// closes the gap in the replay accelerates too.
  double acceleration_fraction = 0.85;
  int max_iterations = 300;            ///< Ipopt iterations
  double max_seconds = 60.0;           ///< Ipopt's max_cpu_time
  double tolerance = 1e-6;             ///< Ipopt tol (constraint violation tolerance is 1e-6 of a limit)
  double finite_difference_step = 1e-6;
  int print_level = 0;                 ///< Ipopt print level (INSAT_IPOPT_PRINT overrides)
  /// Hessian: Gauss–Newton of the effort (constraint curvature left out), or Ipopt's L-BFGS one
  /// (false; slow: the effort's curvature in q spans ~dt⁻⁴ across frequencies).
  bool gauss_newton_hessian = true;
  void Validate() const;
};

struct CollocationProblem {
  State start;                          ///< x^S (q_0 and v_0)
  Eigen::VectorXd goal;                 ///< q^G, reached at rest
  double dt = 0.0;                      ///< knot spacing = the control interval [s]
  std::vector<Eigen::VectorXd> initial; ///< K+1 initial knots (initial[0] = start.q, last two = goal)
  double tube = 0.0;                    ///< |q_k − initial_k| ≤ tube [rad] (≤ 0 or inf: joint range only)
  bool optimize = true;                 ///< false: no Ipopt, the initial knots evaluated as they are
};

/// The worst use of one limit over a trajectory.
struct LimitUse {
  double ratio = 0.0;   ///< max |value| / real limit
  int joint = -1;       ///< where
  int knot = -1;
  double value = 0.0;   ///< the signed value there
};

struct CollocationResult {
  bool solved = false;                  ///< a usable iterate (converged, acceptable or feasible) within every bound (to 1e-3 relative)
  std::string ipopt_status;             ///< Ipopt's return status in words
  std::string message;                  ///< solved: a summary; else which limit is exceeded, by how much
  std::vector<Eigen::VectorXd> q;       ///< K+1 knots of the final iterate
  std::vector<Eigen::VectorXd> qd;      ///< K+1 velocities v_k
  std::vector<Eigen::VectorXd> u;       ///< K torques u_k = ID(q_k, v_k, a_k) [N·m]
  double effort = 0.0;                  ///< Σ dt ‖u/u_lim‖² (real limits)
  LimitUse torque, velocity, acceleration;  ///< against the REAL limits (per-interval a_k)
  int iterations = 0;
  double seconds = 0.0;
};

class DirectCollocation {
 public:
  explicit DirectCollocation(std::shared_ptr<const Scenario> scenario);
  ~DirectCollocation();
  DirectCollocation(const DirectCollocation&) = delete;
  DirectCollocation& operator=(const DirectCollocation&) = delete;

  CollocationResult Solve(const CollocationProblem& problem, const CollocationOptions& options,
                          const StopCondition& stop = {});

  /// ID(q, v, a) [N·m] in free space (what the transcription uses).
  Eigen::VectorXd InverseDynamics(const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& a);

  const Scenario& scenario() const { return *scenario_; }

 private:
  std::shared_ptr<const Scenario> scenario_;
  MjModelPtr model_;  // contacts and constraints disabled
  MjDataPtr data_;
};

/// "joint_2 needs 1.19x its torque limit (46.5 of 39.0 N·m) at t = 0.42 s" for a LimitUse.
std::string DescribeLimitUse(const Scenario& scenario, const LimitUse& use, const char* what, const char* unit,
                             double limit, double dt);

}  // namespace insat
