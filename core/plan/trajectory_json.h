#pragma once
// The trajectory part of plan.json (docs/plan-format.md): dt, t, q, qd, u and the feedback law, as
// PlanToJson writes them and anything that reads a plan back (the robustness check's plan-file
// replay, insat-client, insat-render) parses them. Doubles are written with the shortest text that
// reads back to the same value, so a plan read back replays bit for bit.

#include <string>

#include <nlohmann/json.hpp>

#include "core/optimization/trajectory.h"

namespace insat {

/// The feedback law's "type" in plan.json.
inline constexpr const char* kFeedbackType = "tvlqr";

/// Writes dt, t (T+1 times), q, qd (T+1 states), u (T torques) and, when the trajectory has a law,
/// "feedback": {"type": "tvlqr", "K": T matrices of N rows of 2N}, into `j`.
void WriteTrajectoryJson(const Trajectory& trajectory, nlohmann::json& j);

/// Reads them back for a robot of `dof` joints (contact flags and costs are not read). Throws
/// std::invalid_argument naming the key that is missing or of the wrong shape.
Trajectory ReadTrajectoryJson(const nlohmann::json& j, int dof);

}  // namespace insat
