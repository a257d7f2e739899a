#include "core/static_torque.h"

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

#include "core/mujoco_support.h"

namespace insat {

Eigen::VectorXd GravityTorque(const mjModel& model, mjData& data, const Eigen::VectorXd& q) {
  if (q.size() != model.nq) {
    throw std::invalid_argument(fmt::format("GravityTorque: q has size {}, model has nq = {}", q.size(), model.nq));
  }
  InstallMujocoErrorHandlers();
  std::copy_n(q.data(), model.nq, data.qpos);
  std::fill_n(data.qvel, model.nv, 0.0);
  // Only the smooth-dynamics pipeline is needed: positions, com frames, (zero) velocities, then
  // recursive Newton–Euler with q̈ = 0 gives C(q, 0)·0 + G(q) = G(q).
  mj_kinematics(&model, &data);
  mj_comPos(&model, &data);
  mj_comVel(&model, &data);
  Eigen::VectorXd g(model.nv);
  mj_rne(&model, &data, 0, g.data());
  return g;
}

StaticTorqueCheck CheckStaticTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q) {
  StaticTorqueCheck check;
  check.gravity = GravityTorque(scenario.model(), data, q);
  const Eigen::VectorXd& limit = scenario.limits().torque;
  check.margin = limit - check.gravity.cwiseAbs();
  check.feasible = (check.margin.array() >= 0.0).all();
  const Eigen::VectorXd ratio = check.gravity.cwiseAbs().cwiseQuotient(limit);
  Eigen::Index worst = 0;
  check.worst_ratio = ratio.maxCoeff(&worst);
  check.worst_joint = static_cast<int>(worst);
  return check;
}

}  // namespace insat
