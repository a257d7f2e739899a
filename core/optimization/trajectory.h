#pragma once
// A full-D trajectory φ (paper Sec. V): times, states, joint torques, virtual contact parameters
// and per-step contact flags, with its cost breakdown. A value type; copies are deep.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "core/dynamics/scenario.h"
#include "core/dynamics/virtual_contact_model.h"

namespace insat {

struct CostBreakdown {
  double effort = 0.0;             ///< Σ dt ‖u/u_lim‖² (the optimized effort, Eq. 8; dimensionless·s)
  double effort_raw = 0.0;         ///< Σ dt ‖u‖² [N²·m²·s]
  double virtual_penalty = 0.0;    ///< Σ w·θ at the current homotopy weight
  double goal_error = 0.0;         ///< max |q_T − q_to| [rad] (and scaled velocity error at a goal)
  double constraint_violation = 0.0; ///< Σ of limit violations (velocity, acceleration, joint range)
  double max_virtual_force = 0.0;  ///< largest |Γ| applied [N]
  double max_torque_ratio = 0.0;   ///< max |u|/u_lim
  double max_penetration = 0.0;    ///< deepest contact-surface penetration [m]
  double total = 0.0;              ///< the merit J minimized by the optimizer
};

/// One feedback gain K_k (N × 2N), shared: the whole trajectories O_w makes of a prefix and a segment,
/// the nodes that store them and their replays hold the same gains, not copies (a 9-DoF gain is 1.3 kB
/// per interval, a search keeps thousands of trajectories of hundreds of intervals).
using FeedbackGain = std::shared_ptr<const Eigen::MatrixXd>;
using FeedbackLaw = std::vector<FeedbackGain>;
/// Each of `gains` as a shared gain (copied once).
FeedbackLaw ShareGains(const std::vector<Eigen::MatrixXd>& gains);

struct Trajectory {
  double dt = 0.0;                                          ///< control interval [s]
  std::vector<Eigen::VectorXd> x;                           ///< T+1 states [q; q̇]
  std::vector<Eigen::VectorXd> u;                           ///< T joint torques [N·m]
  std::vector<std::vector<VirtualContactParameters>> theta; ///< T × pairs (empty: all zero)
  std::vector<std::uint64_t> contact;                       ///< T per-interval surface bitmask
  /// The feedback law that executes the plan (docs/plan-format.md, "feedback"): T gains K_k (N × 2N),
  /// applied once per control interval k as u_k = clamp(u[k] + K_k (x(t_k) − x[k]), ±u_lim) and held
  /// over the interval (FeedbackTorque). Empty: open loop (every K_k = 0).
  FeedbackLaw feedback;
  CostBreakdown cost;

  int intervals() const { return static_cast<int>(u.size()); }
  double duration() const { return dt * intervals(); }
  int dof() const { return x.empty() ? 0 : static_cast<int>(x.front().size() / 2); }
  State state(int i) const {
    const int n = dof();
    return {x[i].head(n), x[i].tail(n)};
  }
  /// The last state, with the last torque applied (State::torque).
  State final_state() const {
    State s = state(static_cast<int>(x.size()) - 1);
    if (!u.empty() && u.size() + 1 == x.size()) s.torque = u.back();
    return s;
  }
  /// Fraction of intervals touching any contact surface.
  double contact_fraction() const;
  /// True if every virtual parameter is exactly zero.
  bool virtual_forces_off() const;
  bool has_feedback() const { return !feedback.empty(); }
  /// The torque the plan's law applies at interval k from the state x(t_k) reached:
  /// clamp(u[k] + K_k (x − x[k]), ±torque_limit); u[k] clamped alone without feedback. At x = x[k]
  /// it is u[k] exactly (the nominal replay of a plan reproduces its own states bit for bit).
  Eigen::VectorXd FeedbackTorque(int k, const Eigen::VectorXd& x, const Eigen::VectorXd& torque_limit) const;
};

/// A slew limit on a commanded torque: `u` within ±max_step of the torque `previous` applied in the
/// interval before (ValidationOptions::TorqueStepBound), so that a tracking law's torques take no step
/// a torque loop could not follow. Empty `previous` (the first interval) or `max_step` (unbounded): `u`.
Eigen::VectorXd SlewLimited(const Eigen::VectorXd& u, const Eigen::VectorXd& previous, const Eigen::VectorXd& max_step);

/// `v` with each of v[begin, end) replaced by the mean of v[i − half, i + half] clipped to [begin, end)
/// (a centred moving average within the range; half 0: unchanged).
void AverageWithin(std::vector<Eigen::VectorXd>& v, int begin, int end, int half);

}  // namespace insat
