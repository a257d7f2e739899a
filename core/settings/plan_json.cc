#include "core/settings/plan_json.h"

#include <mujoco/mujoco.h>

#include "core/plan/trajectory_json.h"

namespace insat {

namespace {
nlohmann::json Array(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}
}  // namespace

std::vector<std::string> SurfaceNames(const Scenario& scenario, std::uint64_t mask) {
  std::vector<std::string> names;
  const auto& geoms = scenario.contact_surface_geoms();
  for (size_t s = 0; s < geoms.size() && s < 64; ++s) {
    if (mask & (std::uint64_t{1} << s)) {
      const char* name = mj_id2name(&scenario.model(), mjOBJ_GEOM, geoms[s]);
      names.emplace_back(name ? name : "geom" + std::to_string(geoms[s]));
    }
  }
  return names;
}

nlohmann::json RobustnessJson(const RobustnessReport& report) {
  nlohmann::json replays = nlohmann::json::array();
  for (const PerturbedReplay& r : report.replays) {
    replays.push_back({{"name", r.name},
                       {"feasible", r.feasible},
                       {"message", r.message},
                       {"goal_error", r.goal_error},
                       {"goal_velocity_error", r.goal_velocity_error},
                       {"max_torque_ratio", r.max_torque_ratio},
                       {"saturated_intervals", r.saturated_intervals},
                       {"max_torque_step_ratio", r.max_torque_step_ratio}});
  }
  return {{"robust", report.robust}, {"message", report.message}, {"seconds", report.seconds}, {"replays", std::move(replays)}};
}

nlohmann::json PlanToJson(const PlanResult& result, const Scenario& scenario, const PlannerConfiguration& configuration) {
  const PlanStats& s = result.stats;
  const Trajectory& traj = result.trajectory;
  nlohmann::json j;
  j["format"] = "insat-plan/1";
  j["status"] = std::string(ToString(result.status));
  j["message"] = result.message;
  j["scenario"] = scenario.name();
  j["scenario_file"] = scenario.source();
  j["threads"] = s.threads;
  j["planning_time_s"] = s.wall_seconds;
  j["payload_mass"] = scenario.payload_mass();
  j["options"] = SettingsJson(configuration);
  j["stats"] = {{"expansions", s.expansions},
                {"generated", s.generated},
                {"pruned", s.pruned},
                {"projected", s.projected},
                {"contact_nodes", s.contact_nodes},
                {"optimizations", s.optimizations},
                {"optimizations_succeeded", s.optimizations_succeeded},
                {"speculative_optimizations", s.speculative_optimizations},
                {"optimizations_reused", s.optimizations_reused},
                {"segment_optimizations", s.segment_optimizations},
                {"whole_optimizations", s.whole_optimizations},
                {"edges_without_trajectory", s.edges_without_trajectory},
                {"reopened", s.reopened},
                {"open_size", s.open_size},
                {"best_heuristic", s.best_heuristic},
                {"static_path_expansions", s.static_path_expansions},
                {"static_path_nodes", s.static_path_nodes},
                {"static_path_seconds", s.static_path_seconds},
                {"static_path_restarts", s.static_path_restarts},
                {"static_path_round", s.static_path_round},
                {"path_successors", s.path_successors},
                {"path_successors_reached", s.path_successors_reached},
                {"refinement_phases", s.refinement_phases},
                {"refinement_braced", s.refinement_braced},
                {"refinement_effort_before", s.refinement_effort_before},
                {"refinement_effort_after", s.refinement_effort_after},
                {"refinement_seconds", s.refinement_seconds},
                {"refinement_candidates_refused", s.refinement_candidates_refused},
                {"plan_optimization_iterations", s.plan_optimization_iterations},
                {"plan_optimization_accepted", s.plan_optimization_accepted},
                {"plan_optimization_refused", s.plan_optimization_refused},
                {"plan_optimization_effort_before", s.plan_optimization_effort_before},
                {"plan_optimization_effort_after", s.plan_optimization_effort_after},
                {"plan_optimization_seconds", s.plan_optimization_seconds},
                {"fragile_plans", s.fragile_plans},
                {"fragile_passed", s.fragile_passed},
                {"robustness_seconds", s.robustness_seconds},
                {"optimization_seconds", s.optimization_seconds},
                {"whole_optimization_seconds", s.whole_optimization_seconds},
                {"seed_seconds", s.seed_seconds},
                {"rollout_seconds", s.rollout_seconds},
                {"linearize_seconds", s.linearize_seconds},
                {"qp_seconds", s.qp_seconds},
                {"lattice_seconds", s.lattice_seconds},
                {"search_seconds", s.search_seconds},
                {"wall_seconds", s.wall_seconds}};
  j["joint_names"] = scenario.joint_names();
  j["torque_limit"] = Array(scenario.limits().torque);
  j["contact_surfaces"] = SurfaceNames(scenario, ~std::uint64_t{0});
  WriteTrajectoryJson(traj, j);  // dt, t, q, qd, u, feedback
  nlohmann::json contact = nlohmann::json::array();
  for (const auto mask : traj.contact) contact.push_back(SurfaceNames(scenario, mask));
  j["contact"] = contact;
  // The figures of the trajectory written (a solved plan's, or the fragile one insat-plan --out-fragile
  // writes with its validation); zero where there is none.
  const bool with_plan = !traj.u.empty();
  j["max_torque_ratio"] = with_plan ? result.validation.max_torque_ratio : 0.0;
  j["goal_error"] = with_plan ? result.validation.goal_error : 0.0;
  j["contact_fraction"] = with_plan ? traj.contact_fraction() : 0.0;  // touching: within touch_distance
  // Eq. 8's limits (ValidationOptions): really in contact (dist ≤ 0), the acceleration as checked and
  // per interval outside the onset windows and inside them, the largest torque step between intervals.
  const ValidationReport& v = result.validation;
  j["in_contact_fraction"] = with_plan ? v.in_contact_fraction : 0.0;
  j["max_velocity_ratio"] = with_plan ? v.max_velocity_ratio : 0.0;
  j["max_acceleration_ratio"] = with_plan ? v.max_acceleration_ratio : 0.0;  // as checked (acceleration_window)
  j["max_interval_acceleration_ratio"] = with_plan ? v.max_interval_acceleration_ratio : 0.0;  // per interval
  j["max_onset_acceleration_ratio"] = with_plan ? v.max_onset_acceleration_ratio : 0.0;
  j["onset_intervals"] = with_plan ? v.onset_intervals : 0;
  j["max_torque_step_ratio"] = with_plan ? v.max_torque_step_ratio : 0.0;
  j["effort"] = with_plan ? EffortCost(traj, scenario.limits()) : 0.0;
  // The headroom the feed-forward kept: 1 − max |u|/u_lim of the nominal replay (its torques are the
  // feed-forward), against InsatOptions::torque_headroom.
  j["torque_headroom_kept"] = with_plan ? 1.0 - result.validation.max_torque_ratio : 0.0;
  j["feedback_source"] = result.feedback_source;
  if (result.robustness.checked) j["robustness"] = RobustnessJson(result.robustness);
  return j;
}

}  // namespace insat
