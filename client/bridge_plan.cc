#include "client/bridge_plan.h"

#include <optional>
#include <stdexcept>
#include <vector>

#include <Eigen/Core>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/plan/robustness.h"

namespace insat::robot {
namespace fs = std::filesystem;
using insat::plan_t;

namespace {
// "" when the plan's joints (number and names) are those of s's robot, else why not.
std::string CheckJoints(const plan_t& msg, const Scenario& s) {
  if (msg.num_joints != s.dof()) {
    return fmt::format("the plan has {} joints, the robot ({}) {}", msg.num_joints, s.name(), s.dof());
  }
  if (!msg.joint_names.empty() && msg.joint_names != s.joint_names()) {
    return fmt::format("joint names [{}] differ from the robot's ({}) [{}]", fmt::join(msg.joint_names, " "), s.name(),
                       fmt::join(s.joint_names(), " "));
  }
  return "";
}

// The model to execute on with the plan's payload mass; throws (the reason to refuse) if there is none.
std::shared_ptr<const Scenario> LoadModel(const plan_t& msg, const BridgeModelOptions& options, std::string& label) {
  std::optional<Scenario> scenario;
  if (options.override_scenario) {
    // --scenario: the plan's own scenario is not loaded; its robot must be this one.
    if (const std::string wrong = CheckJoints(msg, *options.override_scenario); !wrong.empty()) {
      throw std::runtime_error(fmt::format("{} (--scenario {} instead of the plan's own '{}')", wrong, options.override_name,
                                           msg.scenario));
    }
    scenario = *options.override_scenario;
    label = fmt::format("--scenario {} (model '{}'; the plan's own: '{}')", options.override_name, options.override_scenario->name(),
                        msg.scenario);
  } else if (!msg.scenario_path.empty()) {
    const fs::path path = ResolveScenarioFile(msg.scenario_path, options.source_dir);
    scenario = Scenario::Load(path);
    label = path.string();
  } else if (!msg.scenario_xml.empty()) {
    scenario = Scenario::LoadFromString(msg.scenario_xml, msg.scenario.empty() ? "inline" : msg.scenario, options.scenario_dir);
    label = fmt::format("inline scenario '{}'", msg.scenario);
  } else {
    throw std::runtime_error("the plan names no scenario (scenario_path and scenario_xml are empty)");
  }
  if (scenario->payload_body()) {
    if (!(msg.payload_mass >= 0.0)) throw std::runtime_error(fmt::format("payload mass {} kg is invalid", msg.payload_mass));
    if (msg.payload_mass != scenario->payload_mass()) scenario = scenario->WithPayloadMass(msg.payload_mass);
  } else if (msg.payload_mass > 0.0) {
    throw std::runtime_error(fmt::format("the plan carries a {} kg payload but scenario '{}' has no payload body",
                                         msg.payload_mass, scenario->name()));
  }
  // The sim as a real arm differs from the model (--payload-scale, --friction-scale).
  if (options.payload_scale != 1.0) scenario = scenario->WithBodyMassScale(PerturbedLoadBody(*scenario), options.payload_scale);
  if (options.friction_scale != 1.0) scenario = scenario->WithFrictionScale(options.friction_scale);
  return std::make_shared<const Scenario>(std::move(*scenario));
}

// "" when the job is ready, else why the plan is refused.
std::string Prepare(const plan_t& msg, const BridgeModelOptions& options, BridgeJob& job) {
  job.scenario = LoadModel(msg, options, job.scenario_label);
  job.payload_mass = msg.payload_mass;
  job.plan_scenario = msg.scenario;
  const Scenario& s = *job.scenario;
  if (const std::string wrong = CheckJoints(msg, s); !wrong.empty()) return wrong;
  ExecutablePlan& p = job.plan;
  p.task_id = msg.task_id;
  p.dt = msg.dt;
  auto vec = [](const std::vector<double>& v) { return Eigen::Map<const Eigen::VectorXd>(v.data(), v.size()).eval(); };
  for (const auto& row : msg.q) p.q.push_back(vec(row));
  for (const auto& row : msg.qd) p.qd.push_back(vec(row));
  for (const auto& row : msg.u) p.u.push_back(vec(row));
  for (const auto& gain : msg.K) {
    Eigen::MatrixXd K(static_cast<Eigen::Index>(gain.size()), gain.empty() ? 0 : static_cast<Eigen::Index>(gain.front().size()));
    for (size_t r = 0; r < gain.size(); ++r) {
      if (static_cast<Eigen::Index>(gain[r].size()) != K.cols()) return fmt::format("feedback law: K rows of unequal length");
      K.row(static_cast<Eigen::Index>(r)) = vec(gain[r]).transpose();
    }
    p.K.push_back(std::move(K));
  }
  return CheckPlanLimits(p, s);
}

}  // namespace

fs::path ResolveScenarioFile(const std::string& file, const fs::path& source_dir) {
  fs::path path = file;
  if (path.is_relative() && !fs::exists(path) && !source_dir.empty() && fs::exists(source_dir / path)) {
    path = source_dir / path;
  }
  return path;
}

std::string PrepareBridgeJob(const plan_t& msg, const BridgeModelOptions& options, BridgeJob& job) {
  try {
    return Prepare(msg, options, job);
  } catch (const std::exception& e) {
    return e.what();
  }
}

}  // namespace insat::robot
