#include "core/plan/plan_result.h"

namespace insat {

std::string_view ToString(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSolved: return "solved";
    case PlanStatus::kTimeout: return "timeout";
    case PlanStatus::kCancelled: return "cancelled";
    case PlanStatus::kInvalidStart: return "invalid_start";
    case PlanStatus::kInvalidGoal: return "invalid_goal";
    case PlanStatus::kNoPath: return "no_path";
    case PlanStatus::kInternalError: return "internal_error";
  }
  return "unknown";
}

}  // namespace insat
