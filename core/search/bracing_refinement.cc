#include "core/search/bracing_refinement.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>

#include "core/dynamics/linearization.h"
#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/static_torque.h"

namespace insat {

void BracingRefinementOptions::Validate() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("BracingRefinementOptions: ") + what);
  };
  require(!blend.empty(), "blend must list at least one factor");
  for (double a : blend) require(a > 0.0 && a <= 1.0, "every blend factor must be in (0, 1]");
  require(friction_scale > 0.0 && friction_scale <= 1.0, "friction_scale must be in (0, 1]");
  require(force_weight >= 0.0, "force_weight must be >= 0");
  require(ramp_duration >= 0.0, "ramp_duration must be >= 0");
  require(passes >= 1, "passes must be >= 1");
  require(tracking_position_scale > 0.0 && tracking_velocity_scale > 0.0, "tracking scales must be > 0");
  require(step_weight >= 0.0, "step_weight must be >= 0");
  require(brace_smoothing >= 0.0 && brace_smoothing <= 1.0, "brace_smoothing must be in [0, 1] s");
}

namespace {

using Clock = std::chrono::steady_clock;
const bool kTrace = std::getenv("INSAT_REFINE_TRACE") != nullptr;  // diagnostics, read once

double Effort(const std::vector<Eigen::VectorXd>& u, const Eigen::VectorXd& limit, double dt) {
  double e = 0.0;
  for (const auto& ui : u) e += dt * ui.cwiseQuotient(limit).squaredNorm();
  return e;
}

}  // namespace

BracingRefinementResult RefineBracing(ContactDynamics& dynamics, const Trajectory& plan, const SegmentTarget& target,
                                      const BracingRefinementOptions& options, const StopCondition& stop,
                                      const RefinementCandidateTest& test) {
  options.Validate();
  const auto t0 = Clock::now();
  const Scenario& scenario = dynamics.scenario();
  const mjModel& m = dynamics.model();
  const JointLimits& lim = scenario.limits();
  // Feed-forward and tracked torques stay within the headroom that the plan's feedback law needs.
  const Eigen::VectorXd ulim_ff = options.validation.torque_headroom * lim.torque;
  const Eigen::VectorXd max_step = options.validation.TorqueStepBound(lim.torque);
  const int n = scenario.dof();
  const int T = plan.intervals();
  const double dt = dynamics.control_interval();
  if (T == 0 || static_cast<int>(plan.x.size()) != T + 1) {
    throw std::invalid_argument("RefineBracing: the plan needs T controls and T+1 states");
  }
  const State from = plan.state(0);

  BracingRefinementResult result;
  result.validation = ValidateTrajectory(dynamics, from, plan, target, options.validation);  // in closed loop, its own law
  if (!result.validation.feasible) {
    throw std::invalid_argument("RefineBracing: the plan does not validate: " + result.validation.message);
  }
  // The states the candidates track: the plan's own replay, then the latest kept candidate's (whose
  // realized torques become the feed-forward, so that realizing it again reproduces it exactly).
  Trajectory reference = result.validation.replay;
  result.trajectory = reference;
  result.effort_before = result.effort_after = Effort(reference.u, lim.torque, dt);

  // u_brace along the replay (u_free: its free-space inverse dynamics with the interval's mean q̈)
  // where it touches a surface that can carry load.
  MjDataPtr scratch = MakeData(m);
  mjData& d = *scratch;
  BracingOptions bracing;
  bracing.friction_scale = options.friction_scale;
  bracing.force_weight = options.force_weight;
  bracing.touch_distance = options.touch_distance;
  bracing.slip_regularization = options.slip_regularization;
  std::vector<Eigen::VectorXd> u_brace(static_cast<size_t>(T));
  std::vector<char> braceable(static_cast<size_t>(T), 0);
  for (int i = 0; i < T; ++i) {
    if (i >= static_cast<int>(reference.contact.size()) || reference.contact[static_cast<size_t>(i)] == 0) continue;
    const Eigen::VectorXd q = reference.x[static_cast<size_t>(i)].head(n);
    const Eigen::VectorXd qd = reference.x[static_cast<size_t>(i)].tail(n);
    const Eigen::VectorXd qdd = (reference.x[static_cast<size_t>(i) + 1].tail(n) - qd) / dt;
    const Eigen::VectorXd u_free = InverseDynamics(m, d, q, qd, qdd);  // Eq. 2 with Ω = 0
    const BracingTorqueCheck braced =
        BraceRequiredTorque(scenario, d, q, u_free, bracing, nullptr, options.kinetic_friction ? &qd : nullptr);
    if (braced.contacts == 0 || !braced.message.empty()) continue;
    u_brace[static_cast<size_t>(i)] = braced.torque.cwiseMax(-ulim_ff).cwiseMin(ulim_ff);
    braceable[static_cast<size_t>(i)] = (braced.torque - reference.u[static_cast<size_t>(i)]).cwiseAbs().maxCoeff() > 1e-9 ? 1 : 0;
  }
  std::vector<std::pair<int, int>> phases;  // [begin, end) runs of braceable intervals
  for (int i = 0; i < T;) {
    if (!braceable[static_cast<size_t>(i)]) {
      ++i;
      continue;
    }
    int j = i;
    while (j < T && braceable[static_cast<size_t>(j)]) ++j;
    phases.emplace_back(i, j);
    i = j;
  }
  // u_brace averaged over brace_smoothing within each phase (a centred moving average).
  const int half = static_cast<int>(std::lround(options.brace_smoothing / dt)) / 2;
  for (const auto& [begin, end] : phases) AverageWithin(u_brace, begin, end, half);
  result.phases = static_cast<int>(phases.size());
  if (phases.empty()) {
    result.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return result;
  }

  // Tracking gains from the free-space dynamics linearized along the replay: the plan's law (memoryless)
  // and the candidates' tracking law (with memory of the last torque, charging the torque step).
  std::vector<IntervalJacobians> jacobians;
  LinearizeAlong(*MakeFreeSpaceDynamics(dynamics), reference.x, reference.u, LinearizationOptions{}, jacobians);
  const std::vector<Eigen::MatrixXd> gains =
      TrackingGains(jacobians, options.tracking_position_scale, options.tracking_velocity_scale, lim.torque);
  MemoryTrackingGains memory;  // without a cost on the step: none, the candidates track with `gains`
  if (options.step_weight > 0.0) {
    memory = TrackingGainsWithMemory(jacobians, options.tracking_position_scale, options.tracking_velocity_scale, lim.torque,
                                     options.step_weight);
  }
  const std::vector<Eigen::MatrixXd>& state_gains = memory.state.empty() ? gains : memory.state;

  const FeedbackLaw law = ShareGains(gains);  // every candidate's law: the same gains, shared
  // A feed-forward realized in plain MuJoCo while tracking the reference states: the candidate plan is
  // the realized torques and states with the same gains as its feedback law (realized again, it
  // reproduces itself: the feedback term is zero on its own states).
  auto realize = [&](const std::vector<Eigen::VectorXd>& feed_forward, Trajectory& candidate) {
    Eigen::VectorXd previous;  // the tracked torques slew-limited, as the optimizer's (ValidationOptions::torque_step_limit)
    const RolloutResult r = Rollout(dynamics, reference.x.front(), T, [&](int i, const Eigen::VectorXd& x) {
      const auto k = static_cast<size_t>(i);
      Eigen::VectorXd tracked = feed_forward[k] + state_gains[k] * (x - reference.x[k]);
      if (i > 0 && !memory.previous.empty()) tracked += memory.previous[k] * (previous - feed_forward[k - 1]);
      return previous = SlewLimited(tracked, previous, max_step).cwiseMax(-ulim_ff).cwiseMin(ulim_ff);
    });
    if (r.numerical_error_interval >= 0) return false;
    candidate.dt = dt;
    candidate.x = r.x;
    candidate.u = r.u;
    candidate.feedback = law;
    return true;
  };

  const int ramp_intervals = static_cast<int>(std::lround(options.ramp_duration / dt));
  std::vector<Eigen::VectorXd> feed_forward = reference.u;  // tracks the reference exactly: zero feedback
  std::vector<Eigen::VectorXd> candidate_ff;
  Trajectory candidate;
  for (int pass = 0; pass < options.passes && !result.stopped; ++pass) {
    const int accepted_before = result.braced_phases;
    for (const auto& [begin, end] : phases) {
      for (const double alpha : options.blend) {
        if (stop.ShouldStop()) {
          result.stopped = true;
          break;
        }
        candidate_ff = feed_forward;
        for (int i = begin; i < end; ++i) {
          // Ramped in after a touch-down and out before a lift-off (not at the plan's own start or
          // end): a step in the contact force is a step in the joint acceleration.
          double ramp = 1.0;
          if (begin > 0) ramp = std::min(ramp, (i - begin + 1) / static_cast<double>(ramp_intervals + 1));
          if (end < T) ramp = std::min(ramp, (end - i) / static_cast<double>(ramp_intervals + 1));
          const auto k = static_cast<size_t>(i);
          candidate_ff[k] = feed_forward[k] + alpha * ramp * (u_brace[k] - feed_forward[k]);
        }
        if (!realize(candidate_ff, candidate)) continue;
        const double effort = Effort(candidate.u, lim.torque, dt);
        if (kTrace) {
          fmt::print(stderr, "refine: phase [{}, {}) alpha {} effort {:.4f} (now {:.4f})\n", begin, end, alpha, effort,
                     result.effort_after);
        }
        if (!(effort < result.effort_after)) continue;
        ++result.candidates;
        ValidationReport v = ValidateTrajectory(dynamics, from, candidate, target, options.validation);
        if (kTrace) fmt::print(stderr, "refine:   {}\n", v.message);
        if (!v.feasible || !(v.replay.cost.effort < result.effort_after)) continue;
        if (test) {
          test(v);
          if (kTrace) fmt::print(stderr, "refine:   test: {}\n", v.feasible ? "passed" : v.message);
          if (!v.feasible) {
            ++result.candidates_refused;
            continue;  // the phase's next α
          }
        }
        feed_forward = candidate.u;
        reference = v.replay;
        result.effort_after = v.replay.cost.effort;
        result.trajectory = v.replay;
        result.validation = std::move(v);
        ++result.braced_phases;
        break;
      }
      if (result.stopped) break;
    }
    if (result.braced_phases == accepted_before) break;  // a pass that kept nothing: the next would not either
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return result;
}

}  // namespace insat
