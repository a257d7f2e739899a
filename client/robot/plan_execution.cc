#include "client/robot/plan_execution.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace insat::robot {

Eigen::VectorXd ExecutablePlan::RmsTorque() const {
  if (u.empty()) return {};
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(u.front().size());
  for (const auto& ui : u) sum += ui.cwiseAbs2();
  return (sum / static_cast<double>(u.size())).cwiseSqrt();
}

ExecutablePlan FromTrajectory(const Trajectory& trajectory, std::string task_id) {
  ExecutablePlan p;
  p.task_id = std::move(task_id);
  p.dt = trajectory.dt;
  const int n = trajectory.dof();
  for (const auto& x : trajectory.x) {
    p.q.push_back(x.head(n));
    p.qd.push_back(x.tail(n));
  }
  p.u = trajectory.u;
  for (const FeedbackGain& K : trajectory.feedback) p.K.push_back(*K);
  return p;
}

Eigen::VectorXd LawTorque(const ExecutablePlan& plan, int k, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                          const Eigen::VectorXd& limit) {
  const int T = plan.intervals();
  if (T < 1 || k < 0 || k > T) throw std::invalid_argument("LawTorque: interval out of range");
  const int gain = std::min(k, T - 1);  // k = T: the last interval's law around x_T
  Eigen::VectorXd e(2 * q.size());
  e << q - plan.q[static_cast<size_t>(k)], qd - plan.qd[static_cast<size_t>(k)];
  Eigen::VectorXd u = plan.u[static_cast<size_t>(gain)];
  if (plan.has_feedback()) u += plan.K[static_cast<size_t>(gain)] * e;
  return u.cwiseMax(-limit).cwiseMin(limit);
}

namespace {

// The first violation of one kind and how many there were.
struct Finding {
  std::string first;
  int count = 0;
  void Add(const std::string& what) {
    if (count++ == 0) first = what;
  }
  void AppendTo(std::vector<std::string>& out, const char* unit) const {
    if (count == 0) return;
    out.push_back(count == 1 ? first : fmt::format("{} (and {} more {})", first, count - 1, unit));
  }
};

}  // namespace

std::string CheckPlanLimits(const ExecutablePlan& plan, const Scenario& scenario, double tolerance) {
  const int n = scenario.dof();
  const JointLimits& lim = scenario.limits();
  const auto& names = scenario.joint_names();
  std::vector<std::string> problems;
  const int T = plan.intervals();
  if (!(std::isfinite(plan.dt) && plan.dt > 0.0)) problems.push_back(fmt::format("dt = {} s is not a positive number", plan.dt));
  if (T < 1) problems.push_back("the plan has no intervals (u is empty)");
  if (static_cast<int>(plan.q.size()) != T + 1 || static_cast<int>(plan.qd.size()) != T + 1) {
    problems.push_back(fmt::format("sizes: {} q and {} q̇ states for {} intervals (need T+1 = {})", plan.q.size(),
                                   plan.qd.size(), T, T + 1));
  }
  Finding size, nonfinite, range, velocity, torque;
  auto check_vector = [&](const Eigen::VectorXd& v, const char* what, int i) {
    if (v.size() != n) {
      size.Add(fmt::format("{}[{}] has {} entries, the robot {} joints", what, i, v.size(), n));
      return false;
    }
    if (!v.allFinite()) {
      nonfinite.Add(fmt::format("{}[{}] is not finite (NaN or inf)", what, i));
      return false;
    }
    return true;
  };
  for (int i = 0; i < static_cast<int>(plan.q.size()); ++i) {
    if (!check_vector(plan.q[i], "q", i)) continue;
    for (int j = 0; j < n; ++j) {
      const double slack = tolerance * std::max(1.0, std::max(std::abs(lim.q_min[j]), std::abs(lim.q_max[j])));
      const double q = plan.q[i][j];
      if (q < lim.q_min[j] - slack || q > lim.q_max[j] + slack) {
        range.Add(fmt::format("joint range: q[{}] {} = {:.4f} rad outside [{:.4f}, {:.4f}]", i, names[j], q, lim.q_min[j],
                              lim.q_max[j]));
      }
    }
  }
  for (int i = 0; i < static_cast<int>(plan.qd.size()); ++i) {
    if (!check_vector(plan.qd[i], "qd", i)) continue;
    for (int j = 0; j < n; ++j) {
      const double v = plan.qd[i][j];
      if (std::abs(v) > lim.velocity[j] * (1.0 + tolerance)) {
        velocity.Add(fmt::format("velocity limit: qd[{}] {} = {:.4f} rad/s beyond ±{:.4f}", i, names[j], v, lim.velocity[j]));
      }
    }
  }
  for (int i = 0; i < T; ++i) {
    if (!check_vector(plan.u[i], "u", i)) continue;
    for (int j = 0; j < n; ++j) {
      const double u = plan.u[i][j];
      if (std::abs(u) > lim.torque[j] * (1.0 + tolerance)) {
        torque.Add(fmt::format("torque limit: u[{}] {} = {:.4f} N·m beyond ±{:.4f}", i, names[j], u, lim.torque[j]));
      }
    }
  }
  if (plan.has_feedback()) {
    if (static_cast<int>(plan.K.size()) != T) {
      problems.push_back(fmt::format("feedback law: {} gains for {} intervals", plan.K.size(), T));
    } else {
      for (int i = 0; i < T; ++i) {
        const Eigen::MatrixXd& K = plan.K[static_cast<size_t>(i)];
        if (K.rows() != n || K.cols() != 2 * n) {
          size.Add(fmt::format("K[{}] is {}×{}, the robot needs {}×{}", i, K.rows(), K.cols(), n, 2 * n));
        } else if (!K.allFinite()) {
          nonfinite.Add(fmt::format("K[{}] is not finite (NaN or inf)", i));
        }
      }
    }
  }
  size.AppendTo(problems, "vectors");
  nonfinite.AppendTo(problems, "vectors");
  range.AppendTo(problems, "values");
  velocity.AppendTo(problems, "values");
  torque.AppendTo(problems, "values");
  std::string out;
  for (const auto& p : problems) {
    if (!out.empty()) out += "; ";
    out += p;
  }
  return out;
}

JointCommand CommandAt(const ExecutablePlan& plan, double t) {
  JointCommand c;
  c.time = t;
  const int T = plan.intervals();
  if (T < 1) throw std::invalid_argument("CommandAt: empty plan");
  if (t >= plan.duration()) {
    c.q_des = plan.q[T];
    c.qd_des = plan.qd[T];
    c.tau_ff = plan.u[T - 1];
    return c;
  }
  const double tt = std::max(t, 0.0);
  const int i = std::clamp(static_cast<int>(std::floor(tt / plan.dt)), 0, T - 1);
  const double s = std::clamp(tt / plan.dt - i, 0.0, 1.0);
  c.q_des = (1.0 - s) * plan.q[i] + s * plan.q[i + 1];
  c.qd_des = (1.0 - s) * plan.qd[i] + s * plan.qd[i + 1];
  c.tau_ff = plan.u[i];
  return c;
}

ExecutionReport ExecutePlan(RobotInterface& robot, JointTorqueServo& servo, const ExecutablePlan& plan,
                            const ExecutionOptions& options, const TickCallback& on_tick, const StopCondition& stop) {
  const int n = robot.dof();
  ExecutionReport report;
  report.rms_torque = Eigen::VectorXd::Zero(n);
  servo.Reset();
  if (plan.intervals() < 1 || static_cast<int>(plan.q.size()) != plan.intervals() + 1 || plan.q.front().size() != n) {
    report.fault_flags = fault::kPlanRefused;
    report.message = "plan refused: empty or its size does not fit the robot";
    return report;
  }
  RobotState s = robot.ReadState();
  const double t0 = s.time;
  {
    const double tolerance = options.start_tolerance > 0 ? options.start_tolerance : servo.options().tracking_error_limit;
    const double offset = s.q.allFinite() ? (s.q - plan.q.front()).cwiseAbs().maxCoeff() : INFINITY;
    if (!(offset <= tolerance)) {
      report.fault_flags = fault::kPlanRefused;
      report.message = fmt::format("plan refused: the robot is {:.3f} rad from the plan's first state (limit {:.3f} rad)",
                                   offset, tolerance);
      report.final_error = s.q.allFinite() ? (s.q - plan.q.back()).cwiseAbs().maxCoeff() : INFINITY;
      return report;
    }
  }
  const JointLimits& lim = robot.limits();
  const double period = robot.period();
  const double plan_end = plan.duration();
  const double settle = std::max(0.0, options.settle_seconds);
  double end = plan_end + settle;  // plan time at which the execution ends
  bool faulted = false;
  Eigen::VectorXd sum_sq = Eigen::VectorXd::Zero(n);
  int rms_samples = 0;
  // The plan's feedback law: one torque per control interval from the state measured at its start.
  const bool law = options.feedback_law && plan.has_feedback();
  if (law) servo.set_pd_while_executing(options.servo_pd);
  report.control = !law ? "feed-forward + joint PD" : options.servo_pd ? "feedback law + joint PD" : "feedback law";
  const int T = plan.intervals();
  long law_slot = -1;  // the control interval whose torque is held (after the end: hold intervals T, T+1, …)
  Eigen::VectorXd law_torque;

  while (true) {
    const double t = s.time - t0;
    if (t >= end - 0.5 * period) break;
    if (stop.ShouldStop()) {
      report.stopped = true;
      break;
    }
    JointCommand c = CommandAt(plan, t);
    c.time = s.time;
    if (law) {
      const long slot = static_cast<long>(std::floor((t + 0.5 * period) / plan.dt));
      if (slot != law_slot && s.q.allFinite() && s.qd.allFinite()) {
        law_torque = LawTorque(plan, static_cast<int>(std::min<long>(slot, T)), s.q, s.qd, lim.torque);
        law_slot = slot;
      }
      if (law_torque.size() == n) c.tau_ff = law_torque;
    }
    const bool dropout = t >= options.dropout_start && t < options.dropout_start + options.dropout_duration;
    if (!dropout) servo.SetCommand(c);
    const ServoMode before = servo.mode();
    const Eigen::VectorXd tau = servo.Compute(s);
    if (before == ServoMode::kExecuting && servo.mode() == ServoMode::kExecuting) {
      report.max_tracking_error = std::max(report.max_tracking_error, (s.q - c.q_des).cwiseAbs().maxCoeff());
    }
    if (!faulted && servo.faults() != 0) {
      faulted = true;
      end = std::min(end, t + settle);
    }
    robot.ApplyTorque(tau);
    RobotState next = robot.ReadState();
    ++report.ticks;
    const Eigen::VectorXd& applied = next.tau_measured;
    if (t < plan_end) {
      sum_sq += applied.cwiseAbs2();
      ++rms_samples;
    }
    report.max_torque_ratio = std::max(report.max_torque_ratio, (applied.cwiseAbs().array() / lim.torque.array()).maxCoeff());
    if (on_tick) {
      RobotState at = s;
      at.tau_measured = applied;
      on_tick(at, servo.active_command(), servo.mode(), servo.faults());
    }
    s = std::move(next);
  }
  if (rms_samples > 0) report.rms_torque = (sum_sq / rms_samples).cwiseSqrt();
  report.duration = s.time - t0;
  report.fault_flags = servo.faults();
  report.final_error = s.q.allFinite() ? (s.q - plan.q.back()).cwiseAbs().maxCoeff() : INFINITY;
  report.completed = report.fault_flags == 0 && !report.stopped;
  if (report.fault_flags) {
    report.message = servo.fault_message();
  } else if (report.stopped) {
    report.message = fmt::format("stopped at t = {:.3f} s of {:.3f} s", s.time - t0, plan_end);
  } else {
    report.message = fmt::format("completed: {:.3f} s plan + {:.3f} s settle, final error {:.4f} rad", plan_end,
                                 settle, report.final_error);
  }
  return report;
}

}  // namespace insat::robot
