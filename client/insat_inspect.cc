// insat-inspect: load a scenario, check it, and roll out its dynamics with and without the virtual
// contact model. The foundation's demo: it shows what the planner will face (which limits bind,
// which surfaces are near) before any planning.

#include <chrono>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "client/parse_vector.h"
#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/mujoco_support.h"
#include "core/search/insat_planner.h"
#include "core/search/lattice.h"
#include "core/dynamics/scenario.h"
#include "core/dynamics/static_torque.h"

using namespace insat;

namespace {

std::string Vec(const Eigen::VectorXd& v, int precision = 3) {
  std::string s = "[";
  for (int i = 0; i < v.size(); ++i) s += fmt::format("{}{:.{}f}", i ? " " : "", v[i], precision);
  return s + "]";
}

void PrintStatic(const char* label, const Scenario& scenario, mjData& data, const State& x) {
  const StaticTorqueCheck c = CheckStaticTorque(scenario, data, x.q);
  fmt::print("  {:<6} q = {}\n         G(q) = {} N·m  ->  {} (worst joint {} '{}' at {:.0f}% of its limit)\n", label,
             Vec(x.q), Vec(c.gravity, 2), c.feasible ? "holdable in free space" : "NOT holdable in free space",
             c.worst_joint + 1, scenario.joint_names()[c.worst_joint], 100.0 * c.worst_ratio);
  const BracingTorqueCheck b = CheckBracingTorque(scenario, data, x.q);
  if (b.contacts > 0) {
    fmt::print("         bracing on {} surface contacts ({:.1f} N normal force): u = {} N·m  ->  {} (worst {:.0f}% of a limit)\n",
               b.contacts, b.normal_force, Vec(b.torque, 2), b.feasible ? "holdable" : "NOT holdable",
               100.0 * b.worst_ratio);
  }
}

struct RolloutSummary {
  RolloutResult result;
  double seconds = 0;
};

RolloutSummary RunHold(ContactDynamics& dynamics, const State& from, const Eigen::VectorXd& u_hold, int intervals,
                       const std::vector<VirtualContactParameters>& theta) {
  std::vector<Eigen::VectorXd> u(intervals, u_hold);
  std::vector<std::vector<VirtualContactParameters>> th;
  if (!theta.empty()) th.assign(intervals, theta);
  const auto t0 = std::chrono::steady_clock::now();
  RolloutSummary s{Rollout(dynamics, StackState(from), u, th), 0.0};
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

void PrintRollout(const char* label, const Scenario& scenario, const State& from, const RolloutSummary& s,
                  int substeps) {
  const auto& r = s.result;
  std::uint64_t touched = 0;
  double penetration = 0, max_virtual = 0, max_normal = 0;
  int collision_at = -1;
  for (size_t i = 0; i < r.reports.size(); ++i) {
    touched |= r.reports[i].surfaces_touched;
    penetration = std::max(penetration, r.reports[i].max_surface_penetration);
    max_virtual = std::max(max_virtual, r.reports[i].max_virtual_force);
    max_normal = std::max(max_normal, r.reports[i].max_contact_normal_force);
    if (collision_at < 0 && r.reports[i].collision) collision_at = static_cast<int>(i);
  }
  const int n = scenario.dof();
  const Eigen::VectorXd drift = r.x.back().head(n) - from.q;
  std::vector<std::string> names;
  for (size_t k = 0; k < scenario.contact_surface_geoms().size(); ++k) {
    if (touched & (std::uint64_t{1} << k)) names.push_back(ObjectName(scenario.model(), mjOBJ_GEOM, scenario.contact_surface_geoms()[k]));
  }
  const double steps = static_cast<double>(r.reports.size()) * substeps;
  fmt::print("  {}:\n    drift after {:.2f} s: {} rad (|max| {:.3f})\n", label,
             r.reports.size() * substeps * scenario.model().opt.timestep, Vec(drift), drift.cwiseAbs().maxCoeff());
  fmt::print("    surfaces touched: {}; deepest surface penetration {:.4f} m; largest contact force {:.1f} N; "
             "largest virtual force {:.1f} N\n",
             names.empty() ? std::string("none") : fmt::format("{}", fmt::join(names, ", ")), penetration, max_normal,
             max_virtual);
  if (collision_at >= 0) {
    const auto& rep = r.reports[collision_at];
    fmt::print("    COLLISION at interval {}: {} penetrated {}\n", collision_at,
               ObjectName(scenario.model(), mjOBJ_GEOM, rep.collision_robot_geom),
               ObjectName(scenario.model(), mjOBJ_GEOM, rep.collision_other_geom));
  }
  if (r.numerical_error_interval >= 0) {
    fmt::print("    NUMERICAL ERROR at interval {}: {}\n", r.numerical_error_interval,
               r.reports[r.numerical_error_interval].warning);
  }
  fmt::print("    {:.0f} MuJoCo steps in {:.3f} s ({:.0f} steps/s)\n", steps, s.seconds, steps / s.seconds);
}

// "q1 q2 … qN" → q with N = the scenario's joints; throws std::invalid_argument naming the problem.
Eigen::VectorXd ParseConfiguration(const std::string& text, const Scenario& scenario) {
  const std::vector<double> values = ParseVector(text, "--configuration");
  if (static_cast<int>(values.size()) != scenario.dof()) {
    throw std::invalid_argument(fmt::format("--configuration: {} values for {} joints in '{}'", values.size(), scenario.dof(), text));
  }
  return Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

// The planner's static check of one configuration (Lattice::Evaluate: joint limits, collision,
// the contact projection, static torque in free space or braced), and what it touches.
void PrintConfiguration(const Scenario& scenario, const Lattice& lattice, mjData& data, const Eigen::VectorXd& q) {
  const LatticeConfiguration c = lattice.Evaluate(q, data);
  fmt::print("  q = {}\n    {}{}", Vec(q), c.valid() ? "valid lattice node" : fmt::format("not a node: {}: {}", ToString(c.verdict), c.reason),
             c.valid() ? fmt::format(", {}; static torque {:.3f} of the nearest limit ({})", c.in_contact ? "in contact" : "in free space",
                                     c.torque_ratio, c.in_contact ? "braced, or free space where that holds" : "gravity with the payload")
                       : std::string());
  fmt::print("\n");
  if (c.projected) fmt::print("    projected onto the surface band: q = {} (moved {:.3f} rad, max-norm)\n", Vec(c.q), (c.q - q).cwiseAbs().maxCoeff());
  const mjModel& m = scenario.model();
  std::copy_n(c.q.data(), m.nq, data.qpos);
  mj_fwdPosition(&m, &data);
  for (int i = 0; i < data.ncon; ++i) {
    const mjContact& con = data.contact[i];
    if (con.dist > 0.01 || scenario.is_robot_geom(con.geom1) == scenario.is_robot_geom(con.geom2)) continue;
    fmt::print("    {} – {}: {:.4f} m\n", ObjectName(m, mjOBJ_GEOM, con.geom1), ObjectName(m, mjOBJ_GEOM, con.geom2), con.dist);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Load an INSAT scenario file, check its limits, and roll out its contact dynamics.\n"
               "The start and the goal are each held with gravity compensation clamped to the torque limits and\n"
               "with the motors off (plain MuJoCo), and the goal once more with the virtual contact model on."};
  std::string file;
  double duration = 1.0, payload = -1.0, k = 20.0;
  int substeps = 10;
  app.add_option("scenario", file, "scenario MJCF file, or a name found in --scenario-dir (planar_ledge: DIR/planar_ledge.xml)")->required();
  std::string scenario_dir = DefaultScenarioDirectory().string();
  app.add_option("--scenario-dir", scenario_dir, "where a scenario name that is not a file is looked up")->capture_default_str();
  app.add_option("--duration", duration, "rollout duration [s]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--payload", payload, "override the payload mass [kg]")->check(CLI::NonNegativeNumber);
  app.add_option("--substeps", substeps, "MuJoCo steps per control interval")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--virtual-k", k, "virtual stiffness k [N] of every candidate pair for the second rollout")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  std::vector<std::string> configurations;
  double max_projection = 0.0;
  app.add_option("--configuration", configurations,
                 "instead of the rollouts: the planner's static check (Lattice::Evaluate) of this configuration, "
                 "N space-separated joint values [rad]; repeatable")
      ->take_all();
  app.add_option("--max-projection", max_projection, "with --configuration: LatticeOptions::max_projection_distance [rad] (0: no bound)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  double headroom = InsatOptions{}.torque_headroom;
  app.add_option("--torque-headroom", headroom,
                 "with --configuration: a node holds within this fraction of every torque limit (the planner's headroom)")
      ->check(CLI::Range(0.05, 1.0))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    const ScenarioLookup lookup = FindScenarioFile(file, {scenario_dir});
    if (!lookup.file) throw std::invalid_argument(fmt::format("scenario '{}' not found (tried {})", file, lookup.Tried()));
    Scenario loaded = Scenario::Load(*lookup.file);
    const std::size_t compile_bytes = LastModelCompileBytes();
    if (payload >= 0.0) loaded = loaded.WithPayloadMass(payload);
    auto scenario = std::make_shared<const Scenario>(std::move(loaded));
    const mjModel& m = scenario->model();
    fmt::print("scenario {} ({})\n", scenario->name(), scenario->source());
    fmt::print("  {} joints, timestep {} s, payload {:.2f} kg, {} contact surfaces, {} candidate pairs\n",
               scenario->dof(), m.opt.timestep, scenario->payload_mass(), scenario->contact_surface_geoms().size(),
               scenario->contact_pairs().size());
    fmt::print("  MJCF compile: {:.1f} MB allocated through MuJoCo (a scenario may take {} MiB); model {:.1f} MB, "
               "each mjData's stack {:.1f} MB\n",
               compile_bytes / 1e6, kModelCompileBudget >> 20, m.nbuffer / 1e6, m.nstack * sizeof(mjtNum) / 1e6);
    const JointLimits& lim = scenario->limits();
    for (int j = 0; j < scenario->dof(); ++j) {
      fmt::print("  joint {} {:<24} range [{:+.3f}, {:+.3f}] rad  |qd| <= {:.3f} rad/s  |qdd| <= {:.1f} rad/s^2  |u| <= {:.1f} N·m\n",
                 j + 1, scenario->joint_names()[j], lim.q_min[j], lim.q_max[j], lim.velocity[j], lim.acceleration[j],
                 lim.torque[j]);
    }
    std::vector<std::string> surfaces;
    for (int g : scenario->contact_surface_geoms()) surfaces.push_back(ObjectName(m, mjOBJ_GEOM, g));
    fmt::print("  contact surfaces: {}\n", surfaces.empty() ? std::string("(none: free space)") : fmt::format("{}", fmt::join(surfaces, " ")));

    MjDataPtr scratch = MakeData(m);
    if (!configurations.empty()) {
      LatticeOptions lattice_options;
      lattice_options.max_projection_distance = max_projection;
      lattice_options.torque_fraction = headroom;
      const Lattice lattice(scenario, lattice_options);
      fmt::print("static check of {} configuration(s) (the lattice's: limits, collision, contact projection, static torque):\n",
                 configurations.size());
      for (const std::string& text : configurations) PrintConfiguration(*scenario, lattice, *scratch, ParseConfiguration(text, *scenario));
      return 0;
    }
    fmt::print("static torque (gravity compensation with the payload):\n");
    PrintStatic("start", *scenario, *scratch, scenario->start());
    PrintStatic("goal", *scenario, *scratch, scenario->goal());

    ContactDynamicsOptions options;
    options.substeps = substeps;
    ContactDynamics dynamics(scenario, options);
    // Each keyframe held two ways: gravity compensation clamped to the torque limits (what free space
    // asks for), and motors off (what resting on the surfaces leaves). A goal that needs bracing drifts
    // under the first and stays under the second when a surface carries it.
    const int intervals = std::max(1, static_cast<int>(duration / dynamics.control_interval() + 0.5));
    for (const auto& [label, state] : {std::pair<const char*, const State*>{"start", &scenario->start()},
                                       std::pair<const char*, const State*>{"goal", &scenario->goal()}}) {
      const Eigen::VectorXd g = GravityTorque(m, *scratch, state->q);
      const Eigen::VectorXd u_hold = g.cwiseMax(-lim.torque).cwiseMin(lim.torque);
      fmt::print("rollouts from the {} ({} control intervals of {} s):\n", label, intervals, dynamics.control_interval());
      PrintRollout(fmt::format("u = clamp(G(q)) = {} N·m", Vec(u_hold, 2)).c_str(), *scenario, *state,
                   RunHold(dynamics, *state, u_hold, intervals, {}), substeps);
      PrintRollout("u = 0 (motors off)", *scenario, *state,
                   RunHold(dynamics, *state, Eigen::VectorXd::Zero(scenario->dof()), intervals, {}), substeps);
    }
    if (dynamics.num_pairs() > 0) {
      const std::vector<VirtualContactParameters> theta(dynamics.num_pairs(), VirtualContactParameters{k, 0.1 * k, 0.5});
      const Eigen::VectorXd u_hold = GravityTorque(m, *scratch, scenario->goal().q).cwiseMax(-lim.torque).cwiseMin(lim.torque);
      fmt::print("the goal again, u = clamp(G(q)), with the virtual contact model on:\n");
      PrintRollout(fmt::format("k = {} N, b = {} N·s/m, mu = 0.5 at every candidate pair", k, 0.1 * k).c_str(), *scenario,
                   scenario->goal(), RunHold(dynamics, scenario->goal(), u_hold, intervals, theta), substeps);
    }
    return 0;
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-inspect: {}\n", e.what());
    return 1;
  }
}
