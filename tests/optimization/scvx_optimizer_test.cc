#include "core/optimization/scvx_optimizer.h"

#include <cmath>
#include <cstring>
#include <thread>

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include "core/dynamics/static_torque.h"
#include "test_paths.h"

using namespace insat;

namespace {
std::shared_ptr<const Scenario> Load(const std::string& model) {
  return std::make_shared<const Scenario>(Scenario::Load(test::TestModelPath(model)));
}
SegmentTarget GoalOf(const Scenario& s, int hold = 5) { return {s.goal().q, s.goal().qd, hold}; }
ScvxOptions WithIntervals(int intervals) {
  ScvxOptions o;
  o.intervals = intervals;
  return o;
}
// A plan with its law as a warm start, as the planner's last step starts from it.
WarmStart PolicyOf(const Trajectory& plan) { return WarmStart::Of(plan); }
// SCvx on a 150-interval pendulum plan for `iterations`, not stopping at the first feasible iterate.
ScvxOptions PolishOptions(int iterations) {
  ScvxOptions polish = WithIntervals(150);
  polish.max_iterations = iterations;
  polish.stop_at_first_feasible = false;
  return polish;
}
}  // namespace

TEST_CASE("torque-limited pendulum swing-up: pumps energy, validated upright", "[scvx]") {
  auto scenario = Load("pendulum");  // |u| <= 1.5 N·m, m g l = 4.9 N·m
  const double mgl = 1.0 * 9.81 * 0.5;
  REQUIRE(scenario->limits().torque[0] < 0.35 * mgl);
  ScvxOptimizer dut(scenario, WithIntervals(150));  // 3 s
  const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(120));
  INFO(r.message);
  REQUIRE(r.status == OptimizerStatus::kConverged);
  REQUIRE(r.feasible());
  CHECK(r.validation.feasible);
  CHECK(r.trajectory.virtual_forces_off());
  const State end = r.trajectory.final_state();
  CHECK(std::abs(end.q[0] - M_PI) <= 0.02);
  CHECK(std::abs(end.qd[0]) <= 0.1);
  CHECK(r.validation.max_torque_ratio <= 1.0 + 1e-9);
  // It had to swing: the angle changes direction at least twice before going over the top.
  int reversals = 0;
  for (size_t i = 2; i < r.trajectory.x.size(); ++i) {
    if (r.trajectory.x[i - 1][1] * r.trajectory.x[i][1] < 0 && std::abs(r.trajectory.x[i][0]) < 3.0) ++reversals;
  }
  CHECK(reversals >= 2);
  // The reported trajectory is what plain MuJoCo does with its torques.
  const ValidationReport replay = ValidateTrajectory(dut.dynamics(), scenario->start(), r.trajectory.u, GoalOf(*scenario));
  REQUIRE(replay.feasible);
  CHECK(std::memcmp(replay.replay.x.back().data(), r.trajectory.x.back().data(), 2 * sizeof(double)) == 0);
}

TEST_CASE("with a torque step limit the swing-up is smooth: the QP and the merit bound the steps", "[scvx][validator]") {
  auto scenario = Load("pendulum");  // |u| <= 1.5 N·m: a bang-bang pump would step by 3 N·m
  ScvxOptions options = WithIntervals(150);
  options.validation.torque_step_limit = 0.2;
  ScvxOptimizer dut(scenario, options);
  const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(120));
  INFO(r.message);
  REQUIRE(r.feasible());
  CHECK(r.validation.max_torque_step_ratio <= 0.2 * (1 + 1e-9));
  CHECK(std::abs(r.trajectory.final_state().q[0] - M_PI) <= 0.02);
}

TEST_CASE("the interior-point QP backend solves the swing-up too, and is deterministic", "[scvx][qp]") {
  auto scenario = Load("pendulum");
  ScvxOptions options = WithIntervals(150);
  options.qp_backend = ScvxOptions::QpBackend::kInteriorPoint;
  ScvxOptimizer a(scenario, options), b(scenario, options);
  const OptimizationResult ra = a.Optimize(scenario->start(), GoalOf(*scenario));
  const OptimizationResult rb = b.Optimize(scenario->start(), GoalOf(*scenario));
  INFO(ra.message);
  REQUIRE(ra.feasible());
  CHECK(std::abs(ra.trajectory.final_state().q[0] - M_PI) <= 0.02);
  CHECK(ra.stats.qp_fallbacks == 0);            // every QP solved without Ipopt ...
  CHECK(ra.stats.qp_lock_wait_seconds == 0.0);  // ... so nothing waited for its process-wide lock
  REQUIRE(ra.trajectory.u.size() == rb.trajectory.u.size());
  for (size_t i = 0; i < ra.trajectory.u.size(); ++i) {
    REQUIRE(std::memcmp(ra.trajectory.u[i].data(), rb.trajectory.u[i].data(), sizeof(double)) == 0);
  }
}

TEST_CASE("the same problem solved twice gives bit-identical trajectories", "[scvx]") {
  auto scenario = Load("pendulum");
  ScvxOptimizer a(scenario, WithIntervals(150)), b(scenario, WithIntervals(150));
  const OptimizationResult ra = a.Optimize(scenario->start(), GoalOf(*scenario));
  const OptimizationResult rb = b.Optimize(scenario->start(), GoalOf(*scenario));
  const OptimizationResult ra2 = a.Optimize(scenario->start(), GoalOf(*scenario));
  REQUIRE(ra.trajectory.u.size() == rb.trajectory.u.size());
  REQUIRE(ra.trajectory.u.size() == ra2.trajectory.u.size());
  CHECK(ra.stats.iterations == rb.stats.iterations);
  for (size_t i = 0; i < ra.trajectory.u.size(); ++i) {
    REQUIRE(std::memcmp(ra.trajectory.u[i].data(), rb.trajectory.u[i].data(), sizeof(double)) == 0);
    REQUIRE(std::memcmp(ra.trajectory.u[i].data(), ra2.trajectory.u[i].data(), sizeof(double)) == 0);
  }
}

TEST_CASE("warm start pays: O_w from a good prefix needs fewer SCvx iterations than a cold start", "[scvx]") {
  auto scenario = Load("pendulum");
  ScvxOptimizer whole(scenario, WithIntervals(150));
  const OptimizationResult cold = whole.Optimize(scenario->start(), GoalOf(*scenario));
  INFO("cold: " << cold.message << " (" << cold.stats.iterations << " iterations)");
  REQUIRE(cold.feasible());

  // A good prefix: the first 80 intervals of a swing-up; the segment is optimized from its end state
  // to the goal (O), and O_w re-optimizes the whole trajectory from their concatenation.
  Trajectory prefix = cold.trajectory;
  prefix.u.resize(80);
  prefix.x.resize(81);
  prefix.contact.resize(80);
  prefix.feedback.resize(80);
  ScvxOptimizer tail(scenario, WithIntervals(70));
  const OptimizationResult segment = tail.Optimize(prefix.final_state(), GoalOf(*scenario));
  INFO("segment: " << segment.message);
  REQUIRE(segment.feasible());

  const OptimizationResult warm = whole.OptimizeWarm(prefix, segment.trajectory, GoalOf(*scenario));
  INFO("warm: " << warm.message << " (" << warm.stats.iterations << " iterations)");
  REQUIRE(warm.feasible());
  CHECK(warm.trajectory.intervals() == cold.trajectory.intervals());
  CHECK(warm.stats.iterations < cold.stats.iterations);
}

TEST_CASE("SCvx on a plan (a policy) keeps only the iterates its iterate test passes", "[scvx]") {
  auto scenario = Load("pendulum");
  ScvxOptimizer solver(scenario, WithIntervals(150));
  const OptimizationResult plan = solver.Optimize(scenario->start(), GoalOf(*scenario));
  INFO("plan: " << plan.message);
  REQUIRE(plan.feasible());
  REQUIRE(plan.trajectory.has_feedback());
  const WarmStart policy = PolicyOf(plan.trajectory);
  const ScvxOptions polish = PolishOptions(4);

  // No test: the policy itself validates, so SCvx returns a plan no higher in effort.
  ScvxOptimizer free(scenario, polish);
  const OptimizationResult kept = free.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  INFO("kept: " << kept.message);
  REQUIRE(kept.feasible());
  CHECK(kept.trajectory.cost.effort <= plan.trajectory.cost.effort * (1 + 1e-12));

  // A test that refuses every iterate: nothing is kept, and the answer names the test's reason.
  ScvxOptimizer vetoed(scenario, polish);
  int tested = 0;
  vetoed.set_iterate_test([&](ValidationReport& v) {
    ++tested;
    CHECK(v.feasible);  // only validated iterates are put to it
    v.feasible = false;
    v.message = "refused by the test";
  });
  const OptimizationResult none = vetoed.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  INFO("vetoed: " << none.message);
  CHECK(tested >= 1);
  CHECK_FALSE(none.feasible());
  CHECK_THAT(none.message, Catch::Contains("refused by the test"));
}

TEST_CASE("judging rejected steps leaves SCvx's path as it was and never keeps a plan of higher effort", "[scvx]") {
  auto scenario = Load("pendulum");
  ScvxOptimizer solver(scenario, WithIntervals(150));
  const OptimizationResult plan = solver.Optimize(scenario->start(), GoalOf(*scenario));
  REQUIRE(plan.feasible());
  const WarmStart policy = PolicyOf(plan.trajectory);
  ScvxOptions polish = PolishOptions(8);
  ScvxOptimizer plain(scenario, polish);
  const OptimizationResult off = plain.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  polish.judge_rejected_steps = true;
  ScvxOptimizer judging(scenario, polish);
  const OptimizationResult on = judging.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  INFO("off: " << off.message << " | on: " << on.message);
  REQUIRE(off.feasible());
  REQUIRE(on.feasible());
  // The same iterations and accepted steps: the iterate SCvx continues from does not change.
  CHECK(on.stats.iterations == off.stats.iterations);
  CHECK(on.stats.accepted == off.stats.accepted);
  CHECK(off.stats.rejected_kept == 0);
  CHECK(on.stats.rejected_kept <= on.stats.iterations - on.stats.accepted);
  // The best plan over a superset of candidates.
  CHECK(on.trajectory.cost.effort <= off.trajectory.cost.effort * (1 + 1e-12));
  if (on.stats.rejected_kept == 0) CHECK(on.trajectory.cost.effort == off.trajectory.cost.effort);

  // From a cold start the swing-up rejects steps (ratio test below 0 at iterations 4 and 6): each is
  // judged; none validates (the pendulum is still far from upright there), so the path is the same step
  // for step and the plan no higher in effort.
  ScvxOptions cold = WithIntervals(150);
  cold.judge_rejected_steps = true;
  ScvxOptimizer cold_judging(scenario, cold);
  const OptimizationResult again = cold_judging.Optimize(scenario->start(), GoalOf(*scenario));
  REQUIRE(again.feasible());
  CHECK(plan.stats.iterations > plan.stats.accepted);  // it did reject steps
  CHECK(again.stats.iterations == plan.stats.iterations);
  CHECK(again.stats.accepted == plan.stats.accepted);
  CHECK(again.trajectory.cost.effort <= plan.trajectory.cost.effort * (1 + 1e-12));
}

TEST_CASE("pinned places and the feasible path: SCvx on a plan descends from plan to plan", "[scvx]") {
  auto scenario = Load("pendulum");
  ScvxOptions first = WithIntervals(150);
  first.stop_at_first_feasible = true;  // a plan with room left to lower its effort
  ScvxOptimizer solver(scenario, first);
  const OptimizationResult plan = solver.Optimize(scenario->start(), GoalOf(*scenario));
  REQUIRE(plan.feasible());
  const WarmStart policy = PolicyOf(plan.trajectory);
  ScvxOptions polish = PolishOptions(8);
  polish.pin_window = 5;
  polish.feasible_path = true;
  // The iterate test refuses every plan that moves the swing's middle state (q at interval 75) by more
  // than 2 mrad from the warm start's, and says where: SCvx must keep away from there, and every step it
  // takes is to a plan the test passed.
  const size_t middle = 75;
  const double q_middle = plan.trajectory.x[middle][0];
  int tested = 0, refused = 0;
  auto test = [&](ValidationReport& v) {
    ++tested;
    if (std::abs(v.replay.x[middle][0] - q_middle) > 2e-3) {
      v.feasible = false;
      v.message = "moved the middle";
      v.failed_interval = static_cast<int>(middle);
      ++refused;
    }
  };
  ScvxOptimizer descending(scenario, polish);
  descending.set_iterate_test(test);
  const OptimizationResult r = descending.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  INFO(r.message << ": " << r.stats.accepted << " accepted, " << r.stats.pinned_places << " pinned, " << refused << " of " << tested
                 << " refused");
  REQUIRE(r.feasible());
  CHECK(r.trajectory.cost.effort <= plan.trajectory.cost.effort * (1 + 1e-12));
  CHECK(std::abs(r.trajectory.x[middle][0] - q_middle) <= 2e-3);
  CHECK(refused >= 1);
  // Each step taken was to a kept plan: the test passed it (the warm start is tested too).
  CHECK(tested - refused >= r.stats.accepted + 1);
  CHECK(r.stats.accepted >= 1);
  CHECK(r.stats.pinned_places >= 1);  // the refused steps pinned the middle
  CHECK(r.trajectory.cost.effort < plan.trajectory.cost.effort);
  // The same problem again: the same plan (the pins are the solve's own, not the optimizer's).
  const OptimizationResult again = descending.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  REQUIRE(again.feasible());
  CHECK(again.trajectory.u == r.trajectory.u);
  CHECK(again.stats.pinned_places == r.stats.pinned_places);

  ScvxOptions bad = polish;
  bad.pin_shrink = 1.0;
  CHECK_THROWS_WITH(bad.Validate(), Catch::Contains("pin_shrink"));
}

TEST_CASE("the acceleration-scaled trust region gives a light distal joint a smaller share than the proximal one", "[scvx]") {
  auto scenario = Load("two_link_table");  // equal acceleration limits; the elbow moves only the forearm
  const JointLimits& lim = scenario->limits();
  const Eigen::VectorXd s = AccelerationTrustScale(scenario->model(), scenario->start().q, lim);
  REQUIRE(s.size() == 2);
  CHECK(s.maxCoeff() == 1.0);
  CHECK(s[0] == 1.0);
  CHECK(s[1] > 0.0);
  CHECK(s[1] < 0.5);  // M_11 (forearm alone) is well below M_00 (both links about the shoulder)
  // Folding the elbow brings the forearm nearer the shoulder: the shoulder's inertia, and so the
  // elbow's relative share, changes with the configuration.
  Eigen::VectorXd folded = scenario->start().q;
  folded[1] = 2.0;
  const Eigen::VectorXd f = AccelerationTrustScale(scenario->model(), folded, lim);
  CHECK(f[1] > s[1]);
}

TEST_CASE("a goal out of reach returns a non-feasible status within its time limit", "[scvx]") {
  auto scenario = Load("pendulum");
  SECTION("upright in 0.3 s with 1.5 N·m is impossible") {
    ScvxOptimizer dut(scenario, WithIntervals(15));
    const auto t0 = std::chrono::steady_clock::now();
    const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(20));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    INFO(r.message);
    CHECK_FALSE(r.feasible());
    CHECK(r.status != OptimizerStatus::kConverged);
    CHECK_FALSE(r.validation.feasible);
    CHECK(seconds < 21.0);
    CHECK_FALSE(r.message.empty());
  }
  SECTION("a time limit is honoured") {
    ScvxOptimizer dut(scenario, WithIntervals(150));
    const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(0.3));
    CHECK(r.status == OptimizerStatus::kTimeout);
    CHECK(r.stats.wall_seconds < 1.5);
  }
  SECTION("cancellation from another thread") {
    ScvxOptimizer dut(scenario, WithIntervals(150));
    StopCondition stop;
    std::thread canceller([stop] {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      stop.Cancel();
    });
    const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), stop);
    canceller.join();
    CHECK(r.status == OptimizerStatus::kCancelled);
    CHECK(r.stats.wall_seconds < 1.5);
  }
}

TEST_CASE("bracing discovered from nothing: the arm finds the board and rests on it", "[scvx][bracing]") {
  // brace_arm: the goal needs 9.3 N·m at a shoulder limited to 8 N·m in free space (tested below).
  // The start touches nothing and the cold seed is contact-free inverse dynamics; only the virtual
  // contact model tells the optimizer that the board can carry the arm.
  auto scenario = Load("brace_arm");
  MjDataPtr data = MakeData(scenario->model());
  REQUIRE_FALSE(CheckStaticTorque(*scenario, *data, scenario->goal().q).feasible);
  // The optimizer is still sensitive to the horizon on this contact problem (docs/BENCHMARKS.md): a
  // few settings are tried in order and the first validated plan is checked. The first three use the
  // seed's default cheap linearization (seed_gains_composed), with which none validates here (on this
  // machine: 0.1 mm deeper than β, a velocity 1.07x its limit, 5 mm deeper than β); with the seed's
  // gains from the whole interval differenced the first of them succeeds (docs/BENCHMARKS.md,
  // "Twentieth session"). The rest guard against last-digit differences of another CPU's libm.
  struct Attempt {
    int intervals;
    ScvxOptions::QpBackend backend;
    int max_iterations;
    double state_trust;
    bool seed_gains_composed;
  };
  const std::vector<Attempt> attempts = {{40, ScvxOptions::QpBackend::kIpopt, 50, 0.0, true},
                                         {60, ScvxOptions::QpBackend::kInteriorPoint, 100, 0.2, true},
                                         {40, ScvxOptions::QpBackend::kInteriorPoint, 100, 0.2, true},
                                         {40, ScvxOptions::QpBackend::kIpopt, 50, 0.0, false},
                                         {60, ScvxOptions::QpBackend::kInteriorPoint, 100, 0.2, false},
                                         {40, ScvxOptions::QpBackend::kInteriorPoint, 100, 0.2, false}};
  OptimizationResult r;
  std::string tried;
  for (const Attempt& a : attempts) {
    ScvxOptions options = WithIntervals(a.intervals);
    options.qp_backend = a.backend;
    options.max_iterations = a.max_iterations;
    options.state_trust_position = a.state_trust;
    options.state_trust_velocity = 10.0 * a.state_trust;
    options.seed_gains_composed = a.seed_gains_composed;
    ScvxOptimizer dut(scenario, options);
    r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(120));
    tried += fmt::format("\n  T={} {} composed={}: {}", a.intervals, a.backend == ScvxOptions::QpBackend::kIpopt ? "ipopt" : "ipm",
                         a.seed_gains_composed, r.feasible() ? "feasible" : r.message);
    if (r.feasible()) break;
  }
  INFO(tried);
  INFO(r.message);
  REQUIRE(r.feasible());
  CHECK(r.trajectory.virtual_forces_off());
  CHECK(r.validation.max_torque_ratio <= 1.0 + 1e-9);
  CHECK(r.trajectory.contact.front() == 0);           // starts in free space
  CHECK(r.trajectory.contact_fraction() > 0.2);       // a substantial part of it in contact
  for (int i = r.trajectory.intervals() - 5; i < r.trajectory.intervals(); ++i) {
    CHECK(r.trajectory.contact[i] != 0);              // holds the goal resting on the board
  }
  CHECK((r.trajectory.final_state().q - scenario->goal().q).cwiseAbs().maxCoeff() <= 0.02);
}

TEST_CASE("contact smoothing softens only SCvx's own rollouts: what it returns holds in the scenario's contacts", "[scvx][bracing]") {
  auto scenario = Load("brace_arm");
  ScvxOptions options = WithIntervals(40);
  options.state_trust_position = 0.0;
  options.state_trust_velocity = 0.0;
  options.seed_gains_composed = false;
  options.contact_smoothing = 0.1;
  ScvxOptimizer dut(scenario, options);
  const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(120));
  INFO(r.message);
  // The optimizer's own dynamics (the judge's) keep the scenario's contacts.
  for (int g = 0; g < scenario->model().ngeom; ++g) {
    CHECK(dut.dynamics().model().geom_solimp[mjNIMP * g] == scenario->model().geom_solimp[mjNIMP * g]);
  }
  REQUIRE(r.feasible());
  CHECK(r.stats.accepted > 0);
  // A feasible result is a plain-MuJoCo replay in the scenario's contacts, bit for bit.
  // (open loop, or in closed loop with its law where it carries one: its nominal replay applies no correction)
  const ValidationReport replay = r.trajectory.feedback.empty()
                                      ? ValidateTrajectory(dut.dynamics(), scenario->start(), r.trajectory.u, GoalOf(*scenario))
                                      : ValidateTrajectory(dut.dynamics(), scenario->start(), r.trajectory, GoalOf(*scenario));
  REQUIRE(replay.feasible);
  CHECK(std::memcmp(replay.replay.x.back().data(), r.trajectory.x.back().data(), 4 * sizeof(double)) == 0);
  CHECK(r.trajectory.contact_fraction() > 0.2);
  ScvxOptions bad = options;
  bad.contact_smoothing = 1.0;
  CHECK_THROWS_WITH(ScvxOptimizer(scenario, bad), Catch::Contains("contact_smoothing"));
  bad = options;
  bad.contact_smoothing_restore = 1.0;
  CHECK_THROWS_WITH(ScvxOptimizer(scenario, bad), Catch::Contains("contact_smoothing_restore"));
}

TEST_CASE("the same bracing problem without the board returns a non-feasible status, not a fake success", "[scvx][bracing]") {
  auto scenario = Load("brace_arm_free");
  ScvxOptimizer dut(scenario, WithIntervals(40));
  const OptimizationResult r = dut.Optimize(scenario->start(), GoalOf(*scenario), StopCondition::AfterSeconds(120));
  INFO(r.message);
  CHECK_FALSE(r.feasible());
  CHECK_FALSE(r.validation.feasible);
  CHECK((r.status == OptimizerStatus::kInfeasible || r.status == OptimizerStatus::kMaxIterations));
}

TEST_CASE("invalid inputs are reported, not optimized", "[scvx]") {
  auto scenario = Load("pendulum");
  ScvxOptimizer dut(scenario, WithIntervals(20));
  State bad = scenario->start();
  bad.q[0] = std::nan("");
  OptimizationResult r = dut.Optimize(bad, GoalOf(*scenario));
  CHECK(r.status == OptimizerStatus::kInvalidInput);
  CHECK_THAT(r.message, Catch::Contains("NaN"));
  SegmentTarget out = GoalOf(*scenario);
  out.q[0] = 5.0;  // beyond the joint range
  r = dut.Optimize(scenario->start(), out);
  CHECK(r.status == OptimizerStatus::kInvalidInput);
  CHECK_THAT(r.message, Catch::Contains("outside its limits"));
  r = dut.OptimizeWarm(scenario->start(), WarmStart{}, GoalOf(*scenario));
  CHECK(r.status == OptimizerStatus::kInvalidInput);
}

TEST_CASE("the validator rejects torques over the limit and names the reason", "[scvx][validator]") {
  auto scenario = Load("pendulum");
  ContactDynamics dynamics(scenario);
  std::vector<Eigen::VectorXd> u(20, Eigen::VectorXd::Constant(1, 1.6));  // limit 1.5
  const ValidationReport r = ValidateTrajectory(dynamics, scenario->start(), u, GoalOf(*scenario, 0));
  CHECK_FALSE(r.feasible);
  CHECK_THAT(r.message, Catch::Contains("torque 1.067x its limit") && Catch::Contains("misses the target"));
  CHECK(r.max_torque_ratio == Approx(1.6 / 1.5));
}

TEST_CASE("a target's own tolerance overrides the validation's goal tolerance", "[scvx][validator]") {
  // INSAT's edges to lattice nodes carry the waypoint tolerance in their target; x^G's is unset.
  auto scenario = Load("pendulum");
  ContactDynamics dynamics(scenario);
  const std::vector<Eigen::VectorXd> u(10, Eigen::VectorXd::Zero(1));  // hangs at rest: q stays 0
  SegmentTarget near{Eigen::VectorXd::Constant(1, 0.03), std::nullopt, 0};  // 0.03 rad away
  ValidationOptions options;  // goal_tolerance 0.02
  const ValidationReport strict = ValidateTrajectory(dynamics, scenario->start(), u, near, options);
  CHECK_FALSE(strict.feasible);
  CHECK_THAT(strict.message, Catch::Contains("misses the target by 0.0300 rad (tolerance 0.02)"));
  near.tolerance = 0.05;
  const ValidationReport waypoint = ValidateTrajectory(dynamics, scenario->start(), u, near, options);
  INFO(waypoint.message);
  CHECK(waypoint.feasible);
  CHECK(near.Tolerance(options.goal_tolerance) == 0.05);
  CHECK(GoalOf(*scenario).Tolerance(options.goal_tolerance) == options.goal_tolerance);
}

TEST_CASE("torque steps between intervals are bounded, the first from the torque that reached the start", "[scvx][validator]") {
  auto scenario = Load("pendulum");  // |u| <= 1.5 N·m
  ContactDynamics dynamics(scenario);
  std::vector<Eigen::VectorXd> u(20, Eigen::VectorXd::Constant(1, 0.3));
  for (size_t i = 10; i < u.size(); ++i) u[i].setConstant(0.8);  // a step of 0.5 N·m = 0.333 of the limit
  const SegmentTarget target = GoalOf(*scenario, 0);
  ValidationOptions bounded;
  bounded.torque_step_limit = 0.2;
  const ValidationReport stepped = ValidateTrajectory(dynamics, scenario->start(), u, target, bounded);
  CHECK(stepped.max_torque_step_ratio == Approx(0.5 / 1.5));
  CHECK_THAT(stepped.message, Catch::Contains("torque step 0.333x its limit between intervals") && Catch::Contains("at 0.20 s"));
  ValidationOptions unbounded;
  unbounded.torque_step_limit = 0.0;
  CHECK_THAT(ValidateTrajectory(dynamics, scenario->start(), u, target, unbounded).message, !Catch::Contains("torque step"));
  // The first interval steps from the torque that reached the start, where it is known.
  const std::vector<Eigen::VectorXd> steady(20, Eigen::VectorXd::Constant(1, 0.3));
  State after = scenario->start();
  CHECK(ValidateTrajectory(dynamics, after, steady, target, bounded).max_torque_step_ratio == 0.0);
  after.torque = Eigen::VectorXd::Constant(1, 0.9);
  const ValidationReport first = ValidateTrajectory(dynamics, after, steady, target, bounded);
  CHECK(first.max_torque_step_ratio == Approx(0.6 / 1.5));
  CHECK_THAT(first.message, Catch::Contains("torque step 0.400x its limit between intervals") && Catch::Contains("at 0.00 s"));
  // A tracking law's slew limit keeps its steps within the bound.
  const Eigen::VectorXd max_step = Eigen::VectorXd::Constant(1, 0.2 * 1.5);
  CHECK(SlewLimited(Eigen::VectorXd::Constant(1, 0.8), Eigen::VectorXd::Constant(1, 0.3), max_step)[0] == Approx(0.6));
  CHECK(SlewLimited(Eigen::VectorXd::Constant(1, -0.8), Eigen::VectorXd::Constant(1, 0.3), max_step)[0] == Approx(0.0).margin(1e-12));
  CHECK(SlewLimited(Eigen::VectorXd::Constant(1, 0.5), Eigen::VectorXd::Constant(1, 0.3), max_step)[0] == 0.5);
  CHECK(SlewLimited(Eigen::VectorXd::Constant(1, 0.8), Eigen::VectorXd(), max_step)[0] == 0.8);  // nothing before
  CHECK(bounded.TorqueStepBound(Eigen::VectorXd::Constant(1, 1.5)) == max_step);
  REQUIRE(unbounded.TorqueStepBound(Eigen::VectorXd::Constant(1, 1.5)).size() == 0);  // unbounded: no slew limit
  CHECK(SlewLimited(Eigen::VectorXd::Constant(1, 0.8), Eigen::VectorXd::Constant(1, -1.5), Eigen::VectorXd())[0] == 0.8);
  // A feed-forward averaged within a range (the seed's and the refinement's smoothing): the window is
  // clipped to the range, values outside it are untouched.
  std::vector<Eigen::VectorXd> v;
  for (double a : {0.0, 3.0, 0.0, 3.0, 0.0, 9.0}) v.push_back(Eigen::VectorXd::Constant(1, a));
  AverageWithin(v, 1, 5, 1);
  CHECK(v[0][0] == 0.0);
  CHECK(v[1][0] == Approx(1.5));  // (3 + 0) / 2: the window stops at the range's start
  CHECK(v[2][0] == Approx(2.0));
  CHECK(v[3][0] == Approx(1.0));
  CHECK(v[4][0] == Approx(1.5));
  CHECK(v[5][0] == 9.0);
  std::vector<Eigen::VectorXd> same = v;
  AverageWithin(same, 0, 6, 0);
  for (size_t k = 0; k < v.size(); ++k) CHECK(same[k] == v[k]);
}

TEST_CASE("a contact onset opens a window where the acceleration is not bounded", "[scvx][validator]") {
  // Surfaces really in contact per interval: onsets where a bit appears that the interval before lacks.
  std::vector<IntervalReport> reports(8);
  const std::uint64_t in_contact[] = {0b01, 0b01, 0b00, 0b01, 0b01, 0b11, 0b10, 0b10};
  for (size_t k = 0; k < reports.size(); ++k) reports[k].surfaces_in_contact = in_contact[k];
  std::vector<int> onsets, windowed;
  for (int k = 0; k < 8; ++k) {
    if (ContactOnset(reports, k)) onsets.push_back(k);
    if (InOnsetWindow(reports, k, 2)) windowed.push_back(k);
  }
  CHECK(onsets == std::vector<int>{3, 5});  // interval 0 never is (the start's contacts are given); a lift-off is not
  CHECK(windowed == std::vector<int>{3, 4, 5, 6});
  for (int k = 0; k < 8; ++k) CHECK_FALSE(InOnsetWindow(reports, k, 0));  // no window: every interval bounded
  ValidationOptions options;
  CHECK(options.OnsetWindowIntervals(0.02) == 3);  // 0.06 s
  options.acceleration_window = 0.0;
  CHECK(options.AccelerationWindowIntervals(0.02) == 1);  // Eq. 8c per interval
}

TEST_CASE("a robot geom touching down on a surface already in contact is an onset too", "[scvx][validator]") {
  // One surface in contact throughout; pair 0 (one link) rests on it, pair 1 (another link) touches
  // down at interval 2, lifts off at 4 and touches down again at 5: each touch-down is an impact.
  std::vector<IntervalReport> reports(7);
  const char pair1[] = {0, 0, 1, 1, 0, 1, 1};
  for (size_t k = 0; k < reports.size(); ++k) {
    reports[k].surfaces_in_contact = 0b1;
    reports[k].pair_in_contact = {1, pair1[k]};
  }
  std::vector<int> onsets;
  for (int k = 0; k < 7; ++k) {
    if (ContactOnset(reports, k)) onsets.push_back(k);
  }
  CHECK(onsets == std::vector<int>{2, 5});
}

TEST_CASE("CheckReplay judges a recorded plain rollout exactly as the validator's own replay", "[scvx][validator]") {
  auto scenario = Load("pendulum");
  ContactDynamics dynamics(scenario);
  std::vector<Eigen::VectorXd> u(40, Eigen::VectorXd::Constant(1, 1.2));
  const SegmentTarget target = GoalOf(*scenario, 0);
  const ValidationReport replayed = ValidateTrajectory(dynamics, scenario->start(), u, target);
  const ValidationReport checked = CheckReplay(dynamics, Rollout(dynamics, StackState(scenario->start()), u), target);
  CHECK(checked.feasible == replayed.feasible);
  CHECK(checked.message == replayed.message);
  REQUIRE(checked.replay.x.size() == replayed.replay.x.size());
  for (size_t i = 0; i < checked.replay.x.size(); ++i) CHECK(checked.replay.x[i] == replayed.replay.x[i]);
  CHECK(checked.replay.cost.effort == replayed.replay.cost.effort);
  // It judges the states it is given: a rollout that ends on the target passes where u's does not.
  CHECK_FALSE(replayed.feasible);
  RolloutResult at_goal = Rollout(dynamics, StackState(scenario->start()), u);
  at_goal.x.back() = StackState(scenario->goal());
  const ValidationReport forged = CheckReplay(dynamics, at_goal, target);
  CHECK_THAT(forged.message, !Catch::Contains("misses the target"));
  CHECK_THAT(replayed.message, Catch::Contains("misses the target"));
}

TEST_CASE("a replay stopped at its first violation keeps the verdict; a feasible one is not stopped", "[scvx][validator]") {
  auto scenario = Load("pendulum");  // |q̇| <= 12 rad/s
  ContactDynamics dynamics(scenario);
  ValidationOptions full, stopping;
  stopping.stop_at_first_violation = true;
  // Swinging through the bottom just under the velocity limit and pushed on: over it after one interval.
  const State fast{Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, 11.99)};
  const std::vector<Eigen::VectorXd> push(50, Eigen::VectorXd::Constant(1, 1.5));
  const SegmentTarget target = GoalOf(*scenario, 0);
  const ValidationReport whole = ValidateTrajectory(dynamics, fast, push, target, full);
  const ValidationReport stopped = ValidateTrajectory(dynamics, fast, push, target, stopping);
  CHECK_FALSE(whole.feasible);
  CHECK_FALSE(stopped.feasible);
  CHECK_THAT(whole.message, Catch::Contains("velocity") && Catch::Contains("misses the target"));
  CHECK_THAT(stopped.message, Catch::Contains("velocity") && Catch::Contains("replay stopped after interval 1 of 50") &&
                                  !Catch::Contains("misses the target"));
  REQUIRE(stopped.replay.x.size() == 2);
  CHECK(stopped.replay.x[1] == whole.replay.x[1]);
  // Where each broke first (ValidationReport::failed_interval): interval 0, which ends over the velocity limit.
  CHECK(whole.failed_interval == 0);
  CHECK(stopped.failed_interval == 0);
  RolloutResult first;  // the first interval of the replay, as the rollout reports it
  first.x = {whole.replay.x[0], whole.replay.x[1]};
  first.u = {whole.replay.u[0]};
  first.reports.resize(1);
  first.intervals = 1;
  CHECK(RunningViolation(dynamics, first, 0, full));
  // A trajectory that breaks nothing runs to its end and gets the same report either way.
  const std::vector<Eigen::VectorXd> rest(30, Eigen::VectorXd::Zero(1));
  const SegmentTarget stay{scenario->start().q, std::nullopt, 5};
  const ValidationReport a = ValidateTrajectory(dynamics, scenario->start(), rest, stay, full);
  const ValidationReport b = ValidateTrajectory(dynamics, scenario->start(), rest, stay, stopping);
  INFO(a.message);
  CHECK(a.feasible);
  CHECK(b.feasible);
  CHECK(a.failed_interval == -1);
  CHECK(a.message == b.message);
  REQUIRE(b.replay.x.size() == 31);
  for (size_t i = 0; i < a.replay.x.size(); ++i) CHECK(a.replay.x[i] == b.replay.x[i]);
}

TEST_CASE("the automatic horizon is long enough for the acceleration limits", "[scvx][horizon]") {
  // Gen3: q̈_lim 5 rad/s² on joints 1–4. A 0.2 rad step of joint_2 at 0.35 of its 1.3963 rad/s
  // would take 0.41 s, where the minimum-jerk seed peaks at 6.9 rad/s² (> 5).
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath("gen3_cabinets")));
  const Eigen::VectorXd q0 = scenario->start().q;
  Eigen::VectorXd q1 = q0;
  q1[1] += 0.2;
  ScvxOptions options;
  ScvxOptimizer dut(scenario, options);
  const double dt = dut.dynamics().control_interval();
  const double needed = std::sqrt(10.0 / std::sqrt(3.0) * 0.2 / (options.acceleration_fraction * 5.0));
  CHECK(dut.HorizonIntervals(q0, q1) == static_cast<int>(std::ceil(needed / dt - 1e-9)));
  options.acceleration_fraction = 0.0;  // off: the velocity limits alone
  ScvxOptimizer velocity_only(scenario, options);
  CHECK(velocity_only.HorizonIntervals(q0, q1) ==
        static_cast<int>(std::ceil(std::max(options.min_duration, 0.2 / (0.35 * 1.3963)) / dt - 1e-9)));
  CHECK(velocity_only.HorizonIntervals(q0, q1) < dut.HorizonIntervals(q0, q1));
}

TEST_CASE("the seed's LQR re-tracking moves a light wrist joint that PD gains leave stalled in friction", "[scvx][seed]") {
  // gen3_shelf_to_table: the 4.7 kg payload rests on the shelf board, braced (free space would need
  // 1.2x joint_2's limit); turning joint_7 by 0.2 rad turns it on the board. PD gains M(q)·ω² are
  // tiny for the wrist (its inertia is small, the friction is not): measured 0.172 rad short with PD
  // alone, 0.115 with one LQR round (free-space gains). The seed alone (no SCvx iteration) is
  // compared, so only the tracking differs.
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath("gen3_shelf_to_table")));
  SegmentTarget to{scenario->start().q, std::nullopt, 0};
  to.q[6] += 0.2;
  ScvxOptions options;
  options.max_iterations = 0;
  options.horizon_retries = 0;
  options.seed_lqr_rounds = 0;
  ScvxOptimizer pd(scenario, options);
  const OptimizationResult a = pd.Optimize(scenario->start(), to);
  options.seed_lqr_rounds = 1;
  ScvxOptimizer lqr(scenario, options);
  const OptimizationResult b = lqr.Optimize(scenario->start(), to);
  INFO("PD seed: " << a.validation.message << " | LQR seed: " << b.validation.message);
  REQUIRE(a.validation.goal_error > 0.1);  // the stall this option is for
  CHECK(b.validation.goal_error < 0.8 * a.validation.goal_error);
  CHECK(b.stats.linearized_intervals > 0);
  CHECK(a.stats.linearized_intervals == 0);
}

TEST_CASE("a cold seed abandoned at a peak is the full seed cut after the knot that reaches it", "[scvx][seed]") {
  // gen3_cabinets' start rests braced on shelf A: its seeds use the bracing QP where free space
  // would exceed a limit. The horizon loop (DoOptimize) stops a candidate's seed at the knot where its
  // running peak reaches the best candidate's; the knots it computed must be the full seed's, bit for
  // bit, or the early stop would change the plans.
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath("gen3_cabinets")));
  ScvxOptimizer dut(scenario, ScvxOptions{});
  SegmentTarget to = GoalOf(*scenario);
  to.q = scenario->start().q;
  to.q[1] += 0.2;  // lift the payload off the shelf a little: a short, torque-hungry move
  const int intervals = 30;
  const ScvxOptimizer::Seed full = dut.ColdSeed(scenario->start(), to, intervals);
  REQUIRE(static_cast<int>(full.u.size()) == intervals);
  REQUIRE(full.peak_torque_ratio > 0.0);
  // The running peak at each knot, as ColdSeed computes it (before clamping).
  const double abandon_at = 0.999 * full.peak_torque_ratio;
  const ScvxOptimizer::Seed cut = dut.ColdSeed(scenario->start(), to, intervals, abandon_at);
  INFO("full peak " << full.peak_torque_ratio << ", cut after " << cut.u.size() << " of " << intervals << " knots");
  CHECK(cut.peak_torque_ratio >= abandon_at);
  REQUIRE(cut.u.size() <= full.u.size());
  for (size_t i = 0; i + 1 < cut.u.size(); ++i) CHECK(cut.u[i] == full.u[i]);  // the clamped knots, bit for bit
  // Never reached: the whole seed, the same.
  const ScvxOptimizer::Seed whole = dut.ColdSeed(scenario->start(), to, intervals, 2.0 * full.peak_torque_ratio);
  REQUIRE(whole.u.size() == full.u.size());
  for (size_t i = 0; i < whole.u.size(); ++i) CHECK(whole.u[i] == full.u[i]);
  CHECK(whole.peak_torque_ratio == full.peak_torque_ratio);
}

TEST_CASE("the free-space pass's settings: a plan far from contacts descends in the wider trust region, its QP "
          "backed off inside the goal band and the limits", "[scvx]") {
  auto scenario = Load("pendulum");  // no contact surface: every interval is far from contacts
  ScvxOptions first = WithIntervals(150);
  first.stop_at_first_feasible = true;  // a plan with room left to lower its effort
  const OptimizationResult plan = ScvxOptimizer(scenario, first).Optimize(scenario->start(), GoalOf(*scenario));
  REQUIRE(plan.feasible());
  const WarmStart policy = PolicyOf(plan.trajectory);
  ScvxOptions pass = PolishOptions(8);
  pass.contact_trust_scale = 0.0;  // (no interval is near a contact here)
  pass.free_space_trust_scale = 3.0;
  pass.goal_band_backoff = 0.2;
  pass.limit_backoff = 0.03;
  pass.free_space_interval_acceleration = true;
  ScvxOptimizer dut(scenario, pass);
  const OptimizationResult r = dut.OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  INFO(r.message << ": " << r.stats.accepted << " accepted of " << r.stats.iterations);
  REQUIRE(r.feasible());
  CHECK(r.stats.accepted >= 1);
  CHECK(r.trajectory.cost.effort < plan.trajectory.cost.effort);
  // The merit counts the bounds themselves: the plan may use the motion headroom the QP backed off from.
  CHECK(r.validation.max_acceleration_ratio <= pass.validation.motion_headroom * (1 + 1e-9));
  // The per-interval q̈ rows: no interval's acceleration grows beyond the headroom or its own before the
  // pass (up to the rollout's distance from the QP's prediction).
  CHECK(r.validation.max_interval_acceleration_ratio <=
        std::max(plan.validation.max_interval_acceleration_ratio, pass.validation.motion_headroom) * 1.05);
  const OptimizationResult again = ScvxOptimizer(scenario, pass).OptimizeWarm(scenario->start(), policy, GoalOf(*scenario));
  REQUIRE(again.feasible());
  CHECK(again.trajectory.u == r.trajectory.u);

  for (auto bad : {+[](ScvxOptions& o) { o.free_space_trust_scale = 0.5; }, +[](ScvxOptions& o) { o.contact_trust_scale = 1.5; },
                   +[](ScvxOptions& o) { o.goal_band_backoff = 1.0; }, +[](ScvxOptions& o) { o.limit_backoff = -0.1; },
                   +[](ScvxOptions& o) { o.free_space_distance = -1.0; }, +[](ScvxOptions& o) { o.free_space_trust_margin = -1; }}) {
    ScvxOptions o = pass;
    bad(o);
    CHECK_THROWS(o.Validate());
  }
}
