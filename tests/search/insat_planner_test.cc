// The INSAT planner (core/search/insat_planner.h) and its lattice (core/search/lattice.h): planar_ledge solved
// with contact, thread-count independence, cancellation, time limit, no path, and the lattice's
// limits and contact projection.

#include <chrono>
#include <thread>

#include <catch2/catch.hpp>

#include "core/dynamics/contact_dynamics.h"
#include "core/search/insat_planner.h"
#include "core/search/lattice.h"
#include "core/dynamics/mujoco_support.h"
#include "core/settings/plan_json.h"
#include "core/dynamics/static_torque.h"
#include "core/optimization/trajectory_validator.h"
#include "test_paths.h"
#include "workers/thread_pool.h"

using namespace insat;

namespace {

std::shared_ptr<const Scenario> Load(const std::string& path, const std::optional<Eigen::VectorXd>& start = std::nullopt) {
  Scenario s = Scenario::Load(path);
  if (start) s = s.WithStartGoal(State{*start, Eigen::VectorXd::Zero(s.dof())}, std::nullopt);
  return std::make_shared<const Scenario>(std::move(s));
}

// planar_ledge from links 4–5 raised 0.6 rad off the ledge (links 2–3 lying on it): a CI-sized
// instance of the scenario's final phase, every node braced on the ledge.
std::shared_ptr<const Scenario> LedgeInstance() {
  Eigen::VectorXd q(5);
  q << -1.5707963, 0, 0, -0.6, 0;
  return Load(test::ScenarioPath("planar_ledge"), q);
}

// The deepest robot–surface penetration and whether a non-surface geom is penetrated, by MuJoCo itself.
std::pair<double, bool> Penetration(const Scenario& scenario, const Eigen::VectorXd& q) {
  const mjModel& m = scenario.model();
  MjDataPtr d = MakeData(m);
  std::copy_n(q.data(), m.nq, d->qpos);
  mj_fwdPosition(&m, d.get());
  double deepest = 0.0;
  bool collision = false;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const bool r1 = scenario.is_robot_geom(c.geom1), r2 = scenario.is_robot_geom(c.geom2);
    if (r1 == r2) continue;
    const int other = r1 ? c.geom2 : c.geom1;
    if (scenario.is_contact_surface(other)) deepest = std::max(deepest, -static_cast<double>(c.dist));
    else if (c.dist < 0) collision = true;
  }
  return {deepest, collision};
}

}  // namespace

TEST_CASE("lattice successors are ±δ per joint and respect the joint limits") {
  auto scenario = Load(test::TestModelPath("two_link_table"));
  Lattice lattice(scenario, {});
  MjDataPtr d = MakeData(scenario->model());
  const Eigen::VectorXd q = scenario->start().q;
  const auto successors = lattice.Successors(q);
  REQUIRE(successors.size() == 4);
  for (size_t k = 0; k < successors.size(); ++k) {
    const Eigen::VectorXd step = successors[k] - q;
    CHECK(step.cwiseAbs().maxCoeff() == Approx(0.2));
    CHECK(step.cwiseAbs().sum() == Approx(0.2));  // one joint at a time
  }
  // A configuration beyond the elbow's range is not a node.
  Eigen::VectorXd beyond = q;
  beyond[1] = scenario->limits().q_max[1] + 0.05;
  const LatticeConfiguration c = lattice.Evaluate(beyond, *d);
  CHECK(c.verdict == LatticeVerdict::kJointLimit);
  CHECK_THAT(c.reason, Catch::Contains("elbow"));
  // Every valid configuration lies inside the limits.
  for (const auto& s : successors) {
    const LatticeConfiguration e = lattice.Evaluate(s, *d);
    if (e.valid()) {
      CHECK((e.q.array() >= scenario->limits().q_min.array()).all());
      CHECK((e.q.array() <= scenario->limits().q_max.array()).all());
      CHECK(e.torque_ratio <= 1.0);
    }
  }
}

TEST_CASE("a penetrating successor is projected into the surface band; a non-surface geom discards it") {
  auto scenario = Load(test::TestModelPath("two_link_table"));
  Lattice lattice(scenario, {});
  MjDataPtr d = MakeData(scenario->model());
  const double beta = lattice.options().surface_band;
  Eigen::VectorXd into_table(2);
  into_table << -0.4, 0.0;  // the payload 3 cm inside the table top
  REQUIRE(Penetration(*scenario, into_table).first > 0.02);  // far deeper than beta
  const LatticeConfiguration c = lattice.Evaluate(into_table, *d);
  REQUIRE(c.valid());
  CHECK(c.projected);
  CHECK(c.in_contact);
  const auto [depth, collision] = Penetration(*scenario, c.q);
  CHECK(depth <= beta);
  CHECK(depth > 0.0);  // in X^S: touching, not hovering
  CHECK_FALSE(collision);
  CHECK(c.max_penetration == Approx(depth).margin(1e-9));

  Eigen::VectorXd into_wall(2);
  into_wall << 3.0, 0.0;  // the arm swung round through the wall (not a contact surface)
  REQUIRE(Penetration(*scenario, into_wall).second);
  const LatticeConfiguration w = lattice.Evaluate(into_wall, *d);
  CHECK(w.verdict == LatticeVerdict::kCollision);
  CHECK_THAT(w.reason, Catch::Contains("wall"));
}

TEST_CASE("planar_ledge: the plan ends on the ledge, braced, within every torque limit") {
  auto scenario = LedgeInstance();
  MjDataPtr d = MakeData(scenario->model());
  // The goal cannot be held in free space: the ledge must carry the arm.
  REQUIRE_FALSE(CheckStaticTorque(*scenario, *d, scenario->goal().q).feasible);

  InsatPlanner planner(scenario);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(120));
  INFO(result.message);
  REQUIRE(result.status == PlanStatus::kSolved);
  const Trajectory& plan = result.trajectory;
  REQUIRE(plan.intervals() > 0);
  CHECK(result.validation.feasible);
  CHECK(result.validation.max_torque_ratio <= 1.0 + 1e-9);
  CHECK(plan.virtual_forces_off());
  CHECK(plan.contact_fraction() > 0.5);
  REQUIRE_FALSE(plan.contact.empty());
  CHECK(SurfaceNames(*scenario, plan.contact.back()) == std::vector<std::string>{"ledge"});
  CHECK((plan.final_state().q - scenario->goal().q).cwiseAbs().maxCoeff() <= 0.02);
  CHECK(result.stats.expansions >= 1);
  CHECK(result.stats.optimizations_succeeded >= 1);

  // An independent replay in plain MuJoCo (a fresh ContactDynamics, virtual forces off) agrees.
  ContactDynamics dynamics(scenario);
  const ValidationReport replay = ValidateTrajectory(
      dynamics, scenario->start(), plan.u, {scenario->goal().q, scenario->goal().qd, InsatOptions::Defaults().goal_hold_intervals});
  INFO(replay.message);
  CHECK(replay.feasible);
  for (const auto& u : plan.u) CHECK((u.cwiseAbs().array() <= scenario->limits().torque.array() * (1 + 1e-9)).all());
}

TEST_CASE("SCvx on the found plan lowers its effort, and plan_iterations 0 keeps the refined plan") {
  auto scenario = LedgeInstance();
  InsatOptions none = InsatOptions::Defaults();
  none.plan_iterations = 0;
  const PlanResult refined = InsatPlanner(scenario, none).Plan(StopCondition::AfterSeconds(120));
  const PlanResult optimized = InsatPlanner(scenario).Plan(StopCondition::AfterSeconds(120));
  INFO(refined.message << " | " << optimized.message);
  REQUIRE(refined.solved());
  REQUIRE(optimized.solved());
  CHECK(refined.stats.plan_optimization_iterations == 0);
  CHECK(refined.unoptimized_trajectory.x.empty());
  // The same search and refinement, then SCvx's iterations on the whole plan.
  CHECK(optimized.stats.expansions == refined.stats.expansions);
  CHECK(optimized.stats.plan_optimization_effort_before == refined.trajectory.cost.effort);
  // The three passes (plan_iterations, the pinned pass, the free-space pass), the first one run to its
  // budget here.
  const InsatOptions defaults = InsatOptions::Defaults();
  CHECK(optimized.stats.plan_optimization_iterations >= defaults.plan_iterations);
  CHECK(optimized.stats.plan_optimization_iterations <=
        defaults.plan_iterations + defaults.plan_pinned_iterations + defaults.plan_free_space_iterations);
  CHECK(optimized.stats.plan_optimization_accepted >= 1);
  CHECK(optimized.stats.plan_optimization_effort_after < optimized.stats.plan_optimization_effort_before);
  // Kept (robust): the plan is SCvx's iterate, validated in plain MuJoCo, with the refined one behind it.
  CHECK(optimized.trajectory.cost.effort == optimized.stats.plan_optimization_effort_after);
  CHECK(optimized.trajectory.cost.effort < refined.trajectory.cost.effort);
  CHECK(optimized.unoptimized_trajectory.cost.effort == refined.trajectory.cost.effort);
  CHECK(optimized.validation.feasible);
  CHECK(optimized.trajectory.virtual_forces_off());
  CHECK(optimized.robustness.robust);
  CHECK(optimized.validation.max_acceleration_ratio <= InsatOptions::Defaults().plan_motion_headroom * (1 + 1e-9));

  // One pass (plan_pinned_iterations 0): the same search and refinement, a plan no lower in effort (the
  // pinned pass starts from the first pass's plan and returns it unless it finds a lower robust one).
  InsatOptions one = InsatOptions::Defaults();
  one.plan_pinned_iterations = 0;
  one.plan_free_space_iterations = 0;
  const PlanResult single = InsatPlanner(scenario, one).Plan(StopCondition::AfterSeconds(120));
  REQUIRE(single.solved());
  CHECK(single.stats.expansions == optimized.stats.expansions);
  CHECK(single.stats.plan_optimization_iterations <= one.plan_iterations);
  CHECK(optimized.trajectory.cost.effort <= single.trajectory.cost.effort);
  CHECK(single.robustness.robust);

  // Without the free-space pass: the same first two passes, a plan no lower in effort (the free-space pass
  // starts from theirs and returns it unless it finds a lower robust one).
  InsatOptions two = InsatOptions::Defaults();
  two.plan_free_space_iterations = 0;
  const PlanResult pinned = InsatPlanner(scenario, two).Plan(StopCondition::AfterSeconds(120));
  REQUIRE(pinned.solved());
  CHECK(pinned.stats.plan_optimization_iterations <= two.plan_iterations + two.plan_pinned_iterations);
  CHECK(optimized.trajectory.cost.effort <= pinned.trajectory.cost.effort);
  CHECK(pinned.trajectory.cost.effort <= single.trajectory.cost.effort);
  CHECK(optimized.robustness.robust);
}

// planar_ledge from hanging (the whole scenario) is solved through the insat-plan command in
// tests/insat_plan_test.cc.

TEST_CASE("the plan does not depend on the number of threads") {
  auto scenario = LedgeInstance();
  InsatPlanner serial(scenario);
  const PlanResult one = serial.Plan(StopCondition::AfterSeconds(120));
  REQUIRE(one.solved());
  for (const int threads : {2, 4}) {
    InsatPlanner parallel(scenario, InsatOptions::Defaults(), std::make_shared<ThreadPool>(threads));
    REQUIRE(parallel.threads() == threads);
    const PlanResult many = parallel.Plan(StopCondition::AfterSeconds(120));
    INFO(threads << " threads");
    REQUIRE(many.solved());
    CHECK(many.stats.threads == threads);
    CHECK(many.stats.expansions == one.stats.expansions);
    CHECK(many.stats.optimizations == one.stats.optimizations);
    CHECK(many.stats.optimizations_reused == one.stats.optimizations_reused);
    REQUIRE(many.trajectory.intervals() == one.trajectory.intervals());
    bool identical = true;
    for (int i = 0; i < one.trajectory.intervals(); ++i) identical &= (many.trajectory.u[i].array() == one.trajectory.u[i].array()).all();
    for (size_t i = 0; i < one.trajectory.x.size(); ++i) identical &= (many.trajectory.x[i].array() == one.trajectory.x[i].array()).all();
    CHECK(identical);
    // plan.json differs only in timing and the thread count.
    nlohmann::json a = PlanToJson(one, *scenario, InsatOptions::Defaults());
    nlohmann::json b = PlanToJson(many, *scenario, InsatOptions::Defaults());
    for (auto* j : {&a, &b}) {
      j->erase("threads");
      j->erase("planning_time_s");
      j->erase("stats");
      (*j)["robustness"].erase("seconds");
    }
    CHECK(a == b);
  }
}

TEST_CASE("attempts reused from the memo change no result and do not depend on the thread count") {
  // The first 8 expansions of gen3_shelf_to_table with its reproduce options (scripts/reproduce):
  // siblings reach the same projected targets from shared ancestors, so some attempts repeat.
  auto scenario = Load(test::ScenarioPath("gen3_shelf_to_table"));
  InsatOptions options = InsatOptions::Defaults();
  options.heuristic = InsatOptions::Heuristic::kStaticPath;
  options.static_path_epsilon = 5.0;
  options.static_path_contact_cost = 1.0;
  options.lattice.max_projection_distance = 0.1;
  options.waypoint_tolerance = 0.05;
  options.segment.max_iterations = 0;
  options.whole.max_iterations = 0;
  options.max_expansions = 8;
  InsatOptions fresh = options;
  fresh.reuse_attempts = false;
  InsatPlanner without(scenario, fresh, std::make_shared<ThreadPool>(2));
  const PlanResult a = without.Plan(StopCondition::AfterSeconds(300));
  InsatPlanner with(scenario, options, std::make_shared<ThreadPool>(2));
  const PlanResult b = with.Plan(StopCondition::AfterSeconds(300));
  InsatPlanner serial(scenario, options);
  const PlanResult c = serial.Plan(StopCondition::AfterSeconds(300));
  INFO(a.message << " / " << b.message << " / " << c.message);
  for (const PlanResult* r : {&a, &b, &c}) {
    REQUIRE(r->status == PlanStatus::kNoPath);  // the expansion limit
    CHECK(r->stats.expansions == 8);
  }
  CHECK(a.stats.optimizations_reused == 0);
  CHECK(b.stats.optimizations_reused > 0);
  CHECK(b.stats.optimizations_reused < b.stats.optimizations);
  CHECK(c.stats.optimizations_reused == b.stats.optimizations_reused);  // the memo keeps the sequential walk's attempts only
  for (const PlanResult* r : {&b, &c}) {
    CHECK(r->stats.optimizations == a.stats.optimizations);
    CHECK(r->stats.optimizations_succeeded == a.stats.optimizations_succeeded);
    CHECK(r->stats.edges_without_trajectory == a.stats.edges_without_trajectory);
    CHECK(r->stats.reopened == a.stats.reopened);
    CHECK(r->stats.open_size == a.stats.open_size);
    CHECK(r->stats.best_heuristic == a.stats.best_heuristic);
  }
}

TEST_CASE("cancelling a plan returns kCancelled within a second") {
  auto scenario = Load(test::ScenarioPath("planar_ledge"));  // the whole scenario: far longer than this test
  InsatPlanner planner(scenario, InsatOptions::Defaults(), std::make_shared<ThreadPool>(2));
  const StopCondition stop;
  std::chrono::steady_clock::time_point cancelled_at;
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    cancelled_at = std::chrono::steady_clock::now();
    stop.Cancel();
  });
  const PlanResult result = planner.Plan(stop);
  const auto returned = std::chrono::steady_clock::now();
  canceller.join();
  CHECK(result.status == PlanStatus::kCancelled);
  CHECK(std::chrono::duration<double>(returned - cancelled_at).count() < 1.0);
  CHECK(result.trajectory.intervals() == 0);
}

TEST_CASE("a time limit returns kTimeout, never a plan") {
  auto scenario = Load(test::ScenarioPath("planar_ledge"));
  InsatPlanner planner(scenario);
  const auto t0 = std::chrono::steady_clock::now();
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(1.0));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(result.status == PlanStatus::kTimeout);
  CHECK(seconds < 2.0);
  CHECK(result.trajectory.intervals() == 0);
}

TEST_CASE("an unreachable goal returns kNoPath") {
  // The torque-limited pendulum: upright (G = 0) is a valid goal, but every lattice node between
  // needs more than the 1.5 N·m limit to hold, so the search runs out of nodes.
  auto scenario = Load(test::TestModelPath("pendulum"));
  InsatPlanner planner(scenario);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(60));
  CHECK(result.status == PlanStatus::kNoPath);
  CHECK_THAT(result.message, Catch::Contains("OPEN is empty"));
  CHECK(result.stats.pruned > 0);
  CHECK(result.trajectory.intervals() == 0);
}

TEST_CASE("the waypoint tolerance and the attempt cap are checked options") {
  InsatOptions o = InsatOptions::Defaults();
  o.waypoint_tolerance = 0.05;
  o.max_segment_attempts = 3;
  CHECK_NOTHROW(o.Validate());
  o.waypoint_tolerance = 0.5 * o.lattice.resolution;  // a waypoint could then be reached from the next cell
  CHECK_THROWS_AS(o.Validate(), std::invalid_argument);
  o.waypoint_tolerance = -0.01;
  CHECK_THROWS_AS(o.Validate(), std::invalid_argument);
  o.waypoint_tolerance = 0.0;
  o.max_segment_attempts = -1;
  CHECK_THROWS_AS(o.Validate(), std::invalid_argument);
}

TEST_CASE("the rounds of the static path portfolio, and the derived settings resolved in one place") {
  using Search = InsatOptions::StaticPathSearch;
  InsatOptions o = InsatOptions::Defaults();
  REQUIRE(o.heuristic == InsatOptions::Heuristic::kStaticPath);
  REQUIRE(o.static_path_search == Search::kPortfolio);
  // The portfolio: the lattice path, the one preferring free space, then restarts + 1 sampled paths
  // (seeds counting up from static_seed), those with their shortcut successors.
  o.static_path_restarts = 2;
  o.static_rrt.seed = 7;
  o.coarse_lattice_factor = 1.0;  // no coarse rounds (below)
  std::vector<StaticPathRound> rounds = StaticPathRounds(o);
  REQUIRE(rounds.size() == 5);
  CHECK(rounds[0].search == Search::kLattice);
  CHECK(rounds[0].contact_cost == o.static_path_contact_cost);
  CHECK_FALSE(rounds[0].path_successors);
  CHECK(rounds[1].search == Search::kLattice);
  CHECK(rounds[1].contact_cost == o.static_path_free_space_cost);
  for (int k = 0; k < 3; ++k) {
    CHECK(rounds[static_cast<size_t>(2 + k)].search == Search::kSampling);
    CHECK(rounds[static_cast<size_t>(2 + k)].seed == 7u + static_cast<unsigned>(k));
    CHECK(rounds[static_cast<size_t>(2 + k)].path_successors);
  }
  CHECK(rounds[3].Name() == "sampled path (seed 8)");
  for (const StaticPathRound& r : rounds) CHECK_FALSE(r.coarse);
  // With a coarse lattice, the same five again on it.
  o.coarse_lattice_factor = 1.5;
  const std::vector<StaticPathRound> both = StaticPathRounds(o);
  REQUIRE(both.size() == 10);
  for (size_t r = 0; r < 5; ++r) {
    CHECK(both[r + 5].coarse);
    CHECK(both[r + 5].search == both[r].search);
    CHECK(both[r + 5].seed == both[r].seed);
  }
  CHECK(both[7].Name() == "sampled path (seed 7), coarse lattice");
  o.coarse_lattice_factor = 1.0;
  // The same costs twice are one round.
  o.static_path_free_space_cost = o.static_path_contact_cost;
  CHECK(StaticPathRounds(o).size() == 4);
  o.static_path_search = Search::kLattice;
  REQUIRE(StaticPathRounds(o).size() == 1);
  CHECK(StaticPathRounds(o)[0].Name() == "lattice path (contact cost 0)");
  o.static_path_search = Search::kSampling;
  CHECK(StaticPathRounds(o).size() == 3);
  CHECK_FALSE(StaticPathRounds(o)[0].path_successors);  // only where asked for outside the portfolio
  o.heuristic = InsatOptions::Heuristic::kEuclidean;
  CHECK(StaticPathRounds(o).empty());

  // "0: derived" is decided in Resolved(), nowhere else.
  InsatOptions d = InsatOptions::Defaults();
  d.lattice.resolution = 0.3;
  const InsatOptions r = d.Resolved();
  CHECK(r.waypoint_tolerance == Approx(0.075));
  CHECK(r.max_segment_distance == Approx(0.75));
  CHECK(r.segment.validation.torque_headroom == d.torque_headroom);
  CHECK(r.whole.validation.motion_headroom == d.motion_headroom);
  CHECK(r.lattice.max_projection_distance == Approx(0.15));
  d.waypoint_tolerance = 0.01;
  CHECK(d.Resolved().waypoint_tolerance == 0.01);  // a value given is kept
  CHECK_NOTHROW(r.Validate());
  // Without a torque-step bound the refinement tracks with the memoryless law; under a bound b its law
  // charges the step, S = (2/b)² R, and u_brace is averaged over its ramp.
  CHECK(r.refinement.step_weight == 0.0);
  CHECK(r.refinement.brace_smoothing == 0.0);
  d.torque_step_limit = 0.2;
  const InsatOptions bounded = d.Resolved();
  CHECK(bounded.refinement.step_weight == Approx(100.0));
  CHECK(bounded.refinement.brace_smoothing == d.refinement.ramp_duration);
  CHECK(bounded.segment.seed_smoothing == 0.0);  // not derived from the bound: a setting of its own
  d.seed_smoothing = 0.1;
  CHECK(d.Resolved().segment.seed_smoothing == 0.1);
  CHECK(d.Resolved().whole.seed_smoothing == 0.1);
}

TEST_CASE("an invalid start or goal is reported as such") {
  Eigen::VectorXd q(2);
  q << 3.0, 0.0;  // through the wall
  auto scenario = Load(test::TestModelPath("two_link_table"), q);
  InsatPlanner planner(scenario);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(10));
  CHECK(result.status == PlanStatus::kInvalidStart);
  CHECK_THAT(result.message, Catch::Contains("wall"));
}

TEST_CASE("a projection that would move a successor farther than max_projection_distance fails it") {
  auto scenario = Load(test::TestModelPath("two_link_table"));
  MjDataPtr d = MakeData(scenario->model());
  Eigen::VectorXd into_table(2);
  into_table << -0.4, 0.0;  // the payload 3 cm inside the table top
  const LatticeConfiguration free_bound = Lattice(scenario, {}).Evaluate(into_table, *d);
  REQUIRE(free_bound.valid());
  REQUIRE(free_bound.projected);
  const double moved = (free_bound.q - into_table).cwiseAbs().maxCoeff();
  REQUIRE(moved > 0.01);
  LatticeOptions tight;
  tight.max_projection_distance = 0.5 * moved;
  const LatticeConfiguration refused = Lattice(scenario, tight).Evaluate(into_table, *d);
  CHECK(refused.verdict == LatticeVerdict::kProjectionFailed);
  CHECK_THAT(refused.reason, Catch::Contains("projection moved it"));
  LatticeOptions loose;
  loose.max_projection_distance = 2.0 * moved;
  const LatticeConfiguration kept = Lattice(scenario, loose).Evaluate(into_table, *d);
  CHECK(kept.valid());
  CHECK((kept.q - free_bound.q).norm() == 0.0);
}

TEST_CASE("a contact cost makes the static path prefer free space where both connect") {
  // gen3_shelf_to_table: the payload starts on the shelf board and ends on the table top, both
  // braced. By joint-space length alone the path slides it along the board and the table; with a
  // contact cost it lifts off as soon as free space can hold it (the sliding edges are the hardest
  // for the trajectory optimizer).
  auto scenario = Load(test::ScenarioPath("gen3_shelf_to_table"));
  Lattice lattice(scenario, {});
  MjDataPtr d = MakeData(scenario->model());
  auto contact_nodes = [&](const StaticPath& p) {
    int n = 0;
    for (const auto& q : p.q) n += lattice.Evaluate(q, *d).in_contact ? 1 : 0;
    return n;
  };
  const StaticPath plain = FindStaticPath(lattice, *d, 5.0, 200000);
  const StaticPath costly = FindStaticPath(lattice, *d, 5.0, 200000, {}, 1.0);
  REQUIRE(plain.outcome == StaticPath::Outcome::kFound);
  REQUIRE(costly.outcome == StaticPath::Outcome::kFound);
  INFO("contact nodes: " << contact_nodes(plain) << " of " << plain.q.size() << " without the cost, "
                          << contact_nodes(costly) << " of " << costly.q.size() << " with it");
  REQUIRE(contact_nodes(plain) > 2);  // more than the start and goal
  CHECK(contact_nodes(costly) < contact_nodes(plain));
}

namespace {
double CostToGoOf(const std::vector<Eigen::VectorXd>& q) {
  double length = 0.0;
  for (size_t k = 0; k + 1 < q.size(); ++k) length += (q[k + 1] - q[k]).norm();
  return length;
}
}  // namespace

TEST_CASE("the static path search connects start and goal through valid lattice nodes, or says it cannot") {
  auto scenario = LedgeInstance();
  Lattice lattice(scenario, {});
  MjDataPtr d = MakeData(scenario->model());
  const StaticPath path = FindStaticPath(lattice, *d, 2.0, 10000);
  REQUIRE(path.outcome == StaticPath::Outcome::kFound);
  REQUIRE(path.q.size() >= 2);
  CHECK((path.q.front() - scenario->start().q).norm() == 0.0);
  CHECK((path.q.back() - scenario->goal().q).norm() == 0.0);
  for (size_t k = 0; k + 1 < path.q.size(); ++k) {
    CHECK(lattice.Evaluate(path.q[k], *d).valid());
    CHECK((path.q[k + 1] - path.q[k]).cwiseAbs().maxCoeff() <= lattice.options().resolution + 1e-9);
    CHECK(path.cost_to_go[k] > path.cost_to_go[k + 1]);
  }
  CHECK(path.cost_to_go.back() == 0.0);
  // On the path the heuristic is the cost to go; off it, never below the cheapest detour.
  CHECK(path.Heuristic(path.q.front(), 100.0) == Approx(path.cost_to_go.front()));

  // Backward (from the goal): the same kind of path, start … goal, its cost to go the path length.
  const StaticPath backward = FindStaticPath(lattice, *d, 2.0, 10000, {}, 0.0, SearchDirection::kBackward);
  REQUIRE(backward.outcome == StaticPath::Outcome::kFound);
  REQUIRE(backward.q.size() >= 2);
  CHECK((backward.q.front() - scenario->start().q).norm() == 0.0);
  CHECK((backward.q.back() - scenario->goal().q).norm() == 0.0);
  for (size_t k = 0; k + 1 < backward.q.size(); ++k) {
    CHECK(lattice.Evaluate(backward.q[k + 1], *d).valid());
    CHECK((backward.q[k + 1] - backward.q[k]).cwiseAbs().maxCoeff() <= lattice.options().resolution + 1e-9);
    CHECK(backward.cost_to_go[k] == Approx(backward.cost_to_go[k + 1] + (backward.q[k + 1] - backward.q[k]).norm()));
  }
  CHECK(backward.cost_to_go.back() == 0.0);
  // Where the goal is off the forward lattice (δ = 0.23 here), the backward search's unprojected nodes
  // (on the goal's lattice, q_goal + δ·k) are moved onto the forward one (q_start + δ·k): none stays
  // on the goal's lattice, and the heuristic does not charge the lattices' offset at every node.
  LatticeOptions odd;
  odd.resolution = 0.23;
  const Lattice odd_lattice(scenario, odd);
  auto on = [&](const Eigen::VectorXd& q, const Eigen::VectorXd& anchor) {
    const Eigen::ArrayXd k = (q - anchor).array() / odd.resolution;
    return ((k - k.round()).abs() < 1e-9).all();
  };
  REQUIRE_FALSE(on(scenario->goal().q, scenario->start().q));
  const StaticPath snapped = FindStaticPath(odd_lattice, *d, 2.0, 20000, {}, 0.0, SearchDirection::kBackward);
  REQUIRE(snapped.outcome == StaticPath::Outcome::kFound);
  int on_forward = 0;
  for (size_t k = 1; k + 1 < snapped.q.size(); ++k) {
    CHECK_FALSE(on(snapped.q[k], scenario->goal().q));
    on_forward += on(snapped.q[k], scenario->start().q) ? 1 : 0;
  }
  CHECK(on_forward > 0);
  CHECK(snapped.cost_to_go.front() == Approx(CostToGoOf(snapped.q)));

  // Neighbouring-joint pairs: 2(N−1) more successors, q ± δ(e_j − e_{j+1}), after the 2N single ones.
  LatticeOptions pairs;
  pairs.neighbour_pair_successors = true;
  const Lattice pair_lattice(scenario, pairs);
  const Eigen::VectorXd& q0 = scenario->start().q;
  const auto single = lattice.Successors(q0), both = pair_lattice.Successors(q0);
  const int n = scenario->dof();
  REQUIRE(both.size() == single.size() + 2 * static_cast<size_t>(n - 1));
  for (size_t i = 0; i < single.size(); ++i) CHECK(both[i] == single[i]);
  Eigen::VectorXd step = Eigen::VectorXd::Zero(n);
  step[0] = pairs.resolution;
  step[1] = -pairs.resolution;
  CHECK(both[single.size()] == q0 + step);
  CHECK(both[single.size() + 1] == q0 - step);

  // The torque-limited pendulum: the lattice between hanging and upright is empty.
  auto pendulum = Load(test::TestModelPath("pendulum"));
  Lattice pendulum_lattice(pendulum, {});
  MjDataPtr dp = MakeData(pendulum->model());
  CHECK(FindStaticPath(pendulum_lattice, *dp, 2.0, 10000).outcome == StaticPath::Outcome::kExhausted);
  InsatOptions options = InsatOptions::Defaults();
  options.heuristic = InsatOptions::Heuristic::kStaticPath;
  options.static_path_search = InsatOptions::StaticPathSearch::kLattice;  // the lattice path alone: a proof
  InsatPlanner planner(pendulum, options);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(30));
  CHECK(result.status == PlanStatus::kNoPath);
  CHECK_THAT(result.message, Catch::Contains("no statically feasible lattice path"));
  // The portfolio (the default) tries every round, then the Euclidean search, and says why each
  // round had no path.
  InsatPlanner portfolio(pendulum, InsatOptions::Defaults());
  const PlanResult all = portfolio.Plan(StopCondition::AfterSeconds(60));
  INFO(all.message);
  CHECK(all.status == PlanStatus::kNoPath);
  CHECK_THAT(all.message, Catch::Contains("OPEN is empty") && Catch::Contains("lattice path (contact cost 0): exhausted") &&
                              Catch::Contains("sampled path (seed 1)") && Catch::Contains("coarse lattice"));
}
