// libFuzzer target: bytes on INSAT_TASK, through the server's own steps (PlanningService::OnTask):
// DecodeMessage, then PrepareTask (scenario by name or inline MJCF, payload, start/goal overrides,
// settings JSON). A TaskRejected is the answer to bad input; any other exception escapes and is a
// finding (the server would answer it as an internal error). scripts/fuzz task_t SECONDS.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.h"
#include "insat/task_t.hpp"
#include "server/lcm_subscribe.h"
#include "server/messages.h"

namespace {
// insat-server's defaults without flags: the default planner configuration, 1 thread.
insat::service::ServiceDefaults ServerDefaults() {
  insat::service::ServiceDefaults d;
  d.scenario_dir = insat::fuzz::ScenarioDir();
  return d;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  insat::fuzz::UseMujocoBlockPool();
  static insat::service::ServiceDefaults defaults = ServerDefaults();
  static insat::service::ScenarioCache cache;
  insat::task_t task;
  if (!insat::service::DecodeMessage(task, data, static_cast<int>(size))) return 0;  // answered "not an insat.task_t"
  try {
    insat::service::PrepareTask(task, defaults, cache);
  } catch (const insat::service::TaskRejected&) {
  }
  return 0;
}
