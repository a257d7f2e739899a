#include "core/optimization/trajectory_optimizer.h"

#include <fmt/format.h>

namespace insat {

OptimizerStats& OptimizerStats::operator+=(const OptimizerStats& other) {
  iterations += other.iterations;
  accepted += other.accepted;
  rollouts += other.rollouts;
  linearized_intervals += other.linearized_intervals;
  interval_rollouts += other.interval_rollouts;
  qp_iterations += other.qp_iterations;
  qp_fallbacks += other.qp_fallbacks;
  iterates_refused += other.iterates_refused;
  rejected_kept += other.rejected_kept;
  pinned_places += other.pinned_places;
  rollout_seconds += other.rollout_seconds;
  linearize_seconds += other.linearize_seconds;
  qp_seconds += other.qp_seconds;
  wall_seconds += other.wall_seconds;
  seed_seconds += other.seed_seconds;
  qp_lock_wait_seconds += other.qp_lock_wait_seconds;
  final_trust_region = other.final_trust_region;
  final_virtual_weight = other.final_virtual_weight;
  return *this;
}

std::string_view ToString(OptimizerStatus status) {
  switch (status) {
    case OptimizerStatus::kConverged: return "converged";
    case OptimizerStatus::kMaxIterations: return "max_iterations";
    case OptimizerStatus::kInfeasible: return "infeasible";
    case OptimizerStatus::kCancelled: return "cancelled";
    case OptimizerStatus::kTimeout: return "timeout";
    case OptimizerStatus::kNumericalError: return "numerical_error";
    case OptimizerStatus::kInvalidInput: return "invalid_input";
  }
  return "unknown";
}

std::string TrajectoryOptimizer::CheckInputs(const State& from, const SegmentTarget& to) const {
  try {
    scenario().ValidateState(from, "segment start");
    State target{to.q, to.qd.value_or(Eigen::VectorXd::Zero(to.q.size()))};
    scenario().ValidateState(target, "segment target");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  if (to.hold_intervals < 0) return "hold_intervals must be >= 0";
  return {};
}

OptimizationResult TrajectoryOptimizer::Optimize(const State& from, const SegmentTarget& to, const StopCondition& stop) {
  if (std::string problem = CheckInputs(from, to); !problem.empty()) {
    OptimizationResult r;
    r.status = OptimizerStatus::kInvalidInput;
    r.message = problem;
    return r;
  }
  return DoOptimize(from, nullptr, to, stop);
}

OptimizationResult TrajectoryOptimizer::OptimizeWarm(const State& from, const WarmStart& seed, const SegmentTarget& to,
                                                     const StopCondition& stop) {
  OptimizationResult r;
  r.status = OptimizerStatus::kInvalidInput;
  if (std::string problem = CheckInputs(from, to); !problem.empty()) {
    r.message = problem;
    return r;
  }
  if (seed.u.empty()) {
    r.message = "warm start has no control intervals";
    return r;
  }
  if (!seed.theta.empty() && seed.theta.size() != seed.u.size()) {
    r.message = fmt::format("warm start has {} controls but {} parameter sets", seed.u.size(), seed.theta.size());
    return r;
  }
  for (const auto& u : seed.u) {
    if (u.size() != scenario().dof() || !u.allFinite()) {
      r.message = "warm start control of the wrong size or not finite";
      return r;
    }
  }
  if (seed.has_policy() && (seed.feedback.size() != seed.u.size() || seed.x.size() != seed.u.size() + 1)) {
    r.message = fmt::format("warm start policy: {} controls need {} gains and {} states, it has {} and {}", seed.u.size(),
                            seed.u.size(), seed.u.size() + 1, seed.feedback.size(), seed.x.size());
    return r;
  }
  return DoOptimize(from, &seed, to, stop);
}

OptimizationResult TrajectoryOptimizer::OptimizeWarm(const Trajectory& prefix, const Trajectory& segment,
                                                     const SegmentTarget& to, const StopCondition& stop) {
  WarmStart seed;
  const bool with_theta = !prefix.theta.empty() || !segment.theta.empty();
  auto append = [&](const Trajectory& t) {
    for (int i = 0; i < t.intervals(); ++i) {
      seed.u.push_back(t.u[i]);
      if (with_theta) seed.theta.push_back(t.theta.empty() ? std::vector<VirtualContactParameters>() : t.theta[i]);
    }
  };
  append(prefix);
  append(segment);
  if (prefix.has_feedback() && segment.has_feedback() && !segment.x.empty()) {
    seed.x = prefix.x;
    seed.x.insert(seed.x.end(), segment.x.begin() + 1, segment.x.end());
    seed.feedback = prefix.feedback;
    seed.feedback.insert(seed.feedback.end(), segment.feedback.begin(), segment.feedback.end());
  }
  if (prefix.x.empty()) {
    OptimizationResult r;
    r.message = "prefix trajectory has no states";
    return r;
  }
  return OptimizeWarm(prefix.state(0), seed, to, stop);
}

}  // namespace insat
