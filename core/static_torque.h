#pragma once
// Static torque feasibility of a configuration (paper Sec. V-A: "every newly generated node is
// checked to not violate joint angle limits and joint torque limits by calculating the gravity
// compensation"). G(q) includes the payload, whatever mass the scenario's model gives it.

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "core/scenario.h"

namespace insat {

/// Gravity torque G(q) [N·m], size N: the joint torques that hold q at rest in free space
/// (Eq. 2 with q̇ = q̈ = 0 and no contact). Uses `data` as scratch.
Eigen::VectorXd GravityTorque(const mjModel& model, mjData& data, const Eigen::VectorXd& q);

struct StaticTorqueCheck {
  Eigen::VectorXd gravity;  ///< G(q) [N·m]
  Eigen::VectorXd margin;   ///< τ_lim − |G(q)| per joint [N·m]; negative where the limit is exceeded
  bool feasible = false;    ///< every margin ≥ 0
  int worst_joint = -1;     ///< joint with the largest |G_j| / τ_lim_j
  double worst_ratio = 0.0; ///< that ratio (> 1: infeasible)
};

/// Free-space static torque check at q against the scenario's torque limits.
StaticTorqueCheck CheckStaticTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q);

}  // namespace insat
