// core/dynamics/surface_contacts: the gradient of a robot–surface contact's distance in the joints.
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <catch2/catch.hpp>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"
#include "core/dynamics/static_torque.h"
#include "core/dynamics/surface_contacts.h"
#include "test_paths.h"

using namespace insat;

namespace {

// planar_ledge with links 2–3 lying on the ledge (the robustness test's start).
Scenario LedgeResting() {
  Scenario s = Scenario::Load(test::ScenarioPath("planar_ledge"));
  Eigen::VectorXd q(5);
  q << -1.5707963, 0, 0, -0.6, 0;
  return s.WithStartGoal(State{q, Eigen::VectorXd::Zero(5)}, std::nullopt);
}

void Pose(const Scenario& s, const Eigen::VectorXd& q, mjData& d) {
  std::copy_n(q.data(), s.model().nq, d.qpos);
  std::fill_n(d.qvel, s.model().nv, 0.0);
  mj_fwdPosition(&s.model(), &d);
}

// The distance at q of the contact of the same geom pair nearest to `at` (the contact point at the
// unperturbed q; a capsule on a face has several); +inf where that pair has none.
double ContactDistance(const Scenario& s, const Eigen::VectorXd& q, mjData& d, const mjContact& at) {
  Pose(s, q, d);
  double dist = std::numeric_limits<double>::infinity(), nearest = std::numeric_limits<double>::infinity();
  for (int i = 0; i < d.ncon; ++i) {
    const mjContact& c = d.contact[i];
    if (std::minmax(c.geom1, c.geom2) != std::minmax(at.geom1, at.geom2)) continue;
    const double gap = (Eigen::Vector3d(c.pos[0], c.pos[1], c.pos[2]) - Eigen::Vector3d(at.pos[0], at.pos[1], at.pos[2])).norm();
    if (gap < nearest) nearest = gap, dist = c.dist;
  }
  return dist;
}

}  // namespace

TEST_CASE("a surface contact's distance gradient is the distance's derivative in the joints") {
  const Scenario s = LedgeResting();
  MjDataPtr d = MakeData(s.model());
  const Eigen::VectorXd q = s.start().q;
  Pose(s, q, *d);
  std::vector<mjtNum> jacp;
  int checked = 0;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact c = d->contact[i];
    const bool r1 = s.is_robot_geom(c.geom1), r2 = s.is_robot_geom(c.geom2);
    if (r1 == r2 || !s.is_contact_surface(r1 ? c.geom2 : c.geom1)) continue;
    Pose(s, q, *d);
    const Eigen::VectorXd g = SurfaceDistanceGradient(s, c, *d, jacp);
    REQUIRE(g.size() == s.dof());
    REQUIRE(g.norm() > 1e-3);
    // A step along the gradient changes that pair's distance by h‖g‖² to first order (central difference).
    const double h = 1e-5 / g.norm();
    MjDataPtr scratch = MakeData(s.model());
    const double up = ContactDistance(s, q + h * g, *scratch, c);
    const double down = ContactDistance(s, q - h * g, *scratch, c);
    REQUIRE(std::isfinite(up - down));
    CHECK((up - down) / (2 * h) == Approx(g.squaredNorm()).epsilon(0.02));
    ++checked;
  }
  CHECK(checked >= 1);
}

TEST_CASE("SurfaceContactGradients: one row per touching surface contact, none in free space") {
  const Scenario resting = LedgeResting();
  MjDataPtr d = MakeData(resting.model());
  const double touch = BracingOptions{}.touch_distance;
  const Eigen::MatrixXd G = SurfaceContactGradients(resting, resting.start().q, *d, touch);
  CHECK(G.rows() >= 1);
  CHECK(G.cols() == resting.dof());
  // A step in G's null space keeps every touching contact's distance to first order.
  const Eigen::MatrixXd N = G.fullPivLu().kernel();
  REQUIRE(N.cols() >= 1);
  const Eigen::VectorXd step = 1e-6 * N.col(0).normalized();
  CHECK((G * step).cwiseAbs().maxCoeff() < 1e-12);
  // A touch distance below every contact's distance gives no rows.
  CHECK(SurfaceContactGradients(resting, resting.start().q, *d, -1.0).rows() == 0);
  // The scenario's own start hangs in free space.
  const Scenario hanging = Scenario::Load(test::ScenarioPath("planar_ledge"));
  CHECK(SurfaceContactGradients(hanging, hanging.start().q, *d, touch).rows() == 0);
}
