// libFuzzer target: planner settings JSON as insat-plan --settings FILE and a task's settings field
// read it (SettingsOf, then ApplySettings over the defaults: core/settings/planner_settings.h).
// std::invalid_argument naming the key is the answer to bad input; any other exception escapes and
// is a finding. Accepted settings round-trip through SettingsJson. scripts/fuzz settings_json SECONDS.
#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "core/settings/planner_settings.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const nlohmann::json j = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;  // "not JSON"
  insat::PlannerConfiguration configuration;
  try {
    insat::ApplySettings(insat::SettingsOf(j), configuration);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  insat::PlannerConfiguration again;
  insat::ApplySettings(insat::SettingsJson(configuration), again);  // what was accepted reads back
  if (insat::SettingsJson(again) != insat::SettingsJson(configuration)) __builtin_trap();
  return 0;
}
