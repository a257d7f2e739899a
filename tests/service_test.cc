// Integration tests of the planning service: real insat-server / insat-client / lcm-logger
// processes talking over LCM on this host (udpm, ttl=0), each test on its own port and channel
// prefix so that tests can run in parallel. Every process a test starts is stopped by ChildProcess.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>

#include "child_process.h"
#include "client/task_client.h"
#include "core/search/insat_planner.h"
#include "core/settings/plan_json.h"
#include "core/settings/planner_settings.h"
#include "insat/cancel_t.hpp"
#include "insat/execution_t.hpp"
#include "insat/robot_status_t.hpp"
#include "insat/progress_t.hpp"
#include "insat/server_status_t.hpp"
#include "server/messages.h"
#include "server/lcm_subscribe.h"
#include "server/task_journal.h"
#include "test_paths.h"

using namespace insat;
using namespace insat::service;

namespace {

std::string Binary(const std::string& relative) { return std::string(INSAT_BINARY_DIR) + "/" + relative; }

std::filesystem::path ScratchDir() {
  auto dir = std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("service-{}", getpid());
  std::filesystem::create_directories(dir);
  return dir;
}

// A test's own LCM network: port and channel prefix derived from the process id.
struct Network {
  int port = 17000 + static_cast<int>(getpid() % 20000);
  std::string url = fmt::format("udpm://239.255.76.67:{}?ttl=0", port);
  std::string prefix = fmt::format("T{}_", getpid());
  Channels channels = Channels::Make(prefix);
};

// The planar_ledge goal with the last joint raised 0.1 rad: one goal segment, ~0.1 s to plan.
task_t TrivialTask(const std::string& id) {
  task_t t{};
  t.task_id = id;
  t.scenario_path = test::ScenarioPath("planar_ledge");
  t.num_joints = 5;
  t.has_start = true;
  t.start_q = {-1.5707963, 0, 0, 0, -0.1};
  t.start_qd = {0, 0, 0, 0, 0};
  t.goal_q = t.start_qd;
  t.goal_qd = t.start_qd;
  t.payload_mass = -1.0;
  return t;
}

// The whole planar_ledge from hanging: runs far longer than any of these tests.
task_t LongTask(const std::string& id) {
  task_t t{};
  t.task_id = id;
  t.scenario_path = test::ScenarioPath("planar_ledge");
  t.payload_mass = -1.0;
  t.settings = R"({"time_limit": 120})";
  return t;
}

// A journal file of its own (removed if an earlier run left it).
std::filesystem::path FreshJournal() {
  static int count = 0;
  const std::filesystem::path path = ScratchDir() / fmt::format("journal-{}.sqlite", ++count);
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path.string() + suffix);
  return path;
}

struct Server {
  Network net;
  std::filesystem::path journal;
  std::unique_ptr<test::ChildProcess> process;
  // With a fresh journal of its own, or `journal_file` (a restart on an earlier server's journal).
  explicit Server(const std::vector<std::string>& extra = {}, std::filesystem::path journal_file = {})
      : journal(journal_file.empty() ? FreshJournal() : std::move(journal_file)) {
    static int count = 0;
    std::vector<std::string> args{"--lcm-url", net.url, "--channel-prefix", net.prefix, "--threads", "2",
                                  "--journal", journal.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    process = std::make_unique<test::ChildProcess>(Binary("server/insat-server"), args,
                                                   (ScratchDir() / fmt::format("server-{}.log", ++count)).string());
  }
  ClientOptions client_options() const {
    ClientOptions o;
    o.lcm_url = net.url;
    o.channels = net.channels;
    return o;
  }
};

// Waits until the server's heartbeat is heard (it is up and subscribed).
void WaitForServer(TaskClient& client, Server& server) {
  INFO(server.process->log());
  REQUIRE(client.WaitForStatus(10.0).has_value());
}

// Pumps until the task's progress arrives (it is running).
bool WaitForProgress(TaskClient& client, const std::string& id, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (!client.tracked(id).progress && std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    client.Pump(0.05);
  }
  return client.tracked(id).progress.has_value();
}

}  // namespace

TEST_CASE("submit -> plan: the server plans a task and the plan is the in-process planner's") {
  Server server;
  TaskClient client(server.client_options());
  WaitForServer(client, server);
  client.Submit(TrivialTask("round-trip"));
  REQUIRE(client.WaitForPlan("round-trip", test::Scaled(60.0)));
  const TrackedTask& t = client.tracked("round-trip");
  INFO(server.process->log());
  REQUIRE(t.ack);
  CHECK(t.ack->accepted);
  REQUIRE(t.plan->status == int(plan_t::SOLVED));
  CHECK(t.plans_received == 1);
  CHECK(t.plan->num_states == t.plan->num_intervals + 1);
  CHECK(t.plan->threads == 2);

  // The same request planned in this process (1 thread): bit-identical trajectory.
  Scenario scenario = Scenario::Load(test::ScenarioPath("planar_ledge"));
  scenario = scenario.WithStartGoal(State{Eigen::Map<const Eigen::VectorXd>(t.plan->q[0].data(), 5), Eigen::VectorXd::Zero(5)},
                                    std::nullopt);
  auto shared = std::make_shared<const Scenario>(scenario);
  InsatPlanner planner(shared);
  const PlanResult local = planner.Plan();
  REQUIRE(local.solved());
  const nlohmann::json a = PlanToJson(local, *shared, InsatOptions::Defaults());
  const nlohmann::json b = PlanMessageToJson(*t.plan);
  for (const char* key : {"status", "scenario", "dt", "t", "q", "qd", "u", "contact", "max_torque_ratio", "goal_error",
                          "contact_fraction", "joint_names", "torque_limit"}) {
    INFO(key);
    CHECK(a[key] == b[key]);
  }

  // insat-client as a process writes the same plan.json.
  const auto out = ScratchDir() / "client-plan.json";
  const int rc = test::RunProgram(Binary("client/insat-client"),
                                  {"--lcm-url", server.net.url, "--channel-prefix", server.net.prefix, "submit", "planar_ledge",
                                   "--start", "-1.5707963 0 0 0 -0.1", "--wait", "--out", out.string()},
                                  (ScratchDir() / "client.log").string(), 60.0);
  CHECK(rc == 0);
  std::ifstream f(out);
  REQUIRE(f);
  const nlohmann::json c = nlohmann::json::parse(f);
  CHECK(c["status"] == "solved");
  CHECK(c["q"] == a["q"]);
  CHECK(c["u"] == a["u"]);
  // Its settings: every one, the server's defaults (the planner's).
  CHECK(c["options"] == SettingsJson(PlannerConfiguration{}));

  // A task's settings reach the planner: insat-client's flags, carried as task_t.settings, and the
  // plan the in-process planner makes with the same settings.
  const auto tuned = ScratchDir() / "client-plan-tuned.json";
  const int rc_tuned = test::RunProgram(Binary("client/insat-client"),
                                        {"--lcm-url", server.net.url, "--channel-prefix", server.net.prefix, "submit", "planar_ledge",
                                         "--start", "-1.5707963 0 0 0 -0.1", "--torque-headroom", "0.9", "--epsilon", "3",
                                         "--wait", "--out", tuned.string()},
                                        (ScratchDir() / "client-tuned.log").string(), 60.0);
  CHECK(rc_tuned == 0);
  const nlohmann::json d = nlohmann::json::parse(std::ifstream(tuned));
  CHECK(d["options"]["torque_headroom"] == 0.9);
  CHECK(d["options"]["epsilon"] == 3.0);
  CHECK(d["max_torque_ratio"].get<double>() <= 0.9 + 1e-9);
  PlannerConfiguration same;
  ApplySettings(nlohmann::json{{"torque_headroom", 0.9}, {"epsilon", 3.0}}, same);
  InsatPlanner tuned_planner(shared, same.options);
  const PlanResult tuned_local = tuned_planner.Plan();
  REQUIRE(tuned_local.solved());
  CHECK(d["u"] == PlanToJson(tuned_local, *shared, same)["u"]);

  // The service runs the baseline too ({"planner": "baseline"}): the same task, whose start rests on
  // the ledge, is refused by it for what it is (contact is collision to the baseline).
  const auto baseline = ScratchDir() / "client-plan-baseline.json";
  test::RunProgram(Binary("client/insat-client"),
                   {"--lcm-url", server.net.url, "--channel-prefix", server.net.prefix, "submit", "planar_ledge", "--start",
                    "-1.5707963 0 0 0 -0.1", "--planner", "baseline", "--wait", "--out", baseline.string()},
                   (ScratchDir() / "client-baseline.log").string(), 60.0);
  std::ifstream fb(baseline);
  REQUIRE(fb);
  const nlohmann::json e = nlohmann::json::parse(fb);
  CHECK(e["status"] == "invalid_start");
  CHECK_THAT(e["message"].get<std::string>(), Catch::Contains("the baseline (RRT-Connect + direct collocation) treats every contact"));
  CHECK(e["options"]["planner"] == "baseline");
}

namespace {
struct RobotListener {
  std::vector<execution_t> executions;
  int statuses = 0;
  double max_status_torque = 0.0;
  void OnExecution(const lcm::ReceiveBuffer*, const std::string&, const execution_t* e) { executions.push_back(*e); }
  void OnStatus(const lcm::ReceiveBuffer*, const std::string&, const robot_status_t* s) {
    ++statuses;
    for (double tau : s->tau_measured) max_status_torque = std::max(max_status_torque, std::abs(tau));
  }
};
}  // namespace

TEST_CASE("submit -> plan -> execute: the bridge runs the server's plan and reports the torques it used") {
  Server server;
  test::ChildProcess bridge(Binary("client/insat-bridge"),
                            {"--lcm-url", server.net.url, "--channel-prefix", server.net.prefix, "--realtime-factor", "0",
                             "--once", "--log-dir", (ScratchDir() / "executions").string()},
                            (ScratchDir() / "bridge.log").string());
  TaskClient client(server.client_options());
  RobotListener robot;
  Subscribe<&RobotListener::OnExecution>(client.lcm(), server.net.channels.robot_execution, &robot);
  Subscribe<&RobotListener::OnStatus>(client.lcm(), server.net.channels.robot_status, &robot);
  WaitForServer(client, server);
  client.Pump(0.5);  // the bridge subscribes
  client.Submit(TrivialTask("execute-me"));
  REQUIRE(client.WaitForPlan("execute-me", test::Scaled(60.0)));
  const plan_t& plan = *client.tracked("execute-me").plan;
  REQUIRE(plan.status == int(plan_t::SOLVED));
  const auto t0 = std::chrono::steady_clock::now();
  while (robot.executions.empty() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20)) client.Pump(0.05);
  INFO(bridge.log());
  REQUIRE(robot.executions.size() == 1);
  const execution_t& e = robot.executions.front();
  CHECK(e.task_id == "execute-me");
  CHECK(e.completed);
  CHECK(e.fault_flags == 0);
  CHECK(e.duration >= plan.dt * plan.num_intervals);
  REQUIRE(e.num_joints == 5);
  // The executed torques are the plan's: RMS within 5 % of the plan's own u plus 0.5 % of the joint's
  // limit (the bridge's PD, Kp = τ_lim/0.05 rad, for 0.25 mrad of tracking error; robot_bridge_test).
  for (int j = 0; j < 5; ++j) {
    double sum = 0.0;
    for (const auto& u : plan.u) sum += u[j] * u[j];
    const double planned = std::sqrt(sum / plan.num_intervals);
    INFO("joint " << j + 1 << " planned " << planned << " executed " << e.rms_torque[j]);
    CHECK(std::abs(e.rms_torque[j] - planned) <= 0.05 * planned + 0.005 * plan.torque_limit[j]);
  }
  CHECK(e.max_torque_ratio <= 1.0);
  CHECK(e.max_tracking_error < 0.01);
  CHECK(robot.statuses > 100);  // ROBOT_STATUS streamed during the execution
  CHECK(bridge.WaitExit(5.0));   // --once
  CHECK(bridge.exit_code() == 0);
}

TEST_CASE("a queue of 20 tasks is answered exactly once each, in order") {
  Server server;
  TaskClient client(server.client_options());
  WaitForServer(client, server);
  std::vector<std::string> ids;
  for (int i = 0; i < 20; ++i) {
    ids.push_back(fmt::format("burst-{:02d}", i));
    client.Submit(TrivialTask(ids.back()));
  }
  REQUIRE(client.WaitForAll(test::Scaled(120.0)));
  client.Pump(0.5);  // any extra answer would arrive now
  INFO(server.process->log());
  CHECK(client.plan_order() == ids);
  for (const auto& id : ids) {
    const TrackedTask& t = client.tracked(id);
    INFO(id);
    CHECK(t.plans_received == 1);
    CHECK(t.plan->status == int(plan_t::SOLVED));
    CHECK(t.submissions == 1);
  }
  auto status = client.WaitForStatus(3.0);
  REQUIRE(status);
  CHECK(status->tasks_planned == 20);
  CHECK(status->plans_published == 20);
  CHECK(status->duplicates == 0);
}

TEST_CASE("a burst of 80 tasks is answered from the first datagram of each: no subscription queue drops one") {
  // Each task's preparation (its scenario loaded and compiled on the server's LCM thread) takes
  // milliseconds, and 80 datagrams arrive at once: a subscription queue of LCM's default 30 messages
  // drops the rest. The client does not resend within the test, so every ack answers the only datagram.
  Server server;
  ClientOptions options = server.client_options();
  options.resend_period = 600.0;
  TaskClient client(options);
  WaitForServer(client, server);
  std::vector<std::string> ids;
  for (int i = 0; i < 80; ++i) {
    ids.push_back(fmt::format("flood-{:02d}", i));
    client.Submit(TrivialTask(ids.back()));
  }
  INFO(server.process->log());
  int accepted = 0, refused = 0;
  for (const auto& id : ids) {
    INFO(id);
    REQUIRE(client.WaitForAck(id, test::Scaled(30.0)));
    CHECK(client.tracked(id).submissions == 1);
    (client.tracked(id).ack->accepted ? accepted : refused) += 1;
  }
  CHECK(accepted >= 32);  // the default queue's capacity (and the running task), the rest refused as full
  CHECK(accepted + refused == 80);
}

TEST_CASE("cancel a queued and a running task") {
  Server server;
  TaskClient client(server.client_options());
  WaitForServer(client, server);
  client.Submit(LongTask("long"));
  client.Submit(TrivialTask("queued"));
  REQUIRE(client.WaitForAck("long", 5.0));
  REQUIRE(client.WaitForAck("queued", 5.0));
  CHECK(client.tracked("queued").ack->queue_position >= 1);
  // Running: its progress arrives.
  REQUIRE(WaitForProgress(client, "long", 10.0));
  // Progress at >= 2 Hz and the heartbeat at 1 Hz while planning.
  const int progress_before = client.tracked("long").progress_received;
  const auto hb1 = client.WaitForStatus(2.0);
  const auto hb2 = client.WaitForStatus(2.0);
  REQUIRE(hb1);
  REQUIRE(hb2);
  const double heartbeat_period = (hb2->utime - hb1->utime) * 1e-6;
  CHECK(heartbeat_period == Approx(1.0).margin(0.2));
  CHECK(hb2->state == int(server_status_t::PLANNING));
  CHECK(hb2->running_task_id == "long");
  CHECK(hb2->queue_length == 1);
  CHECK(client.tracked("long").progress_received - progress_before >= 2);  // during ~1 s
  CHECK(client.tracked("long").progress->elapsed > 0.5);

  auto ack = client.Cancel("queued", 5.0);
  REQUIRE(ack);
  CHECK(ack->accepted);
  REQUIRE(client.WaitForPlan("queued", 5.0));
  CHECK(client.tracked("queued").plan->status == int(plan_t::CANCELLED));
  CHECK_FALSE(client.tracked("long").plan);

  const auto cancel_sent = std::chrono::steady_clock::now();
  ack = client.Cancel("long", 5.0);
  REQUIRE(ack);
  CHECK(ack->accepted);
  REQUIRE(client.WaitForPlan("long", 5.0));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - cancel_sent).count();
  CHECK(client.tracked("long").plan->status == int(plan_t::CANCELLED));
  CHECK(seconds < 2.0);

  // Cancelling a finished task is refused; the server goes on serving.
  ack = client.Cancel("queued", 5.0);
  REQUIRE(ack);
  CHECK_FALSE(ack->accepted);
  client.Submit(TrivialTask("after"));
  REQUIRE(client.WaitForPlan("after", test::Scaled(60.0)));
  CHECK(client.tracked("after").plan->status == int(plan_t::SOLVED));
}

TEST_CASE("bad input is answered with what is wrong, and the server keeps serving") {
  Server server;
  TaskClient client(server.client_options());
  WaitForServer(client, server);

  struct Case {
    std::string id;
    task_t task;
    std::int8_t status;
    std::string says;
  };
  std::vector<Case> cases;
  auto add = [&](const std::string& id, task_t t, std::int8_t status, const std::string& says) {
    t.task_id = id;
    cases.push_back({id, std::move(t), status, says});
  };
  task_t t = TrivialTask("");
  t.scenario_path = "no_such_scenario";
  add("unknown-scenario", t, plan_t::INVALID_REQUEST, "not found");
  t = TrivialTask("");
  t.scenario_path.clear();
  t.scenario_xml = "<mujoco><worldbody><body></mujoco>";
  add("broken-scenario", t, plan_t::INVALID_REQUEST, "scenario");
  t = TrivialTask("");
  t.num_joints = 3;
  t.start_q.resize(3);
  t.start_qd.resize(3);
  t.goal_q.resize(3);
  t.goal_qd.resize(3);
  add("wrong-sizes", t, plan_t::INVALID_REQUEST, "num_joints = 3");
  t = TrivialTask("");
  t.start_q[2] = std::numeric_limits<double>::quiet_NaN();
  add("nan-start", t, plan_t::INVALID_START, "NaN");
  t = TrivialTask("");
  t.start_q[0] = 10.0;
  add("out-of-limit-start", t, plan_t::INVALID_START, "start");
  t = TrivialTask("");
  t.settings = R"({"time_limit": -1})";
  add("negative-time-limit", t, plan_t::INVALID_REQUEST, "setting time_limit: -1 is not allowed");
  t = TrivialTask("");
  t.payload_mass = std::numeric_limits<double>::infinity();
  add("infinite-payload", t, plan_t::INVALID_REQUEST, "payload_mass");
  t = TrivialTask("");
  t.settings = R"({"heuristic": "manhattan"})";
  add("unknown-heuristic", t, plan_t::INVALID_REQUEST, "one of euclidean, static-path");
  t = TrivialTask("");
  t.settings = R"({"waypoint_tolerance": 0.5})";  // must stay below resolution / 2
  add("waypoint-tolerance-too-large", t, plan_t::INVALID_REQUEST, "waypoint_tolerance");
  t = TrivialTask("");
  t.settings = R"({"torque_hedroom": 0.9})";
  add("unknown-setting", t, plan_t::INVALID_REQUEST, "unknown setting 'torque_hedroom'");
  t = TrivialTask("");
  t.settings = "{not json";
  add("settings-not-json", t, plan_t::INVALID_REQUEST, "settings: not JSON");
  for (auto& c : cases) client.Submit(c.task);

  // A message of another type on the task channel, and garbage bytes.
  cancel_t wrong{};
  wrong.task_id = "not-a-task";
  client.lcm().publish(server.net.channels.task, &wrong);
  const std::string garbage = "\x01\x02garbage\xff\xfe not an lcm message";
  client.lcm().publish(server.net.channels.task, garbage.data(), static_cast<unsigned>(garbage.size()));

  // Bytes with a valid fingerprint whose string length field is 0 (LCM's decode threw on them and the
  // exception killed the server: the input tests/fuzz found, tests/fuzz/regressions/service_messages/),
  // on the cancel channel and, as a task whose task_id length is -5, on the task channel.
  auto with_string_length = [](auto message, int length) {
    std::string bytes(static_cast<std::size_t>(message.getEncodedSize()), '\0');
    message.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
    for (int i = 0; i < 4; ++i) bytes[16 + i] = static_cast<char>((static_cast<std::uint32_t>(length) >> (24 - 8 * i)) & 0xff);
    return bytes;  // 8 bytes of fingerprint, 8 of utime, then the first string's length
  };
  cancel_t cancel_probe{};
  cancel_probe.task_id = "x";
  const std::string bad_cancel = with_string_length(cancel_probe, 0);
  client.lcm().publish(server.net.channels.cancel, bad_cancel.data(), static_cast<unsigned>(bad_cancel.size()));
  const std::string bad_task = with_string_length(TrivialTask("y"), -5);
  client.lcm().publish(server.net.channels.task, bad_task.data(), static_cast<unsigned>(bad_task.size()));

  client.Submit(TrivialTask("valid-after-bad"));
  // Valid overrides: the scenario inline (its <include> resolved in the server's scenario dir) and a
  // lighter payload.
  task_t inline_task = TrivialTask("valid-inline");
  {
    std::ifstream f(test::ScenarioPath("planar_ledge"));
    std::stringstream text;
    text << f.rdbuf();
    inline_task.scenario_xml = text.str();
    inline_task.scenario_path.clear();
  }
  client.Submit(inline_task);
  task_t light = TrivialTask("valid-light-payload");
  light.payload_mass = 0.2;
  client.Submit(light);
  REQUIRE(client.WaitForAll(test::Scaled(60.0)));
  client.Pump(0.3);
  INFO(server.process->log());
  for (const auto& c : cases) {
    INFO(c.id);
    const TrackedTask& tr = client.tracked(c.id);
    REQUIRE(tr.plan);
    CHECK(tr.plan->status == c.status);
    CHECK_THAT(tr.plan->message, Catch::Contains(c.says));
    CHECK(tr.plans_received == 1);
    REQUIRE(tr.ack);
    CHECK_FALSE(tr.ack->accepted);
  }
  REQUIRE(client.anonymous_plans().size() == 3);
  for (const auto& p : client.anonymous_plans()) {
    CHECK(p.status == int(plan_t::INVALID_REQUEST));
    CHECK_THAT(p.message, Catch::Contains("not an insat.task_t"));
  }
  CHECK(client.tracked("valid-after-bad").plan->status == int(plan_t::SOLVED));
  const plan_t& inline_plan = *client.tracked("valid-inline").plan;
  CHECK(inline_plan.status == int(plan_t::SOLVED));
  CHECK(inline_plan.scenario_xml == inline_task.scenario_xml);  // a bridge can load it
  CHECK(inline_plan.u == client.tracked("valid-after-bad").plan->u);
  const plan_t& light_plan = *client.tracked("valid-light-payload").plan;
  CHECK(light_plan.status == int(plan_t::SOLVED));
  CHECK(light_plan.payload_mass == Approx(0.2));
  CHECK(client.tracked("valid-after-bad").plan->payload_mass == Approx(0.5));
  auto status = client.WaitForStatus(3.0);
  REQUIRE(status);
  CHECK(status->bad_messages == 4);
  CHECK(status->tasks_planned == 3);
  CHECK(server.process->running());
}

TEST_CASE("with messages lost on the wire, every task gets its plan and none is planned twice") {
  // The server drops 30 % of the requests it receives and of the acks and plans it sends.
  Server server({"--drop-incoming", "0.3", "--drop-outgoing", "0.3", "--drop-seed", "7"});
  ClientOptions options = server.client_options();
  options.resend_period = 0.1;
  options.plan_request_period = 0.5;
  TaskClient client(options);
  WaitForServer(client, server);
  std::vector<std::string> ids;
  for (int i = 0; i < 10; ++i) {
    ids.push_back(fmt::format("lossy-{}", i));
    client.Submit(TrivialTask(ids.back()));
  }
  REQUIRE(client.WaitForAll(test::Scaled(120.0)));
  INFO(server.process->log());
  int resubmissions = 0, plan_requests = 0;
  for (const auto& id : ids) {
    const TrackedTask& t = client.tracked(id);
    CHECK(t.plan->status == int(plan_t::SOLVED));
    resubmissions += t.submissions - 1;
    plan_requests += t.plan_requests;
  }
  CHECK(resubmissions + plan_requests > 0);  // the protocol had work to do
  std::optional<server_status_t> status;
  for (int i = 0; i < 3 && !status; ++i) status = client.WaitForStatus(2.0);
  REQUIRE(status);
  CHECK(status->tasks_received == 10);
  CHECK(status->tasks_planned == 10);  // never planned twice
  CHECK(status->plans_published == 10);
}

TEST_CASE("a full queue refuses a task clearly, and takes it again once there is room") {
  Server server({"--queue-capacity", "2"});
  TaskClient client(server.client_options());
  WaitForServer(client, server);
  client.Submit(LongTask("busy"));
  REQUIRE(WaitForProgress(client, "busy", 10.0));  // running: the queue is empty again
  client.Submit(TrivialTask("q1"));
  client.Submit(TrivialTask("q2"));
  client.Submit(TrivialTask("q3"));
  for (const char* id : {"q1", "q2", "q3"}) REQUIRE(client.WaitForAck(id, 5.0));
  CHECK(client.tracked("q1").ack->accepted);
  CHECK(client.tracked("q2").ack->queue_position == 2);
  const ack_t& refused = *client.tracked("q3").ack;
  CHECK_FALSE(refused.accepted);
  CHECK(refused.state == int(ack_t::REFUSED));
  CHECK_THAT(refused.reason, Catch::Contains("queue full"));
  CHECK(client.tracked("q3").done());  // no plan will come for it
  client.Pump(0.3);
  CHECK_FALSE(client.tracked("q3").plan);
  REQUIRE(client.Cancel("busy", 5.0));
  REQUIRE(client.WaitForPlan("q2", test::Scaled(60.0)));
  CHECK(client.tracked("q2").plan->status == int(plan_t::SOLVED));
  // Room again: the same task, resubmitted under a new id, is taken.
  task_t again = TrivialTask("q3-again");
  client.Submit(again);
  REQUIRE(client.WaitForPlan("q3-again", test::Scaled(60.0)));
  CHECK(client.tracked("q3-again").plan->status == int(plan_t::SOLVED));
  auto status = client.WaitForStatus(3.0);
  REQUIRE(status);
  CHECK(status->refused == 1);
  CHECK(status->queue_capacity == 2);
}

TEST_CASE("SIGTERM with a non-empty queue stops within 2 s and answers every task") {
  Server server;
  TaskClient client(server.client_options());
  WaitForServer(client, server);
  client.Submit(LongTask("running"));
  for (int i = 0; i < 3; ++i) client.Submit(TrivialTask(fmt::format("waiting-{}", i)));
  for (const auto& [id, t] : client.tasks()) REQUIRE(client.WaitForAck(id, 5.0));
  REQUIRE(WaitForProgress(client, "running", 10.0));
  const auto sent = std::chrono::steady_clock::now();
  server.process->Signal(SIGTERM);
  REQUIRE(server.process->WaitExit(5.0));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  CHECK(seconds < 2.0);
  CHECK(server.process->exit_code() == 0);
  client.Pump(0.3);
  INFO(server.process->log());
  for (const auto& [id, t] : client.tasks()) {
    INFO(id);
    REQUIRE(t.plan);
    CHECK(t.plan->status == int(plan_t::CANCELLED));
    CHECK(t.plans_received == 1);
  }
  REQUIRE(client.last_status());
  CHECK(client.last_status()->state == int(server_status_t::STOPPED));
}

TEST_CASE("a session recorded with lcm-logger decodes with the generated types") {
  Server server;
  const auto log_file = ScratchDir() / "session.lcmlog";
  std::filesystem::remove(log_file);
  TaskClient client(server.client_options());
  WaitForServer(client, server);
  {
    test::ChildProcess logger("/usr/bin/lcm-logger", {"--lcm-url=" + server.net.url, "-f", log_file.string()},
                              (ScratchDir() / "logger.log").string());
    client.Pump(0.5);  // the logger subscribes
    client.Submit(TrivialTask("logged"));
    REQUIRE(client.WaitForPlan("logged", test::Scaled(60.0)));
    client.WaitForStatus(3.0);
    client.Pump(0.3);
    logger.Signal(SIGINT);
    REQUIRE(logger.WaitExit(5.0));
  }
  lcm::LogFile log(log_file.string(), "r");
  REQUIRE(log.good());
  std::map<std::string, int> decoded;
  int events = 0, failures = 0;
  const Channels& ch = server.net.channels;
  for (const lcm::LogEvent* e = log.readNextEvent(); e; e = log.readNextEvent()) {
    ++events;
    auto decode = [&](auto message) {
      if (message.decode(e->data, 0, e->datalen) < 0) ++failures;
      else ++decoded[e->channel];
    };
    if (e->channel == ch.task) decode(task_t{});
    else if (e->channel == ch.ack) decode(ack_t{});
    else if (e->channel == ch.plan) decode(plan_t{});
    else if (e->channel == ch.progress) decode(progress_t{});
    else if (e->channel == ch.server_status) decode(server_status_t{});
  }
  CHECK(failures == 0);
  CHECK(decoded[ch.task] >= 1);
  CHECK(decoded[ch.ack] >= 1);
  CHECK(decoded[ch.plan] >= 1);
  CHECK(decoded[ch.server_status] >= 1);

  // The Java types jar decodes the same session (lcm-spy's view of it).
  const auto java_log = ScratchDir() / "java-decode.log";
  const int rc = test::RunProgram(INSAT_JAVA,
                                  {"-cp", INSAT_JAVA_CLASSPATH, "DecodeLcmLog", log_file.string(), ch.task + "=insat.task_t",
                                   ch.ack + "=insat.ack_t", ch.plan + "=insat.plan_t", ch.progress + "=insat.progress_t",
                                   ch.server_status + "=insat.server_status_t"},
                                  java_log.string(), 60.0);
  std::ifstream jf(java_log);
  std::stringstream java_out;
  java_out << jf.rdbuf();
  INFO(java_out.str());
  CHECK(rc == 0);
  CHECK_THAT(java_out.str(), Catch::Contains(ch.plan + " insat.plan_t decoded " + std::to_string(decoded[ch.plan])));
  CHECK_THAT(java_out.str(), Catch::Contains(ch.task + " insat.task_t decoded " + std::to_string(decoded[ch.task])));
}

TEST_CASE("the journal keeps taken tasks and final plans, in order, and forgets what it is told to") {
  const std::filesystem::path path = FreshJournal();
  {
    TaskJournal journal(path);
    CHECK(journal.Load().empty());
    journal.Accepted(TrivialTask("a"), true);
    journal.Accepted(TrivialTask("b"), false);
    journal.Accepted(TrivialTask("c"), true);
    journal.Finished("b", ErrorPlanMessage("b", plan_t::INVALID_REQUEST, "why b"));
    journal.Finished("a", ErrorPlanMessage("a", plan_t::CANCELLED, "why a"));
    journal.Accepted(TrivialTask("d"), true);
    journal.Forget("c");
  }
  TaskJournal reopened(path);  // what a restarted server reads
  const std::vector<TaskJournal::Entry> entries = reopened.Load();
  REQUIRE(entries.size() == 3);
  CHECK(entries[0].task_id == "a");
  CHECK(entries[0].taken);
  REQUIRE(entries[0].plan);
  CHECK(entries[0].plan->status == int(plan_t::CANCELLED));
  CHECK(entries[0].plan->message == "why a");
  CHECK(entries[0].task.start_q == TrivialTask("a").start_q);
  CHECK(entries[1].task_id == "b");
  CHECK_FALSE(entries[1].taken);
  REQUIRE(entries[1].plan);
  CHECK(entries[1].plan->status == int(plan_t::INVALID_REQUEST));
  CHECK(entries[2].task_id == "d");
  CHECK_FALSE(entries[2].plan);
}

TEST_CASE("a file that is not an insat-server journal is refused with what is wrong") {
  auto refused = [](const std::filesystem::path& path, const std::string& expected) {
    INFO(path.string());
    try {
      TaskJournal journal(path);
      FAIL("opened");
    } catch (const std::runtime_error& e) {
      CHECK_THAT(e.what(), Catch::Contains(expected));
      CHECK_THAT(e.what(), Catch::Contains(path.string()));
    }
  };
  const std::filesystem::path garbage = FreshJournal();
  std::ofstream(garbage) << std::string(4096, 'x');
  refused(garbage, "not a readable SQLite database");

  auto with_sqlite = [](const std::filesystem::path& path, const char* sql) {
    sqlite3* db = nullptr;
    REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
    CHECK(sqlite3_exec(db, sql, nullptr, nullptr, nullptr) == SQLITE_OK);
    sqlite3_close(db);
  };
  const std::filesystem::path other = FreshJournal();
  with_sqlite(other, "CREATE TABLE notes (text TEXT)");
  refused(other, "another program");

  {
    const std::filesystem::path held = FreshJournal();
    TaskJournal first(held);  // a running server's
    refused(held, "in use by another process");
  }

  const std::filesystem::path newer = FreshJournal();
  { TaskJournal journal(newer); }
  with_sqlite(newer, "PRAGMA user_version = 99");
  refused(newer, "format version 99");

  // insat-server exits with the reason instead of serving without its journal.
  const int rc = test::RunProgram(Binary("server/insat-server"), {"--journal", garbage.string(), "--quiet"},
                                  (ScratchDir() / "refused.log").string(), 20.0);
  CHECK(rc == 1);
  std::ifstream log(ScratchDir() / "refused.log");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  CHECK_THAT(text, Catch::Contains("not a readable SQLite database"));
}

TEST_CASE("a server killed while planning answers every task it had taken after its restart, none planned twice") {
  auto server = std::make_unique<Server>();
  const std::filesystem::path journal = server->journal;
  TaskClient client(server->client_options());
  WaitForServer(client, *server);
  std::vector<std::string> ids;
  for (int i = 0; i < 10; ++i) {
    ids.push_back(fmt::format("killed-{:02d}", i));
    task_t task = TrivialTask(ids.back());
    if (i == 2) {  // the third runs for seconds: the server is killed while it plans
      task = LongTask(ids.back());
      task.settings = R"({"time_limit": 5})";
    }
    client.Submit(task);
  }
  for (const auto& id : ids) REQUIRE(client.WaitForAck(id, 10.0));
  REQUIRE(client.WaitForPlan(ids[0], test::Scaled(60.0)));
  REQUIRE(client.WaitForPlan(ids[1], test::Scaled(60.0)));
  REQUIRE(WaitForProgress(client, ids[2], 20.0));
  const plan_t first_plan = *client.tracked(ids[0]).plan;
  server->process->Signal(SIGKILL);
  REQUIRE(server->process->WaitExit(5.0));
  for (size_t i = 2; i < ids.size(); ++i) CHECK_FALSE(client.tracked(ids[i]).plan);

  server = std::make_unique<Server>(std::vector<std::string>{}, journal);  // the same journal, network and channels
  REQUIRE(client.WaitForAll(test::Scaled(120.0)));
  client.Pump(0.5);
  INFO(server->process->log());
  CHECK_THAT(server->process->log(), Catch::Contains("2 finished task(s) kept, 8 taken but unfinished task(s) queued"));
  for (size_t i = 0; i < ids.size(); ++i) {
    INFO(ids[i]);
    const TrackedTask& t = client.tracked(ids[i]);
    REQUIRE(t.plan);
    CHECK(t.plan->status == int(i == 2 ? plan_t::TIMEOUT : plan_t::SOLVED));
  }
  // The finished ones keep their plan (the same message, not planned again) ...
  const std::optional<plan_t> kept = client.FetchPlan(ids[0], 10.0);
  REQUIRE(kept);
  CHECK(kept->utime == first_plan.utime);
  CHECK(kept->planning_time == first_plan.planning_time);
  // ... and each of the other 8 was planned exactly once, by the restarted server.
  const auto status = client.WaitForStatus(3.0);
  REQUIRE(status);
  CHECK(status->tasks_planned == 8);
  CHECK(status->plans_published == 8);
}
