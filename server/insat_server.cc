// insat-server: the long-running planning service. LCM tasks in, a bounded FIFO queue, the
// multithreaded INSAT planner, progress (≥ 2 Hz), final plans and a 1 Hz heartbeat out.
// Channels and fields: docs/messages.md. SIGINT/SIGTERM stop it within 2 s: the running task is
// cancelled and every queued task is answered with a cancelled plan. Killed (SIGKILL, power loss),
// it answers on restart from its journal every task it had taken (--journal, server/task_journal.h).

#include <atomic>
#include <csignal>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "core/settings/planner_settings.h"
#include "server/planning_service.h"

using namespace insat;
using namespace insat::service;

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"insat-server: plan tasks received over LCM with multithreaded INSAT (docs/messages.md).\n"
               "Stops on SIGINT/SIGTERM within 2 s, answering every queued task with a cancelled plan."};
  ServiceOptions options;
  options.defaults.scenario_dir = DefaultScenarioDirectory();
  std::string prefix;
  std::vector<std::string> overrides;
  int threads = 2;
  bool quiet = false;
  app.add_option("--lcm-url", options.lcm_url, "LCM URL (keep ttl=0: traffic stays on this host)")->capture_default_str();
  app.add_option("--threads", threads, "planner worker threads K (a task may ask for fewer)")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--queue-capacity", options.queue_capacity, "queued tasks beyond the running one; more are refused")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--keep-plans", options.keep_plans, "final plans kept for plan requests and resubmissions")->check(CLI::Range(1, 1000000))->capture_default_str();
  app.add_option("--time-limit", options.defaults.configuration.time_limit, "default planning time limit of a task [s]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--scenario-dir", options.defaults.scenario_dir, "relative scenario paths and inline <include>s resolve here")->capture_default_str();
  app.add_option("--channel-prefix", prefix, "prefix of every channel name (e.g. TEST1_)");
  app.add_option("--channel", overrides, "rename one channel: KEY=NAME (KEY a default name, e.g. INSAT_TASK=MY_TASKS)");
  app.add_option("--progress-period", options.progress_period, "progress publishing period [s]")->check(CLI::Range(0.01, 0.5))->capture_default_str();
  app.add_option("--drop-incoming", options.drop_incoming, "testing: drop this fraction of received requests")->check(CLI::Range(0.0, 0.95));
  app.add_option("--drop-outgoing", options.drop_outgoing, "testing: drop this fraction of published acks and plans")->check(CLI::Range(0.0, 0.95));
  app.add_option("--drop-seed", options.drop_seed, "testing: seed of the message dropping");
  std::string settings_file;
  app.add_option("--settings", settings_file,
                 "the server's default planner settings from FILE (a JSON object of KEY: VALUE, docs/settings.md, or a "
                 "plan.json: its \"options\"); a task's own settings apply over them; --time-limit overrides the file's");
  std::string journal = DefaultJournalPath().string();
  bool no_journal = false;
  app.add_option("--journal", journal,
                 "the durable journal of taken tasks and final plans (SQLite; docs/messages.md \"Journal\"): after a "
                 "crash or SIGKILL the server answers every task it had taken")
      ->capture_default_str();
  app.add_flag("--no-journal", no_journal, "keep the queue in memory only (a killed server loses its queued tasks)");
  app.add_flag("--quiet", quiet, "no log lines");
  CLI11_PARSE(app, argc, argv);
  if (!settings_file.empty()) {
    try {
      PlannerConfiguration& configuration = options.defaults.configuration;
      const double time_limit = configuration.time_limit;
      ApplySettings(ReadSettingsFile(settings_file), configuration);
      if (app.count("--time-limit") > 0) configuration.time_limit = time_limit;
    } catch (const std::invalid_argument& e) {
      fmt::print(stderr, "insat-server: {}\n", e.what());
      return 1;
    }
  }
  options.defaults.max_threads = threads;
  if (!no_journal) {
    if (journal.empty()) {
      fmt::print(stderr, "insat-server: no journal file (neither XDG_STATE_HOME nor HOME is set): give --journal FILE or --no-journal\n");
      return 1;
    }
    options.journal = journal;
  }
  options.verbose = !quiet;

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGPIPE, SIG_IGN);
  try {
    options.channels = Channels::Make(prefix, overrides);
    PlanningService service(options);
    service.Run(g_stop);
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-server: {}\n", e.what());
    return 1;
  }
  return 0;
}
