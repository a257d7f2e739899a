#pragma once
// The geometry of the robot's contacts with the scenario's contact surfaces at a configuration: the
// gradient of a contact's distance in the joints, d(dist)/dq = n_outᵀ J(contact point), which the
// lattice's contact projection (paper Fig. 3) steps along and whose null space keeps every touching
// contact (the perturbed starts of the robustness check slide along the surfaces in it).

#include <vector>

#include <Eigen/Dense>
#include <mujoco/mujoco.h>

#include "core/dynamics/scenario.h"

namespace insat {

/// The normal of a robot–surface contact out of the surface, into the robot geom `robot_geom` (MuJoCo's
/// contact frame points from geom1 to geom2).
Eigen::Vector3d NormalIntoRobot(const mjContact& contact, int robot_geom);

/// The translational Jacobian (3 × nv) of the contact point on `robot_geom`'s body, a view of `jacp`
/// (scratch, resized to 3 × nv; valid while it lives). d must be posed (kinematics computed).
using ContactPointJacobian = Eigen::Map<const Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
ContactPointJacobian ContactJacobian(const mjModel& m, const mjData& d, const mjContact& contact, int robot_geom,
                                     std::vector<mjtNum>& jacp);

/// d(dist)/dq of a robot–surface contact of a posed d (its kinematics and contacts computed):
/// n_outᵀ J(contact point), n_out the contact normal out of the surface into the robot. `jacp` is
/// scratch (resized to 3 × nv).
Eigen::VectorXd SurfaceDistanceGradient(const Scenario& scenario, const mjContact& contact, mjData& d,
                                        std::vector<mjtNum>& jacp);

/// The gradients (rows) of the robot's contacts with the contact surfaces at q (at rest, posed in
/// `scratch`) whose distance is at most `touch_distance` [m]: a joint step in their null space keeps
/// every such contact. No rows in free space.
Eigen::MatrixXd SurfaceContactGradients(const Scenario& scenario, const Eigen::VectorXd& q, mjData& scratch,
                                        double touch_distance);

}  // namespace insat
