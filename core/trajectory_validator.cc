#include "core/trajectory_validator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace insat {

int ValidationOptions::AccelerationWindowIntervals(double dt) const {
  return std::max(1, static_cast<int>(std::lround(acceleration_window / dt)));
}

Eigen::VectorXd WindowedAcceleration(const std::vector<Eigen::VectorXd>& x, int i, int window, double dt) {
  const int n = static_cast<int>(x[static_cast<size_t>(i)].size() / 2);
  const int back = std::min(i, window);
  return (x[static_cast<size_t>(i)].tail(n) - x[static_cast<size_t>(i - back)].tail(n)) / (back * dt);
}

namespace {

// The per-state limits of state i ≥ 1 of x = [q; q̇]: max |q̇|/q̇_lim and max windowed |q̈|/q̈_lim over
// the joints, and whether a joint is out of its range (CheckReplay's and RunningViolation's check).
struct StateLimits {
  double velocity_ratio = 0.0, acceleration_ratio = 0.0;
  Eigen::Index velocity_joint = 0, acceleration_joint = 0;  // where the ratios are largest
  bool out_of_range = false;
};
StateLimits CheckState(const JointLimits& lim, const std::vector<Eigen::VectorXd>& x, int i, int window, double dt) {
  const Eigen::Index n = lim.torque.size();
  const auto q = x[static_cast<size_t>(i)].head(n), qd = x[static_cast<size_t>(i)].tail(n);
  StateLimits c;
  c.velocity_ratio = qd.cwiseAbs().cwiseQuotient(lim.velocity).maxCoeff(&c.velocity_joint);
  c.acceleration_ratio =
      WindowedAcceleration(x, i, window, dt).cwiseAbs().cwiseQuotient(lim.acceleration).maxCoeff(&c.acceleration_joint);
  c.out_of_range = ((q - lim.q_max).array() > 1e-9).any() || ((lim.q_min - q).array() > 1e-9).any();
  return c;
}

}  // namespace

bool RunningViolation(const ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x, int i, const IntervalReport& report,
                      const ValidationOptions& options) {
  if (report.collision || report.max_surface_penetration > dynamics.options().surface_band) return true;
  const double dt = dynamics.control_interval();
  const double slack = 1.0 + options.limit_tolerance;
  const StateLimits c = CheckState(dynamics.scenario().limits(), x, i, options.AccelerationWindowIntervals(dt), dt);
  const double bound = options.motion_headroom * slack;
  return c.velocity_ratio > bound || c.acceleration_ratio > bound || c.out_of_range;
}

namespace {
RolloutStopTest StopAtFirstViolation(const ContactDynamics& dynamics, const ValidationOptions& options) {
  if (!options.stop_at_first_violation) return {};
  return [&dynamics, &options](const RolloutResult& r, int i) {
    return RunningViolation(dynamics, r.x, i + 1, r.reports[static_cast<size_t>(i)], options);
  };
}
}  // namespace

ValidationReport ValidateTrajectory(ContactDynamics& dynamics, const State& from, const Trajectory& plan,
                                    const SegmentTarget& target, const ValidationOptions& options) {
  const int T = plan.intervals();
  if (plan.has_feedback() && (static_cast<int>(plan.feedback.size()) != T || static_cast<int>(plan.x.size()) < T)) {
    throw std::invalid_argument(fmt::format("ValidateTrajectory: a feedback law needs {} gains and reference states, has {} and {}",
                                            T, plan.feedback.size(), plan.x.size()));
  }
  const Eigen::VectorXd& limit = dynamics.scenario().limits().torque;
  ValidationReport r = CheckReplay(
      dynamics,
      Rollout(dynamics, StackState(from), T, [&](int k, const Eigen::VectorXd& x) { return plan.FeedbackTorque(k, x, limit); },
              {}, false, StopAtFirstViolation(dynamics, options)),
      target, options);
  r.replay.feedback = plan.feedback;
  return r;
}

ValidationReport ValidateTrajectory(ContactDynamics& dynamics, const State& from, const std::vector<Eigen::VectorXd>& u,
                                    const SegmentTarget& target, const ValidationOptions& options) {
  return CheckReplay(dynamics, Rollout(dynamics, StackState(from), u, {}, false, StopAtFirstViolation(dynamics, options)),
                     target, options);
}

ValidationReport CheckReplay(const ContactDynamics& dynamics, const RolloutResult& replay, const SegmentTarget& target,
                             const ValidationOptions& options) {
  const Scenario& scenario = dynamics.scenario();
  const JointLimits& lim = scenario.limits();
  const int n = scenario.dof();
  const double dt = dynamics.control_interval();
  const double slack = 1.0 + options.limit_tolerance;
  const std::vector<Eigen::VectorXd>& u = replay.u;
  ValidationReport r;
  std::vector<std::string> problems;
  if (replay.intervals == 0) problems.push_back("the trajectory has no control intervals");

  std::pair<int, int> worst_torque{0, 0};  // (interval, joint)
  for (size_t i = 0; i < u.size(); ++i) {
    if (!u[i].allFinite()) {
      problems.push_back(fmt::format("u[{}] is not finite", i));
      break;
    }
    Eigen::Index joint = 0;
    const double ratio = u[i].cwiseAbs().cwiseQuotient(lim.torque).maxCoeff(&joint);
    if (ratio > r.max_torque_ratio) {
      r.max_torque_ratio = ratio;
      worst_torque = {static_cast<int>(i), static_cast<int>(joint)};
    }
    if (ratio >= 1.0 - 1e-12) ++r.saturated_intervals;
  }
  r.replay.dt = dt;
  r.replay.u = u;
  r.replay.x = replay.x;
  for (const auto& rep : replay.reports) {
    r.replay.contact.push_back(rep.surfaces_touched);
    r.max_surface_penetration = std::max(r.max_surface_penetration, rep.max_surface_penetration);
    r.collision |= rep.collision;
  }
  if (replay.numerical_error_interval >= 0) {
    r.numerical_error = true;
    problems.push_back(fmt::format("MuJoCo numerical error at interval {}: {}", replay.numerical_error_interval,
                                   replay.reports[replay.numerical_error_interval].warning));
  }
  const int window = options.AccelerationWindowIntervals(dt);
  bool range_violated = false;
  std::pair<int, int> worst_velocity{0, 0}, worst_acceleration{0, 0};  // (state, joint)
  for (size_t i = 1; i < r.replay.x.size(); ++i) {
    const StateLimits c = CheckState(lim, r.replay.x, static_cast<int>(i), window, dt);
    if (c.velocity_ratio > r.max_velocity_ratio) {
      r.max_velocity_ratio = c.velocity_ratio;
      worst_velocity = {static_cast<int>(i), static_cast<int>(c.velocity_joint)};
    }
    if (c.acceleration_ratio > r.max_acceleration_ratio) {
      r.max_acceleration_ratio = c.acceleration_ratio;
      worst_acceleration = {static_cast<int>(i), static_cast<int>(c.acceleration_joint)};
    }
    range_violated |= c.out_of_range;
  }
  // Where a limit is broken worst: the joint and the time of that state (or interval's start).
  auto where = [&](const std::pair<int, int>& at) {
    return fmt::format("{} at {:.2f} s", scenario.joint_names()[static_cast<size_t>(at.second)], at.first * dt);
  };
  if (r.max_torque_ratio > options.torque_headroom * slack) {
    problems.push_back(options.torque_headroom < 1.0
                           ? fmt::format("torque {:.3f}x its limit ({}; headroom: at most {:.3f}x)", r.max_torque_ratio,
                                         where(worst_torque), options.torque_headroom)
                           : fmt::format("torque {:.3f}x its limit ({})", r.max_torque_ratio, where(worst_torque)));
  }
  const double motion_bound = options.motion_headroom * slack;
  const std::string motion_note =
      options.motion_headroom < 1.0 ? fmt::format("; headroom: at most {:.3f}x", options.motion_headroom) : std::string();
  if (r.max_velocity_ratio > motion_bound) {
    problems.push_back(fmt::format("velocity {:.3f}x its limit ({}{})", r.max_velocity_ratio, where(worst_velocity), motion_note));
  }
  if (r.max_acceleration_ratio > motion_bound) {
    problems.push_back(
        fmt::format("acceleration {:.3f}x its limit ({}{})", r.max_acceleration_ratio, where(worst_acceleration), motion_note));
  }
  if (range_violated) problems.push_back("a joint left its range");
  if (r.collision) {
    // Name the first collision.
    for (const auto& rep : replay.reports) {
      if (rep.collision) {
        problems.push_back(fmt::format("collision: {} penetrated {} (not a contact surface)",
                                       ObjectName(scenario.model(), mjOBJ_GEOM, rep.collision_robot_geom),
                                       ObjectName(scenario.model(), mjOBJ_GEOM, rep.collision_other_geom)));
        break;
      }
    }
  }
  const double beta = dynamics.options().surface_band;
  if (r.max_surface_penetration > beta) {
    problems.push_back(fmt::format("penetrates a contact surface by {:.4f} m (> beta = {} m)", r.max_surface_penetration, beta));
  }

  if (replay.stopped_interval >= 0) {
    // Ended at the first violation (ValidationOptions::stop_at_first_violation): the target is not checked.
    problems.push_back(fmt::format("replay stopped after interval {} of {}", replay.stopped_interval + 1, replay.intervals));
  } else {
    // The target on the final hold states.
    const int last = static_cast<int>(r.replay.x.size()) - 1;
    const int first_hold = std::max(0, last - std::max(0, target.hold_intervals));
    for (int i = first_hold; i <= last; ++i) {
      r.goal_error = std::max(r.goal_error, (r.replay.x[i].head(n) - target.q).cwiseAbs().maxCoeff());
      if (target.qd) {
        r.goal_velocity_error = std::max(r.goal_velocity_error, (r.replay.x[i].tail(n) - *target.qd).cwiseAbs().maxCoeff());
      }
    }
    if (!(r.goal_error <= options.goal_tolerance)) {
      problems.push_back(fmt::format("misses the target by {:.4f} rad (tolerance {})", r.goal_error, options.goal_tolerance));
    }
    if (target.qd && !(r.goal_velocity_error <= options.goal_velocity_tolerance)) {
      problems.push_back(fmt::format("target velocity off by {:.4f} rad/s (tolerance {})", r.goal_velocity_error,
                                     options.goal_velocity_tolerance));
    }
  }

  r.replay.cost.max_torque_ratio = r.max_torque_ratio;
  r.replay.cost.max_penetration = r.max_surface_penetration;
  r.replay.cost.goal_error = r.goal_error;
  for (const auto& ui : u) {
    r.replay.cost.effort += dt * ui.cwiseQuotient(lim.torque).squaredNorm();
    r.replay.cost.effort_raw += dt * ui.squaredNorm();
  }
  r.replay.cost.total = r.replay.cost.effort;
  r.feasible = problems.empty();
  if (r.feasible) {
    r.message = "feasible";
  } else {
    r.message = problems.front();
    for (size_t k = 1; k < problems.size(); ++k) r.message += "; " + problems[k];
  }
  return r;
}

}  // namespace insat
