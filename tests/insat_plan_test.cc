// The proof, end to end: `insat-plan` (the command line, as a user runs it) solves the
// whole planar_ledge — from hanging to stretched out on the ledge, a goal the arm cannot hold in
// free space — and plan.json holds a validated plan that ends on the ledge, touches it for a
// substantial part of the motion and keeps every |u| ≤ u_lim. The plan is replayed here again in
// plain MuJoCo from its torques alone. About 5 minutes on 2 cores.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "child_process.h"
#include "core/contact_dynamics.h"
#include "core/mujoco_support.h"
#include "core/static_torque.h"
#include "core/trajectory_validator.h"
#include "test_paths.h"

using namespace insat;

TEST_CASE("insat-plan solves planar_ledge from hanging to the ledge, braced, within every limit") {
  const auto dir = std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("insat-plan-{}", getpid());
  std::filesystem::create_directories(dir);
  const std::string out = (dir / "planar_ledge.json").string();
  const std::string scenario_file = test::ScenarioPath("planar_ledge");
  // The command documented in README.md and docs/BENCHMARKS.md ("planar_ledge from hanging").
  test::ChildProcess plan(std::string(INSAT_BINARY_DIR) + "/client/insat-plan",
                          {scenario_file, "--heuristic", "static-path", "--resolution", "0.3", "--segment-iterations", "0",
                           "--whole-iterations", "0", "--waypoint-tolerance", "0.075", "--threads", "2", "--time-limit",
                           "1400", "--out", out},
                          (dir / "insat-plan.log").string());
  REQUIRE(plan.WaitExit(1450.0));
  INFO(plan.log());
  REQUIRE(plan.exit_code() == 0);  // 0 only for a validated plan

  std::ifstream f(out);
  REQUIRE(f);
  const nlohmann::json j = nlohmann::json::parse(f);
  REQUIRE(j["status"] == "solved");
  const Scenario scenario = Scenario::Load(scenario_file);
  const int n = scenario.dof();

  // The goal is statically infeasible in free space: the ledge must carry the arm there.
  MjDataPtr data = MakeData(scenario.model());
  CHECK_FALSE(CheckStaticTorque(scenario, *data, scenario.goal().q).feasible);

  // Ends on the ledge, in contact for a substantial part of the motion.
  const auto& contact = j["contact"];
  REQUIRE(contact.size() > 0);
  CHECK(contact.back() == nlohmann::json::array({"ledge"}));
  CHECK(j["contact_fraction"].get<double>() >= 0.3);
  CHECK(j["max_torque_ratio"].get<double>() <= 1.0);

  // Every |u| ≤ u_lim, and the torques alone, replayed from the start keyframe in plain MuJoCo
  // (virtual forces off), reach x^G within every limit.
  std::vector<Eigen::VectorXd> u;
  for (const auto& row : j["u"]) {
    REQUIRE(row.size() == static_cast<size_t>(n));
    Eigen::VectorXd v(n);
    for (int k = 0; k < n; ++k) v[k] = row[static_cast<size_t>(k)].get<double>();
    CHECK((v.cwiseAbs().array() <= scenario.limits().torque.array()).all());
    u.push_back(v);
  }
  REQUIRE(u.size() + 1 == j["q"].size());
  ContactDynamics dynamics(std::make_shared<const Scenario>(scenario));
  const ValidationReport replay = ValidateTrajectory(dynamics, scenario.start(), u, {scenario.goal().q, scenario.goal().qd, 5});
  INFO(replay.message);
  CHECK(replay.feasible);
  CHECK(replay.goal_error <= ValidationOptions{}.goal_tolerance);
}
