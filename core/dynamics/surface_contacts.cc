#include "core/dynamics/surface_contacts.h"

#include <algorithm>

namespace insat {

Eigen::Vector3d NormalIntoRobot(const mjContact& contact, int robot_geom) {
  const double sign = robot_geom == contact.geom2 ? 1.0 : -1.0;
  return sign * Eigen::Vector3d(contact.frame[0], contact.frame[1], contact.frame[2]);
}

ContactPointJacobian ContactJacobian(const mjModel& m, const mjData& d, const mjContact& contact, int robot_geom,
                                     std::vector<mjtNum>& jacp) {
  jacp.resize(3 * static_cast<size_t>(m.nv));
  mj_jac(&m, &d, jacp.data(), nullptr, contact.pos, m.geom_bodyid[robot_geom]);
  return ContactPointJacobian(jacp.data(), 3, m.nv);
}

Eigen::VectorXd SurfaceDistanceGradient(const Scenario& scenario, const mjContact& contact, mjData& d,
                                        std::vector<mjtNum>& jacp) {
  const int robot = scenario.is_robot_geom(contact.geom1) ? contact.geom1 : contact.geom2;
  return ContactJacobian(scenario.model(), d, contact, robot, jacp).transpose() * NormalIntoRobot(contact, robot);
}

Eigen::MatrixXd SurfaceContactGradients(const Scenario& scenario, const Eigen::VectorXd& q, mjData& d,
                                        double touch_distance) {
  const mjModel& m = scenario.model();
  std::copy_n(q.data(), m.nq, d.qpos);
  std::fill_n(d.qvel, m.nv, 0.0);
  mj_fwdPosition(&m, &d);
  std::vector<mjtNum> jacp;
  std::vector<Eigen::VectorXd> rows;
  for (int i = 0; i < d.ncon; ++i) {
    const mjContact& con = d.contact[i];
    const bool r1 = scenario.is_robot_geom(con.geom1), r2 = scenario.is_robot_geom(con.geom2);
    if (r1 == r2 || !scenario.is_contact_surface(r1 ? con.geom2 : con.geom1)) continue;
    if (con.dist > touch_distance) continue;
    rows.push_back(SurfaceDistanceGradient(scenario, con, d, jacp));
  }
  Eigen::MatrixXd G(static_cast<Eigen::Index>(rows.size()), scenario.dof());
  for (size_t r = 0; r < rows.size(); ++r) G.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
  return G;
}

}  // namespace insat
