#include "core/plan/robustness.h"

#include <chrono>
#include <functional>
#include <stdexcept>

#include <Eigen/Cholesky>

#include <fmt/format.h>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/static_torque.h"
#include "core/dynamics/surface_contacts.h"
#include "core/plan/trajectory_json.h"

namespace insat {

void RobustnessOptions::Validate() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("RobustnessOptions: ") + what);
  };
  require(start_offset >= 0.0 && start_offset <= 0.1, "start_offset must be in [0, 0.1] rad");
  require(start_patterns >= 1 && start_patterns <= 4, "start_patterns must be in [1, 4]");
  require(payload_mass_change >= 0.0 && payload_mass_change < 1.0, "payload_mass_change must be in [0, 1)");
  require(friction_change >= 0.0 && friction_change < 1.0, "friction_change must be in [0, 1)");
}

namespace {

PerturbedReplay Replay(std::string name, const std::shared_ptr<const Scenario>& scenario, const State& from, const Trajectory& plan,
                       const SegmentTarget& target, const ValidationOptions& validation,
                       const ContactDynamicsOptions& dynamics_options) {
  ContactDynamics dynamics(scenario, dynamics_options);
  const ValidationReport v = ValidateTrajectory(dynamics, from, plan, target, validation);
  PerturbedReplay r;
  r.name = std::move(name);
  r.feasible = v.feasible;
  r.message = v.message;
  r.goal_error = v.goal_error;
  r.goal_velocity_error = v.goal_velocity_error;
  r.max_torque_ratio = v.max_torque_ratio;
  r.saturated_intervals = v.saturated_intervals;
  r.max_torque_step_ratio = v.max_torque_step_ratio;
  r.failed_interval = v.failed_interval;
  return r;
}

// `offset` moved into the null space of the contact gradients G (rows d(dist)/dq), then scaled back
// to the offset's max-norm.
Eigen::VectorXd AlongSurfaces(const Eigen::MatrixXd& G, const Eigen::VectorXd& offset) {
  if (G.rows() == 0) return offset;
  const Eigen::MatrixXd GGt = G * G.transpose() + 1e-12 * Eigen::MatrixXd::Identity(G.rows(), G.rows());
  const Eigen::VectorXd along = offset - G.transpose() * GGt.ldlt().solve(G * offset);
  const double largest = along.cwiseAbs().maxCoeff();
  if (!(largest > 1e-9 * offset.cwiseAbs().maxCoeff())) return Eigen::VectorXd::Zero(offset.size());
  return along * (offset.cwiseAbs().maxCoeff() / largest);
}

}  // namespace

int PerturbedLoadBody(const Scenario& scenario) {
  if (scenario.payload_body()) return *scenario.payload_body();
  const mjModel& m = scenario.model();
  return m.jnt_bodyid[m.njnt - 1];
}

Eigen::VectorXd OffsetAlongSurfaces(const std::shared_ptr<const Scenario>& scenario, const Eigen::VectorXd& q,
                                    const Eigen::VectorXd& offset) {
  MjDataPtr scratch = MakeData(scenario->model());
  const JointLimits& lim = scenario->limits();
  const Eigen::MatrixXd G = SurfaceContactGradients(*scenario, q, *scratch, BracingOptions{}.touch_distance);
  return (q + AlongSurfaces(G, offset)).cwiseMax(lim.q_min).cwiseMin(lim.q_max);
}

RobustnessReport CheckRobustness(const std::shared_ptr<const Scenario>& scenario, const Trajectory& plan, const SegmentTarget& target,
                                 const ValidationOptions& validation, const RobustnessOptions& options,
                                 const ContactDynamicsOptions& dynamics_options) {
  options.Validate();
  RobustnessReport report;
  report.robust = true;
  if (!options.enabled) {
    report.message = "not checked (robustness off)";
    return report;
  }
  const auto t0 = std::chrono::steady_clock::now();
  report.checked = true;
  ValidationOptions perturbed = validation;
  perturbed.torque_headroom = 1.0;  // the law may use the whole limit; it clamps there
  perturbed.motion_headroom = 1.0;  // and the motion its whole limits: the headroom was the nominal's
  // The law's reaction to the perturbation steps as it must: its steps are reported, the bound is the
  // nominal feed-forward's (ValidationOptions::torque_step_limit).
  perturbed.torque_step_limit = 0.0;
  perturbed.stop_at_first_violation = false;  // report the whole replay's goal error
  const State start = plan.state(0);
  const int n = scenario->dof();

  // The replays, in order; each runs only when the ones before it passed (stop_at_first_failure).
  std::vector<std::function<PerturbedReplay()>> replays;
  if (options.start_offset > 0.0) {
    // A start that rests on a surface is offset along it: a real arm lying on the surface a little
    // differently is not inside it (an offset into it would be pushed out by MuJoCo's contact within
    // a few milliseconds, an impact no arm at rest undergoes).
    for (int p = 0; p < options.start_patterns; ++p) {
      Eigen::VectorXd sign(n);
      std::string signs;
      for (int j = 0; j < n; ++j) {
        sign[j] = p == 0 ? 1.0 : p == 1 ? -1.0 : (((j + p) % 2 == 0) ? 1.0 : -1.0);
        signs += j == 0 ? "" : " ";
        signs += sign[j] > 0 ? "+" : "-";
      }
      replays.push_back([&, sign, signs] {
        State from = start;
        from.q = OffsetAlongSurfaces(scenario, start.q, options.start_offset * sign);
        return Replay(fmt::format("start offset {:g} rad ({})", options.start_offset, signs), scenario, from, plan, target, perturbed,
                      dynamics_options);
      });
    }
  }
  if (options.payload_mass_change > 0.0) {
    const bool payload = scenario->payload_body().has_value();
    const int body = PerturbedLoadBody(*scenario);
    for (const double s : {1.0 - options.payload_mass_change, 1.0 + options.payload_mass_change}) {
      replays.push_back([&, payload, body, s] {
        auto changed = std::make_shared<const Scenario>(scenario->WithBodyMassScale(body, s));
        return Replay(fmt::format("{} mass x{:g}", payload ? "payload" : "tip link", s), changed, start, plan, target, perturbed,
                      dynamics_options);
      });
    }
  }
  if (options.friction_change > 0.0) {
    for (const double s : {1.0 - options.friction_change, 1.0 + options.friction_change}) {
      replays.push_back([&, s] {
        auto changed = std::make_shared<const Scenario>(scenario->WithFrictionScale(s));
        return Replay(fmt::format("friction x{:g}", s), changed, start, plan, target, perturbed, dynamics_options);
      });
    }
  }
  if (options.plan_file) {
    replays.push_back([&] {
      nlohmann::json j;
      WriteTrajectoryJson(plan, j);
      const Trajectory read_back = ReadTrajectoryJson(nlohmann::json::parse(j.dump()), n);
      return Replay("plan.json read back", scenario, read_back.state(0), read_back, target, perturbed, dynamics_options);
    });
  }
  for (const auto& replay : replays) {
    report.replays.push_back(replay());
    if (options.stop_at_first_failure && !report.replays.back().feasible) break;
  }
  const size_t planned = replays.size();

  int failed = 0;
  for (const PerturbedReplay& r : report.replays) {
    if (r.feasible) continue;
    if (failed++ == 0) report.message = fmt::format("not robust: {}: {}", r.name, r.message);
  }
  report.robust = failed == 0;
  if (report.robust) {
    report.message = fmt::format("robust under {} perturbed closed-loop replays", report.replays.size());
  } else if (failed > 1) {
    report.message += fmt::format(" (and {} more of {} replays failed)", failed - 1, report.replays.size());
  } else if (report.replays.size() < planned) {
    report.message += fmt::format(" (replay {} of {}; the rest not run)", report.replays.size(), planned);
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace insat
