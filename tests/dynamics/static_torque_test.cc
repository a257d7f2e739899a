#include "core/dynamics/static_torque.h"

#include <algorithm>
#include <cmath>

#include <catch2/catch.hpp>

#include "core/dynamics/mujoco_support.h"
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

TEST_CASE("inverse dynamics: G(q) at rest, M(q) q̈ added, M(q) left in qM", "[static_torque]") {
  const Scenario dut = Scenario::Load(test::TestModelPath("two_link_table"));
  const mjModel& m = dut.model();
  MjDataPtr data = MakeData(m);
  Eigen::VectorXd q(2), qdd(2);
  q << 0.4, -0.9;
  qdd << 1.5, -2.0;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(2);
  const Eigen::VectorXd g = GravityTorque(m, *data, q);
  CHECK((InverseDynamics(m, *data, q, zero, zero) - g).cwiseAbs().maxCoeff() < 1e-12);
  const Eigen::VectorXd tau = InverseDynamics(m, *data, q, zero, qdd);
  std::vector<mjtNum> dense(4);
  mj_fullM(&m, dense.data(), data->qM);
  const Eigen::Map<const Eigen::Matrix<mjtNum, 2, 2, Eigen::RowMajor>> M(dense.data());
  CHECK(M(0, 0) > 0.0);
  CHECK((tau - g - M * qdd).cwiseAbs().maxCoeff() < 1e-9);
  CHECK_THROWS_WITH(InverseDynamics(m, *data, q, Eigen::VectorXd::Zero(3), qdd), Catch::Contains("sizes"));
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

TEST_CASE("bracing check: a surface carries what the motors cannot", "[static_torque][bracing]") {
  SECTION("planar_ledge goal: 15 N·m at joint 1 in free space, held resting on the ledge") {
    const Scenario dut = Scenario::Load(test::ScenarioPath("planar_ledge"));
    MjDataPtr data = MakeData(dut.model());
    const BracingTorqueCheck check = CheckBracingTorque(dut, *data, dut.goal().q);
    INFO(check.message << " torque " << check.torque.transpose());
    CHECK_FALSE(check.free_space.feasible);
    CHECK(check.contacts > 0);
    CHECK(check.feasible);
    CHECK(check.worst_ratio < 0.5);  // the ledge carries nearly everything
    // The contact forces carry (most of) the arm's weight: arm + payload mass × g.
    double mass = dut.payload_mass();
    for (int b = 1; b < dut.model().nbody; ++b) {
      if (dut.model().body_weldid[b] != 0 && b != *dut.payload_body()) mass += dut.model().body_mass[b];
    }
    CHECK(check.normal_force > 0.5 * mass * 9.81);
  }
  SECTION("gen3_shelf_to_table start: J2 beyond its 39 N·m limit unless the shelf carries the payload") {
    const Scenario dut = Scenario::Load(test::ScenarioPath("gen3_shelf_to_table"));
    MjDataPtr data = MakeData(dut.model());
    const BracingTorqueCheck check = CheckBracingTorque(dut, *data, dut.start().q);
    INFO(check.message << " torque " << check.torque.transpose());
    CHECK_FALSE(check.free_space.feasible);
    CHECK(check.feasible);
  }
  SECTION("the bracing test arm: its goal rests on the board") {
    const Scenario dut = Scenario::Load(test::TestModelPath("brace_arm"));
    MjDataPtr data = MakeData(dut.model());
    const BracingTorqueCheck at_goal = CheckBracingTorque(dut, *data, dut.goal().q);
    CHECK_FALSE(at_goal.free_space.feasible);
    CHECK(at_goal.feasible);
    // At the start nothing is touched: the bracing check is the free-space check.
    const BracingTorqueCheck at_start = CheckBracingTorque(dut, *data, dut.start().q);
    CHECK(at_start.contacts == 0);
    CHECK(at_start.feasible == at_start.free_space.feasible);
    CHECK((at_start.torque - at_start.free_space.gravity).cwiseAbs().maxCoeff() < 1e-6);
  }
  SECTION("no surface, no help") {
    const Scenario dut = Scenario::Load(test::TestModelPath("brace_arm_free"));
    MjDataPtr data = MakeData(dut.model());
    const BracingTorqueCheck check = CheckBracingTorque(dut, *data, dut.goal().q);
    CHECK(check.contacts == 0);
    CHECK_FALSE(check.feasible);
    CHECK(check.worst_ratio == Approx(check.free_space.worst_ratio).epsilon(1e-6));
  }
}

TEST_CASE("braced feed-forward of a sliding contact: regularized Coulomb friction, continuous from rest",
          "[static_torque][bracing]") {
  CHECK(KineticFrictionFraction(0.0, 0.003) == 0.0);
  CHECK(KineticFrictionFraction(0.003, 0.003) == Approx(1.0 / std::sqrt(2.0)));
  CHECK(KineticFrictionFraction(0.3, 0.003) > 0.9999);
  CHECK(KineticFrictionFraction(2 * kStickingSpeed, 0.0) == 1.0);  // s₀ = 0: Coulomb's switch
  CHECK(KineticFrictionFraction(0.5 * kStickingSpeed, 0.0) == 0.0);

  // The shelf scenario's start: the payload rests on the shelf board and joint_1 slides it along.
  const Scenario dut = Scenario::Load(test::ScenarioPath("gen3_shelf_to_table"));
  MjDataPtr data = MakeData(dut.model());
  const Eigen::VectorXd q = dut.start().q;
  const Eigen::VectorXd G = InverseDynamics(dut.model(), *data, q, Eigen::VectorXd::Zero(dut.dof()),
                                            Eigen::VectorXd::Zero(dut.dof()));
  const Eigen::VectorXd& limit = dut.limits().torque;
  auto braced = [&](double joint_1_speed, double slip_regularization) {
    BracingOptions options;
    options.slip_regularization = slip_regularization;
    Eigen::VectorXd qd = Eigen::VectorXd::Zero(dut.dof());
    qd[0] = joint_1_speed;
    const BracingTorqueCheck check = BraceRequiredTorque(dut, *data, q, G, options, nullptr, &qd);
    REQUIRE(check.message.empty());
    REQUIRE(check.contacts > 0);
    return Eigen::VectorXd(check.torque.cwiseQuotient(limit));  // in units of each limit
  };
  // The largest change of the braced torque between joint_1 speeds 1.05x apart, from 1e-5 to 1 rad/s.
  auto largest_step = [&](double slip_regularization) {
    double largest = 0.0;
    Eigen::VectorXd before = braced(1e-5, slip_regularization);
    for (double speed = 1.05e-5; speed < 1.0; speed *= 1.05) {
      const Eigen::VectorXd now = braced(speed, slip_regularization);
      largest = std::max(largest, (now - before).cwiseAbs().maxCoeff());
      before = now;
    }
    return largest;
  };
  const Eigen::VectorXd sticking = braced(0.0, 0.003);
  INFO("sticking " << sticking.transpose() << "\nkinetic at 1 rad/s " << braced(1.0, 0.0).transpose());
  // Coulomb's switch: the jump a torque-step bound cannot follow, where the contact points pass 1 mm/s.
  CHECK(largest_step(0.0) > 0.2);  // 0.53 of joint_2's limit: joint_1 1.5 → 1.8 mrad/s, the contact points passing 1 mm/s
  // Regularized (s₀ = 3 mm/s): at 1e-5 rad/s still sticking, at 1 rad/s the switch's kinetic torque,
  // and no jump between.
  CHECK((braced(1e-5, 0.003) - sticking).cwiseAbs().maxCoeff() < 0.01);
  CHECK((braced(1.0, 0.003) - braced(1.0, 0.0)).cwiseAbs().maxCoeff() < 0.05);
  CHECK(largest_step(0.003) < 0.06);  // 0.044: the torque goes over at joint_1 3–20 mrad/s
}
