// The issue's proof, end to end: `insat-plan` (the command line, as a user runs it) solves the
// whole planar_ledge — from hanging to stretched out on the ledge, a goal the arm cannot hold in
// free space — and plan.json holds a validated plan that ends on the ledge, touches it for a
// substantial part of the motion and keeps every |u| within the headroom. The plan's feedback law is
// replayed here again in plain MuJoCo. About 5 minutes on 2 cores. Then the ledge's last phase with
// the defaults: its plan.json is a policy (feedback law, headroom, perturbed replays), replayed by
// hand in plain MuJoCo from the file alone, nominal and from a perturbed start.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "child_process.h"
#include "core/dynamics/contact_dynamics.h"
#include "core/search/insat_planner.h"
#include "core/dynamics/mujoco_support.h"
#include "core/plan/robustness.h"
#include "core/dynamics/static_torque.h"
#include "core/settings/planner_settings.h"
#include "core/plan/trajectory_json.h"
#include "core/optimization/trajectory_validator.h"
#include "test_paths.h"

using namespace insat;

TEST_CASE("insat-plan solves planar_ledge from hanging to the ledge, braced, within every limit") {
  const auto dir = std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("insat-plan-{}", getpid());
  std::filesystem::create_directories(dir);
  const std::string out = (dir / "planar_ledge.json").string();
  const std::string scenario_file = test::ScenarioPath("planar_ledge");
  // The defaults, as a user runs it (README.md): no setting but the threads (the static path
  // portfolio finds its round; docs/BENCHMARKS.md, "Portfolio").
  test::ChildProcess plan(std::string(INSAT_BINARY_DIR) + "/client/insat-plan",
                          {scenario_file, "--threads", "2", "--time-limit", "1400", "--out", out},
                          (dir / "insat-plan.log").string());
  REQUIRE(plan.WaitExit(1450.0));
  INFO(plan.log());
  REQUIRE(plan.exit_code() == 0);  // 0 only for a validated plan

  std::ifstream f(out);
  REQUIRE(f);
  const nlohmann::json j = nlohmann::json::parse(f);
  REQUIRE(j["status"] == "solved");
  nlohmann::json defaults = SettingsJson(PlannerConfiguration{});  // nothing but the defaults (and the limit)
  defaults["time_limit"] = 1400.0;
  CHECK(j["options"] == defaults);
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

  // Every |u| within the headroom (InsatOptions::torque_headroom, recorded in plan.json), and the plan's
  // feedback law, replayed from the start keyframe in plain MuJoCo (virtual forces off), reaches x^G
  // within every limit.
  const double headroom = j["options"]["torque_headroom"].get<double>();
  CHECK(headroom == InsatOptions{}.torque_headroom);
  std::vector<Eigen::VectorXd> u;
  for (const auto& row : j["u"]) {
    REQUIRE(row.size() == static_cast<size_t>(n));
    Eigen::VectorXd v(n);
    for (int k = 0; k < n; ++k) v[k] = row[static_cast<size_t>(k)].get<double>();
    CHECK((v.cwiseAbs().array() <= headroom * (1.0 + 1e-9) * scenario.limits().torque.array()).all());
    u.push_back(v);
  }
  REQUIRE(u.size() + 1 == j["q"].size());
  const Trajectory policy = ReadTrajectoryJson(j, n);
  REQUIRE(policy.feedback.size() == u.size());
  CHECK(j["robustness"]["robust"] == true);
  ContactDynamics dynamics(std::make_shared<const Scenario>(scenario));
  const ValidationReport replay = ValidateTrajectory(dynamics, scenario.start(), policy, {scenario.goal().q, scenario.goal().qd, 5});
  INFO(replay.message);
  CHECK(replay.feasible);
  CHECK(replay.goal_error <= ValidationOptions{}.goal_tolerance);
}

namespace {

// plan.json's feedback law replayed in plain MuJoCo as docs/plan-format.md states it, without the
// planner's code: mj_step, dt/timestep steps per interval, ctrl = clamp(u_k + K_k (x(t_k) − x_k)).
struct LawReplay {
  std::vector<Eigen::VectorXd> x;  // at the start of every interval, and the end
};
LawReplay ReplayLaw(const mjModel& m, const nlohmann::json& j, const Eigen::VectorXd& q0, const Eigen::VectorXd& qd0) {
  const int n = m.nu;
  auto vec = [](const nlohmann::json& a) {
    Eigen::VectorXd v(static_cast<Eigen::Index>(a.size()));
    for (size_t i = 0; i < a.size(); ++i) v[static_cast<Eigen::Index>(i)] = a[i].get<double>();
    return v;
  };
  MjDataPtr d = MakeData(m);
  mj_resetData(&m, d.get());
  for (int k = 0; k < n; ++k) {
    d->qpos[k] = q0[k];
    d->qvel[k] = qd0[k];
  }
  const int substeps = static_cast<int>(std::lround(j["dt"].get<double>() / m.opt.timestep));
  const auto& u = j["u"];
  const auto& K = j["feedback"]["K"];
  LawReplay r;
  for (size_t i = 0; i <= u.size(); ++i) {
    Eigen::VectorXd x(2 * n);
    for (int k = 0; k < n; ++k) {
      x[k] = d->qpos[k];
      x[n + k] = d->qvel[k];
    }
    r.x.push_back(x);
    if (i == u.size()) break;
    Eigen::VectorXd ref(2 * n);
    ref << vec(j["q"][i]), vec(j["qd"][i]);
    Eigen::VectorXd ctrl = vec(u[i]);
    for (int row = 0; row < n; ++row) ctrl[row] += vec(K[i][static_cast<size_t>(row)]).dot(x - ref);
    for (int k = 0; k < n; ++k) {
      const double lim = j["torque_limit"][static_cast<size_t>(k)].get<double>();
      d->ctrl[k] = std::clamp(ctrl[k], -lim, lim);
    }
    for (int s = 0; s < substeps; ++s) mj_step(&m, d.get());
  }
  return r;
}

}  // namespace

TEST_CASE("insat-plan's plan for the ledge's last phase is a policy: feedback law, headroom, perturbed replays, replayed by hand") {
  const auto dir = std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("insat-plan-law-{}", getpid());
  std::filesystem::create_directories(dir);
  const std::string out = (dir / "ledge_last.json").string();
  const std::string scenario_file = test::ScenarioPath("planar_ledge");
  // README's command for the last phase, with the defaults.
  test::ChildProcess plan(std::string(INSAT_BINARY_DIR) + "/client/insat-plan",
                          {scenario_file, "--start", "-1.5707963 0 0 -0.6 0", "--threads", "2", "--out", out},
                          (dir / "insat-plan.log").string());
  REQUIRE(plan.WaitExit(300.0));
  INFO(plan.log());
  REQUIRE(plan.exit_code() == 0);
  std::ifstream f(out);
  const nlohmann::json j = nlohmann::json::parse(f);
  REQUIRE(j["status"] == "solved");
  const Scenario loaded = Scenario::Load(scenario_file);
  const int n = loaded.dof();
  const size_t T = j["u"].size();

  // The law: T gains of N rows of 2N.
  REQUIRE(j["feedback"]["type"] == "tvlqr");
  REQUIRE(j["feedback"]["K"].size() == T);
  for (const auto& K : j["feedback"]["K"]) {
    REQUIRE(K.size() == static_cast<size_t>(n));
    for (const auto& row : K) REQUIRE(row.size() == static_cast<size_t>(2 * n));
  }
  // Headroom: the feed-forward within the default headroom of every limit.
  const double headroom = InsatOptions{}.torque_headroom;
  CHECK(j["options"]["torque_headroom"].get<double>() == headroom);
  CHECK(j["max_torque_ratio"].get<double>() <= headroom + 1e-9);
  CHECK(j["torque_headroom_kept"].get<double>() >= 1.0 - headroom - 1e-9);
  // The perturbed replays the planner ran, each feasible.
  REQUIRE(j["robustness"]["robust"] == true);
  REQUIRE(j["robustness"]["replays"].size() == 9);
  for (const auto& r : j["robustness"]["replays"]) {
    INFO(r["name"].get<std::string>() << ": " << r["message"].get<std::string>());
    CHECK(r["feasible"] == true);
    CHECK(r["goal_error"].get<double>() <= 0.02);
  }

  // Replayed by hand from the file: the nominal run reproduces the plan's states bit for bit ...
  const mjModel& m = loaded.model();
  auto row = [&](const char* key, size_t i) {
    Eigen::VectorXd v(n);
    for (int k = 0; k < n; ++k) v[k] = j[key][i][static_cast<size_t>(k)].get<double>();
    return v;
  };
  const Eigen::VectorXd q0 = row("q", 0), qd0 = row("qd", 0);
  const LawReplay nominal = ReplayLaw(m, j, q0, qd0);
  double deviation = 0.0;
  for (size_t i = 0; i <= T; ++i) {
    Eigen::VectorXd x(2 * n);
    x << row("q", i), row("qd", i);
    deviation = std::max(deviation, (nominal.x[i] - x).cwiseAbs().maxCoeff());
  }
  CHECK(deviation == 0.0);
  // ... and from a start 1e-3 rad off (every joint, along the ledge it rests on), reaches the goal.
  auto shared = std::make_shared<const Scenario>(loaded);
  for (const double sign : {1.0, -1.0}) {
    const Eigen::VectorXd q1 = OffsetAlongSurfaces(shared, q0, Eigen::VectorXd::Constant(n, sign * 1e-3));
    const LawReplay perturbed = ReplayLaw(m, j, q1, qd0);
    const double miss = (perturbed.x.back().head(n) - loaded.goal().q).cwiseAbs().maxCoeff();
    INFO("start offset " << sign * 1e-3 << ": goal missed by " << miss << " rad");
    CHECK(miss <= 0.02);
    for (const auto& x : perturbed.x) CHECK((x.tail(n).cwiseAbs().array() <= loaded.limits().velocity.array()).all());
  }
}

TEST_CASE("insat-plan --settings plan.json plans with exactly the plan's settings again: the same plan") {
  const auto dir = std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("insat-plan-settings-{}", getpid());
  std::filesystem::create_directories(dir);
  const std::string scenario_file = test::ScenarioPath("planar_ledge");
  const std::string exe = std::string(INSAT_BINARY_DIR) + "/client/insat-plan";
  const std::string first = (dir / "first.json").string(), again = (dir / "again.json").string();
  // Settings away from their defaults, from the command line ...
  test::ChildProcess plan(exe,
                          {scenario_file, "--start", "-1.5707963 0 0 -0.6 0", "--threads", "2", "--torque-headroom", "0.9",
                           "--epsilon", "4", "--robust-friction", "0.1", "--no-bracing-refinement", "--out", first},
                          (dir / "first.log").string());
  REQUIRE(plan.WaitExit(300.0));
  INFO(plan.log());
  REQUIRE(plan.exit_code() == 0);
  const nlohmann::json a = nlohmann::json::parse(std::ifstream(first));
  CHECK(a["options"]["torque_headroom"] == 0.9);
  CHECK(a["options"]["epsilon"] == 4.0);
  CHECK(a["options"]["bracing_refinement"] == false);
  CHECK(a["options"]["time_limit"] == 600.0);
  // ... and back from its plan.json alone, on 1 thread.
  test::ChildProcess replan(exe, {scenario_file, "--start", "-1.5707963 0 0 -0.6 0", "--settings", first, "--out", again},
                            (dir / "again.log").string());
  REQUIRE(replan.WaitExit(300.0));
  INFO(replan.log());
  REQUIRE(replan.exit_code() == 0);
  const nlohmann::json b = nlohmann::json::parse(std::ifstream(again));
  CHECK(b["options"] == a["options"]);
  CHECK(b["u"] == a["u"]);
  CHECK(b["q"] == a["q"]);
  CHECK(b["feedback"] == a["feedback"]);
  // A bad settings file is refused naming the key, before any planning.
  const std::string bad = (dir / "bad.json").string();
  std::ofstream(bad) << R"({"torque_headroom": 0.9, "waypoint_tolerence": 0.05})";
  test::ChildProcess refused(exe, {scenario_file, "--settings", bad}, (dir / "bad.log").string());
  REQUIRE(refused.WaitExit(30.0));
  CHECK(refused.exit_code() == 1);
  CHECK_THAT(refused.log(), Catch::Contains("unknown setting 'waypoint_tolerence'"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("insat-plan finds a scenario by name, as insat-client submit does, and names where it looked") {
  const auto dir = std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("insat-plan-name-{}", getpid());
  std::filesystem::create_directories(dir);
  const std::string exe = std::string(INSAT_BINARY_DIR) + "/client/insat-plan";
  // A bare name is the scenario directory's NAME.xml (configs/scenarios by default): it loads and plans
  // (stopped by a 1 s time limit here: exit 3).
  test::ChildProcess named(exe, {"planar_ledge", "--time-limit", "1", "--quiet"}, (dir / "named.log").string());
  REQUIRE(named.WaitExit(120.0));
  INFO(named.log());
  CHECK(named.exit_code() == 3);
  CHECK_THAT(named.log(), Catch::Contains("planar_ledge (5 DoF)"));
  // --scenario-dir moves the lookup; a name found nowhere is refused with every place tried.
  test::ChildProcess missing(exe, {"planar_ledge", "--scenario-dir", dir.string()}, (dir / "missing.log").string());
  REQUIRE(missing.WaitExit(30.0));
  CHECK(missing.exit_code() == 1);
  CHECK_THAT(missing.log(), Catch::Contains("scenario 'planar_ledge' not found (tried planar_ledge, "));
  CHECK_THAT(missing.log(), Catch::Contains((dir / "planar_ledge.xml").string()));
  std::filesystem::remove_all(dir);
}
