// Plans planar_ledge's last phase — links 4–5 raised 0.6 rad off the ledge, back onto it and out to
// the goal — with the installed INSAT library and its default settings, and prints the result.
// Usage: plan_ledge_last_phase [SCENARIO_FILE] [TIME_LIMIT_S]   (exit 0: a validated, robust plan)
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "core/dynamics/scenario.h"
#include "core/search/insat_planner.h"
#include "workers/thread_pool.h"

int main(int argc, char** argv) {
  const std::string file = argc > 1 ? argv[1] : std::string(INSAT_SCENARIO_DIR) + "/planar_ledge.xml";
  const double time_limit = argc > 2 ? std::atof(argv[2]) : 300.0;
  try {
    const insat::Scenario scenario = insat::Scenario::Load(file);
    Eigen::VectorXd q(scenario.dof());
    q << -1.5707963, 0, 0, -0.6, 0;  // the hanging arm's links 4–5 raised off the ledge
    auto task = std::make_shared<const insat::Scenario>(
        scenario.WithStartGoal(insat::State{q, Eigen::VectorXd::Zero(scenario.dof())}, std::nullopt));

    insat::InsatPlanner planner(task, insat::InsatOptions::Defaults(), std::make_shared<insat::ThreadPool>(2));
    const insat::PlanResult r = planner.Plan(insat::StopCondition::AfterSeconds(time_limit));

    std::printf("scenario %s: %s (%s)\n", file.c_str(), std::string(insat::ToString(r.status)).c_str(), r.message.c_str());
    if (!r.solved()) return 1;
    std::printf("plan: %d intervals of %.3f s (%.2f s), effort Σ dt‖u/u_lim‖² %.4f, max |u|/u_lim %.3f, goal error %.4f rad\n",
                r.trajectory.intervals(), r.trajectory.dt, r.trajectory.duration(), insat::EffortCost(r.trajectory, task->limits()),
                r.validation.max_torque_ratio, r.validation.goal_error);
    std::printf("perturbed closed-loop replays: %s; planned in %.1f s with %d threads\n",
                r.robustness.robust ? "robust" : "fragile", r.stats.wall_seconds, r.stats.threads);
    return r.robustness.robust ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "plan_ledge_last_phase: %s\n", e.what());
    return 2;
  }
}
