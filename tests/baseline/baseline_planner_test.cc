// The baseline planner (core/baseline/baseline_planner.h: OMPL RRT-Connect with contact as collision, then
// direct collocation with Ipopt, validated in plain MuJoCo): free-space Gen3 solved within every
// limit, honest refusals where the task needs contact, the torque-limits-lifted mode reporting the
// excess over the real limits, and every returned plan re-validated here.

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <thread>

#include <catch2/catch.hpp>

#include "core/baseline/baseline_planner.h"
#include "core/baseline/collocation.h"
#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/mujoco_support.h"
#include "core/optimization/trajectory_validator.h"
#include "core/qp/ipopt_lock.h"
#include "core/qp/ipopt_qp_solver.h"
#include "test_paths.h"

using namespace insat;
using Catch::Matchers::Contains;

namespace {

std::shared_ptr<const Scenario> Load(const std::string& name) {
  return std::make_shared<const Scenario>(Scenario::Load(test::ScenarioPath(name)));
}

// Replays a returned plan from the start in plain MuJoCo (BaselineReplayModel: ctrl clamping off when
// the limits were lifted, so the torques are applied as planned) with the validator.
ValidationReport Revalidate(std::shared_ptr<const Scenario> scenario, const PlanResult& result, const BaselineOptions& options) {
  std::shared_ptr<mjModel> model(BaselineReplayModel(*scenario, options).release(), MjModelDeleter{});
  ContactDynamics dynamics(scenario, model, options.dynamics);
  const SegmentTarget target{scenario->goal().q, scenario->goal().qd, options.goal_hold_intervals};
  return ValidateTrajectory(dynamics, scenario->start(), result.trajectory.u, target, options.validation);
}

}  // namespace

TEST_CASE("baseline: free-space Gen3 with 2.5 kg gets a plan within every limit, re-validated here") {
  auto scenario = Load("gen3_cabinets_freespace");
  BaselineOptions options;
  BaselinePlanner planner(scenario, options);
  const auto t0 = std::chrono::steady_clock::now();
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(60));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(result.message);
  REQUIRE(result.status == PlanStatus::kSolved);
  CHECK(seconds < 30.0);
  CHECK(result.validation.feasible);
  CHECK(result.validation.max_torque_ratio <= 1.0);
  CHECK(planner.last_report().rrt_solved);
  CHECK(planner.last_report().max_torque_ratio <= 1.0);
  CHECK(result.stats.optimizations >= 1);
  CHECK(result.stats.wall_seconds > 0.0);
  CHECK_THAT(result.message, Contains("validated in plain MuJoCo"));
  CHECK(result.trajectory.contact_fraction() == 0.0);  // contact is collision for the baseline

  // (d) a returned plan validates in plain MuJoCo, whoever checks it.
  const ValidationReport v = Revalidate(scenario, result, options);
  INFO(v.message);
  CHECK(v.feasible);
  CHECK(v.max_torque_ratio <= 1.0);
  CHECK(v.max_velocity_ratio <= 1.0);
  CHECK(v.max_acceleration_ratio <= 1.0);
  CHECK_FALSE(v.collision);
  REQUIRE(v.replay.x.size() == result.trajectory.x.size());
  CHECK((v.replay.x.back() - result.trajectory.x.back()).cwiseAbs().maxCoeff() == 0.0);  // bit-identical replay
}

TEST_CASE("baseline: planar_ledge's goal lies on the ledge, so the baseline refuses it honestly") {
  BaselinePlanner planner(Load("planar_ledge"));
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(30));
  INFO(result.message);
  CHECK(result.status == PlanStatus::kInvalidGoal);
  CHECK_THAT(result.message, Contains("treats every contact as collision"));
  CHECK_THAT(result.message, Contains("ledge"));
  CHECK(result.trajectory.u.empty());
}

TEST_CASE("baseline: gen3_shelf_to_table is not solved, naming the torque limit the free-space start exceeds") {
  auto scenario = Load("gen3_shelf_to_table");
  BaselinePlanner planner(scenario);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(30));
  INFO(result.message);
  CHECK_FALSE(result.solved());
  CHECK(result.trajectory.u.empty());
  CHECK_THAT(result.message, Contains("joint_2"));
  CHECK_THAT(result.message, Contains("torque") || Contains("N·m"));
}

TEST_CASE("baseline: with the torque limits lifted, a free-space plan reports max |u|/u_lim against the real limits") {
  auto scenario = Load("gen3_cabinets_freespace");
  BaselineOptions options;
  options.torque_limit_scale = 2.0;
  BaselinePlanner planner(scenario, options);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(60));
  INFO(result.message);
  REQUIRE(result.status == PlanStatus::kSolved);
  const BaselineReport& report = planner.last_report();
  CHECK(report.torque_limit_scale == 2.0);
  CHECK(report.max_torque_ratio <= 2.0);
  CHECK(result.validation.max_torque_ratio == Approx(report.max_torque_ratio));  // the REAL ratio
  CHECK_THAT(result.message, Contains("LIFTED"));
  CHECK_THAT(result.message, Contains("against the REAL limits"));
  if (report.max_torque_ratio > 1.0) CHECK_THAT(result.message, Contains("exceeding them by"));

  // (d) Re-validated here against the real limits: at most the torque check fails.
  const ValidationReport v = Revalidate(scenario, result, options);
  INFO(v.message);
  CHECK(v.max_torque_ratio == Approx(report.max_torque_ratio));
  CHECK(v.feasible == (report.max_torque_ratio <= 1.0 + 1e-9));
  CHECK(v.max_velocity_ratio <= 1.0);
  CHECK(v.max_acceleration_ratio <= 1.0);
  CHECK_FALSE(v.collision);
  CHECK(v.goal_error <= options.validation.goal_tolerance);
  if (!v.feasible) {
    CHECK(v.message.rfind("torque ", 0) == 0);
    CHECK(v.message.find(';') == std::string::npos);  // the only problem
  }
}

TEST_CASE("baseline: gen3_shelf_to_table with the torque limits lifted reports by how much the real ones are exceeded") {
  auto scenario = Load("gen3_shelf_to_table");
  BaselineOptions options;
  options.torque_limit_scale = std::numeric_limits<double>::infinity();
  options.endpoint_contact = BaselineOptions::EndpointContact::kAllowResting;  // the keyframes rest on the board/table
  options.duration_retries = 0;  // CI-sized: one duration, one tube, then the path itself
  options.tube_retries = 0;
  BaselinePlanner planner(scenario, options);
  const PlanResult result = planner.Plan(StopCondition::AfterSeconds(60));
  INFO(result.message);
  const BaselineReport& report = planner.last_report();
  CHECK(report.rrt_solved);
  CHECK(report.max_torque_ratio > 1.0);  // free space needs more than the real limits (joint_2 at the start)
  CHECK(report.worst_torque_joint == 1);
  CHECK_THAT(result.message, Contains("against the REAL limits"));
  // Solved since the replay model's detection margins are cut (BaselineReplayModel): before, a
  // phantom box–box contact ejected the payload from the shelf in every replay.
  REQUIRE(result.solved());
  CHECK_THAT(result.message, Contains("exceeding them by"));
  const ValidationReport v = Revalidate(scenario, result, options);
  INFO(v.message);
  CHECK(v.max_torque_ratio == Approx(report.max_torque_ratio));
  CHECK_FALSE(v.collision);
  CHECK(v.max_velocity_ratio <= 1.0 + 1e-9);
}

TEST_CASE("baseline: a cancelled stop condition returns kCancelled at once") {
  BaselinePlanner planner(Load("gen3_cabinets_freespace"));
  StopCondition stop;
  stop.Cancel();
  const PlanResult result = planner.Plan(stop);
  CHECK(result.status == PlanStatus::kCancelled);
  CHECK(result.trajectory.u.empty());
}

TEST_CASE("collocation: inverse dynamics at rest is the gravity torque, and options are checked") {
  auto scenario = Load("gen3_cabinets_freespace");
  DirectCollocation collocation(scenario);
  const int n = scenario->dof();
  const Eigen::VectorXd u = collocation.InverseDynamics(scenario->start().q, Eigen::VectorXd::Zero(n), Eigen::VectorXd::Zero(n));
  CHECK(u.allFinite());
  CHECK(u.cwiseAbs().maxCoeff() > 1.0);  // the 2.5 kg payload weighs on joint_2
  CollocationOptions bad;
  bad.torque_fraction = 0.0;
  CHECK_THROWS(bad.Validate());
  BaselineOptions bo;
  bo.torque_limit_scale = -1.0;
  CHECK_THROWS_AS(BaselinePlanner(scenario, bo), std::invalid_argument);
}

TEST_CASE("collocation and the Ipopt QP solver hold the process's one Ipopt lock (MUMPS is not thread-safe)") {
  // While this thread holds IpoptLock(), neither a collocation solve nor an Ipopt QP solver on other
  // threads may run Ipopt; both finish once it is released. (Each had its own mutex before, so a
  // baseline solve and an SCvx QP fallback could run MUMPS at once.)
  auto scenario = Load("gen3_cabinets_freespace");
  CollocationProblem problem;
  problem.start = scenario->start();
  problem.goal = scenario->start().q;
  problem.goal[0] += 0.05;
  problem.dt = 0.05;
  for (int k = 0; k <= 6; ++k) {
    problem.initial.push_back(k < 5 ? Eigen::VectorXd(scenario->start().q + (problem.goal - scenario->start().q) * (k / 5.0))
                                    : problem.goal);
  }
  CollocationOptions options;
  options.max_iterations = 5;
  ConvexQp qp;  // min (z − 1)², 0 ≤ z ≤ 3
  qp.hessian_diagonal = Eigen::VectorXd::Constant(1, 2.0);
  qp.gradient = Eigen::VectorXd::Constant(1, -2.0);
  qp.lower = Eigen::VectorXd::Zero(1);
  qp.upper = Eigen::VectorXd::Constant(1, 3.0);
  qp.constraint_lower.resize(0);
  qp.constraint_upper.resize(0);

  std::atomic<bool> collocation_done{false}, qp_done{false};
  CollocationResult collocated;
  QpSolution solved;
  std::unique_lock<std::mutex> held(IpoptLock());
  std::thread collocation_thread([&] {
    DirectCollocation collocation(scenario);
    collocated = collocation.Solve(problem, options);
    collocation_done = true;
  });
  std::thread qp_thread([&] {
    IpoptQpSolver solver;
    solved = solver.Solve(qp);
    qp_done = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  CHECK_FALSE(collocation_done);
  CHECK_FALSE(qp_done);
  held.unlock();
  collocation_thread.join();
  qp_thread.join();
  CHECK(collocation_done);
  CHECK(qp_done);
  CHECK(collocated.iterations > 0);
  CHECK(collocated.u.size() == 6);
  CHECK(solved.status == QpStatus::kSolved);
  CHECK(solved.z[0] == Approx(1.0).margin(1e-6));
}
