#pragma once
// What the planning service does with its messages, free of any LCM connection:
//  - PrepareTask: a task_t → a ready planning request (scenario loaded, overrides applied, options
//    checked), or a TaskRejected naming what is wrong and the plan status that says so;
//  - PlanMessage / ErrorPlanMessage: a PlanResult (or a refusal) → the final plan_t;
//  - PlanMessageToJson: a plan_t → the plan.json document of docs/plan-format.md (what
//    insat-client writes; the same format as insat-plan's);
//  - PlanJsonToMessage: the reverse, a stored plan.json → a plan_t (insat-client execute sends it
//    to the robot bridge).
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "core/search/insat_planner.h"
#include "core/settings/planner_settings.h"
#include "insat/plan_t.hpp"
#include "insat/task_t.hpp"

namespace insat::service {

/// plan_t status code of a planner status.
std::int8_t StatusCode(PlanStatus status);
/// The plan.json status word of a plan_t status code ("solved", ..., "invalid_request").
std::string StatusName(std::int8_t code);
/// The plan_t status code of a plan.json status word (StatusName's inverse); nullopt if unknown.
std::optional<std::int8_t> StatusFromName(const std::string& name);

/// A task that cannot be planned: `status` is the plan_t status code that says why.
class TaskRejected : public std::runtime_error {
 public:
  TaskRejected(std::int8_t status, const std::string& message) : std::runtime_error(message), status_(status) {}
  std::int8_t status() const { return status_; }

 private:
  std::int8_t status_;
};

/// The server's defaults for options a task leaves at 0.
struct ServiceDefaults {
  std::filesystem::path scenario_dir;  ///< relative scenario paths and inline <include>s resolve here
  int max_threads = 1;                 ///< the server's --threads
  PlannerConfiguration configuration;  ///< the planner, its settings and the time limit (a task's apply over them)
};

/// A task ready for the planner.
struct PreparedTask {
  std::string task_id;
  std::shared_ptr<const Scenario> scenario;
  std::string scenario_path;  ///< resolved ("" for inline)
  std::string scenario_xml;   ///< the inline MJCF, if any
  double payload_mass = 0.0;
  PlannerConfiguration configuration;  ///< the server's defaults with the task's settings applied
  int threads = 1;
};

/// Loaded scenarios by resolved path (reloaded when the file changes). Thread-safe.
class ScenarioCache {
 public:
  std::shared_ptr<const Scenario> Load(const std::filesystem::path& file);

 private:
  struct Entry {
    std::filesystem::file_time_type mtime;
    std::shared_ptr<const Scenario> scenario;
  };
  std::mutex mutex_;
  std::map<std::string, Entry> entries_;
};

/// Checks and prepares a task; throws TaskRejected (INVALID_REQUEST, INVALID_START or
/// INVALID_GOAL) with a message naming the field and the problem.
PreparedTask PrepareTask(const insat::task_t& task, const ServiceDefaults& defaults, ScenarioCache& cache);

/// The final plan of a planned task. `queue_seconds`: from acceptance to the start of planning.
insat::plan_t PlanMessage(const PlanResult& result, const PreparedTask& task, double queue_seconds);
/// A final plan without a trajectory (refused, cancelled while queued, bad input...).
insat::plan_t ErrorPlanMessage(const std::string& task_id, std::int8_t status, const std::string& message);

/// plan.json (docs/plan-format.md) of a received plan.
nlohmann::json PlanMessageToJson(const insat::plan_t& plan);

/// A plan.json document that does not read as one: what() names the key and the problem.
class PlanJsonError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// The plan_t of a plan.json document (docs/plan-format.md), the reverse of PlanMessageToJson:
/// PlanJsonToMessage(PlanMessageToJson(m)) equals m on every field but utime (set to now here).
/// Also reads insat-plan's plan.json (core/settings/plan_json.h, PlanToJson). Keys a writer may leave out
/// take these values: task_id, scenario_xml "", queue_time_s 0, options and stats 0, payload_mass
/// -1 (not said: the plan was made with its scenario file's own payload), contact_surfaces the
/// surfaces named in `contact` in order of first appearance. Checks the shape (format, a known
/// status, N joint names, N torque limits, T+1 states of N finite numbers, T torques, T contact
/// entries; a solved plan has T ≥ 1) and throws PlanJsonError naming the key otherwise.
insat::plan_t PlanJsonToMessage(const nlohmann::json& plan);

}  // namespace insat::service
