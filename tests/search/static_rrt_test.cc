// The sampling static path search (core/search/static_rrt.h), the lattice's snap onto a surface
// (Lattice::EvaluateOrSnap) and INSAT's shortcut successors onto the static path: hyper9_tube_step
// (the 9-DoF arm entering the tube and lying over the step) solved end to end with 2 threads.

#include <algorithm>

#include <catch2/catch.hpp>

#include "core/dynamics/contact_dynamics.h"
#include "core/search/insat_planner.h"
#include "core/search/lattice.h"
#include "core/dynamics/mujoco_support.h"
#include "core/settings/plan_json.h"
#include "core/search/static_rrt.h"
#include "core/dynamics/static_torque.h"
#include "core/optimization/trajectory_validator.h"
#include "test_paths.h"
#include "workers/thread_pool.h"

using namespace insat;

namespace {

std::shared_ptr<const Scenario> Hyper9() {
  return std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath("hyper9_tube_step")));
}

// The options of scripts/reproduce's hyper9 run (insat-plan --heuristic static-path --static-search
// sampling --path-successors --segment-iterations 0 --whole-iterations 0 --waypoint-tolerance 0.05),
// without its --static-restarts 3 (seed 1's path alone, one round).
InsatOptions Hyper9Options() {
  InsatOptions options = InsatOptions::Defaults();
  options.heuristic = InsatOptions::Heuristic::kStaticPath;
  options.static_path_search = InsatOptions::StaticPathSearch::kSampling;
  options.static_path_restarts = 0;
  options.lattice.max_projection_distance = 3.2;  // no bound, as in that run (the default is δ/2 now)
  options.static_path_successors = true;
  options.segment.max_iterations = 0;
  options.whole.max_iterations = 0;
  options.waypoint_tolerance = 0.05;
  return options;
}

Eigen::VectorXd Q(std::initializer_list<double> values) {
  Eigen::VectorXd q(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (const double v : values) q[i++] = v;
  return q;
}

// World position of a site at configuration q.
Eigen::Vector3d SitePosition(const Scenario& scenario, const Eigen::VectorXd& q, const char* site) {
  const mjModel& m = scenario.model();
  MjDataPtr d = MakeData(m);
  std::copy_n(q.data(), m.nq, d->qpos);
  mj_kinematics(&m, d.get());
  const int id = mj_name2id(&m, mjOBJ_SITE, site);
  REQUIRE(id >= 0);
  return Eigen::Vector3d(d->site_xpos[3 * id], d->site_xpos[3 * id + 1], d->site_xpos[3 * id + 2]);
}

}  // namespace

TEST_CASE("EvaluateOrSnap puts an arm hanging just above a surface down onto it") {
  auto scenario = Hyper9();
  Lattice lattice(scenario, {});
  MjDataPtr d = MakeData(scenario->model());
  // The forearm stretched into the tube, the wrist tip resting on the floor: braced, valid.
  const Eigen::VectorXd resting = Q({0, 1.48, 0, 0, -0.18, 0, 0.801, 0, 0});
  const LatticeConfiguration rest = lattice.Evaluate(resting, *d);
  REQUIRE(rest.valid());
  REQUIRE(rest.in_contact);
  // The wrist turned up 0.15 rad: the tip hangs above the floor and the arm cannot hold itself.
  Eigen::VectorXd lifted = resting;
  lifted[6] -= 0.15;
  const LatticeConfiguration hanging = lattice.Evaluate(lifted, *d);
  REQUIRE(hanging.verdict == LatticeVerdict::kTorqueLimit);
  REQUIRE_FALSE(hanging.in_contact);
  // Snapped: back on the floor, braced, a small move.
  const LatticeConfiguration snapped = lattice.EvaluateOrSnap(lifted, *d, 0.05);
  INFO(snapped.reason);
  REQUIRE(snapped.valid());
  CHECK(snapped.in_contact);
  CHECK(snapped.projected);
  CHECK(snapped.max_penetration <= lattice.options().surface_band);
  CHECK((snapped.q - lifted).cwiseAbs().maxCoeff() < 0.15);
  // Out of reach (1 mm), or reach 0: the plain verdict.
  CHECK(lattice.EvaluateOrSnap(lifted, *d, 0.001).verdict == LatticeVerdict::kTorqueLimit);
  CHECK(lattice.EvaluateOrSnap(lifted, *d, 0.0).verdict == LatticeVerdict::kTorqueLimit);
  // A configuration already valid is returned as Evaluate has it.
  const LatticeConfiguration same = lattice.EvaluateOrSnap(resting, *d, 0.05);
  CHECK(same.q == rest.q);
  CHECK_FALSE(same.projected);
}

TEST_CASE("the sampling static path search finds hyper9's way into the tube, deterministically") {
  auto scenario = Hyper9();
  Lattice lattice(scenario, {});
  MjDataPtr d = MakeData(scenario->model());
  StaticRrtOptions options;  // seed 1, nodes one lattice step (0.2 rad) apart
  const StaticPath path = FindStaticPathRrt(lattice, *d, options);
  REQUIRE(path.outcome == StaticPath::Outcome::kFound);
  REQUIRE(path.q.size() >= 3);
  CHECK(path.q.front() == scenario->start().q);
  CHECK(path.q.back() == scenario->goal().q);
  int in_contact = 0;
  for (size_t k = 0; k < path.q.size(); ++k) {
    const LatticeConfiguration c = lattice.Evaluate(path.q[k], *d);
    INFO("node " << k << ": " << c.reason);
    REQUIRE(c.valid());
    CHECK_FALSE(c.projected);  // every node already lies in the band (or free)
    CHECK(c.torque_ratio <= options.max_torque_ratio + 1e-9);  // the torque margin
    in_contact += c.in_contact ? 1 : 0;
    if (k + 1 < path.q.size()) {
      CHECK((path.q[k + 1] - path.q[k]).cwiseAbs().maxCoeff() <= options.spacing + 1e-9);
      CHECK(path.cost_to_go[k] == Approx(path.cost_to_go[k + 1] + (path.q[k + 1] - path.q[k]).norm()));
    }
  }
  CHECK(in_contact >= 2);  // it lies down on the floor and the step, it is not carried
  CHECK(path.cost_to_go.back() == 0.0);
  CHECK(path.expansions >= 1);
  CHECK(path.evaluations > path.expansions);

  // The same options give the same path; another seed, another search.
  const StaticPath again = FindStaticPathRrt(lattice, *d, options);
  REQUIRE(again.q.size() == path.q.size());
  for (size_t k = 0; k < path.q.size(); ++k) CHECK(again.q[k] == path.q[k]);
  CHECK(again.evaluations == path.evaluations);

  // A budget too small: kBudget, no path; a stop: kStopped.
  StaticRrtOptions tiny = options;
  tiny.max_samples = 1;
  const StaticPath none = FindStaticPathRrt(lattice, *d, tiny);
  CHECK(none.outcome == StaticPath::Outcome::kBudget);
  CHECK(none.q.empty());
  CHECK(FindStaticPathRrt(lattice, *d, options, [] { return true; }).outcome == StaticPath::Outcome::kStopped);
  StaticRrtOptions bad = options;
  bad.max_torque_ratio = 1.5;  // (0, 1]
  CHECK_THROWS_AS(FindStaticPathRrt(lattice, *d, bad), std::invalid_argument);
  bad = options;
  bad.spacing = 0.5 * bad.step;
  CHECK_THROWS_AS(FindStaticPathRrt(lattice, *d, bad), std::invalid_argument);
}

TEST_CASE("hyper9_tube_step: the defaults enter the tube and lie over the step, robust under the perturbed replays") {
  auto scenario = Hyper9();
  MjDataPtr d = MakeData(scenario->model());
  // Stretched out in the tube the arm cannot hold itself: the floor and the step must carry it.
  REQUIRE_FALSE(CheckStaticTorque(*scenario, *d, scenario->goal().q).feasible);

  // The defaults, as insat-plan and the service run them: the static path portfolio (its sampled
  // rounds with their shortcut successors), greedy turns, the perturbed replays of the plan found.
  // (Until the seventeenth session only a recipe — one sampled path, no projection bound, no
  // perturbed replays — reached this goal: docs/BENCHMARKS.md.)
  const InsatOptions options = InsatOptions::Defaults();
  InsatPlanner planner(scenario, options, std::make_shared<ThreadPool>(2));
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(900));
  INFO(result.message);
  REQUIRE(result.status == PlanStatus::kSolved);
  const Trajectory& plan = result.trajectory;
  CHECK(result.validation.feasible);
  CHECK(result.robustness.robust);
  CHECK(result.validation.max_torque_ratio <= options.torque_headroom * (1.0 + 1e-9));
  CHECK(static_cast<int>(plan.feedback.size()) == plan.intervals());  // the plan's law
  CHECK(plan.virtual_forces_off());
  CHECK(result.stats.static_path_nodes >= 3);
  CHECK(result.stats.path_successors_reached >= 1);
  CHECK((plan.final_state().q - scenario->goal().q).cwiseAbs().maxCoeff() <= 0.02);
  // It ends lying on the floor and the step, the tool tip beyond the step (x > 0.775), inside the tube.
  REQUIRE_FALSE(plan.contact.empty());
  const std::vector<std::string> last = SurfaceNames(*scenario, plan.contact.back());
  CHECK(std::find(last.begin(), last.end(), "tube_floor") != last.end());
  CHECK(std::find(last.begin(), last.end(), "tube_step") != last.end());
  const Eigen::Vector3d tip = SitePosition(*scenario, plan.final_state().q, "end_effector");
  CHECK(tip.x() > 0.775);
  CHECK(std::abs(tip.y()) < 0.15);
  // It enters from outside: the start's tip is not in the tube.
  CHECK(SitePosition(*scenario, scenario->start().q, "end_effector").x() < 0.40);

  // An independent replay in plain MuJoCo (a fresh ContactDynamics, virtual forces off) agrees.
  ContactDynamics dynamics(scenario);
  const ValidationReport replay = ValidateTrajectory(
      dynamics, scenario->start(), plan, {scenario->goal().q, scenario->goal().qd, options.goal_hold_intervals});
  INFO(replay.message);
  CHECK(replay.feasible);
}

TEST_CASE("hyper9_tube_step: a stalled search hands on to another sampled path's round, the same for 1 and 2 threads") {
  auto scenario = Hyper9();
  InsatOptions options = Hyper9Options();
  options.bracing_refinement = false;
  // Seed 3's path touches down on the tube wall from a free-space hold at 0.947 of joint2's limit,
  // an edge that fails at the search's 11th expansion: 5 expansions later its round hands on to seed
  // 4's (which hands back after its own 5, and so on, each round's patience doubling).
  options.static_rrt.seed = 3;
  options.static_path_restarts = 1;
  options.static_path_stall_expansions = 5;
  options.max_expansions = 24;
  std::vector<PlanResult> results;
  for (const int threads : {1, 2}) {
    InsatPlanner planner(scenario, options, threads > 1 ? std::make_shared<ThreadPool>(threads) : nullptr);
    results.push_back(planner.Plan(StopCondition::AfterSeconds(600)));
  }
  const PlanStats &one = results[0].stats, &two = results[1].stats;
  INFO(results[0].message);
  CHECK(results[0].status == PlanStatus::kNoPath);  // the expansion limit
  CHECK(one.static_path_restarts >= 1);
  CHECK(one.expansions == 24);
  CHECK(one.path_successors_reached >= 10);
  CHECK(two.threads == 2);
  CHECK(two.static_path_restarts == one.static_path_restarts);
  CHECK(two.static_path_evaluations == one.static_path_evaluations);
  CHECK(two.expansions == one.expansions);
  CHECK(two.optimizations == one.optimizations);
  CHECK(two.path_successors_reached == one.path_successors_reached);
  CHECK(two.best_heuristic == one.best_heuristic);
  CHECK(results[1].status == results[0].status);

  options.static_path_stall_expansions = 0;
  CHECK_THROWS_AS(InsatPlanner(scenario, options), std::invalid_argument);
}
