#include "core/static_torque.h"

#include <cmath>

#include <catch2/catch.hpp>

#include "core/mujoco_support.h"
#include "test_paths.h"

using namespace insat;

TEST_CASE("single-link gravity torque equals m g l cos(theta)", "[static_torque]") {
  const Scenario dut = Scenario::Load(test::TestModelPath("single_link"));
  MjDataPtr data = MakeData(dut.model());
  const double m = 2.0, l = 0.5, g = 9.81;
  for (double theta : {-1.2, -0.5, 0.0, 0.3, 1.0, 1.5707963267948966, 2.5}) {
    Eigen::VectorXd q(1);
    q << theta;
    const Eigen::VectorXd tau = GravityTorque(dut.model(), *data, q);
    CHECK(tau[0] == Approx(m * g * l * std::cos(theta)).margin(1e-10));
  }
}

TEST_CASE("static torque check: margin and worst joint", "[static_torque]") {
  const Scenario dut = Scenario::Load(test::TestModelPath("single_link"));  // limit 20 N·m, m g l = 9.81
  MjDataPtr data = MakeData(dut.model());
  Eigen::VectorXd q(1);
  q << 0.0;
  StaticTorqueCheck check = CheckStaticTorque(dut, *data, q);
  CHECK(check.feasible);
  CHECK(check.margin[0] == Approx(20.0 - 9.81));
  CHECK(check.worst_joint == 0);
  CHECK(check.worst_ratio == Approx(9.81 / 20.0));
}

TEST_CASE("payload mass changes the gravity torque linearly", "[static_torque]") {
  const Scenario base = Scenario::Load(test::TestModelPath("two_link_table"));
  REQUIRE(base.payload_mass() == Approx(1.0));
  MjDataPtr data = MakeData(base.model());
  Eigen::VectorXd q(2);
  q << 0.0, 0.0;  // stretched horizontally: the payload sits 0.7 m from the shoulder, 0.35 m from the elbow
  const Eigen::VectorXd g1 = GravityTorque(base.model(), *data, q);
  const Scenario heavier = base.WithPayloadMass(3.0);
  const Scenario none = base.WithPayloadMass(0.0);
  const Eigen::VectorXd g3 = GravityTorque(heavier.model(), *data, q);
  const Eigen::VectorXd g0 = GravityTorque(none.model(), *data, q);
  CHECK(g3[0] - g1[0] == Approx(2.0 * 9.81 * 0.7));
  CHECK(g3[1] - g1[1] == Approx(2.0 * 9.81 * 0.35));
  CHECK(g1[0] - g0[0] == Approx(1.0 * 9.81 * 0.7));
  CHECK(base.payload_mass() == Approx(1.0));  // the original is untouched
  CHECK(none.payload_mass() == 0.0);
}
