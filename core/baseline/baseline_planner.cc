#include "core/baseline/baseline_planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <map>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <ompl/base/PlannerData.h>
#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/datastructures/NearestNeighborsLinear.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include "core/dynamics/static_torque.h"

namespace insat {

namespace ob = ompl::base;
namespace og = ompl::geometric;

void BaselineOptions::Validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("BaselineOptions: " + what); };
  if (!(rrt_range >= 0.0)) fail("rrt_range must be >= 0");
  if (!(rrt_time > 0.0)) fail("rrt_time must be > 0");
  if (!(sampling_padding > 0.0)) fail("sampling_padding must be > 0 (+inf: the joint range)");
  if (!(collision_check_step > 0.0)) fail("collision_check_step must be > 0");
  if (!(collision_margin >= 0.0 && std::isfinite(collision_margin))) fail("collision_margin must be >= 0");
  if (!(simplify_time >= 0.0)) fail("simplify_time must be >= 0");
  if (!(endpoint_radius >= 0.0)) fail("endpoint_radius must be >= 0");
  if (!(speed_fraction > 0.0 && speed_fraction <= 1.0)) fail("speed_fraction must be in (0, 1]");
  if (!(min_duration > 0.0 && max_duration >= min_duration)) fail("need 0 < min_duration <= max_duration");
  if (duration_retries < 0 || tube_retries < 0) fail("retries must be >= 0");
  if (!(duration_growth > 1.0)) fail("duration_growth must be > 1");
  if (!(tube > 0.0)) fail("tube must be > 0");
  if (!(torque_limit_scale > 0.0)) fail("torque_limit_scale must be > 0 (+inf: no torque limit)");
  if (!(tracking_frequency > 0.0)) fail("tracking_frequency must be > 0");
  if (goal_hold_intervals < 0) fail("goal_hold_intervals must be >= 0");
  collocation.Validate();
}

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kLiftedTrackingBound = 10.0;
constexpr double kRestingTolerance = 0.0005;  // [m]
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// OMPL components with their random numbers seeded (determinism for a given seed).
class SeededSampler final : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, unsigned seed) : ob::RealVectorStateSampler(space) { rng_.setLocalSeed(seed); }
};
class SeededRrtConnect final : public og::RRTConnect {
 public:
  SeededRrtConnect(const ob::SpaceInformationPtr& si, unsigned seed) : og::RRTConnect(si) { rng_.setLocalSeed(seed + 1); }
};
class SeededSimplifier final : public og::PathSimplifier {
 public:
  SeededSimplifier(const ob::SpaceInformationPtr& si, unsigned seed) : og::PathSimplifier(si) { rng_.setLocalSeed(seed + 2); }
};

void QuietOmpl() {
  static std::once_flag once;
  std::call_once(once, [] { ompl::msg::setLogLevel(ompl::msg::LOG_ERROR); });
}

// Robot–environment proximity on a model copy whose environment geoms carry the collision margin
// (margin, no gap: MuJoCo then reports every pair closer than the margin; nothing is simulated).
class ContactChecker {
 public:
  struct Hit {
    int robot = -1, other = -1;
    double dist = 0.0;
  };
  ContactChecker(const Scenario& scenario, double margin) : scenario_(scenario) {
    model_ = CopyModel(scenario.model());
    for (int g = 0; g < model_->ngeom; ++g) {
      model_->geom_margin[g] = scenario.is_robot_geom(g) ? 0.0 : margin;
      model_->geom_gap[g] = 0.0;
    }
    data_ = MakeData(*model_);
  }
  // Robot–environment contacts with dist ≤ threshold at q (threshold ≤ the margin).
  std::vector<Hit> Contacts(const Eigen::VectorXd& q, double threshold) {
    mjData& d = *data_;
    std::copy_n(q.data(), model_->nq, d.qpos);
    std::fill_n(d.qvel, model_->nv, 0.0);
    mj_kinematics(model_.get(), &d);
    mj_comPos(model_.get(), &d);
    mj_collision(model_.get(), &d);
    std::vector<Hit> hits;
    for (int i = 0; i < d.ncon; ++i) {
      const mjContact& c = d.contact[i];
      const bool r1 = scenario_.is_robot_geom(c.geom1), r2 = scenario_.is_robot_geom(c.geom2);
      if (r1 == r2 || c.dist > threshold) continue;
      hits.push_back({r1 ? c.geom1 : c.geom2, r1 ? c.geom2 : c.geom1, c.dist});
    }
    return hits;
  }
  std::string Describe(const Hit& h) const {
    return fmt::format("{} {} {} ({:.1f} mm{})", ObjectName(*model_, mjOBJ_GEOM, h.robot),
                       h.dist < 0 ? "penetrates" : "is within the margin of", ObjectName(*model_, mjOBJ_GEOM, h.other),
                       1e3 * h.dist, scenario_.is_contact_surface(h.other) ? ", a contact surface" : "");
  }
  mjData& data() { return *data_; }

 private:
  const Scenario& scenario_;
  MjModelPtr model_;
  MjDataPtr data_;
};

struct Endpoint {
  Eigen::VectorXd q;
  std::map<std::pair<int, int>, double> allowed;  // (robot geom, surface geom) pairs it rests on → their dist there
};

}  // namespace

MjModelPtr BaselineReplayModel(const Scenario& scenario, const BaselineOptions& options) {
  MjModelPtr model = CopyModel(scenario.model());
  if (options.torque_limit_scale != 1.0) model->opt.disableflags |= mjDSBL_CLAMPCTRL;  // torques beyond ctrlrange are applied
  for (const int g : scenario.contact_surface_geoms()) {
    // margin − gap is the distance at which MuJoCo's contact constraint starts: kept as it is.
    const mjtNum constraint_margin = model->geom_margin[g] - model->geom_gap[g];
    model->geom_gap[g] = std::min<mjtNum>(model->geom_gap[g], options.dynamics.touch_distance);
    model->geom_margin[g] = model->geom_gap[g] + constraint_margin;
  }
  return model;
}

struct BaselinePlanner::Impl {
  Impl(std::shared_ptr<const Scenario> s, const BaselineOptions& o)
      : scenario(std::move(s)), options(o), checker(*scenario, o.collision_margin), collocation(scenario) {
    replay_model = BaselineReplayModel(*scenario, o);
    std::shared_ptr<const mjModel> shared(replay_model.release(), MjModelDeleter{});
    dynamics = std::make_unique<ContactDynamics>(scenario, shared, o.dynamics);
    scratch = MakeData(scenario->model());
  }

  // A configuration is valid if every robot–environment contact with dist ≤ threshold is allowed:
  // a pair an endpoint within endpoint_radius rests on, no deeper than the band β.
  bool Valid(const Eigen::VectorXd& q, double threshold, std::string* why = nullptr) {
    for (const auto& hit : checker.Contacts(q, threshold)) {
      bool ok = false;
      // Touch, never press: no deeper than at the endpoint (+ kRestingTolerance).
      for (const auto& e : endpoints) {
        const auto it = e.allowed.find({hit.robot, hit.other});
        if (it != e.allowed.end() && hit.dist >= std::min(it->second, 0.0) - kRestingTolerance &&
            (q - e.q).cwiseAbs().maxCoeff() <= options.endpoint_radius) {
          ok = true;
        }
      }
      if (!ok) {
        if (why) *why = checker.Describe(hit);
        return false;
      }
    }
    return true;
  }

  std::string StaticNote(const Eigen::VectorXd& q, const char* what) {
    const StaticTorqueCheck c = CheckStaticTorque(*scenario, *scratch, q);
    const int j = c.worst_joint;
    if (j < 0) return {};
    return fmt::format("holding the {} at rest in free space needs {} {:.1f} N·m, {:.3f}x its {:.1f} N·m limit", what,
                       scenario->joint_names()[static_cast<size_t>(j)], std::abs(c.gravity[j]), c.worst_ratio,
                       scenario->limits().torque[j]);
  }

  std::shared_ptr<const Scenario> scenario;
  BaselineOptions options;
  ContactChecker checker;
  DirectCollocation collocation;
  MjModelPtr replay_model;
  std::unique_ptr<ContactDynamics> dynamics;
  MjDataPtr scratch;
  std::vector<Endpoint> endpoints;
};

BaselinePlanner::BaselinePlanner(std::shared_ptr<const Scenario> scenario, const BaselineOptions& options)
    : scenario_(std::move(scenario)), options_(options) {
  if (!scenario_) throw std::invalid_argument("BaselinePlanner: no scenario");
  options_.Validate();
  InstallMujocoErrorHandlers();
  QuietOmpl();
  impl_ = std::make_unique<Impl>(scenario_, options_);
}

BaselinePlanner::~BaselinePlanner() = default;

PlanResult BaselinePlanner::Plan(const StopCondition& stop, const ProgressCallback& progress) {
  const auto t_start = Clock::now();
  Impl& im = *impl_;
  const Scenario& sc = *scenario_;
  const JointLimits& lim = sc.limits();
  const int n = sc.dof();
  const double S = options_.torque_limit_scale;
  const bool lifted = S != 1.0;
  report_ = BaselineReport{};
  report_.torque_limit_scale = S;
  PlanResult result;
  result.stats.threads = 1;
  auto finish = [&](PlanStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.stats.wall_seconds = Since(t_start);
    result.stats.optimization_seconds = report_.collocation_seconds;
    result.stats.search_seconds = report_.rrt_seconds + report_.simplify_seconds;
    if (progress) {
      PlanProgress p;
      p.optimizations = result.stats.optimizations;
      p.elapsed_seconds = result.stats.wall_seconds;
      progress(p);
    }
    return result;
  };
  auto stopped = [&](const std::string& where) {
    return finish(stop.cancelled() ? PlanStatus::kCancelled : PlanStatus::kTimeout,
                  fmt::format("baseline {} during {}", stop.cancelled() ? "cancelled" : "timed out", where));
  };

  try {
    // ---- start and goal: contact is collision ----
    im.endpoints.clear();
    const State& start = sc.start();
    const State& goal = sc.goal();
    if (goal.qd.cwiseAbs().maxCoeff() > 0.0) {
      return finish(PlanStatus::kInvalidGoal, "the baseline plans to a goal at rest; the goal keyframe has a velocity");
    }
    const bool allow = options_.endpoint_contact == BaselineOptions::EndpointContact::kAllowResting;
    for (int which = 0; which < 2; ++which) {
      const Eigen::VectorXd& q = which == 0 ? start.q : goal.q;
      const char* name = which == 0 ? "start" : "goal";
      Endpoint e{q, {}};
      std::string why;
      for (const auto& hit : im.checker.Contacts(q, options_.collision_margin)) {
        const bool resting = allow && sc.is_contact_surface(hit.other) && hit.dist >= -options_.dynamics.surface_band;
        if (resting) {
          auto [it, fresh] = e.allowed.emplace(std::make_pair(hit.robot, hit.other), hit.dist);
          if (!fresh) it->second = std::min(it->second, static_cast<double>(hit.dist));
        } else if (why.empty()) {
          why = im.checker.Describe(hit);
        }
      }
      if (!why.empty()) {
        std::string note = im.StaticNote(q, name);
        std::string msg = fmt::format(
            "the {} is in contact: {}; the baseline (RRT-Connect + direct collocation) treats every contact as collision "
            "(margin {} m){}",
            name, why, options_.collision_margin,
            allow ? "" : ", so it cannot plan from or to a braced configuration");
        if (!note.empty()) msg += "; " + note;
        return finish(which == 0 ? PlanStatus::kInvalidStart : PlanStatus::kInvalidGoal, msg);
      }
      im.endpoints.push_back(std::move(e));
    }
    // The goal must be held at rest (the hold) in free space.
    {
      const StaticTorqueCheck g = CheckStaticTorque(sc, *im.scratch, goal.q);
      const double bound = S * options_.collocation.torque_fraction;
      if (std::isfinite(S) && g.worst_ratio > bound) {
        report_.max_torque_ratio = g.worst_ratio;
        report_.worst_torque_joint = g.worst_joint;
        return finish(PlanStatus::kNoPath,
                      fmt::format("the goal cannot be held in free space: {} (the collocation's bound: {:.3g}x); "
                                  "without contact no trajectory can end there",
                                  im.StaticNote(goal.q, "goal"), bound));
      }
    }

    // ---- RRT-Connect in joint space ----
    auto space = std::make_shared<ob::RealVectorStateSpace>(n);
    ob::RealVectorBounds bounds(n);
    const double pad = options_.sampling_padding;
    for (int j = 0; j < n; ++j) {
      bounds.setLow(j, std::max(lim.q_min[j], std::min(start.q[j], goal.q[j]) - pad));
      bounds.setHigh(j, std::min(lim.q_max[j], std::max(start.q[j], goal.q[j]) + pad));
    }
    space->setBounds(bounds);
    const unsigned seed = options_.seed;
    space->setStateSamplerAllocator(
        [seed](const ob::StateSpace* s) -> ob::StateSamplerPtr { return std::make_shared<SeededSampler>(s, seed); });
    auto si = std::make_shared<ob::SpaceInformation>(space);
    Eigen::VectorXd qs(n);
    long checks = 0;
    si->setStateValidityChecker([&](const ob::State* s) {
      const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
      for (int j = 0; j < n; ++j) qs[j] = v->values[j];
      ++checks;
      return im.Valid(qs, options_.collision_margin);
    });
    si->setStateValidityCheckingResolution(std::min(1.0, options_.collision_check_step / space->getMaximumExtent()));
    si->setup();
    ob::ScopedState<> s0(space), s1(space);
    for (int j = 0; j < n; ++j) {
      s0[j] = start.q[j];
      s1[j] = goal.q[j];
    }
    auto pdef = std::make_shared<ob::ProblemDefinition>(si);
    pdef->setStartAndGoalStates(s0, s1);
    auto rrt = std::make_shared<SeededRrtConnect>(si, seed);
    if (options_.rrt_range > 0.0) rrt->setRange(options_.rrt_range);
    rrt->setNearestNeighbors<ompl::NearestNeighborsLinear>();  // deterministic (GNAT draws random numbers)
    rrt->setProblemDefinition(pdef);
    rrt->setup();
    const auto t_rrt = Clock::now();
    const ob::PlannerTerminationCondition ptc = ob::plannerOrTerminationCondition(
        ob::timedPlannerTerminationCondition(options_.rrt_time),
        ob::PlannerTerminationCondition([&stop] { return stop.ShouldStop(); }));
    const ob::PlannerStatus rrt_status = rrt->solve(ptc);
    report_.rrt_seconds = Since(t_rrt);
    {
      ob::PlannerData data(si);
      rrt->getPlannerData(data);
      report_.rrt_tree_states = static_cast<int>(data.numVertices());
    }
    report_.rrt_solved = rrt_status == ob::PlannerStatus::EXACT_SOLUTION;
    const std::string rrt_text = fmt::format("RRT-Connect: {} in {:.2f} s ({} tree states, {} validity checks)",
                                             report_.rrt_solved ? "path found" : "no path", report_.rrt_seconds,
                                             report_.rrt_tree_states, checks);
    if (!report_.rrt_solved) {
      if (stop.ShouldStop()) return stopped(rrt_text);
      return finish(PlanStatus::kNoPath,
                    fmt::format("{}: no contact-free joint-space path within its {} s (every contact is a collision, "
                                "margin {} m)",
                                rrt_text, options_.rrt_time, options_.collision_margin));
    }
    og::PathGeometric path = *pdef->getSolutionPath()->as<og::PathGeometric>();
    report_.path_states_raw = static_cast<int>(path.getStateCount());
    const auto t_simplify = Clock::now();
    if (options_.simplify_time > 0.0) {
      SeededSimplifier simplifier(si, seed);
      simplifier.simplify(path, ob::plannerOrTerminationCondition(
                                    ob::timedPlannerTerminationCondition(options_.simplify_time),
                                    ob::PlannerTerminationCondition([&stop] { return stop.ShouldStop(); })));
    }
    report_.simplify_seconds = Since(t_simplify);
    report_.path_states = static_cast<int>(path.getStateCount());
    report_.path_length = path.length();
    std::vector<Eigen::VectorXd> waypoints;
    for (std::size_t i = 0; i < path.getStateCount(); ++i) {
      const auto* v = path.getState(i)->as<ob::RealVectorStateSpace::StateType>();
      waypoints.emplace_back(Eigen::Map<const Eigen::VectorXd>(v->values, n));
    }
    waypoints.front() = start.q;
    waypoints.back() = goal.q;
    const std::string path_text =
        fmt::format("{}; path of {} waypoints ({} before simplification), {:.3f} rad", rrt_text, report_.path_states,
                    report_.path_states_raw, report_.path_length);
    if (progress) {
      PlanProgress p;
      p.elapsed_seconds = Since(t_start);
      progress(p);
    }
    if (stop.ShouldStop()) return stopped(path_text);

    // ---- time parameterization: rest to rest on every straight segment of the path, each a
    // minimum-jerk motion peaking at speed_fraction of the velocity and acceleration limits. The
    // initial guess thus lies exactly on the collision-free path (no corner is cut).
    const double dt = im.dynamics->control_interval();
    std::vector<double> segment_duration;
    for (size_t i = 1; i < waypoints.size(); ++i) {
      const Eigen::VectorXd d = (waypoints[i] - waypoints[i - 1]).cwiseAbs();
      double D = 0.0;
      for (int j = 0; j < n; ++j) {
        D = std::max({D, 1.875 * d[j] / (options_.speed_fraction * lim.velocity[j]),
                      std::sqrt(5.7735 * d[j] / (options_.speed_fraction * lim.acceleration[j]))});
      }
      segment_duration.push_back(std::max(D, 4.0 * dt));
    }
    double D_path = 0.0;
    for (double d : segment_duration) D_path += d;
    const double D0 = std::max(D_path, options_.min_duration);  // never faster than the path allows
    // q(t) for a motion of total duration D (segment durations scaled by D / D_path).
    auto at = [&](double t, double D) -> Eigen::VectorXd {
      const double scale = D / D_path;
      for (size_t i = 0; i < segment_duration.size(); ++i) {
        const double Di = segment_duration[i] * scale;
        if (t <= Di || i + 1 == segment_duration.size()) {
          const double x = std::clamp(t / Di, 0.0, 1.0);
          const double mj = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
          return waypoints[i] + mj * (waypoints[i + 1] - waypoints[i]);
        }
        t -= Di;
      }
      return goal.q;
    };

    CollocationOptions copt = options_.collocation;
    copt.torque_scale = S;
    const SegmentTarget target{goal.q, goal.qd, options_.goal_hold_intervals};
    std::vector<std::string> failures;
    std::string last_failure;
    for (int attempt = 0; attempt <= options_.duration_retries; ++attempt) {
      const double D = D0 * std::pow(options_.duration_growth, attempt);
      if (attempt > 0 && D > options_.max_duration) break;
      report_.duration = D;
      const int moves = std::max(3, static_cast<int>(std::ceil(D / dt - 1e-9)));  // K − 1
      const int K = moves + 1;
      CollocationProblem pb;
      pb.start = start;
      pb.goal = goal.q;
      pb.dt = dt;
      for (int k = 0; k < moves; ++k) pb.initial.push_back(at(k * dt, moves * dt));
      pb.initial.push_back(goal.q);
      pb.initial.push_back(goal.q);
      double tube = options_.tube;
      bool next_duration = false;
      // Tubes tube, tube/4, ... (tube_retries of them), then the path itself (tube 0: no optimization).
      for (int tube_try = 0; tube_try <= options_.tube_retries + 1 && !next_duration; ++tube_try, tube *= 0.25) {
        if (tube_try == options_.tube_retries + 1) tube = 0.0;
        pb.tube = tube;
        pb.optimize = tube > 0.0;
        if (stop.ShouldStop()) return stopped(path_text + "; collocation");
        CollocationResult col = im.collocation.Solve(pb, copt, stop);
        ++result.stats.optimizations;
        report_.collocations++;
        report_.collocation_seconds += col.seconds;
        report_.max_torque_ratio = col.torque.ratio;
        report_.worst_torque_joint = col.torque.joint;
        if (stop.ShouldStop()) return stopped(path_text + "; collocation");
        if (!col.solved) {
          last_failure = col.message;
          failures.push_back(fmt::format("{:.2f} s: {}", D, col.message));
          next_duration = true;
          break;
        }
        // The collocated knots must stay out of contact (the tube keeps them near the RRT path).
        std::string why;
        bool clear = true;
        for (int k = 0; k <= K && clear; ++k) clear = im.Valid(col.q[static_cast<size_t>(k)], 0.0, &why);
        if (!clear) {
          last_failure = fmt::format("the collocated trajectory (tube {:.4f} rad) touches the environment: {}", tube, why);
          failures.push_back(fmt::format("{:.2f} s: {}", D, last_failure));
          continue;  // narrower tube
        }
        ++result.stats.optimizations_succeeded;

        // ---- replay in plain MuJoCo: open loop, then tracked ----
        const Eigen::VectorXd u_hold = im.collocation.InverseDynamics(goal.q, Eigen::VectorXd::Zero(n), Eigen::VectorXd::Zero(n));
        std::vector<Eigen::VectorXd> u_ff = col.u;
        std::vector<Eigen::VectorXd> x_ref;
        for (int k = 0; k <= K; ++k) {
          Eigen::VectorXd x(2 * n);
          x << col.q[static_cast<size_t>(k)], col.qd[static_cast<size_t>(k)];
          x_ref.push_back(x);
        }
        for (int h = 0; h < options_.goal_hold_intervals; ++h) {
          u_ff.push_back(u_hold);
          x_ref.push_back(StackState(goal));
        }
        // Lifted entirely, the feedback is still clamped (at kLiftedTrackingBound × the limits): a
        // replay that needs more has diverged.
        const Eigen::VectorXd u_bound = std::isfinite(S) ? Eigen::VectorXd(S * lim.torque) : Eigen::VectorXd(kLiftedTrackingBound * lim.torque);
        for (auto& u : u_ff) u = u.cwiseMax(-u_bound).cwiseMin(u_bound);
        // Tracked: u_i = u_ff,i + M(q_ref,i)(ω²(q_ref − q) + 2ω(q̇_ref − q̇)), within the bound.
        std::vector<Eigen::VectorXd> u_tr(u_ff.size());
        const double step_limit = options_.validation.torque_step_limit;
        const Eigen::VectorXd max_step = options_.validation.TorqueStepBound(lim.torque);
        std::string tracking_error;
        {
          const mjModel& m = sc.model();
          mjData& d = *im.scratch;
          std::vector<mjtNum> mass(static_cast<size_t>(n) * n);
          const double w = options_.tracking_frequency;
          const bool trace = std::getenv("INSAT_BASELINE_TRACE") != nullptr;
          ContactDynamics& dyn = *im.dynamics;
          DynamicsMemory memory = dyn.InitialMemory();
          Eigen::VectorXd x = StackState(start), next;
          for (size_t i = 0; i < u_ff.size(); ++i) {
            std::copy_n(x_ref[i].data(), n, d.qpos);
            mj_kinematics(&m, &d);
            mj_comPos(&m, &d);
            mj_crb(&m, &d);
            mj_fullM(&m, mass.data(), d.qM);
            const Eigen::Map<const Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(mass.data(), n, n);
            const Eigen::VectorXd e = x_ref[i] - x;
            // slew-limited as the INSAT planner's tracking (ValidationOptions::torque_step_limit)
            u_tr[i] = SlewLimited(u_ff[i] + M * (w * w * e.head(n) + 2.0 * w * e.tail(n)), i > 0 ? u_tr[i - 1] : Eigen::VectorXd(),
                                  max_step)
                          .cwiseMax(-u_bound)
                          .cwiseMin(u_bound);
            IntervalReport rep;
            dyn.Step(x, u_tr[i], {}, memory, next, &rep);
            if (trace) {
              fmt::print(stderr, "[baseline] tracked {:4d}: |e_q| {:.4f} |e_v| {:.4f} max|u|/lim {:.3f} pen {:.4f} touched {} coll {}\n", i,
                         e.head(n).cwiseAbs().maxCoeff(), e.tail(n).cwiseAbs().maxCoeff(),
                         u_tr[i].cwiseAbs().cwiseQuotient(lim.torque).maxCoeff(), rep.max_surface_penetration, rep.surfaces_touched, rep.collision);
              const mjData& dd = dyn.data();
              for (int c = 0; c < dd.ncon && rep.max_surface_penetration > 0.05; ++c) {
                const mjContact& con = dd.contact[c];
                fmt::print(stderr, "[baseline]   contact {} ({}) – {} ({}): dist {:.4f} at ({:.3f}, {:.3f}, {:.3f})\n",
                           ObjectName(dyn.model(), mjOBJ_GEOM, con.geom1), dyn.model().geom_type[con.geom1],
                           ObjectName(dyn.model(), mjOBJ_GEOM, con.geom2), dyn.model().geom_type[con.geom2], con.dist,
                           con.pos[0], con.pos[1], con.pos[2]);
              }
            }
            if (rep.numerical_error) {
              tracking_error = fmt::format("MuJoCo numerical error at interval {}: {}", i, rep.warning);
              break;
            }
            x = next;
          }
        }
        std::string replay_failures;
        for (int form = 0; form < 2; ++form) {
          const std::vector<Eigen::VectorXd>& u = form == 0 ? u_ff : u_tr;
          if (form == 1 && !tracking_error.empty()) {
            replay_failures += fmt::format("{}tracked replay: {}", replay_failures.empty() ? "" : "; ", tracking_error);
            continue;
          }
          bool finite = true;
          for (const auto& ui : u) finite &= ui.size() == n && ui.allFinite();
          if (!finite) {
            replay_failures += fmt::format("{}{} replay: non-finite torques", replay_failures.empty() ? "" : "; ",
                                           form == 0 ? "open-loop" : "tracked");
            continue;
          }
          ValidationReport v = ValidateTrajectory(*im.dynamics, start, u, target, options_.validation);
          const double slack = 1.0 + options_.validation.limit_tolerance;
          bool ok = v.feasible;
          if (lifted) {
            bool range = false;
            for (size_t i = 1; i < v.replay.x.size(); ++i) {
              const auto q = v.replay.x[i].head(n);
              range |= ((q - lim.q_max).array() > 1e-9).any() || ((lim.q_min - q).array() > 1e-9).any();
            }
            ok = !v.numerical_error && !v.collision && !range && v.max_velocity_ratio <= slack &&
                 v.max_acceleration_ratio <= slack && v.max_surface_penetration <= options_.dynamics.surface_band &&
                 (step_limit <= 0 || v.max_torque_step_ratio <= step_limit * slack) &&
                 v.goal_error <= options_.validation.goal_tolerance &&
                 (!target.qd || v.goal_velocity_error <= options_.validation.goal_velocity_tolerance) &&
                 (!std::isfinite(S) || v.max_torque_ratio <= S * slack);
          }
          std::string contact_why;
          if (ok) {  // contact is collision: the replay must not touch anything (but what the endpoints rest on)
            for (size_t i = 0; i < v.replay.x.size() && ok; ++i) {
              ok = im.Valid(v.replay.x[i].head(n), options_.dynamics.touch_distance, &contact_why);
              if (!ok) contact_why = fmt::format("at t = {:.2f} s {}", i * dt, contact_why);
            }
            if (ok && !allow) {
              for (size_t i = 0; i < v.replay.contact.size() && ok; ++i) {
                if (v.replay.contact[i] != 0) {
                  ok = false;
                  contact_why = fmt::format("touches a contact surface during interval {} (t = {:.2f} s)", i, i * dt);
                }
              }
            }
          }
          const char* form_name = form == 0 ? "open-loop" : "tracked";
          if (!ok) {
            replay_failures += fmt::format("{}{} replay: {}", replay_failures.empty() ? "" : "; ", form_name,
                                           contact_why.empty() ? v.message : contact_why);
            continue;
          }
          // ---- solved ----
          report_.replay = form_name;
          report_.max_torque_ratio = 0.0;
          for (const auto& ui : u) {
            for (int j = 0; j < n; ++j) {
              const double r = std::abs(ui[j]) / lim.torque[j];
              if (r > report_.max_torque_ratio) {
                report_.max_torque_ratio = r;
                report_.worst_torque_joint = j;
              }
            }
          }
          std::string torque_text = fmt::format(
              "max |u|/u_lim {:.3f} ({})", report_.max_torque_ratio,
              sc.joint_names()[static_cast<size_t>(std::max(0, report_.worst_torque_joint))]);
          if (lifted) {
            v.feasible = true;
            v.message = fmt::format(
                "feasible against the torque limits lifted {}; against the real limits: {}",
                std::isfinite(S) ? fmt::format("x{:.3g}", S) : std::string("entirely"), v.max_torque_ratio > slack
                    ? fmt::format("torque {:.3f}x its limit", v.max_torque_ratio) : std::string("within them"));
            torque_text = fmt::format(
                "torque limits LIFTED ({}) in the collocation and the validation; against the REAL limits max |u|/u_lim "
                "= {:.3f} ({}: {:.2f} of {:.2f} N·m){}",
                std::isfinite(S) ? fmt::format("x{:.3g}", S) : std::string("no bound"), report_.max_torque_ratio,
                sc.joint_names()[static_cast<size_t>(report_.worst_torque_joint)],
                report_.max_torque_ratio * lim.torque[report_.worst_torque_joint], lim.torque[report_.worst_torque_joint],
                report_.max_torque_ratio > 1.0
                    ? fmt::format(", exceeding them by {:.1f}%", 100.0 * (report_.max_torque_ratio - 1.0))
                    : std::string(", within them"));
          }
          result.trajectory = v.replay;
          result.validation = std::move(v);
          return finish(PlanStatus::kSolved,
                        fmt::format("baseline plan validated in plain MuJoCo ({} replay of the collocated torques, no "
                                    "contact): {}; {}; {}",
                                    form_name, torque_text, path_text, col.message));
        }
        last_failure = fmt::format("the collocated trajectory did not validate: {}", replay_failures);
        failures.push_back(fmt::format("{:.2f} s: {}", D, last_failure));
        next_duration = true;  // a slower motion is easier to track
      }
    }
    std::string tried;
    for (const auto& f : failures) tried += (tried.empty() ? "" : " | ") + f;
    std::string msg = fmt::format("baseline found no feasible trajectory: {}", last_failure);
    const std::string start_note = im.StaticNote(start.q, "start");
    const StaticTorqueCheck sc0 = CheckStaticTorque(sc, *im.scratch, start.q);
    if (sc0.worst_ratio > 1.0) msg += fmt::format(" ({})", start_note);
    if (lifted) {
      msg += fmt::format("; torque limits lifted ({}); against the REAL limits the last collocation needed max |u|/u_lim = {:.3f}",
                         std::isfinite(S) ? fmt::format("x{:.3g}", S) : std::string("no bound"), report_.max_torque_ratio);
    }
    msg += fmt::format("; {}; attempts: {}", path_text, tried);
    return finish(PlanStatus::kNoPath, msg);
  } catch (const std::exception& e) {
    return finish(PlanStatus::kInternalError, fmt::format("baseline: {}", e.what()));
  }
}

}  // namespace insat
