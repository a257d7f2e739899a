#include "core/search/bracing_refinement.h"

#include <algorithm>
#include <memory>

#include <catch2/catch.hpp>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/static_torque.h"
#include "test_paths.h"

using namespace insat;

namespace {

// A plan that holds the start for `intervals`: the free-space gravity torque G(q) with a PD of
// bandwidth 10 rad/s (M(q)-scaled) on the drift, as realized in plain MuJoCo. It validates (the
// open-loop replay of realized torques is the same rollout) and, where the start rests on a
// surface, touches it without leaning on it.
Trajectory HoldWithGravityTorque(ContactDynamics& dynamics, int intervals) {
  const Scenario& scenario = dynamics.scenario();
  const mjModel& m = scenario.model();
  const int n = scenario.dof();
  MjDataPtr data = MakeData(m);
  const Eigen::VectorXd q0 = scenario.start().q;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  const Eigen::VectorXd g = InverseDynamics(m, *data, q0, zero, zero);  // G(q0), with M(q0) in data->qM
  std::vector<mjtNum> dense(static_cast<size_t>(n) * n);
  mj_fullM(&m, dense.data(), data->qM);
  const Eigen::Map<const Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(dense.data(), n, n);
  const double w = 10.0;
  Trajectory t;
  t.dt = dynamics.control_interval();
  t.x.push_back(StackState(scenario.start()));
  DynamicsMemory memory = dynamics.InitialMemory();
  Eigen::VectorXd next;
  for (int i = 0; i < intervals; ++i) {
    const Eigen::VectorXd& x = t.x.back();
    t.u.push_back(g + M * (w * w * (q0 - x.head(n)) - 2.0 * w * x.tail(n)));
    dynamics.Step(x, t.u.back(), {}, memory, next);
    t.x.push_back(next);
  }
  return t;
}

}  // namespace

TEST_CASE("bracing refinement lets the shelf carry the payload of a plan resting on it", "[bracing_refinement]") {
  // gen3_cabinets starts with the 2.5 kg payload resting on shelf A (0.3 mm into the board).
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath("gen3_cabinets")));
  ContactDynamics dynamics(scenario);
  const Trajectory plan = HoldWithGravityTorque(dynamics, 50);
  const SegmentTarget hold{scenario->start().q, scenario->start().qd, 10};
  const ValidationReport before = ValidateTrajectory(dynamics, plan.state(0), plan.u, hold);
  INFO(before.message);
  REQUIRE(before.feasible);
  REQUIRE(before.replay.contact_fraction() == Approx(1.0));  // touching the board throughout

  const BracingRefinementResult r = RefineBracing(dynamics, plan, hold);
  INFO("effort " << r.effort_before << " -> " << r.effort_after << ", " << r.braced_phases << " kept of " << r.phases
                 << " phases; " << r.validation.message);
  REQUIRE(r.phases == 1);
  CHECK(r.braced_phases >= 1);
  // Validated like any plan: replayed open loop in plain MuJoCo, every limit, the start held.
  const ValidationReport again = ValidateTrajectory(dynamics, plan.state(0), r.trajectory.u, hold);
  CHECK(again.feasible);
  CHECK(r.validation.feasible);
  CHECK(r.effort_after == Approx(again.replay.cost.effort));
  // The board carries the payload: the shoulder (joint_2, the largest gravity load) needs much less.
  CHECK(r.effort_after < 0.8 * r.effort_before);
  const double shoulder_before = std::abs(plan.u.back()[1]), shoulder_after = std::abs(r.trajectory.u.back()[1]);
  CHECK(shoulder_after < 0.8 * shoulder_before);
  // Deterministic.
  const BracingRefinementResult twice = RefineBracing(dynamics, plan, hold);
  CHECK(twice.effort_after == r.effort_after);

  // A candidate test sees every validated, lower candidate: one that passes all changes nothing; one
  // that refuses the full blend (α = 1) makes each phase try its next α, and one that refuses all
  // leaves the plan as it was.
  std::vector<double> tested;
  const BracingRefinementResult passed =
      RefineBracing(dynamics, plan, hold, {}, {}, [&](ValidationReport& v) { tested.push_back(v.replay.cost.effort); });
  CHECK(passed.effort_after == r.effort_after);
  CHECK(passed.candidates_refused == 0);
  CHECK(static_cast<int>(tested.size()) == r.braced_phases);
  const double first = tested.front();  // the first kept candidate's effort, the full blend's
  const BracingRefinementResult backed_off = RefineBracing(dynamics, plan, hold, {}, {}, [&](ValidationReport& v) {
    if (v.replay.cost.effort <= first) {
      v.feasible = false;
      v.message = "refused";
    }
  });
  INFO("backed off: " << backed_off.effort_after << ", " << backed_off.candidates_refused << " refused");
  CHECK(backed_off.candidates_refused >= 1);
  CHECK(backed_off.braced_phases >= 1);
  CHECK(backed_off.effort_after > first);
  CHECK(backed_off.effort_after < r.effort_before);
  const BracingRefinementResult none = RefineBracing(dynamics, plan, hold, {}, {}, [](ValidationReport& v) { v.feasible = false; });
  CHECK(none.braced_phases == 0);
  CHECK(none.candidates_refused >= 1);
  CHECK(none.effort_after == r.effort_before);

  // Under a torque-step bound, tracked with the law that charges the step and a smoothed u_brace: the
  // refined plan still lets the board carry the payload, within the bound, and steps by less than with
  // the memoryless law.
  BracingRefinementOptions smooth;
  smooth.validation.torque_step_limit = 0.2;
  smooth.step_weight = 100.0;
  smooth.brace_smoothing = 0.1;
  const BracingRefinementResult s = RefineBracing(dynamics, plan, hold, smooth);
  BracingRefinementOptions clamped = smooth;
  clamped.step_weight = 0.0;
  clamped.brace_smoothing = 0.0;
  const BracingRefinementResult c = RefineBracing(dynamics, plan, hold, clamped);
  INFO("smooth: effort " << s.effort_before << " -> " << s.effort_after << ", step " << s.validation.max_torque_step_ratio
                         << "; clamped: " << c.effort_after << ", step " << c.validation.max_torque_step_ratio);
  CHECK(s.validation.feasible);
  CHECK(s.effort_after < 0.8 * s.effort_before);
  CHECK(s.validation.max_torque_step_ratio <= 0.2 + 1e-9);
  // The memoryless law on the same plan (only clamped at the bound) steps by more.
  CHECK(c.validation.feasible);
  CHECK(s.validation.max_torque_step_ratio < 0.8 * c.validation.max_torque_step_ratio);
}

TEST_CASE("bracing refinement leaves a plan in free space as it is, and refuses one that does not validate",
          "[bracing_refinement]") {
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath("gen3_cabinets_freespace")));
  ContactDynamics dynamics(scenario);
  const Trajectory plan = HoldWithGravityTorque(dynamics, 30);
  const SegmentTarget hold{scenario->start().q, scenario->start().qd, 10};
  const BracingRefinementResult r = RefineBracing(dynamics, plan, hold);
  CHECK(r.phases == 0);
  CHECK(r.braced_phases == 0);
  CHECK(r.effort_after == r.effort_before);
  CHECK(r.validation.feasible);
  REQUIRE(r.trajectory.u.size() == plan.u.size());
  for (size_t i = 0; i < plan.u.size(); ++i) CHECK(r.trajectory.u[i] == plan.u[i]);

  Trajectory falling = plan;  // no torque: the arm falls
  for (auto& u : falling.u) u.setZero();
  falling.x = Rollout(dynamics, StackState(scenario->start()), falling.u).x;
  CHECK_THROWS_WITH(RefineBracing(dynamics, falling, hold), Catch::Contains("does not validate"));

  BracingRefinementOptions bad;
  bad.blend = {1.5};
  CHECK_THROWS_WITH(RefineBracing(dynamics, plan, hold, bad), Catch::Contains("blend"));
}
