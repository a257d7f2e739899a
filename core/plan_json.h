#pragma once
// plan.json (docs/plan-format.md): a planning result as JSON, written by insat-plan and, later, by
// the server. Arrays are per step: t, q, qd have T+1 entries (states), u and contact T (intervals).

#include <string>

#include <nlohmann/json.hpp>

#include "core/insat_planner.h"

namespace insat {

/// The plan.json document of a result (a failed result has empty arrays and says why).
nlohmann::json PlanToJson(const PlanResult& result, const Scenario& scenario, const InsatOptions& options);

/// plan.json's "robustness" (the perturbed closed-loop replays) and options.robustness.
nlohmann::json RobustnessJson(const RobustnessReport& report);
nlohmann::json RobustnessOptionsJson(const RobustnessOptions& options);

/// The names of the contact surfaces set in a per-interval bitmask (Trajectory::contact).
std::vector<std::string> SurfaceNames(const Scenario& scenario, std::uint64_t mask);

}  // namespace insat
