// libFuzzer target: MJCF text as a task's inline scenario_xml (or a plan's), through
// Scenario::LoadFromString: MuJoCo's parser and compiler, then the scenario contract (docs/scenarios.md).
// A ScenarioError is the answer to bad input; any other exception, a crash or an exit (MuJoCo's
// error handler) is a finding. scripts/fuzz scenario_xml SECONDS.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/dynamics/scenario.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  insat::fuzz::UseMujocoBlockPool();
  static const std::string dir = insat::fuzz::ScenarioDir();
  const std::string xml(reinterpret_cast<const char*>(data), size);
  try {
    insat::Scenario::LoadFromString(xml, "fuzz", dir);
  } catch (const insat::ScenarioError&) {
  }
  return 0;
}
