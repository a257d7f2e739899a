#pragma once
// The planner interface shared by INSAT (core/search/insat_planner.h) and the paper's baseline, a
// bi-directional RRT followed by direct collocation (core/baseline/baseline_planner.h): one call plans the
// scenario the planner was made for, from its start to its goal, and returns a PlanResult whose
// trajectory (when kSolved) has been validated in plain MuJoCo (core/optimization/trajectory_validator.h).
//
// PlanResult, PlanProgress and PlanStatus: core/plan/plan_result.h (planner-neutral).

#include <functional>

#include "core/plan/plan_result.h"
#include "core/optimization/stop_condition.h"

namespace insat {

class Planner {
 public:
  using ProgressCallback = std::function<void(const PlanProgress&)>;
  virtual ~Planner() = default;

  /// Plans until solved, failed, `stop`'s deadline or cancellation. `progress` (may be empty) is
  /// called from the planning thread.
  virtual PlanResult Plan(const StopCondition& stop = {}, const ProgressCallback& progress = {}) = 0;
};

}  // namespace insat
