// insat-bench-server: what the planning service costs on top of the planner (scripts/bench-server).
//  1. round trip of a trivial task (planar_ledge, one goal segment) through a running insat-server,
//     submit → final plan, vs planning the same task in this process; same run, medians;
//  2. a burst of small tasks submitted at once: throughput through the server vs the same tasks
//     planned one after another in this process.
#include <algorithm>
#include <stdexcept>
#include <chrono>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "client/task_client.h"
#include "core/search/insat_planner.h"
#include "workers/thread_pool.h"

using namespace insat;
using namespace insat::service;
using Clock = std::chrono::steady_clock;

namespace {
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Round-trip overhead and burst throughput of insat-server (start the server first: scripts/bench-server)."};
  ClientOptions options;
  std::string prefix, scenario_file = std::string(INSAT_SOURCE_DIR) + "/configs/scenarios/planar_ledge.xml";
  int repeats = 20, burst = 40, threads = 2;
  app.add_option("--lcm-url", options.lcm_url)->capture_default_str();
  app.add_option("--channel-prefix", prefix);
  app.add_option("--repeats", repeats, "round trips (and in-process plans) to take the median of")->capture_default_str();
  app.add_option("--burst", burst, "tasks in the burst")->capture_default_str();
  app.add_option("--threads", threads, "planner threads, in the server and here")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  options.channels = Channels::Make(prefix);

  const std::vector<double> start{-1.5707963, 0, 0, 0, -0.1};
  auto make_task = [&](const std::string& id) {
    task_t t{};
    t.task_id = id;
    t.scenario_path = scenario_file;
    t.num_joints = 5;
    t.has_start = true;
    t.start_q = start;
    t.start_qd = t.goal_q = t.goal_qd = std::vector<double>(5, 0.0);
    t.payload_mass = -1.0;
    t.threads = threads;
    return t;
  };

  // In process: load + plan, as the server does per task (scenario cached there too).
  Scenario loaded = Scenario::Load(scenario_file);
  auto scenario = std::make_shared<const Scenario>(
      loaded.WithStartGoal(State{Eigen::Map<const Eigen::VectorXd>(start.data(), 5), Eigen::VectorXd::Zero(5)}, std::nullopt));
  std::shared_ptr<TaskRunner> pool;
  if (threads > 1) pool = std::make_shared<ThreadPool>(threads);
  auto plan_here = [&] {
    const auto t0 = Clock::now();
    InsatPlanner planner(scenario, InsatOptions::Defaults(), pool);
    if (!planner.Plan().solved()) throw std::runtime_error("the in-process plan failed");
    return Since(t0);
  };
  TaskClient client(options);
  if (!client.WaitForStatus(10.0)) {
    fmt::print(stderr, "bench-server: no insat-server heartbeat on {}\n", options.channels.server_status);
    return 1;
  }
  // Interleaved (one in process, one through the server) so that load on a shared machine hits both alike.
  std::vector<double> local, remote, remote_planning;
  for (int i = 0; i < repeats; ++i) {
    local.push_back(plan_here());
    const std::string id = fmt::format("bench-rt-{}-{}", NowMicros(), i);
    const auto t0 = Clock::now();
    client.Submit(make_task(id));
    if (!client.WaitForPlan(id, 60.0) || client.tracked(id).plan->status != plan_t::SOLVED) {
      fmt::print(stderr, "bench-server: round trip {} failed\n", i);
      return 1;
    }
    remote.push_back(Since(t0));
    remote_planning.push_back(client.tracked(id).plan->planning_time);
  }
  const double l = Median(local), r = Median(remote), rp = Median(remote_planning);
  fmt::print("round trip, median of {}: in process {:.1f} ms; through insat-server {:.1f} ms (planner {:.1f} ms inside) "
             "→ overhead {:.1f} ms, ratio {:.2f}\n",
             repeats, 1e3 * l, 1e3 * r, 1e3 * rp, 1e3 * (r - l), r / l);

  // Burst, between two halves of the same work in process.
  double serial_seconds = 0.0;
  for (int i = 0; i < burst / 2; ++i) serial_seconds += plan_here();
  std::vector<std::string> ids;
  const auto b0 = Clock::now();
  for (int i = 0; i < burst; ++i) {
    ids.push_back(fmt::format("bench-burst-{}-{}", NowMicros(), i));
    client.Submit(make_task(ids.back()));
  }
  if (!client.WaitForAll(300.0)) {
    fmt::print(stderr, "bench-server: the burst did not finish\n");
    return 1;
  }
  const double burst_seconds = Since(b0);
  int solved = 0, refused = 0;
  for (const auto& id : ids) {
    solved += client.tracked(id).plan && client.tracked(id).plan->status == plan_t::SOLVED;
    refused += client.tracked(id).refused();
  }
  if (refused > 0) fmt::print("burst: {} tasks refused (queue full: start insat-server with a larger --queue-capacity)\n", refused);
  for (int i = burst / 2; i < burst; ++i) serial_seconds += plan_here();
  fmt::print("burst of {} tasks: {} solved in {:.2f} s through insat-server = {:.1f} tasks/s; in process one after another "
             "{:.2f} s = {:.1f} tasks/s; ratio {:.2f}\n",
             burst, solved, burst_seconds, burst / burst_seconds, serial_seconds, burst / serial_seconds,
             burst_seconds / serial_seconds);
  return 0;
}
