// insat-soak: hours of mixed load on a running insat-server (scripts/soak starts the server with
// message loss and runs this; issue 19 §4). Several clients (threads, each its own TaskClient and LCM
// endpoint) submit a mix of valid tasks (planar_ledge from hanging, a short plan),
// invalid ones (each of the ways a task can be wrong) and tasks cancelled after their ack, a few
// outstanding at a time, until --duration or --count. Checks, over every task:
//   - answered exactly once: one final plan, every copy received the same (resends are copies), its
//     status the one its kind must get;
//   - never planned twice: the server's tasks_planned grows by exactly the tasks that reached the
//     planner (valid ones, and cancelled ones not cancelled while queued);
//   - the server's resident memory (VmRSS of --server-pid) sampled every --rss-period, flat after the
//     warm-up (the peaks of the two halves within 10 %); the ack latency (round trip: a submission sent → its ack heard) at the 99th percentile.
// Prints a report and writes it as JSON (--out); exits 1 when a check fails.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "client/task_client.h"
#include "server/lcm_subscribe.h"
#include "server/messages.h"

using namespace insat;
using namespace insat::service;
using Clock = std::chrono::steady_clock;

namespace {
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

enum class Kind { kValid, kInvalid, kCancelled };
const char* KindName(Kind k) { return k == Kind::kValid ? "valid" : k == Kind::kInvalid ? "invalid" : "cancelled"; }

struct Settings {
  ClientOptions client;
  std::string scenario_file;
  int clients = 4;
  double duration = 1800.0;
  long count = 100000;
  int outstanding = 2;  ///< tasks in flight per client
  double invalid_fraction = 0.3, cancel_fraction = 0.1;
  int server_pid = 0;
  double rss_period = 60.0, warmup = 120.0;
  std::uint32_t seed = 1;
};

// What one client saw of one task.
struct Outcome {
  Kind kind;
  std::string id, what;  ///< what: the way an invalid task is wrong
  std::optional<std::int8_t> status;
  std::string message;
  int plans_received = 0;
  bool copies_identical = true;
  bool acked = false;
};

// Listens beside TaskClient on its LCM: ack round trips and every copy of every final plan.
struct Listener {
  TaskClient* client = nullptr;
  std::vector<double> ack_latency_ms;
  std::map<std::string, Clock::time_point> counted;  ///< the send time whose ack was counted
  std::map<std::string, std::set<std::string>> plan_copies;  ///< task → distinct (utime, status, message)

  void OnAck(const lcm::ReceiveBuffer*, const std::string&, const ack_t* ack) {
    if (ack->request != ack_t::TASK || !client->tasks().count(ack->task_id)) return;
    const Clock::time_point sent = client->tracked(ack->task_id).last_sent;
    auto it = counted.find(ack->task_id);
    if (it != counted.end() && it->second == sent) return;  // a second ack of the same submission
    counted[ack->task_id] = sent;
    ack_latency_ms.push_back(1e3 * std::chrono::duration<double>(Clock::now() - sent).count());
  }
  void OnPlan(const lcm::ReceiveBuffer*, const std::string&, const plan_t* plan) {
    if (plan->task_id.empty() || !client->tasks().count(plan->task_id)) return;
    plan_copies[plan->task_id].insert(fmt::format("{} {} {} {}", plan->utime, int(plan->status), plan->message, plan->num_intervals));
  }
};

// An invalid task: each of the ways the service must refuse, in turn.
task_t InvalidTask(const std::string& id, int which, const std::string& scenario_file, std::string& what) {
  task_t t{};
  t.task_id = id;
  t.scenario_path = scenario_file;
  t.payload_mass = -1.0;
  switch (which % 6) {
    case 0: what = "unknown scenario"; t.scenario_path = "no_such_scenario_" + id; break;
    case 1: what = "payload NaN"; t.payload_mass = std::nan(""); break;
    case 2: what = "start of the wrong size"; t.has_start = true; t.num_joints = 3;
            t.start_q = t.start_qd = std::vector<double>(3, 0.0); t.goal_q = t.goal_qd = t.start_q; break;
    case 3: what = "settings not JSON"; t.settings = "{time_limit: 5"; break;
    case 4: what = "unknown setting"; t.settings = R"({"no_such_setting": 1})"; break;
    default: what = "broken inline MJCF"; t.scenario_path.clear(); t.scenario_xml = "<mujoco><worldbody><body></mujoco>"; break;
  }
  return t;
}

void RunClient(int index, const Settings& s, std::atomic<long>& issued, Clock::time_point t0,
               std::vector<Outcome>& outcomes, std::vector<double>& latencies, std::mutex& merge) {
  TaskClient client(s.client);
  Listener listener;
  listener.client = &client;
  Subscribe<&Listener::OnAck>(client.lcm(), s.client.channels.ack, &listener);
  Subscribe<&Listener::OnPlan>(client.lcm(), s.client.channels.plan, &listener);
  std::mt19937 rng(s.seed * 7919u + static_cast<std::uint32_t>(index));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::map<std::string, Outcome> mine;
  std::map<std::string, Clock::time_point> to_cancel;  ///< cancelled kind: acked at → cancel then
  auto in_flight = [&] {
    int n = 0;
    for (const auto& [id, t] : client.tasks()) n += !t.done();
    return n;
  };
  long local = 0;
  while (Since(t0) < s.duration) {
    // Keep `outstanding` tasks in flight.
    while (in_flight() < s.outstanding && Since(t0) < s.duration) {
      const long n = issued.fetch_add(1);
      if (n >= s.count) break;
      Outcome o;
      o.id = fmt::format("soak-{}-{}-{}", s.seed, index, local++);
      const double r = unit(rng);
      task_t task;
      if (r < s.invalid_fraction) {
        o.kind = Kind::kInvalid;
        task = InvalidTask(o.id, static_cast<int>(n), s.scenario_file, o.what);
      } else {
        task = task_t{};
        task.task_id = o.id;
        task.scenario_path = s.scenario_file;
        task.payload_mass = -1.0;
        task.num_joints = 5;
        task.has_start = true;
        task.start_q = {-1.5707963, 0, 0, 0, -0.1};  // hanging: a short plan (bench-server's trivial task)
        task.start_qd = task.goal_q = task.goal_qd = std::vector<double>(5, 0.0);
        o.kind = r < s.invalid_fraction + s.cancel_fraction ? Kind::kCancelled : Kind::kValid;
        if (o.kind == Kind::kCancelled) {  // the whole ledge task: long enough to be cancelled
          task.has_start = false;
          task.settings = R"({"time_limit": 60})";
        }
      }
      client.Submit(task);
      mine[o.id] = o;
    }
    client.Pump(0.02);
    for (auto& [id, o] : mine) {
      const TrackedTask& t = client.tracked(id);
      if (o.kind == Kind::kCancelled && t.acknowledged() && !t.done() && !to_cancel.count(id)) {
        to_cancel[id] = Clock::now() + std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 1500)(rng));
      }
    }
    for (auto it = to_cancel.begin(); it != to_cancel.end();) {
      if (Clock::now() >= it->second && !client.tracked(it->first).done()) {
        client.Cancel(it->first, 10.0);
        it = to_cancel.erase(it);
      } else {
        ++it;
      }
    }
    if (issued.load() >= s.count && in_flight() == 0) break;
  }
  client.WaitForAll(180.0);  // the last ones in flight
  client.Pump(1.0);          // late copies
  std::lock_guard lock(merge);
  for (auto& [id, o] : mine) {
    const TrackedTask& t = client.tracked(id);
    o.acked = t.acknowledged();
    o.plans_received = t.plans_received;
    if (t.plan) {
      o.status = t.plan->status;
      o.message = t.plan->message;
    }
    o.copies_identical = listener.plan_copies[id].size() <= 1;
    outcomes.push_back(o);
  }
  latencies.insert(latencies.end(), listener.ack_latency_ms.begin(), listener.ack_latency_ms.end());
}

long ResidentKiB(int pid) {
  std::ifstream in(fmt::format("/proc/{}/status", pid));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * v.size())) - 1)];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Mixed load on a running insat-server for a bounded time (scripts/soak starts the server and runs this)."};
  Settings s;
  std::string prefix, out;
  s.scenario_file = std::string(INSAT_SOURCE_DIR) + "/configs/scenarios/planar_ledge.xml";
  app.add_option("--lcm-url", s.client.lcm_url)->capture_default_str();
  app.add_option("--channel-prefix", prefix);
  app.add_option("--clients", s.clients, "clients, each its own LCM endpoint")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--duration", s.duration, "[s] stop submitting after this long")->check(CLI::Range(1.0, 86400.0))->capture_default_str();
  app.add_option("--count", s.count, "stop submitting after this many tasks")->check(CLI::Range(1L, 10000000L))->capture_default_str();
  app.add_option("--outstanding", s.outstanding, "tasks in flight per client")->check(CLI::Range(1, 16))->capture_default_str();
  app.add_option("--invalid-fraction", s.invalid_fraction)->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--cancel-fraction", s.cancel_fraction)->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--server-pid", s.server_pid, "insat-server's pid (its resident memory is sampled)")->required();
  app.add_option("--rss-period", s.rss_period, "[s] between memory samples")->capture_default_str();
  app.add_option("--warmup", s.warmup, "[s] memory growth is judged from here on")->capture_default_str();
  app.add_option("--seed", s.seed)->capture_default_str();
  app.add_option("--out", out, "write the report as JSON here");
  CLI11_PARSE(app, argc, argv);
  s.client.channels = Channels::Make(prefix);
  s.client.resend_period = 0.25;

  std::optional<server_status_t> before;
  {
    TaskClient probe(s.client);
    before = probe.WaitForStatus(10.0);
  }
  if (!before) {
    fmt::print(stderr, "soak: no insat-server heartbeat on {}\n", s.client.channels.server_status);
    return 1;
  }
  const auto t0 = Clock::now();
  std::atomic<long> issued{0};
  std::atomic<bool> sampling{true};
  std::vector<std::pair<double, long>> rss;  // (s, KiB)
  std::thread sampler([&] {
    double next = 0.0;
    while (sampling.load()) {
      if (Since(t0) >= next) {
        rss.emplace_back(Since(t0), ResidentKiB(s.server_pid));
        fmt::print("soak: {:7.0f} s  {} tasks issued  server RSS {} KiB\n", Since(t0), issued.load(), rss.back().second);
        std::fflush(stdout);
        next += s.rss_period;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
  std::vector<Outcome> outcomes;
  std::vector<double> latencies;
  std::mutex merge;
  std::vector<std::thread> clients;
  for (int i = 0; i < s.clients; ++i) {
    clients.emplace_back([&, i] { RunClient(i, s, issued, t0, outcomes, latencies, merge); });
  }
  for (auto& c : clients) c.join();
  const double elapsed = Since(t0);
  rss.emplace_back(elapsed, ResidentKiB(s.server_pid));
  sampling = false;
  sampler.join();

  std::optional<server_status_t> after;
  {
    TaskClient probe(s.client);
    after = probe.WaitForStatus(10.0);
  }

  // The checks.
  std::map<std::string, int> by_kind;
  int unanswered = 0, wrong_status = 0, differing_copies = 0;
  long reached_planner = 0;
  std::vector<std::string> problems;
  for (const Outcome& o : outcomes) {
    ++by_kind[KindName(o.kind)];
    if (!o.status) {
      ++unanswered;
      problems.push_back(fmt::format("{} ({}): no final plan", o.id, KindName(o.kind)));
      continue;
    }
    if (!o.copies_identical) {
      ++differing_copies;
      problems.push_back(fmt::format("{}: final plans that differ", o.id));
    }
    const bool queued_cancel = o.message.find("cancelled while queued") != std::string::npos;
    bool ok = false;
    switch (o.kind) {
      case Kind::kValid: ok = *o.status == plan_t::SOLVED; break;
      case Kind::kInvalid: ok = *o.status == plan_t::INVALID_REQUEST || *o.status == plan_t::INVALID_START; break;
      case Kind::kCancelled: ok = *o.status == plan_t::CANCELLED || *o.status == plan_t::SOLVED || *o.status == plan_t::TIMEOUT; break;
    }
    if (!ok) {
      ++wrong_status;
      problems.push_back(fmt::format("{} ({}{}): status {} ({})", o.id, KindName(o.kind), o.what.empty() ? "" : ", " + o.what,
                                     StatusName(*o.status), o.message));
    }
    if (o.kind == Kind::kValid || (o.kind == Kind::kCancelled && !queued_cancel)) ++reached_planner;
  }
  const long planned = after ? after->tasks_planned - before->tasks_planned : -1;
  if (planned != reached_planner) {
    problems.push_back(fmt::format("the server planned {} times for {} tasks that reached the planner", planned, reached_planner));
  }
  // Memory: the upper envelope after the warm-up does not climb — the peak of the second half of the
  // samples within 10 % of the first half's (a sample catches the server between tasks or inside one,
  // so single samples vary by a task's working memory).
  std::vector<std::pair<double, long>> warm;
  for (const auto& sample : rss) {
    if (sample.first >= s.warmup) warm.push_back(sample);
  }
  long first_peak = 0, second_peak = 0;
  for (std::size_t i = 0; i < warm.size(); ++i) {
    long& peak = 2 * i < warm.size() ? first_peak : second_peak;
    peak = std::max(peak, warm[i].second);
  }
  const long warm_kib = warm.empty() ? rss.front().second : warm.front().second, end_kib = rss.back().second;
  const double growth = first_peak > 0 && second_peak > 0 ? double(second_peak - first_peak) / first_peak : 0.0;
  const bool memory_flat = warm.size() < 4 || growth <= 0.10;
  if (!memory_flat) problems.push_back(fmt::format("server RSS peaks grew {:.1f} % from the first half to the second", 100 * growth));
  const double p50 = Percentile(latencies, 0.50), p99 = Percentile(latencies, 0.99), pmax = Percentile(latencies, 1.0);
  if (p99 >= 50.0) problems.push_back(fmt::format("ack round trip p99 {:.1f} ms ≥ 50 ms", p99));

  fmt::print("soak: {:.0f} s, {} clients, {} tasks ({} valid, {} invalid, {} cancelled)\n", elapsed, s.clients, outcomes.size(),
             by_kind["valid"], by_kind["invalid"], by_kind["cancelled"]);
  fmt::print("  answered exactly once: {} of {} ({} unanswered, {} with differing copies, {} with a wrong status)\n",
             outcomes.size() - unanswered - differing_copies, outcomes.size(), unanswered, differing_copies, wrong_status);
  fmt::print("  planned: {} planner runs for {} tasks that reached the planner; server: {} duplicates recognised, {} bad messages\n",
             planned, reached_planner, after ? after->duplicates - before->duplicates : -1,
             after ? after->bad_messages - before->bad_messages : -1);
  fmt::print("  ack round trip over {} acks: median {:.2f} ms, p99 {:.2f} ms, max {:.1f} ms\n", latencies.size(), p50, p99, pmax);
  fmt::print("  server RSS: start {} KiB, after the warm-up ({:.0f} s) {} KiB, peak of the first half {} KiB, of the second {} KiB "
             "({:+.1f} %), end {} KiB\n",
             rss.front().second, s.warmup, warm_kib, first_peak, second_peak, 100 * growth, end_kib);
  for (std::size_t i = 0; i < std::min<std::size_t>(problems.size(), 20); ++i) fmt::print("  PROBLEM: {}\n", problems[i]);
  fmt::print("soak: {}\n", problems.empty() ? "passed" : fmt::format("FAILED ({} problems)", problems.size()));

  if (!out.empty()) {
    nlohmann::json j;
    j["seconds"] = elapsed;
    j["clients"] = s.clients;
    j["tasks"] = outcomes.size();
    j["by_kind"] = by_kind;
    j["unanswered"] = unanswered;
    j["differing_copies"] = differing_copies;
    j["wrong_status"] = wrong_status;
    j["planner_runs"] = planned;
    j["reached_planner"] = reached_planner;
    j["ack_ms"] = {{"count", latencies.size()}, {"p50", p50}, {"p99", p99}, {"max", pmax}};
    nlohmann::json samples = nlohmann::json::array();
    for (const auto& [t, kib] : rss) samples.push_back({t, kib});
    j["rss_kib"] = samples;
    j["rss_peaks_kib"] = {first_peak, second_peak};
    j["problems"] = problems;
    std::ofstream(out) << j.dump(1) << "\n";
  }
  return problems.empty() ? 0 : 1;
}
