#pragma once
// insat-render's reading of a plan.json (docs/plan-format.md): the part of the plan it draws, checked
// against the scenario it is drawn in, and the frames of the strip chosen from it. Shared with its
// fuzz target (tests/fuzz/fuzz_render_plan.cc); the drawing stays in client/insat_render.cc.
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/dynamics/scenario.h"

namespace insat::render {

/// Bad input: a file that cannot be read, not JSON, a plan that is not solved or does not fit its
/// scenario. insat-render answers it with exit code 1 and this message.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The part of plan.json the renderer uses.
struct PlanData {
  std::vector<std::vector<double>> q, qd, u;
  std::vector<double> t;
  std::vector<std::vector<std::string>> contact;  ///< surfaces touched in each interval
  std::vector<std::string> joint_names;
  std::optional<double> payload_mass;  ///< [kg], finite and >= 0 when present
  std::string scenario;
};

/// One frame of the strip: a state of the plan, the torque held from it, and what it touches.
struct Frame {
  int index = 0;  ///< state index in the plan
  double t = 0.0;
  std::vector<double> q, qd, u;
  std::vector<std::string> contact;  ///< surfaces touched (plan.json `contact` of interval index)
};

/// Parses plan.json text; `name` names it in the messages. Throws InputError.
PlanData ParsePlan(const std::string& text, const std::string& name);
/// Reads and parses a plan.json file. Throws InputError.
PlanData ReadPlan(const std::string& file);

/// Throws InputError unless the plan's vectors fit the scenario's joints.
void CheckPlanMatchesScenario(const PlanData& plan, const Scenario& scenario, const std::string& plan_file);

/// Removes from the plan's contact lists the surfaces that the scenario lacks (a plan may be shown in
/// a variant of its scenario, e.g. gen3_cabinets in gen3_cabinets_freespace) and returns their names.
std::set<std::string> DropUnknownSurfaces(PlanData& plan, const Scenario& scenario);

/// K state indices spread evenly over `states` states, first and last included (K = 1: the last).
std::vector<int> FrameIndices(int states, int frames);
/// The frames at FrameIndices of a plan with at least one state.
std::vector<Frame> SelectFrames(const PlanData& plan, int frames);

}  // namespace insat::render
