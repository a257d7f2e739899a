#pragma once
// plan.json (docs/plan-format.md): a planning result as JSON, written by insat-plan and, later, by
// the server. Arrays are per step: t, q, qd have T+1 entries (states), u and contact T (intervals).

#include <string>

#include <nlohmann/json.hpp>

#include "core/search/insat_planner.h"
#include "core/settings/planner_settings.h"

namespace insat {

/// The plan.json document of a result (a failed result has empty arrays and says why); its "options"
/// are every setting of `configuration` (SettingsJson), so that `insat-plan --settings plan.json`
/// plans with exactly them again.
nlohmann::json PlanToJson(const PlanResult& result, const Scenario& scenario, const PlannerConfiguration& configuration);
inline nlohmann::json PlanToJson(const PlanResult& result, const Scenario& scenario, const InsatOptions& options) {
  PlannerConfiguration configuration;
  configuration.options = options;
  return PlanToJson(result, scenario, configuration);
}

/// plan.json's "robustness" (the perturbed closed-loop replays).
nlohmann::json RobustnessJson(const RobustnessReport& report);

/// The names of the contact surfaces set in a per-interval bitmask (Trajectory::contact).
std::vector<std::string> SurfaceNames(const Scenario& scenario, std::uint64_t mask);

}  // namespace insat
