#include "core/dynamics/static_torque.h"

#include <algorithm>
#include <cmath>
#include <vector>
#include <stdexcept>

#include <fmt/format.h>

#include "core/qp/interior_point_qp_solver.h"
#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/surface_contacts.h"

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

Eigen::VectorXd MujocoInverseDynamics(const mjModel& model, mjData& data, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                      const Eigen::VectorXd& qdd) {
  if (q.size() != model.nq || qd.size() != model.nv || qdd.size() != model.nv) {
    throw std::invalid_argument(fmt::format("MujocoInverseDynamics: q, q̇, q̈ have sizes {}, {}, {}; the model has nq = {}, nv = {}",
                                            q.size(), qd.size(), qdd.size(), model.nq, model.nv));
  }
  std::copy_n(q.data(), model.nq, data.qpos);
  std::copy_n(qd.data(), model.nv, data.qvel);
  std::copy_n(qdd.data(), model.nv, data.qacc);
  mj_inverse(&model, &data);
  return Eigen::Map<const Eigen::VectorXd>(data.qfrc_inverse, model.nv);
}

Eigen::VectorXd InverseDynamics(const mjModel& model, mjData& data, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                const Eigen::VectorXd& qdd) {
  if (q.size() != model.nq || qd.size() != model.nv || qdd.size() != model.nv) {
    throw std::invalid_argument(fmt::format("InverseDynamics: q, q̇, q̈ have sizes {}, {}, {}; the model has nq = {}, nv = {}",
                                            q.size(), qd.size(), qdd.size(), model.nq, model.nv));
  }
  InstallMujocoErrorHandlers();
  std::copy_n(q.data(), model.nq, data.qpos);
  std::copy_n(qd.data(), model.nv, data.qvel);
  std::copy_n(qdd.data(), model.nv, data.qacc);
  mj_kinematics(&model, &data);
  mj_comPos(&model, &data);
  mj_crb(&model, &data);
  mj_comVel(&model, &data);
  Eigen::VectorXd tau(model.nv);
  mj_rne(&model, &data, 1, tau.data());
  return tau;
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

BracingTorqueCheck CheckBracingTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q,
                                      const BracingOptions& options, ConvexQpSolver* solver) {
  StaticTorqueCheck free_space = CheckStaticTorque(scenario, data, q);
  BracingTorqueCheck check = BraceRequiredTorque(scenario, data, q, free_space.gravity, options, solver);
  check.free_space = std::move(free_space);
  return check;
}

double KineticFrictionFraction(double slip_speed, double slip_regularization) {
  if (slip_regularization <= 0.0) return slip_speed > kStickingSpeed ? 1.0 : 0.0;  // Coulomb's switch
  return slip_speed / std::hypot(slip_speed, slip_regularization);
}

BracingTorqueCheck BraceRequiredTorque(const Scenario& scenario, mjData& data, const Eigen::VectorXd& q,
                                       const Eigen::VectorXd& required, const BracingOptions& options,
                                       ConvexQpSolver* solver, const Eigen::VectorXd* qd) {
  if (!(options.slip_regularization >= 0.0 && std::isfinite(options.slip_regularization))) {
    throw std::invalid_argument(fmt::format("BracingOptions: slip_regularization must be finite and >= 0 m/s (got {})",
                                            options.slip_regularization));
  }
  if (options.pyramid_edges < 4 || options.pyramid_edges % 2 != 0) {
    throw std::invalid_argument("BracingOptions: pyramid_edges must be even and >= 4");
  }
  const mjModel& m = scenario.model();
  const int n = scenario.dof();
  const Eigen::VectorXd& limit = scenario.limits().torque;
  if (required.size() != n) {
    throw std::invalid_argument(fmt::format("BraceRequiredTorque: required torque has size {}, expected {}", required.size(), n));
  }
  BracingTorqueCheck check;
  const Eigen::VectorXd& G = required;

  // The contacts at q: positions, collision, near contacts (the surfaces' margin reports them).
  std::copy_n(q.data(), n, data.qpos);
  std::fill_n(data.qvel, m.nv, 0.0);
  mj_fwdPosition(&m, &data);
  std::vector<Eigen::MatrixXd> edge_forces;  // per contact: N × K generalized forces of the cone edges
  std::vector<mjtNum> jacp(3 * static_cast<size_t>(m.nv));
  const int K = options.pyramid_edges;
  for (int i = 0; i < data.ncon; ++i) {
    const mjContact& c = data.contact[i];
    const bool robot1 = scenario.is_robot_geom(c.geom1), robot2 = scenario.is_robot_geom(c.geom2);
    if (robot1 == robot2 || c.dist > options.touch_distance) continue;
    const int robot = robot1 ? c.geom1 : c.geom2, other = robot1 ? c.geom2 : c.geom1;
    if (!scenario.is_contact_surface(other)) continue;
    const Eigen::Vector3d normal = NormalIntoRobot(c, robot);
    const Eigen::Vector3d t1(c.frame[3], c.frame[4], c.frame[5]), t2(c.frame[6], c.frame[7], c.frame[8]);
    const double mu = options.friction_scale * c.friction[0];
    const ContactPointJacobian J = ContactJacobian(m, data, c, robot, jacp);
    // The cone's axis and half-width: sticking, the friction cone about the normal; sliding at speed s,
    // the kinetic fraction φ of Coulomb's μ·f_n against the slip and a cone of the rest about it.
    Eigen::Vector3d axis = normal;
    double half_width = mu;
    if (qd != nullptr) {
      const Eigen::Vector3d v = J.leftCols(n) * *qd;  // the robot's contact point velocity
      const Eigen::Vector3d slip = v - v.dot(normal) * normal;
      const double phi = KineticFrictionFraction(slip.norm(), options.slip_regularization);
      if (phi > 0.0) {
        axis = normal - phi * c.friction[0] * slip.normalized();
        half_width = (1.0 - phi) * mu;
      }
    }
    if (half_width == 0.0) {  // sliding under Coulomb's switch: μ·f_n against the slip, the only force
      Eigen::MatrixXd kinetic = Eigen::MatrixXd::Zero(n, K);
      kinetic.col(0) = J.leftCols(n).transpose() * axis;
      edge_forces.push_back(std::move(kinetic));  // the other K − 1 columns carry no force
      continue;
    }
    Eigen::MatrixXd edges(n, K);
    for (int k = 0; k < K; ++k) {
      const double angle = 2.0 * M_PI * k / K;
      const Eigen::Vector3d edge = axis + half_width * (std::cos(angle) * t1 + std::sin(angle) * t2);
      edges.col(k) = J.transpose() * edge;  // generalized force of a unit edge force on the robot
    }
    edge_forces.push_back(std::move(edges));
  }
  check.contacts = static_cast<int>(edge_forces.size());

  // min Σ (u_j/τ_lim,j)² + W Σ s_j + w_f‖λ‖²   s.t.  u + Σ_c E_c λ_c = τ_req,  |u_j| ≤ τ_lim,j + s_j,  λ, s ≥ 0.
  const int L = K * check.contacts;
  const int nvar = n + n + L;  // u, s, λ
  ConvexQp qp;
  qp.hessian_diagonal = Eigen::VectorXd::Zero(nvar);
  qp.gradient = Eigen::VectorXd::Zero(nvar);
  qp.lower = Eigen::VectorXd::Constant(nvar, -kInfinity);
  qp.upper = Eigen::VectorXd::Constant(nvar, kInfinity);
  for (int j = 0; j < n; ++j) {
    qp.hessian_diagonal[j] = 2.0 / (limit[j] * limit[j]);
    qp.gradient[n + j] = options.violation_weight;
    qp.lower[n + j] = 0.0;
  }
  for (int l = 0; l < L; ++l) {
    qp.hessian_diagonal[2 * n + l] = 2.0 * options.force_weight;
    qp.lower[2 * n + l] = 0.0;
  }
  std::vector<double> lo, hi;
  for (int j = 0; j < n; ++j) {  // equilibrium rows
    qp.constraint_entries.emplace_back(j, j, 1.0);
    for (int c = 0; c < check.contacts; ++c) {
      for (int k = 0; k < K; ++k) {
        const double a = edge_forces[c](j, k);
        if (a != 0.0) qp.constraint_entries.emplace_back(j, 2 * n + c * K + k, a);
      }
    }
    lo.push_back(G[j]);
    hi.push_back(G[j]);
  }
  for (int j = 0; j < n; ++j) {  // u_j − s_j ≤ τ_lim,j  and  u_j + s_j ≥ −τ_lim,j
    const int r1 = static_cast<int>(lo.size());
    qp.constraint_entries.emplace_back(r1, j, 1.0);
    qp.constraint_entries.emplace_back(r1, n + j, -1.0);
    lo.push_back(-kInfinity);
    hi.push_back(limit[j]);
    const int r2 = r1 + 1;
    qp.constraint_entries.emplace_back(r2, j, 1.0);
    qp.constraint_entries.emplace_back(r2, n + j, 1.0);
    lo.push_back(-limit[j]);
    hi.push_back(kInfinity);
  }
  qp.constraint_lower = Eigen::Map<Eigen::VectorXd>(lo.data(), static_cast<Eigen::Index>(lo.size()));
  qp.constraint_upper = Eigen::Map<Eigen::VectorXd>(hi.data(), static_cast<Eigen::Index>(hi.size()));

  InteriorPointQpSolver default_solver;
  const QpSolution sol = (solver ? *solver : static_cast<ConvexQpSolver&>(default_solver)).Solve(qp);
  if (sol.status != QpStatus::kSolved) {
    // Without a solution only the free-space answer is trustworthy.
    check.torque = G;
    check.message = sol.message;
  } else {
    check.torque = sol.z.head(n);
    for (int c = 0; c < check.contacts; ++c) check.normal_force += sol.z.segment(2 * n + c * K, K).sum();
  }
  check.margin = limit - check.torque.cwiseAbs();
  check.worst_ratio = check.torque.cwiseAbs().cwiseQuotient(limit).maxCoeff();
  // A limit met to within the solver's accuracy counts as met.
  check.feasible = check.worst_ratio <= 1.0 + 1e-6;
  return check;
}

}  // namespace insat
