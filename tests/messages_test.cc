// server/messages: plan.json ⇄ plan_t. A stored plan.json read back (PlanJsonToMessage) is the
// plan_t it was written from (PlanMessageToJson) on every field, through the text of the file;
// insat-plan's plan.json reads as the trajectory it was written from; malformed documents are
// refused naming the key.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/search/insat_planner.h"
#include "core/settings/plan_json.h"
#include "core/settings/planner_settings.h"
#include "insat/plan_t.hpp"
#include "server/messages.h"
#include "test_paths.h"

using namespace insat;
using namespace insat::service;

namespace {

std::vector<std::uint8_t> Encode(const plan_t& m) {
  std::vector<std::uint8_t> bytes(static_cast<size_t>(m.getEncodedSize()));
  REQUIRE(m.encode(bytes.data(), 0, static_cast<int>(bytes.size())) == static_cast<int>(bytes.size()));
  return bytes;
}

// Every field but utime, named on failure; then the encodings, byte for byte (nothing forgotten).
void CheckSamePlan(plan_t a, plan_t b) {
  CHECK(a.task_id == b.task_id);
  CHECK(int(a.status) == int(b.status));
  CHECK(a.message == b.message);
  CHECK(a.scenario == b.scenario);
  CHECK(a.scenario_path == b.scenario_path);
  CHECK(a.scenario_xml == b.scenario_xml);
  CHECK(a.payload_mass == b.payload_mass);
  CHECK(a.settings == b.settings);
  CHECK(a.threads == b.threads);
  CHECK(a.planning_time == b.planning_time);
  CHECK(a.queue_time == b.queue_time);
  CHECK(a.expansions == b.expansions);
  CHECK(a.generated == b.generated);
  CHECK(a.pruned == b.pruned);
  CHECK(a.optimizations == b.optimizations);
  CHECK(a.optimizations_succeeded == b.optimizations_succeeded);
  CHECK(a.optimization_time == b.optimization_time);
  CHECK(a.search_time == b.search_time);
  CHECK(a.best_heuristic == b.best_heuristic);
  CHECK(a.max_torque_ratio == b.max_torque_ratio);
  CHECK(a.goal_error == b.goal_error);
  CHECK(a.contact_fraction == b.contact_fraction);
  CHECK(a.effort == b.effort);
  CHECK(a.num_joints == b.num_joints);
  CHECK(a.joint_names == b.joint_names);
  CHECK(a.torque_limit == b.torque_limit);
  CHECK(a.dt == b.dt);
  CHECK(a.num_states == b.num_states);
  CHECK(a.num_intervals == b.num_intervals);
  CHECK(a.t == b.t);
  CHECK(a.q == b.q);
  CHECK(a.qd == b.qd);
  CHECK(a.u == b.u);
  CHECK(a.num_surfaces == b.num_surfaces);
  CHECK(a.surface_names == b.surface_names);
  CHECK(a.contact == b.contact);
  CHECK(a.num_gains == b.num_gains);
  CHECK(a.state_size == b.state_size);
  CHECK(a.K == b.K);
  CHECK(a.torque_headroom == b.torque_headroom);
  CHECK(a.robustness == b.robustness);
  a.utime = b.utime = 0;
  CHECK(Encode(a) == Encode(b));
}

// Through the text of a file, as insat-client writes it and reads it back.
plan_t RoundTrip(const plan_t& m) { return PlanJsonToMessage(nlohmann::json::parse(PlanMessageToJson(m).dump(1))); }

// A plan_t with every field set, to values that do not survive a careless conversion (doubles
// that need 17 digits, masks with several bits, a surface never touched, an inline scenario).
plan_t FullPlan() {
  plan_t m{};
  m.utime = 1234567;
  m.task_id = "task-ünïcode 42";
  m.status = plan_t::SOLVED;
  m.message = "validated with virtual forces off";
  m.scenario = "gen3_cabinets";
  m.scenario_path = "/abs/configs/scenarios/gen3_cabinets.xml";
  m.scenario_xml = "<mujoco model=\"x\"/>";
  m.payload_mass = 2.5 + 1e-15;
  {
    PlannerConfiguration c;  // every setting, some at values that need all 17 digits
    c.options.epsilon = 1.0 / 3.0;
    c.options.lattice.resolution = 0.1 + 0.2;
    c.options.torque_headroom = 0.9;
    m.settings = SettingsJson(c).dump();
  }
  m.threads = 3;
  m.planning_time = std::sqrt(2.0);
  m.queue_time = 1e-300;
  m.expansions = 2147483647;
  m.generated = 17;
  m.pruned = 5;
  m.optimizations = 99;
  m.optimizations_succeeded = 98;
  m.optimization_time = M_PI;
  m.search_time = std::exp(1.0);
  m.best_heuristic = 0.123456789012345678;
  m.max_torque_ratio = 0.999999999999;
  m.goal_error = 3e-5;
  m.contact_fraction = 2.0 / 7.0;
  m.effort = 12345.678901234567;
  m.num_joints = 3;
  m.joint_names = {"joint_1", "joint_2", "joint_3"};
  m.torque_limit = {39.0, 39.0 - 1e-13, 9.0};
  m.dt = 0.05;
  m.num_intervals = 4;
  m.num_states = 5;
  for (int i = 0; i < m.num_states; ++i) {
    m.t.push_back(i * m.dt);
    m.q.push_back({std::sin(i + 0.1), -std::cos(i * 1.7), 1e-17 * i});
    m.qd.push_back({i / 3.0, -i / 7.0, 0.0});
  }
  for (int i = 0; i < m.num_intervals; ++i) m.u.push_back({-38.99 + i / 9.0, 1.0 / (i + 1), -8.5 + 1e-9 * i});
  m.num_surfaces = 3;
  m.surface_names = {"cab_a_shelf", "cab_a_wall_inner", "cab_b_shelf"};
  m.contact = {0b001, 0b101, 0, 0b100};  // cab_a_wall_inner never touched
  // The feedback law: one 3 × 6 gain per interval, values that need all 17 digits.
  m.num_gains = m.num_intervals;
  m.state_size = 2 * m.num_joints;
  for (int i = 0; i < m.num_gains; ++i) {
    std::vector<std::vector<double>> K;
    for (int r = 0; r < m.num_joints; ++r) {
      std::vector<double> row;
      for (int c = 0; c < m.state_size; ++c) row.push_back(-std::sqrt(1.0 + i + 3 * r + c) * 1e3 / 7.0);
      K.push_back(row);
    }
    m.K.push_back(K);
  }
  m.torque_headroom = 0.9;
  m.robustness = R"({"message":"robust under 1 perturbed closed-loop replays","replays":[{"feasible":true,"name":"friction x0.8"}],"robust":true,"seconds":0.5})";
  return m;
}

}  // namespace

TEST_CASE("plan_t -> plan.json -> plan_t: equal on every field plan.json carries") {
  SECTION("a solved plan with every field set") {
    const plan_t m = FullPlan();
    CheckSamePlan(m, RoundTrip(m));
  }
  SECTION("without an inline scenario, no scenario_xml key is written and none read") {
    plan_t m = FullPlan();
    m.scenario_xml.clear();
    CHECK_FALSE(PlanMessageToJson(m).contains("scenario_xml"));
    CheckSamePlan(m, RoundTrip(m));
  }
  SECTION("a plan that is not solved (no trajectory)") {
    const plan_t m = ErrorPlanMessage("t-7", plan_t::TIMEOUT, "time limit 10 s reached");
    const plan_t back = RoundTrip(m);
    CHECK(int(back.status) == int(plan_t::TIMEOUT));
    CheckSamePlan(m, back);
  }
  SECTION("the server's plan of a real planned task") {
    ScenarioCache cache;
    ServiceDefaults defaults;
    defaults.scenario_dir = test::SourceDir() / "configs" / "scenarios";
    task_t task{};
    task.task_id = "real";
    task.scenario_path = "planar_ledge";
    task.num_joints = 5;
    task.has_start = true;
    task.start_q = {-1.5707963, 0, 0, 0, -0.1};
    task.start_qd = {0, 0, 0, 0, 0};
    task.goal_q = task.goal_qd = task.start_qd;
    task.payload_mass = -1.0;
    const PreparedTask prepared = PrepareTask(task, defaults, cache);
    InsatPlanner planner(prepared.scenario, prepared.configuration.options);
    const PlanResult result = planner.Plan(StopCondition::AfterSeconds(30));
    REQUIRE(result.solved());
    const plan_t m = PlanMessage(result, prepared, 0.25);
    REQUIRE(m.num_intervals > 0);
    CheckSamePlan(m, RoundTrip(m));

    // insat-plan's plan.json of the same result reads as the same trajectory, payload and surfaces.
    const nlohmann::json file = nlohmann::json::parse(PlanToJson(result, *prepared.scenario, prepared.configuration).dump(1));
    const plan_t p = PlanJsonToMessage(file);
    CHECK(int(p.status) == int(plan_t::SOLVED));
    CHECK(p.scenario == m.scenario);
    CHECK(p.payload_mass == m.payload_mass);
    CHECK(p.joint_names == m.joint_names);
    CHECK(p.torque_limit == m.torque_limit);
    CHECK(p.dt == m.dt);
    CHECK(p.t == m.t);
    CHECK(p.q == m.q);
    CHECK(p.qd == m.qd);
    CHECK(p.u == m.u);
    CHECK(p.surface_names == m.surface_names);
    CHECK(p.contact == m.contact);
    CHECK(p.max_torque_ratio == m.max_torque_ratio);
    CHECK(p.effort == m.effort);
    CHECK(p.expansions == m.expansions);
    CHECK(p.task_id.empty());  // insat-plan has no task
  }
}

TEST_CASE("an older plan.json without payload_mass or contact_surfaces still reads") {
  nlohmann::json j = PlanMessageToJson(FullPlan());
  j.erase("payload_mass");
  j.erase("contact_surfaces");
  j.erase("task_id");
  j.erase("queue_time_s");
  const plan_t m = PlanJsonToMessage(j);
  CHECK(m.payload_mass == -1.0);  // not said: the caller takes the scenario file's
  CHECK(m.task_id.empty());
  // Surfaces in order of first appearance; the same names touched per interval.
  CHECK(m.surface_names == std::vector<std::string>{"cab_a_shelf", "cab_b_shelf"});
  CHECK(m.contact == std::vector<std::int64_t>{0b01, 0b11, 0, 0b10});
}

TEST_CASE("a malformed plan.json is refused naming the key") {
  const nlohmann::json good = PlanMessageToJson(FullPlan());
  auto refused = [&](auto&& edit) {
    nlohmann::json j = good;
    edit(j);
    try {
      PlanJsonToMessage(j);
    } catch (const PlanJsonError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  CHECK_THAT(refused([](nlohmann::json& j) { j = nlohmann::json::array(); }), Catch::Contains("JSON object"));
  CHECK_THAT(refused([](nlohmann::json& j) { j.erase("format"); }), Catch::Contains("'format'") && Catch::Contains("missing"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["format"] = "other/2"; }), Catch::Contains("other/2"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["status"] = "great"; }), Catch::Contains("'status'") && Catch::Contains("great"));
  CHECK_THAT(refused([](nlohmann::json& j) { j.erase("u"); }), Catch::Contains("'u'") && Catch::Contains("missing"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["q"][2].erase(1); }), Catch::Contains("'q[2]'") && Catch::Contains("2 entries"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["u"][1][0] = nullptr; }), Catch::Contains("'u[1][0]'") && Catch::Contains("null"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["qd"][0][2] = "x"; }), Catch::Contains("'qd[0][2]'"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["t"].erase(0); }), Catch::Contains("'t'") && Catch::Contains("T+1"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["contact"].erase(0); }), Catch::Contains("'contact'"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["contact"][0] = {"the_moon"}; }),
             Catch::Contains("'contact[0]'") && Catch::Contains("the_moon"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["torque_limit"] = {39.0}; }), Catch::Contains("'torque_limit'"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["dt"] = 0.0; }), Catch::Contains("'dt'"));
  CHECK_THAT(refused([](nlohmann::json& j) { j["stats"]["expansions"] = 1.5; }), Catch::Contains("'stats.expansions'"));
  CHECK_THAT(refused([](nlohmann::json& j) {
               j["u"] = nlohmann::json::array();
               j["t"] = {0.0};
               j["q"] = {j["q"][0]};
               j["qd"] = {j["qd"][0]};
               j["contact"] = nlohmann::json::array();
             }),
             Catch::Contains("'u'") && Catch::Contains("empty in a solved plan"));
  CHECK(refused([](nlohmann::json&) {}) == "accepted");
  CHECK(StatusFromName("no_path") == std::optional<std::int8_t>(std::int8_t{plan_t::NO_PATH}));
  CHECK(StatusFromName("invalid_request") == std::optional<std::int8_t>(std::int8_t{plan_t::INVALID_REQUEST}));
  CHECK_FALSE(StatusFromName("SOLVED").has_value());
}
