// libFuzzer target: a plan.json file as insat-render reads it (client/render_plan.h: ParsePlan, then
// against planar_ledge CheckPlanMatchesScenario, DropUnknownSurfaces and SelectFrames for 1 to 32
// frames, the range of --frames). InputError is the answer to bad input; any other exception escapes
// and is a finding, as is a frame outside the plan. scripts/fuzz render_plan SECONDS.
#include <cstddef>
#include <cstdint>
#include <string>

#include "client/render_plan.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const insat::Scenario scenario = insat::Scenario::Load(insat::fuzz::ScenarioDir() + "/planar_ledge.xml");
  const std::string text(reinterpret_cast<const char*>(data), size);
  insat::render::PlanData plan;
  try {
    plan = insat::render::ParsePlan(text, "fuzz.json");
    insat::render::CheckPlanMatchesScenario(plan, scenario, "fuzz.json");
  } catch (const insat::render::InputError&) {
    return 0;
  }
  insat::render::DropUnknownSurfaces(plan, scenario);
  const int states = static_cast<int>(plan.q.size());
  for (int frames = 1; frames <= 32; frames = 2 * frames + 1) {
    for (const insat::render::Frame& f : insat::render::SelectFrames(plan, frames)) {
      if (f.index < 0 || f.index >= states || f.q.size() != static_cast<std::size_t>(scenario.dof())) __builtin_trap();
    }
  }
  return 0;
}
