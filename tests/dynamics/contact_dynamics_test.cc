#include "core/dynamics/contact_dynamics.h"

#include <cmath>
#include <cstring>

#include <catch2/catch.hpp>

#include "test_paths.h"

using namespace insat;

namespace {
std::shared_ptr<const Scenario> TwoLink() {
  return std::make_shared<const Scenario>(Scenario::Load(test::TestModelPath("two_link_table")));
}

// A torque sequence that swings the arm down onto the table and drags it along the top.
std::vector<Eigen::VectorXd> SwingDownControls(int intervals) {
  std::vector<Eigen::VectorXd> u;
  for (int i = 0; i < intervals; ++i) {
    Eigen::VectorXd ui(2);
    ui << 4.0 * std::sin(0.2 * i), -2.0 + 1.5 * std::cos(0.13 * i);
    u.push_back(ui);
  }
  return u;
}
}  // namespace

TEST_CASE("with k = b = mu = 0 a rollout is bit-for-bit plain MuJoCo", "[contact_dynamics]") {
  auto scenario = TwoLink();
  ContactDynamics dut(scenario);
  const auto u = SwingDownControls(60);
  const Eigen::VectorXd x0 = StackState(scenario->start());
  const std::vector<std::vector<VirtualContactParameters>> zero_theta(
      u.size(), std::vector<VirtualContactParameters>(dut.num_pairs()));
  const RolloutResult ours = Rollout(dut, x0, u, zero_theta);
  REQUIRE(ours.numerical_error_interval == -1);

  // Plain MuJoCo: the same model, mj_step with ctrl held for `substeps` steps.
  const mjModel& m = scenario->model();
  MjDataPtr d = MakeData(m);
  std::copy_n(x0.data(), 2, d->qpos);
  std::copy_n(x0.data() + 2, 2, d->qvel);
  bool touched_table = false;
  for (size_t i = 0; i < u.size(); ++i) {
    std::copy_n(u[i].data(), 2, d->ctrl);
    for (int s = 0; s < dut.options().substeps; ++s) mj_step(&m, d.get());
    for (int c = 0; c < d->ncon; ++c) touched_table |= d->contact[c].efc_address >= 0;
    const Eigen::VectorXd& x = ours.x[i + 1];
    REQUIRE(std::memcmp(x.data(), d->qpos, 2 * sizeof(double)) == 0);
    REQUIRE(std::memcmp(x.data() + 2, d->qvel, 2 * sizeof(double)) == 0);
  }
  CHECK(touched_table);  // the comparison covered real contact, not only free flight
  bool reported_touch = false;
  for (const auto& r : ours.reports) reported_touch |= r.surfaces_touched != 0;
  CHECK(reported_touch);
}

TEST_CASE("virtual forces act from a distance and push the robot away from the surface", "[contact_dynamics]") {
  auto scenario = TwoLink();
  ContactDynamics dut(scenario);
  // Hold the arm still a few centimetres above the table: q such that the forearm hovers over it.
  State x{Eigen::Vector2d(-0.25, 0.1), Eigen::Vector2d::Zero()};
  const Eigen::VectorXd x0 = StackState(x);
  MjDataPtr scratch = MakeData(scenario->model());
  std::copy_n(x0.data(), 2, scratch->qpos);
  mj_forward(&scenario->model(), scratch.get());
  const Eigen::Vector2d hold(scratch->qfrc_bias[0], scratch->qfrc_bias[1]);

  // Five intervals with the (clamped) holding torque, without and with a virtual spring on every pair.
  auto run = [&](const std::vector<VirtualContactParameters>& theta, double* max_force) {
    DynamicsMemory memory = dut.InitialMemory();
    Eigen::VectorXd xi = x0, next;
    IntervalReport report;
    *max_force = 0.0;
    for (int i = 0; i < 5; ++i) {
      dut.Step(xi, hold, theta, memory, next, &report);
      REQUIRE(std::any_of(report.pair_in_range.begin(), report.pair_in_range.end(), [](char c) { return c; }));
      CHECK_FALSE(report.collision);
      *max_force = std::max(*max_force, report.max_virtual_force);
      xi = next;
    }
    // Height of the payload (the robot point nearest the table) at the final state.
    std::copy_n(xi.data(), 2, scratch->qpos);
    mj_kinematics(&scenario->model(), scratch.get());
    return scratch->xpos[3 * scenario->payload_body().value() + 2];
  };
  double force_off = 0.0, force_on = 0.0;
  const double z_off = run({}, &force_off);
  const double z_on = run(std::vector<VirtualContactParameters>(dut.num_pairs(), {20.0, 1.0, 0.0}), &force_on);
  CHECK(force_off == 0.0);
  CHECK(force_on > 0.1);
  CHECK(z_on > z_off + 1e-4);  // the virtual spring holds the payload up, away from the table
}

TEST_CASE("penetrating a non-surface geom is a collision; numerical blow-ups are reported", "[contact_dynamics]") {
  auto scenario = TwoLink();
  ContactDynamics dut(scenario);
  SECTION("the wall is not a contact surface") {
    State x{Eigen::Vector2d(2.9, 0.3), Eigen::Vector2d::Zero()};  // folded back into the wall
    DynamicsMemory memory = dut.InitialMemory();
    Eigen::VectorXd next;
    IntervalReport report;
    dut.Step(StackState(x), Eigen::Vector2d::Zero(), {}, memory, next, &report);
    CHECK(report.collision);
    CHECK(ObjectName(scenario->model(), mjOBJ_GEOM, report.collision_other_geom) == "wall");
  }
  SECTION("NaN torque") {
    DynamicsMemory memory = dut.InitialMemory();
    Eigen::VectorXd next;
    IntervalReport report;
    Eigen::Vector2d u(std::nan(""), 0.0);
    dut.Step(StackState(scenario->start()), u, {}, memory, next, &report);
    CHECK(report.numerical_error);
  }
  SECTION("wrong sizes are caller errors") {
    DynamicsMemory memory = dut.InitialMemory();
    Eigen::VectorXd next;
    CHECK_THROWS_WITH(dut.Step(Eigen::VectorXd::Zero(3), Eigen::Vector2d::Zero(), {}, memory, next),
                      Catch::Contains("x has size 3"));
  }
}

TEST_CASE("rollouts are deterministic and independent per ContactDynamics", "[contact_dynamics]") {
  auto scenario = TwoLink();
  ContactDynamics a(scenario), b(scenario);
  const auto u = SwingDownControls(40);
  std::vector<std::vector<VirtualContactParameters>> theta(u.size(),
                                                           std::vector<VirtualContactParameters>(a.num_pairs(), {5.0, 0.5, 0.4}));
  const Eigen::VectorXd x0 = StackState(scenario->start());
  const RolloutResult ra = Rollout(a, x0, u, theta);
  Rollout(b, x0, SwingDownControls(13));  // b's data sees other history first
  const RolloutResult rb = Rollout(b, x0, u, theta);
  const RolloutResult ra2 = Rollout(a, x0, u, theta);
  for (size_t i = 0; i < ra.x.size(); ++i) {
    REQUIRE(std::memcmp(ra.x[i].data(), rb.x[i].data(), 4 * sizeof(double)) == 0);
    REQUIRE(std::memcmp(ra.x[i].data(), ra2.x[i].data(), 4 * sizeof(double)) == 0);
  }
}

TEST_CASE("each interval reports how near its nearest candidate pair came", "[contact_dynamics]") {
  auto scenario = TwoLink();
  ContactDynamics dut(scenario);
  const auto u = SwingDownControls(60);
  const RolloutResult r = Rollout(dut, StackState(scenario->start()), u, {});
  REQUIRE(r.numerical_error_interval == -1);
  bool far = false, near = false, touching = false;
  for (const IntervalReport& report : r.reports) {
    const bool in_range = std::any_of(report.pair_in_range.begin(), report.pair_in_range.end(), [](char c) { return c; });
    // A pair in range has a MuJoCo distance (at most the detection range); none in range: infinity.
    CHECK(std::isfinite(report.nearest_pair_distance) == in_range);
    if (!in_range) far = true;
    if (in_range && report.nearest_pair_distance > 0.0) near = true;
    if (report.surfaces_in_contact != 0) {
      CHECK(report.nearest_pair_distance <= 0.0);  // really in contact: dist ≤ 0
      touching = true;
    }
  }
  CHECK(far);  // the rollout covered free flight, a near miss and contact
  CHECK(near);
  CHECK(touching);
}
