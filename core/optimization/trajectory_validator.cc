#include "core/optimization/trajectory_validator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace insat {

int ValidationOptions::OnsetWindowIntervals(double dt) const {
  return static_cast<int>(std::lround(onset_window / dt));
}

int ValidationOptions::AccelerationWindowIntervals(double dt) const {
  return std::max(1, static_cast<int>(std::lround(acceleration_window / dt)));
}

Eigen::VectorXd ValidationOptions::TorqueStepBound(const Eigen::VectorXd& torque_limit) const {
  if (!(torque_step_limit > 0)) return {};
  return torque_step_limit * torque_limit;
}

Eigen::VectorXd IntervalAcceleration(const std::vector<Eigen::VectorXd>& x, int k, double dt) {
  return WindowedAcceleration(x, k, 1, dt);
}

Eigen::VectorXd WindowedAcceleration(const std::vector<Eigen::VectorXd>& x, int k, int window, double dt) {
  const auto i = static_cast<size_t>(k);
  const Eigen::Index n = x[i].size() / 2;
  const int w = std::min(k + 1, std::max(1, window));
  return (x[i + 1].tail(n) - x[i + 1 - static_cast<size_t>(w)].tail(n)) / (w * dt);
}

bool ContactOnset(const std::vector<IntervalReport>& reports, int k) {
  if (k <= 0) return false;
  const auto i = static_cast<size_t>(k);
  if ((reports[i].surfaces_in_contact & ~reports[i - 1].surfaces_in_contact) != 0) return true;
  // A robot geom touching down on a surface that another geom already rests on is an impact too.
  const std::vector<char>&now = reports[i].pair_in_contact, &before = reports[i - 1].pair_in_contact;
  for (size_t p = 0; p < now.size() && p < before.size(); ++p) {
    if (now[p] && !before[p]) return true;
  }
  return false;
}

bool InOnsetWindow(const std::vector<IntervalReport>& reports, int k, int window) {
  for (int o = std::max(1, k - window + 1); o <= k; ++o) {
    if (ContactOnset(reports, o)) return true;
  }
  return false;
}

namespace {

// The limits of interval k of a replay (x[k + 1] and reports[k] computed): max |q̇|/q̇_lim over its
// substeps, the checked |q̈|/q̈_lim (windowed) and the interval's own, |u_k − u_{k−1}|/u_lim, with the
// joints, and whether x[k + 1] is out of the joint range (CheckReplay's and RunningViolation's check).
struct IntervalLimits {
  double velocity_ratio = 0.0, acceleration_ratio = 0.0, interval_acceleration_ratio = 0.0, torque_step_ratio = 0.0;
  Eigen::Index velocity_joint = 0, acceleration_joint = 0, torque_step_joint = 0;  // where the ratios are largest
  bool in_onset_window = false;  // the acceleration is not bounded here
  bool out_of_range = false;
};
IntervalLimits CheckInterval(const JointLimits& lim, const RolloutResult& r, int k, int window, int onset_window, double dt,
                             const Eigen::VectorXd& torque_before) {
  const auto i = static_cast<size_t>(k);
  const Eigen::Index n = lim.torque.size();
  const Eigen::VectorXd& x = r.x[i + 1];
  IntervalLimits c;
  // The substeps' worst velocity (ContactDynamics::Step), and the state's own (a hand-made replay
  // may carry no substep report).
  c.velocity_ratio = std::max(r.reports[i].max_velocity_ratio,
                              x.tail(n).cwiseAbs().cwiseQuotient(lim.velocity).maxCoeff(&c.velocity_joint));
  c.acceleration_ratio =
      WindowedAcceleration(r.x, k, window, dt).cwiseAbs().cwiseQuotient(lim.acceleration).maxCoeff(&c.acceleration_joint);
  c.interval_acceleration_ratio = IntervalAcceleration(r.x, k, dt).cwiseAbs().cwiseQuotient(lim.acceleration).maxCoeff();
  c.in_onset_window = InOnsetWindow(r.reports, k, onset_window);
  const Eigen::VectorXd* before = k > 0 ? &r.u[i - 1] : (torque_before.size() == n ? &torque_before : nullptr);
  if (before != nullptr && i < r.u.size()) {
    c.torque_step_ratio = (r.u[i] - *before).cwiseAbs().cwiseQuotient(lim.torque).maxCoeff(&c.torque_step_joint);
  }
  c.out_of_range = ((x.head(n) - lim.q_max).array() > 1e-9).any() || ((lim.q_min - x.head(n)).array() > 1e-9).any();
  return c;
}

bool ExceedsTorqueStep(double ratio, const ValidationOptions& options) {
  return options.torque_step_limit > 0 && ratio > options.torque_step_limit * (1.0 + options.limit_tolerance);
}

// Whether interval c breaks a limit checked along the way: the velocity (at every substep), the checked
// acceleration outside onset windows, the torque step, the joint range.
bool BreaksMotionLimit(const IntervalLimits& c, const ValidationOptions& options) {
  const double bound = options.motion_headroom * (1.0 + options.limit_tolerance);
  return c.velocity_ratio > bound || (!c.in_onset_window && c.acceleration_ratio > bound) ||
         ExceedsTorqueStep(c.torque_step_ratio, options) || c.out_of_range;
}

}  // namespace

bool RunningViolation(const ContactDynamics& dynamics, const RolloutResult& rollout, int i, const ValidationOptions& options,
                      const Eigen::VectorXd& torque_before) {
  const IntervalReport& report = rollout.reports[static_cast<size_t>(i)];
  if (report.collision || report.max_surface_penetration > dynamics.options().surface_band) return true;
  const double dt = dynamics.control_interval();
  const IntervalLimits c = CheckInterval(dynamics.scenario().limits(), rollout, i, options.AccelerationWindowIntervals(dt),
                                         options.OnsetWindowIntervals(dt), dt, torque_before);
  return BreaksMotionLimit(c, options);
}

namespace {
RolloutStopTest StopAtFirstViolation(const ContactDynamics& dynamics, const ValidationOptions& options,
                                     const Eigen::VectorXd& torque_before) {
  if (!options.stop_at_first_violation) return {};
  return [&dynamics, &options, &torque_before](const RolloutResult& r, int i) {
    return RunningViolation(dynamics, r, i, options, torque_before);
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
              {}, false, StopAtFirstViolation(dynamics, options, from.torque)),
      target, options, from.torque);
  r.replay.feedback = plan.feedback;
  return r;
}

ValidationReport ValidateTrajectory(ContactDynamics& dynamics, const State& from, const std::vector<Eigen::VectorXd>& u,
                                    const SegmentTarget& target, const ValidationOptions& options) {
  return CheckReplay(dynamics, Rollout(dynamics, StackState(from), u, {}, false, StopAtFirstViolation(dynamics, options, from.torque)),
                     target, options, from.torque);
}

ValidationReport CheckReplay(const ContactDynamics& dynamics, const RolloutResult& replay, const SegmentTarget& target,
                             const ValidationOptions& options, const Eigen::VectorXd& torque_before) {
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
  int first_torque = -1;                   // the first interval over the torque headroom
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
    if (ratio > options.torque_headroom * slack && first_torque < 0) first_torque = static_cast<int>(i);
  }
  r.replay.dt = dt;
  r.replay.u = u;
  r.replay.x = replay.x;
  for (const auto& rep : replay.reports) {
    r.replay.contact.push_back(rep.surfaces_touched);
    r.max_surface_penetration = std::max(r.max_surface_penetration, rep.max_surface_penetration);
    r.collision |= rep.collision;
  }
  int failed = std::numeric_limits<int>::max();  // ValidationReport::failed_interval
  auto fail_at = [&failed](int at) { failed = std::min(failed, at); };
  if (replay.numerical_error_interval >= 0) {
    r.numerical_error = true;
    fail_at(replay.numerical_error_interval);
    problems.push_back(fmt::format("MuJoCo numerical error at interval {}: {}", replay.numerical_error_interval,
                                   replay.reports[replay.numerical_error_interval].warning));
  }
  const int window = options.AccelerationWindowIntervals(dt), onset_window = options.OnsetWindowIntervals(dt);
  bool range_violated = false;
  int in_contact = 0;
  // (state or interval, joint) where each limit is broken worst
  std::pair<int, int> worst_velocity{0, 0}, worst_acceleration{0, 0}, worst_step{0, 0};
  const double motion_bound = options.motion_headroom * slack;
  int first_motion = -1;  // the first interval that breaks a limit checked along the way (BreaksMotionLimit)
  for (size_t k = 0; k + 1 < r.replay.x.size(); ++k) {
    const IntervalLimits c = CheckInterval(lim, replay, static_cast<int>(k), window, onset_window, dt, torque_before);
    const int at = static_cast<int>(k);
    if (first_motion < 0 && BreaksMotionLimit(c, options)) first_motion = at;
    if (c.velocity_ratio > r.max_velocity_ratio) {
      r.max_velocity_ratio = c.velocity_ratio;
      worst_velocity = {at + 1, static_cast<int>(c.velocity_joint)};
    }
    if (c.in_onset_window) {
      ++r.onset_intervals;
      r.max_onset_acceleration_ratio = std::max(r.max_onset_acceleration_ratio, c.interval_acceleration_ratio);
    } else {
      r.max_interval_acceleration_ratio = std::max(r.max_interval_acceleration_ratio, c.interval_acceleration_ratio);
      if (c.acceleration_ratio > r.max_acceleration_ratio) {
        r.max_acceleration_ratio = c.acceleration_ratio;
        worst_acceleration = {at, static_cast<int>(c.acceleration_joint)};
      }
    }
    if (c.torque_step_ratio > r.max_torque_step_ratio) {
      r.max_torque_step_ratio = c.torque_step_ratio;
      worst_step = {at, static_cast<int>(c.torque_step_joint)};
    }
    range_violated |= c.out_of_range;
    if (replay.reports[k].surfaces_in_contact != 0) ++in_contact;
  }
  if (!replay.reports.empty()) r.in_contact_fraction = static_cast<double>(in_contact) / static_cast<double>(r.replay.x.size() - 1);
  // Where a limit is broken worst: the joint and the time of that state (or interval's start).
  auto where = [&](const std::pair<int, int>& at) {
    return fmt::format("{} at {:.2f} s", scenario.joint_names()[static_cast<size_t>(at.second)], at.first * dt);
  };
  if (r.max_torque_ratio > options.torque_headroom * slack) {
    fail_at(first_torque);
    problems.push_back(options.torque_headroom < 1.0
                           ? fmt::format("torque {:.3f}x its limit ({}; headroom: at most {:.3f}x)", r.max_torque_ratio,
                                         where(worst_torque), options.torque_headroom)
                           : fmt::format("torque {:.3f}x its limit ({})", r.max_torque_ratio, where(worst_torque)));
  }
  const std::string motion_note =
      options.motion_headroom < 1.0 ? fmt::format("; headroom: at most {:.3f}x", options.motion_headroom) : std::string();
  if (r.max_velocity_ratio > motion_bound) {
    fail_at(first_motion);
    problems.push_back(fmt::format("velocity {:.3f}x its limit ({}{})", r.max_velocity_ratio, where(worst_velocity), motion_note));
  }
  if (r.max_acceleration_ratio > motion_bound) {
    fail_at(first_motion);
    problems.push_back(
        fmt::format("acceleration {:.3f}x its limit ({}{})", r.max_acceleration_ratio, where(worst_acceleration), motion_note));
  }
  if (ExceedsTorqueStep(r.max_torque_step_ratio, options)) {
    fail_at(first_motion);
    problems.push_back(fmt::format("torque step {:.3f}x its limit between intervals ({}; at most {:.3f}x)", r.max_torque_step_ratio,
                                   where(worst_step), options.torque_step_limit));
  }
  if (range_violated) {
    problems.push_back("a joint left its range");
    fail_at(first_motion);
  }
  if (r.collision) {
    // Name the first collision.
    for (const auto& rep : replay.reports) {
      if (rep.collision) {
        fail_at(static_cast<int>(&rep - replay.reports.data()));
        problems.push_back(fmt::format("collision: {} penetrated {} (not a contact surface)",
                                       ObjectName(scenario.model(), mjOBJ_GEOM, rep.collision_robot_geom),
                                       ObjectName(scenario.model(), mjOBJ_GEOM, rep.collision_other_geom)));
        break;
      }
    }
  }
  const double beta = dynamics.options().surface_band;
  if (r.max_surface_penetration > beta) {
    for (size_t k = 0; k < replay.reports.size(); ++k) {
      if (replay.reports[k].max_surface_penetration > beta) {
        fail_at(static_cast<int>(k));
        break;
      }
    }
    problems.push_back(fmt::format("penetrates a contact surface by {:.4f} m (> beta = {} m)", r.max_surface_penetration, beta));
  }

  if (replay.stopped_interval >= 0) {
    // Ended at the first violation (ValidationOptions::stop_at_first_violation): the target is not checked.
    problems.push_back(fmt::format("replay stopped after interval {} of {}", replay.stopped_interval + 1, replay.intervals));
    fail_at(replay.stopped_interval);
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
    const double tolerance = target.Tolerance(options.goal_tolerance);
    if (!(r.goal_error <= tolerance)) {
      fail_at(last);
      problems.push_back(fmt::format("misses the target by {:.4f} rad (tolerance {})", r.goal_error, tolerance));
    }
    if (target.qd && !(r.goal_velocity_error <= options.goal_velocity_tolerance)) {
      fail_at(last);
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
  if (!r.feasible) r.failed_interval = failed == std::numeric_limits<int>::max() ? 0 : failed;
  if (r.feasible) {
    r.message = "feasible";
  } else {
    r.message = problems.front();
    for (size_t k = 1; k < problems.size(); ++k) r.message += "; " + problems[k];
  }
  return r;
}

}  // namespace insat
