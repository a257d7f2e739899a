// libFuzzer target: bytes on INSAT_PLAN at insat-bridge, through the bridge's own steps
// (Bridge::OnPlan): DecodeMessage, then for a SOLVED plan PrepareBridgeJob (client/bridge_plan.h:
// the model by path or inline MJCF, payload, joints, CheckPlanLimits). PrepareBridgeJob returns the
// reason to refuse and must never throw or crash. scripts/fuzz bridge_plan SECONDS.
#include <cstddef>
#include <cstdint>

#include "client/bridge_plan.h"
#include "fuzz_support.h"
#include "insat/plan_t.hpp"
#include "server/lcm_subscribe.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  insat::fuzz::UseMujocoBlockPool();
  static const insat::robot::BridgeModelOptions options = [] {
    insat::robot::BridgeModelOptions o;
    o.source_dir = insat::fuzz::SourceDir();
    o.scenario_dir = insat::fuzz::ScenarioDir();
    return o;
  }();
  insat::plan_t plan;
  if (!insat::service::DecodeMessage(plan, data, static_cast<int>(size))) return 0;  // logged as malformed, ignored
  if (plan.status != insat::plan_t::SOLVED) return 0;              // nothing to execute
  insat::robot::BridgeJob job;
  const std::string problem = insat::robot::PrepareBridgeJob(plan, options, job);
  if (problem.empty() && (!job.scenario || job.plan.q.empty())) __builtin_trap();  // accepted, yet nothing to run
  return 0;
}
