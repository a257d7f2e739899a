#include "core/optimization/inverse_dynamics_optimizer.h"

#include <cmath>
#include <stdexcept>

#include <catch2/catch.hpp>

#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/static_torque.h"
#include "test_paths.h"

using namespace insat;

namespace {
std::shared_ptr<const Scenario> Load(const std::string& model) {
  return std::make_shared<const Scenario>(Scenario::Load(test::TestModelPath(model)));
}
// The two-link arm brought down onto the table by a PD law toward a pose below its top (a smoothstep
// in 1 s, which the arm cannot follow: its shoulder cannot hold the payload, and it falls): the payload
// box lands hard and rests on the table, pressed onto it. The law's torques (within the limits) are the
// plan: replayed open loop, they do the same (x is left for the optimizer's reference).
Trajectory PressOntoTable(const std::shared_ptr<const Scenario>& scenario, int intervals) {
  ContactDynamics dynamics(scenario);
  const int n = scenario->dof();
  const Eigen::Vector2d from = scenario->start().q, to(-0.45, 0.0);
  Trajectory plan;
  plan.dt = dynamics.control_interval();
  Eigen::VectorXd x = StackState(scenario->start()), next;
  DynamicsMemory memory = dynamics.InitialMemory();
  for (int k = 0; k < intervals; ++k) {
    const double t = std::min(1.0, k * plan.dt / 1.0);
    const Eigen::Vector2d target = from + (t * t * (3.0 - 2.0 * t)) * (to - from);
    const Eigen::VectorXd u = (30.0 * (target - x.head(n)) - 5.0 * x.tail(n))
                                  .cwiseMax(-scenario->limits().torque)
                                  .cwiseMin(scenario->limits().torque);
    plan.u.push_back(u);
    dynamics.Step(x, u, {}, memory, next);
    x = next;
  }
  plan.x.assign(intervals + 1, Eigen::VectorXd::Zero(2 * n));
  return plan;
}
// The pendulum hanging at rest, rocked by a torque wiggle (open loop, for 1.2 s, then 10 intervals at
// rest torque): a plan within every limit whose effort a stiller motion lowers.
Trajectory WiggleAtStart(int intervals) {
  Trajectory plan;
  plan.dt = 0.02;
  for (int k = 0; k < intervals; ++k) {
    plan.u.push_back(Eigen::VectorXd::Constant(1, k < intervals - 10 ? 0.6 * std::sin(2.0 * M_PI * k / 25.0) : 0.0));
  }
  plan.x.assign(intervals + 1, Eigen::VectorXd::Zero(2));
  return plan;
}
}  // namespace

TEST_CASE("inverse dynamics on MuJoCo's timestep grid gives back the torques of a replay through contact", "[inverse-dynamics]") {
  auto scenario = Load("two_link_table");
  InverseDynamicsOptimizer dut(scenario);
  const Trajectory plan = PressOntoTable(scenario, 80);
  const std::vector<Eigen::VectorXd> q = dut.ReplayPositions(plan);
  REQUIRE(q.size() == 80u * 10u + 1u);
  // The payload comes down onto the table top and stays there, short of the pose the law asks for.
  CHECK(q.back()[0] < q.front()[0] - 0.3);
  CHECK(q.back()[0] > -0.45 + 0.05);
  InverseDynamicsOptions options;
  options.max_iterations = 0;
  const InverseDynamicsResult r = dut.Optimize(plan, 10, options);
  // ID(q_s, v_s, a_s) with MuJoCo's own contacts reproduces the applied torques (MuJoCo's forward
  // solver converges to its tolerance, hence not to the bit), though the box lands and rests on the table.
  CHECK(r.consistency_before < 0.02);
  // …and the table carries load: without its contacts the same motion needs other torques.
  MjModelPtr free_space = CopyModel(scenario->model());
  free_space->opt.disableflags |= mjDSBL_CONTACT;
  MjDataPtr data = MakeData(*free_space);
  double free_space_miss = 0.0;
  const double h = scenario->model().opt.timestep;
  for (size_t s = 1; s + 1 < q.size(); ++s) {
    const Eigen::VectorXd v = (q[s] - q[s - 1]) / h, a = ((q[s + 1] - q[s]) / h - v) / h;
    const Eigen::VectorXd id = MujocoInverseDynamics(*free_space, *data, q[s], v, a);
    free_space_miss = std::max(free_space_miss, (id - plan.u[s / 10]).cwiseQuotient(scenario->limits().torque).cwiseAbs().maxCoeff());
  }
  CHECK(free_space_miss > 0.5);
  CHECK(r.reference.u == plan.u);
  CHECK(r.reference.x.front().head(2) == scenario->start().q);
  CHECK(r.reference.x[40].head(2) == q[400]);
}

TEST_CASE("the inverse-dynamics optimizer lowers the effort of a plan and keeps its dynamics", "[inverse-dynamics]") {
  auto scenario = Load("pendulum");
  InverseDynamicsOptimizer dut(scenario);
  const Trajectory plan = WiggleAtStart(60);
  InverseDynamicsOptions options;
  options.max_iterations = 40;
  const InverseDynamicsResult r = dut.Optimize(plan, 10, options);
  INFO(r.ipopt_status << ": effort " << r.effort_before << " -> " << r.effort_after << ", consistency "
                      << r.consistency_before << " -> " << r.consistency_after);
  CHECK(r.iterations > 0);
  CHECK(r.consistency_before < 1e-6);  // free space: mj_inverse inverts MuJoCo's step exactly
  CHECK(r.effort_after < 0.97 * r.effort_before);
  CHECK(r.consistency_after < 0.02);
  // Within its bounds: the tube, the torque box.
  const std::vector<Eigen::VectorXd> q0 = dut.ReplayPositions(plan);
  for (size_t s = 0; s < r.q.size(); ++s) CHECK((r.q[s] - q0[s]).cwiseAbs().maxCoeff() <= options.tube + 1e-9);
  for (const Eigen::VectorXd& u : r.reference.u) {
    CHECK(u.cwiseQuotient(scenario->limits().torque).cwiseAbs().maxCoeff() <= options.torque_fraction + 1e-6);
  }
  // The start and the hold do not move.
  CHECK(r.q.front() == q0.front());
  CHECK(r.q.back() == q0.back());
}

TEST_CASE("with its contacts smoothed, the steps whose torques the inverse dynamics misses stay the plan's", "[inverse-dynamics]") {
  auto scenario = Load("two_link_table");
  InverseDynamicsOptimizer dut(scenario);
  const Trajectory plan = PressOntoTable(scenario, 80);
  InverseDynamicsOptions options;
  options.max_iterations = 5;
  options.contact_smoothing = 0.01;  // the landing's forces differ from the scenario's
  options.freeze_mismatch = 0.05;
  options.freeze_window = 3;
  const InverseDynamicsResult r = dut.Optimize(plan, 10, options);
  INFO(r.ipopt_status << ": " << r.frozen_steps << " steps frozen");
  CHECK(r.frozen_steps > 0);
  CHECK(r.frozen_steps < 70 * 10);
  // A frozen interval keeps the plan's torque; the steps before the table is touched are free.
  int kept = 0;
  for (size_t k = 0; k < plan.u.size(); ++k) kept += r.reference.u[k] == plan.u[k];
  CHECK(kept >= r.frozen_steps / 10);
  options.freeze_mismatch = 0.0;
  CHECK(dut.Optimize(plan, 10, options).frozen_steps == 0);
}

TEST_CASE("the inverse-dynamics optimizer refuses bad options and plans", "[inverse-dynamics]") {
  auto scenario = Load("two_link_table");
  InverseDynamicsOptimizer dut(scenario);
  InverseDynamicsOptions bad;
  bad.tube = 0.0;
  CHECK_THROWS_AS(bad.Validate(), std::invalid_argument);
  bad = {};
  bad.contact_smoothing = 1.0;
  CHECK_THROWS_AS(bad.Validate(), std::invalid_argument);
  Trajectory plan = PressOntoTable(scenario, 20);
  CHECK_THROWS_AS(dut.Optimize(plan, 0, {}), std::invalid_argument);  // no hold
  plan.dt = 0.015;  // not a multiple of the 2 ms timestep
  CHECK_THROWS_AS(dut.Optimize(plan, 5, {}), std::invalid_argument);
}
