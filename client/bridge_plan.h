#pragma once
// The bridge's reading of a received plan_t (insat-bridge's INSAT_PLAN handler, and the fuzz target
// tests/fuzz/fuzz_bridge_plan.cc through the same code): the model to execute it on and the
// ExecutablePlan, or the reason the plan is refused.
#include <filesystem>
#include <memory>
#include <string>

#include "client/robot/plan_execution.h"
#include "core/dynamics/scenario.h"
#include "insat/plan_t.hpp"

namespace insat::robot {

/// How the bridge chooses the model a plan runs on.
struct BridgeModelOptions {
  std::filesystem::path source_dir;  ///< a relative scenario_path not found as given is tried under this
  std::string scenario_dir;          ///< include directory of an inline scenario_xml (its meshes)
  /// --scenario: every plan runs on this model (its robot must be the plan's); null: the plan's own.
  std::shared_ptr<const Scenario> override_scenario;
  std::string override_name;     ///< --scenario's argument, for messages
  double payload_scale = 1.0;    ///< the payload's (or tip link's) mass × this (a sim perturbation)
  double friction_scale = 1.0;   ///< every friction coefficient × this (a sim perturbation)
};

/// A plan ready for the servo thread.
struct BridgeJob {
  ExecutablePlan plan;
  std::shared_ptr<const Scenario> scenario;  ///< the model it runs on, the plan's payload mass applied
  std::string scenario_label;                ///< where that model came from, for logs
  std::string plan_scenario;                 ///< the scenario the plan was made for (plan_t.scenario)
  double payload_mass = 0.0;
};

/// A scenario file as given if it exists, else relative to `source_dir` if it exists there.
std::filesystem::path ResolveScenarioFile(const std::string& file, const std::filesystem::path& source_dir);

/// Fills `job` from a SOLVED plan and returns "", or returns why the plan cannot be executed: no or
/// an unloadable scenario, a payload the model cannot take, joints (number, names) other than the
/// robot's, and every CheckPlanLimits problem (sizes, finiteness, dt, ranges, limits, the law's
/// shape). Never throws for the plan's content.
std::string PrepareBridgeJob(const insat::plan_t& msg, const BridgeModelOptions& options, BridgeJob& job);

}  // namespace insat::robot
