// Plans are policies (core/plan/robustness.h, Trajectory::feedback): the feedback law reproduces the plan
// exactly on its own states and holds it where the open-loop torques alone diverge (a start 1e-3 rad
// off, another payload, other friction, the plan read back from plan.json); the perturbed start rests
// on the surfaces as the nominal one does; the law round-trips through plan.json; the planner keeps
// its feed-forward within the headroom and reports a plan that fails its perturbed replays as not
// solved, naming the perturbation.

#include <catch2/catch.hpp>

#include "core/dynamics/contact_dynamics.h"
#include "core/search/insat_planner.h"
#include "core/dynamics/static_torque.h"
#include "core/dynamics/surface_contacts.h"
#include "core/dynamics/mujoco_support.h"
#include "core/settings/plan_json.h"
#include "core/plan/robustness.h"
#include "core/plan/trajectory_json.h"
#include "core/optimization/trajectory_validator.h"
#include "test_paths.h"
#include "workers/thread_pool.h"

using namespace insat;

namespace {

// planar_ledge's last phase (links 4–5 raised 0.6 rad off the ledge): a CI-sized real plan.
std::shared_ptr<const Scenario> LedgeInstance() {
  Scenario s = Scenario::Load(test::ScenarioPath("planar_ledge"));
  Eigen::VectorXd q(5);
  q << -1.5707963, 0, 0, -0.6, 0;
  return std::make_shared<const Scenario>(s.WithStartGoal(State{q, Eigen::VectorXd::Zero(5)}, std::nullopt));
}

SegmentTarget Goal(const Scenario& s) { return {s.goal().q, s.goal().qd, InsatOptions{}.goal_hold_intervals}; }

const PlanResult& LedgePlan() {
  static const PlanResult result = [] {
    InsatPlanner planner(LedgeInstance(), InsatOptions::Defaults(), std::make_shared<ThreadPool>(2));
    return planner.Plan(StopCondition::AfterSeconds(120));
  }();
  return result;
}

}  // namespace

TEST_CASE("a solved plan carries its feedback law, keeps the headroom and holds up under every perturbed replay") {
  const PlanResult& r = LedgePlan();
  INFO(r.message);
  REQUIRE(r.solved());
  const Trajectory& plan = r.trajectory;
  const int n = plan.dof();
  REQUIRE(static_cast<int>(plan.feedback.size()) == plan.intervals());
  for (const FeedbackGain& K : plan.feedback) {
    REQUIRE(K->rows() == n);
    REQUIRE(K->cols() == 2 * n);
    REQUIRE(K->allFinite());
  }
  CHECK(r.feedback_source == "lqr-along-plan");
  // The feed-forward stays within the headroom (0.9 of every limit) that the law needs.
  CHECK(r.validation.max_torque_ratio <= InsatOptions{}.torque_headroom * (1.0 + 1e-9));
  REQUIRE(r.robustness.checked);
  CHECK(r.robustness.robust);
  REQUIRE(r.robustness.replays.size() == 9);  // 4 start sign patterns, payload ±5 %, friction ±20 %, plan.json
  for (const PerturbedReplay& x : r.robustness.replays) {
    INFO(x.name << ": " << x.message);
    CHECK(x.feasible);
    CHECK(x.goal_error <= ValidationOptions{}.goal_tolerance);
    CHECK(x.max_torque_ratio <= 1.0 + 1e-12);
  }
  CHECK(r.robustness.replays.back().name == "plan.json read back");
}

TEST_CASE("the law reproduces the plan bit for bit on its own states, whatever its gains") {
  const PlanResult& r = LedgePlan();
  REQUIRE(r.solved());
  auto scenario = LedgeInstance();
  ContactDynamics dynamics(scenario);
  Trajectory plan = r.trajectory;
  for (const double scale : {1.0, 0.5, 0.0}) {
    for (size_t k = 0; k < plan.feedback.size(); ++k) {
      plan.feedback[k] = std::make_shared<const Eigen::MatrixXd>(*r.trajectory.feedback[k] * scale);
    }
    const ValidationReport v = ValidateTrajectory(dynamics, plan.state(0), plan, Goal(*scenario));
    INFO("gains x" << scale << ": " << v.message);
    CHECK(v.feasible);
    REQUIRE(v.replay.x.size() == plan.x.size());
    bool identical = true;
    for (size_t i = 0; i < plan.x.size(); ++i) identical &= (v.replay.x[i].array() == plan.x[i].array()).all();
    for (int i = 0; i < plan.intervals(); ++i) identical &= (v.replay.u[i].array() == plan.u[i].array()).all();
    CHECK(identical);
    CHECK(v.replay.feedback.size() == plan.feedback.size());
  }
  // FeedbackTorque is u[k] exactly on x[k], and clamps a large correction at the limit.
  const Eigen::VectorXd& limit = scenario->limits().torque;
  CHECK((r.trajectory.FeedbackTorque(3, r.trajectory.x[3], limit).array() == r.trajectory.u[3].array()).all());
  const Eigen::VectorXd far = r.trajectory.x[3] + Eigen::VectorXd::Constant(2 * scenario->dof(), 1.0);
  CHECK(r.trajectory.FeedbackTorque(3, far, limit).cwiseAbs().cwiseQuotient(limit).maxCoeff() == Approx(1.0));
}

TEST_CASE("the same torques open loop end far off the goal from a start 1e-3 rad away; the law holds them") {
  const PlanResult& r = LedgePlan();
  REQUIRE(r.solved());
  auto scenario = LedgeInstance();
  Trajectory open_loop = r.trajectory;
  open_loop.feedback.clear();
  RobustnessOptions all;
  all.stop_at_first_failure = false;
  const RobustnessReport open = CheckRobustness(scenario, open_loop, Goal(*scenario), ValidationOptions{}, all);
  INFO(open.message);
  CHECK(open.checked);
  CHECK_FALSE(open.robust);
  double worst = 0.0;
  for (const PerturbedReplay& x : open.replays) worst = std::max(worst, x.goal_error);
  CHECK(worst > 0.05);  // measured on this plan: 0.07–2.6 rad (an unstable arm open loop)
  CHECK_THAT(open.message, Catch::Contains("not robust: "));
  CHECK(open.replays.size() == 9);
  // By default the check ends at the first failing replay: the same verdict, fewer replays.
  const RobustnessReport first = CheckRobustness(scenario, open_loop, Goal(*scenario), ValidationOptions{});
  CHECK_FALSE(first.robust);
  CHECK(first.replays.size() < 9);
  CHECK_THAT(first.message, Catch::Contains("the rest not run"));
  // With the plan's law: every replay feasible (the first test case).
  CHECK(CheckRobustness(scenario, r.trajectory, Goal(*scenario), ValidationOptions{}).robust);
}

TEST_CASE("a start offset along the surfaces keeps the contacts the start rests on") {
  auto scenario = LedgeInstance();
  const Eigen::VectorXd q = scenario->start().q;
  MjDataPtr d = MakeData(scenario->model());
  const double touch = BracingOptions{}.touch_distance;
  const Eigen::MatrixXd G = SurfaceContactGradients(*scenario, q, *d, touch);
  REQUIRE(G.rows() > 0);  // links 2–3 lie on the ledge
  const Eigen::VectorXd offset = Eigen::VectorXd::Constant(scenario->dof(), -1e-3);
  const Eigen::VectorXd moved = OffsetAlongSurfaces(scenario, q, offset);
  CHECK((moved - q).cwiseAbs().maxCoeff() == Approx(1e-3));
  CHECK((G * (moved - q)).cwiseAbs().maxCoeff() < 1e-9);   // no first-order change of any contact distance
  CHECK((G * offset).cwiseAbs().maxCoeff() > 1e-4);        // the raw offset would press into the ledge or lift off
  // In free space the offset is the offset itself.
  Scenario free = Scenario::Load(test::ScenarioPath("planar_ledge"));
  auto hanging = std::make_shared<const Scenario>(free);
  const Eigen::VectorXd h = hanging->start().q;
  if (SurfaceContactGradients(*hanging, h, *d, touch).rows() == 0) {
    CHECK(((OffsetAlongSurfaces(hanging, h, offset) - h).array() == offset.array()).all());
  }
}

TEST_CASE("the feedback law round-trips through plan.json exactly; a wrong shape is refused naming the key") {
  const PlanResult& r = LedgePlan();
  REQUIRE(r.solved());
  const int n = r.trajectory.dof();
  nlohmann::json j;
  WriteTrajectoryJson(r.trajectory, j);
  REQUIRE(j["feedback"]["type"] == "tvlqr");
  REQUIRE(j["feedback"]["K"].size() == r.trajectory.feedback.size());
  REQUIRE(j["feedback"]["K"][0].size() == static_cast<size_t>(n));
  REQUIRE(j["feedback"]["K"][0][0].size() == static_cast<size_t>(2 * n));
  const Trajectory back = ReadTrajectoryJson(nlohmann::json::parse(j.dump()), n);
  REQUIRE(back.feedback.size() == r.trajectory.feedback.size());
  bool identical = true;
  for (size_t k = 0; k < back.feedback.size(); ++k) identical &= (back.feedback[k]->array() == r.trajectory.feedback[k]->array()).all();
  for (size_t k = 0; k < back.x.size(); ++k) identical &= (back.x[k].array() == r.trajectory.x[k].array()).all();
  CHECK(identical);

  nlohmann::json bad = j;
  bad["feedback"]["type"] = "pd";
  CHECK_THROWS_WITH(ReadTrajectoryJson(bad, n), Catch::Contains("\"feedback\""));
  bad = j;
  bad["feedback"]["K"][2][1].erase(0);
  CHECK_THROWS_WITH(ReadTrajectoryJson(bad, n), Catch::Contains("feedback.K[2][1]"));
  bad = j;
  bad["feedback"]["K"].erase(0);
  CHECK_THROWS_WITH(ReadTrajectoryJson(bad, n), Catch::Contains("feedback.K has"));
  bad = j;
  bad.erase("qd");
  CHECK_THROWS_WITH(ReadTrajectoryJson(bad, n), Catch::Contains("\"qd\""));
}

TEST_CASE("perturbed scenarios and robustness settings refuse bad values") {
  auto scenario = LedgeInstance();
  CHECK_THROWS_AS(scenario->WithFrictionScale(0.0), ScenarioError);
  CHECK_THROWS_AS(scenario->WithFrictionScale(std::nan("")), ScenarioError);
  CHECK_THROWS_AS(scenario->WithBodyMassScale(PerturbedLoadBody(*scenario), -1.0), ScenarioError);
  CHECK_THROWS_AS(scenario->WithBodyMassScale(scenario->model().nbody, 1.0), ScenarioError);
  const Scenario rough = scenario->WithFrictionScale(1.2);
  for (int g = 0; g < scenario->model().ngeom; ++g) {
    CHECK(rough.model().geom_friction[3 * g] == Approx(1.2 * scenario->model().geom_friction[3 * g]));
  }
  const int body = PerturbedLoadBody(*scenario);
  CHECK(scenario->WithBodyMassScale(body, 1.05).model().body_mass[body] == Approx(1.05 * scenario->model().body_mass[body]));
  RobustnessOptions o;
  o.start_offset = -1e-3;
  CHECK_THROWS_WITH(o.Validate(), Catch::Contains("start_offset"));
  o = {};
  o.start_patterns = 5;
  CHECK_THROWS_WITH(o.Validate(), Catch::Contains("start_patterns"));
  o = {};
  o.friction_change = 1.0;
  CHECK_THROWS_WITH(o.Validate(), Catch::Contains("friction_change"));
  InsatOptions bad = InsatOptions::Defaults();
  bad.torque_headroom = 1.2;
  CHECK_THROWS_WITH(bad.Validate(), Catch::Contains("torque_headroom"));
}

// The configuration these fragile-plan cases were written against (the defaults before issue 17:
// the paper's Euclidean heuristic, SCvx budgets 3/2, no projection bound, waypoints held to the
// goal tolerance): its plan of the ledge's last phase fails a 0.1 rad start offset. (The plan of
// today's defaults absorbs even that.)
namespace {
InsatOptions FragileLedgeOptions() {
  InsatOptions options = InsatOptions::Defaults();
  options.heuristic = InsatOptions::Heuristic::kEuclidean;
  options.segment.max_iterations = 3;
  options.whole.max_iterations = 2;
  options.lattice.max_projection_distance = 3.2;
  options.waypoint_tolerance = options.segment.validation.goal_tolerance;
  options.robustness.start_offset = 0.1;  // 0.1 rad per joint: far beyond what this plan's law can absorb
  return options;
}
}  // namespace

TEST_CASE("a plan that fails its perturbed replays is not solved: the planner names the perturbation") {
  auto scenario = LedgeInstance();
  InsatOptions options = FragileLedgeOptions();
  options.search_on_fragile = false;
  InsatPlanner planner(scenario, options, std::make_shared<ThreadPool>(2));
  const PlanResult r = planner.Plan(StopCondition::AfterSeconds(120));
  INFO(r.message);
  CHECK(r.status == PlanStatus::kNoPath);
  CHECK(r.stats.fragile_plans == 1);
  CHECK(r.trajectory.x.empty());  // no plan is reported
  CHECK_THAT(r.message, Catch::Contains("not robust") && Catch::Contains("start offset 0.1 rad"));
  REQUIRE(r.robustness.checked);
  CHECK_FALSE(r.robustness.robust);
  // The fragile plan (insat-plan --out-fragile) keeps the law its replays ran and its nominal validation.
  REQUIRE_FALSE(r.fragile_trajectory.x.empty());
  CHECK(r.fragile_validation.feasible);  // nominally valid: only the perturbed replays failed
  CHECK(r.fragile_trajectory.feedback.size() == r.fragile_trajectory.u.size());
  CHECK((r.feedback_source == "lqr-along-plan" || r.feedback_source == "optimizer"));
  PlanResult fragile = r;
  fragile.trajectory = r.fragile_trajectory;
  fragile.validation = r.fragile_validation;
  const nlohmann::json j = PlanToJson(fragile, *scenario, options);
  CHECK(j["max_torque_ratio"].get<double>() == r.fragile_validation.max_torque_ratio);
  CHECK(j["max_torque_ratio"].get<double>() > 0.0);
  CHECK(j["torque_headroom_kept"].get<double>() == Approx(1.0 - r.fragile_validation.max_torque_ratio));
  CHECK(j["feedback_source"] == r.feedback_source);
  CHECK(j["robustness"]["robust"] == false);
}

TEST_CASE("the validator holds a nominal within the headrooms and names the joint and time of the excess") {
  const PlanResult& r = LedgePlan();
  REQUIRE(r.solved());
  auto scenario = LedgeInstance();
  ContactDynamics dynamics(scenario);
  const SegmentTarget goal = Goal(*scenario);
  ValidationOptions o;
  CHECK(ValidateTrajectory(dynamics, r.trajectory.state(0), r.trajectory, goal, o).feasible);
  o.torque_headroom = 0.5;
  const ValidationReport torque = ValidateTrajectory(dynamics, r.trajectory.state(0), r.trajectory, goal, o);
  CHECK_FALSE(torque.feasible);
  CHECK_THAT(torque.message, Catch::Contains("its limit (joint") && Catch::Contains(" s; headroom: at most 0.500x)"));
  o = {};
  o.motion_headroom = 0.05;
  const ValidationReport motion = ValidateTrajectory(dynamics, r.trajectory.state(0), r.trajectory, goal, o);
  CHECK_FALSE(motion.feasible);
  CHECK_THAT(motion.message, Catch::Contains("headroom: at most 0.050x"));
  // The planner's own: within its headrooms.
  CHECK(r.validation.max_torque_ratio <= InsatOptions{}.torque_headroom * (1 + 1e-9));
  CHECK(r.validation.max_velocity_ratio <= InsatOptions{}.motion_headroom * (1 + 1e-9));
  CHECK(r.validation.max_acceleration_ratio <= InsatOptions{}.motion_headroom * (1 + 1e-9));
}

TEST_CASE("the headroom binds every trajectory the planner validates") {
  auto scenario = LedgeInstance();
  InsatOptions options = InsatOptions::Defaults();
  options.torque_headroom = 0.3;  // the ledge's last phase needs about 0.7 of joint 1's limit
  options.max_expansions = 3;
  InsatPlanner planner(scenario, options, std::make_shared<ThreadPool>(2));
  const PlanResult r = planner.Plan(StopCondition::AfterSeconds(120));
  INFO(r.message);
  CHECK_FALSE(r.solved());
}

TEST_CASE("a search that goes on past fragile plans is the same for 1 and 2 threads") {
  // Every plan to the goal fails its replays here (0.1 rad start offsets), so the search goes on
  // past each goal edge; the successors after it in the same expansion must be run for any thread
  // count (not only where a second thread happened to start them).
  auto scenario = LedgeInstance();
  InsatOptions options = FragileLedgeOptions();
  options.max_expansions = 8;
  PlanStats stats[2];
  for (int k = 0; k < 2; ++k) {
    std::shared_ptr<ThreadPool> pool = k == 0 ? nullptr : std::make_shared<ThreadPool>(2);
    InsatPlanner planner(scenario, options, pool);
    const PlanResult r = planner.Plan(StopCondition::AfterSeconds(600));
    INFO(r.message);
    CHECK_FALSE(r.solved());
    stats[k] = r.stats;
  }
  REQUIRE(stats[0].fragile_plans > 0);
  CHECK(stats[1].fragile_plans == stats[0].fragile_plans);
  // A fragile plan is no edge to the goal: a walk that meets it again (the attempt memo's answer from
  // the same ancestor) goes on to the next ancestor, rather than end there with that plan judged again.
  CHECK(stats[0].fragile_passed >= 1);
  CHECK(stats[1].fragile_passed == stats[0].fragile_passed);
  CHECK(stats[1].expansions == stats[0].expansions);
  CHECK(stats[1].generated == stats[0].generated);
  CHECK(stats[1].optimizations == stats[0].optimizations);
  CHECK(stats[1].optimizations_succeeded == stats[0].optimizations_succeeded);
  CHECK(stats[1].optimizations_reused == stats[0].optimizations_reused);
  CHECK(stats[1].open_size == stats[0].open_size);
}
