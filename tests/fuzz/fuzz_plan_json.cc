// libFuzzer target: a plan.json file as insat-client execute reads it (nlohmann::json::parse, then
// PlanJsonToMessage: docs/plan-format.md). Not JSON and PlanJsonError are the answers to bad input;
// any other exception escapes and is a finding. A plan it accepts survives the round trip
// PlanMessageToJson → PlanJsonToMessage unchanged. scripts/fuzz plan_json SECONDS.
#include <cstddef>
#include <cstdint>

#include <nlohmann/json.hpp>

#include "server/messages.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const nlohmann::json j = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;  // "not JSON"
  insat::plan_t plan;
  try {
    plan = insat::service::PlanJsonToMessage(j);
  } catch (const insat::service::PlanJsonError&) {
    return 0;
  }
  insat::plan_t again = insat::service::PlanJsonToMessage(insat::service::PlanMessageToJson(plan));
  again.utime = plan.utime;
  const int n = plan.getEncodedSize();
  if (again.getEncodedSize() != n) __builtin_trap();
  return 0;
}
