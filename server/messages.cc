#include "server/messages.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <system_error>

#include <fmt/format.h>

#include "core/settings/plan_json.h"
#include "core/settings/planner_settings.h"
#include "core/plan/trajectory_json.h"
#include "server/channels.h"

namespace insat::service {
namespace {

bool AllFinite(const std::vector<double>& v) {
  for (double x : v) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

Eigen::VectorXd ToVector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// A relative path is tried as given (the server's working directory), then in the scenario
// directory, then there with ".xml" appended (FindScenarioFile).
std::filesystem::path ResolveScenario(const std::string& path, const std::filesystem::path& scenario_dir) {
  const ScenarioLookup lookup = FindScenarioFile(path, {scenario_dir});
  if (lookup.file) return *lookup.file;
  throw TaskRejected(insat::plan_t::INVALID_REQUEST, fmt::format("scenario '{}' not found (tried {})", path, lookup.Tried()));
}

nlohmann::json Row(const std::vector<double>& v) { return nlohmann::json(v); }

}  // namespace

std::int8_t StatusCode(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSolved: return insat::plan_t::SOLVED;
    case PlanStatus::kTimeout: return insat::plan_t::TIMEOUT;
    case PlanStatus::kCancelled: return insat::plan_t::CANCELLED;
    case PlanStatus::kInvalidStart: return insat::plan_t::INVALID_START;
    case PlanStatus::kInvalidGoal: return insat::plan_t::INVALID_GOAL;
    case PlanStatus::kNoPath: return insat::plan_t::NO_PATH;
    case PlanStatus::kInternalError: return insat::plan_t::INTERNAL_ERROR;
  }
  return insat::plan_t::INTERNAL_ERROR;
}

std::string StatusName(std::int8_t code) {
  if (code == insat::plan_t::INVALID_REQUEST) return "invalid_request";  // the service's own status
  for (PlanStatus status : {PlanStatus::kSolved, PlanStatus::kTimeout, PlanStatus::kCancelled, PlanStatus::kInvalidStart,
                            PlanStatus::kInvalidGoal, PlanStatus::kNoPath, PlanStatus::kInternalError}) {
    if (StatusCode(status) == code) return std::string(ToString(status));
  }
  return fmt::format("unknown_status_{}", code);
}

std::optional<std::int8_t> StatusFromName(const std::string& name) {
  for (std::int8_t code = insat::plan_t::SOLVED; code <= insat::plan_t::INVALID_REQUEST; ++code) {
    if (StatusName(code) == name) return code;
  }
  return std::nullopt;
}

std::shared_ptr<const Scenario> ScenarioCache::Load(const std::filesystem::path& file) {
  std::error_code ec;
  const auto mtime = std::filesystem::last_write_time(file, ec);
  std::lock_guard lock(mutex_);
  auto it = entries_.find(file.string());
  if (it != entries_.end() && !ec && it->second.mtime == mtime) return it->second.scenario;
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(file));
  if (entries_.size() >= 32) entries_.clear();  // a handful of scenarios in practice
  entries_[file.string()] = {mtime, scenario};
  return scenario;
}

PreparedTask PrepareTask(const insat::task_t& task, const ServiceDefaults& defaults, ScenarioCache& cache) {
  using insat::plan_t;
  PreparedTask p;
  p.task_id = task.task_id;
  if (task.task_id.empty()) throw TaskRejected(plan_t::INVALID_REQUEST, "task_id is empty");
  if (task.task_id.size() > 200) throw TaskRejected(plan_t::INVALID_REQUEST, "task_id is longer than 200 characters");
  for (unsigned char c : task.task_id) {
    if (c < 0x20 || c == 0x7f) throw TaskRejected(plan_t::INVALID_REQUEST, "task_id contains control characters");
  }

  // The scenario: a file, or inline MJCF.
  try {
    if (!task.scenario_xml.empty()) {
      p.scenario = std::make_shared<const Scenario>(
          Scenario::LoadFromString(task.scenario_xml, "inline scenario of task " + task.task_id, defaults.scenario_dir));
      p.scenario_xml = task.scenario_xml;
    } else if (!task.scenario_path.empty()) {
      const auto file = ResolveScenario(task.scenario_path, defaults.scenario_dir);
      p.scenario = cache.Load(file);
      p.scenario_path = file.string();
    } else {
      throw TaskRejected(plan_t::INVALID_REQUEST, "the task names no scenario (scenario_path and scenario_xml are empty)");
    }
  } catch (const ScenarioError& e) {
    throw TaskRejected(plan_t::INVALID_REQUEST, fmt::format("scenario: {}", e.what()));
  }
  Scenario scenario = *p.scenario;
  const int n = scenario.dof();

  // Overrides.
  if (task.payload_mass >= 0.0 || !std::isfinite(task.payload_mass)) {
    if (!std::isfinite(task.payload_mass)) {
      throw TaskRejected(plan_t::INVALID_REQUEST, fmt::format("payload_mass is not finite ({})", task.payload_mass));
    }
    try {
      scenario = scenario.WithPayloadMass(task.payload_mass);
    } catch (const ScenarioError& e) {
      throw TaskRejected(plan_t::INVALID_REQUEST, fmt::format("payload_mass {}: {}", task.payload_mass, e.what()));
    }
  }
  if (task.has_start || task.has_goal) {
    if (task.num_joints != n) {
      throw TaskRejected(plan_t::INVALID_REQUEST,
                         fmt::format("start/goal overrides have num_joints = {}, the scenario '{}' has {} joints",
                                     task.num_joints, scenario.name(), n));
    }
  }
  // A start or goal override: finite, inside the limits (the status names which of the two is wrong).
  auto override_state = [&](const std::vector<double>& q, const std::vector<double>& qd, const char* what,
                            std::int8_t status) {
    if (!AllFinite(q) || !AllFinite(qd)) {
      throw TaskRejected(status, fmt::format("{0}_q/{0}_qd contain NaN or infinite values", what));
    }
    State x{ToVector(q), ToVector(qd)};
    try {
      scenario.ValidateState(x, what);
    } catch (const ScenarioError& e) {
      throw TaskRejected(status, e.what());
    }
    return x;
  };
  std::optional<State> start, goal;
  if (task.has_start) start = override_state(task.start_q, task.start_qd, "start", plan_t::INVALID_START);
  if (task.has_goal) goal = override_state(task.goal_q, task.goal_qd, "goal", plan_t::INVALID_GOAL);
  if (start || goal) {
    try {
      scenario = scenario.WithStartGoal(start, goal);
    } catch (const ScenarioError& e) {
      throw TaskRejected(plan_t::INVALID_REQUEST, e.what());
    }
  }
  p.payload_mass = scenario.payload_mass();
  p.scenario = std::make_shared<const Scenario>(std::move(scenario));

  // Planner settings: the server's defaults, then the task's (one check: ApplySettings).
  if (task.threads < 0) throw TaskRejected(plan_t::INVALID_REQUEST, fmt::format("threads must be >= 0 (got {})", task.threads));
  p.threads = task.threads == 0 ? defaults.max_threads : std::min(task.threads, defaults.max_threads);
  PlannerConfiguration configuration = defaults.configuration;
  if (!task.settings.empty()) {
    nlohmann::json settings;
    try {
      settings = nlohmann::json::parse(task.settings);
    } catch (const nlohmann::json::exception& e) {
      throw TaskRejected(plan_t::INVALID_REQUEST, fmt::format("settings: not JSON ({})", e.what()));
    }
    try {
      ApplySettings(settings, configuration);
    } catch (const std::invalid_argument& e) {
      throw TaskRejected(plan_t::INVALID_REQUEST, e.what());
    }
  }
  p.configuration = std::move(configuration);
  return p;
}

insat::plan_t ErrorPlanMessage(const std::string& task_id, std::int8_t status, const std::string& message) {
  insat::plan_t m{};
  m.utime = NowMicros();
  m.task_id = task_id;
  m.status = status;
  m.message = message;
  m.payload_mass = 0.0;
  m.threads = 0;
  m.num_joints = m.num_states = m.num_intervals = m.num_surfaces = 0;
  m.num_gains = m.state_size = 0;
  m.torque_headroom = 0.0;
  return m;
}

insat::plan_t PlanMessage(const PlanResult& result, const PreparedTask& task, double queue_seconds) {
  const Scenario& scenario = *task.scenario;
  insat::plan_t m = ErrorPlanMessage(task.task_id, StatusCode(result.status), result.message);
  m.scenario = scenario.name();
  m.scenario_path = task.scenario_path;
  m.scenario_xml = task.scenario_xml;
  m.payload_mass = task.payload_mass;
  m.settings = SettingsJson(task.configuration).dump();
  const PlanStats& s = result.stats;
  m.threads = s.threads;
  m.planning_time = s.wall_seconds;
  m.queue_time = queue_seconds;
  m.expansions = s.expansions;
  m.generated = s.generated;
  m.pruned = s.pruned;
  m.optimizations = s.optimizations;
  m.optimizations_succeeded = s.optimizations_succeeded;
  m.optimization_time = s.optimization_seconds;
  m.search_time = s.search_seconds;
  m.best_heuristic = s.best_heuristic;

  const int n = scenario.dof();
  m.num_joints = n;
  m.joint_names = scenario.joint_names();
  m.torque_limit.assign(scenario.limits().torque.data(), scenario.limits().torque.data() + n);
  const auto& surfaces = scenario.contact_surface_geoms();
  for (size_t k = 0; k < surfaces.size() && k < 64; ++k) {
    const auto names = SurfaceNames(scenario, std::uint64_t{1} << k);
    m.surface_names.push_back(names.empty() ? std::string() : names.front());
  }
  m.num_surfaces = static_cast<int>(m.surface_names.size());
  m.torque_headroom = task.configuration.options.torque_headroom;
  if (result.robustness.checked) m.robustness = RobustnessJson(result.robustness).dump();
  if (!result.solved()) return m;

  const Trajectory& traj = result.trajectory;
  m.max_torque_ratio = result.validation.max_torque_ratio;
  m.goal_error = result.validation.goal_error;
  m.contact_fraction = traj.contact_fraction();
  m.effort = EffortCost(traj, scenario.limits());
  m.dt = traj.dt;
  m.num_states = static_cast<int>(traj.x.size());
  m.num_intervals = traj.intervals();
  for (int i = 0; i < m.num_states; ++i) {
    m.t.push_back(i * traj.dt);
    m.q.emplace_back(traj.x[i].data(), traj.x[i].data() + n);
    m.qd.emplace_back(traj.x[i].data() + n, traj.x[i].data() + 2 * n);
  }
  for (int i = 0; i < m.num_intervals; ++i) {
    m.u.emplace_back(traj.u[i].data(), traj.u[i].data() + n);
    m.contact.push_back(static_cast<std::int64_t>(i < static_cast<int>(traj.contact.size()) ? traj.contact[i] : 0));
  }
  m.num_gains = static_cast<int>(traj.feedback.size());
  m.state_size = m.num_gains > 0 ? 2 * n : 0;
  for (const FeedbackGain& K : traj.feedback) {
    std::vector<std::vector<double>> rows;
    for (int r = 0; r < n; ++r) {
      const Eigen::VectorXd row = K->row(r).transpose();
      rows.emplace_back(row.data(), row.data() + row.size());
    }
    m.K.push_back(std::move(rows));
  }
  return m;
}

nlohmann::json PlanMessageToJson(const insat::plan_t& m) {
  nlohmann::json j;
  j["format"] = "insat-plan/1";
  j["status"] = StatusName(m.status);
  j["message"] = m.message;
  j["task_id"] = m.task_id;
  j["scenario"] = m.scenario;
  j["scenario_file"] = m.scenario_path;
  j["threads"] = m.threads;
  j["planning_time_s"] = m.planning_time;
  j["queue_time_s"] = m.queue_time;
  j["payload_mass"] = m.payload_mass;
  if (!m.scenario_xml.empty()) j["scenario_xml"] = m.scenario_xml;
  j["options"] = nlohmann::json::object();
  if (!m.settings.empty()) {
    try {
      j["options"] = nlohmann::json::parse(m.settings);
    } catch (const nlohmann::json::exception&) {
      j["options"] = nlohmann::json::object();  // a foreign writer's; the plan itself is still written
    }
  }
  j["stats"] = {{"expansions", m.expansions},
                {"generated", m.generated},
                {"pruned", m.pruned},
                {"optimizations", m.optimizations},
                {"optimizations_succeeded", m.optimizations_succeeded},
                {"best_heuristic", m.best_heuristic},
                {"optimization_seconds", m.optimization_time},
                {"search_seconds", m.search_time},
                {"wall_seconds", m.planning_time}};
  j["joint_names"] = m.joint_names;
  j["torque_limit"] = m.torque_limit;
  j["contact_surfaces"] = m.surface_names;
  j["dt"] = m.dt;
  nlohmann::json q = nlohmann::json::array(), qd = nlohmann::json::array(), u = nlohmann::json::array(),
                 contact = nlohmann::json::array();
  for (const auto& row : m.q) q.push_back(Row(row));
  for (const auto& row : m.qd) qd.push_back(Row(row));
  for (const auto& row : m.u) u.push_back(Row(row));
  for (const auto mask : m.contact) {
    nlohmann::json names = nlohmann::json::array();
    for (int s = 0; s < m.num_surfaces && s < 64; ++s) {
      if (static_cast<std::uint64_t>(mask) & (std::uint64_t{1} << s)) names.push_back(m.surface_names[s]);
    }
    contact.push_back(names);
  }
  j["t"] = m.t;
  j["q"] = q;
  j["qd"] = qd;
  j["u"] = u;
  if (m.num_gains > 0) j["feedback"] = {{"type", kFeedbackType}, {"K", m.K}};
  j["contact"] = contact;
  j["max_torque_ratio"] = m.max_torque_ratio;
  j["goal_error"] = m.goal_error;
  j["contact_fraction"] = m.contact_fraction;
  j["effort"] = m.effort;
  if (m.status == insat::plan_t::SOLVED) j["torque_headroom_kept"] = 1.0 - m.max_torque_ratio;
  if (!m.robustness.empty()) {
    try {
      j["robustness"] = nlohmann::json::parse(m.robustness);
    } catch (const nlohmann::json::exception&) {
      j["robustness"] = m.robustness;  // kept as the text it came as
    }
  }
  return j;
}

namespace {

// Readers of plan.json keys: a missing optional key gives `fallback`, a key of the wrong type is a
// PlanJsonError naming it.
[[noreturn]] void Bad(const std::string& key, const std::string& problem) {
  throw PlanJsonError(fmt::format("plan.json key '{}': {}", key, problem));
}

const nlohmann::json* Find(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

double Number(const nlohmann::json& v, const std::string& key) {
  if (v.is_null()) Bad(key, "null (a NaN or infinite value when it was written)");
  if (!v.is_number()) Bad(key, fmt::format("not a number ({})", v.type_name()));
  return v.get<double>();
}

double OptNumber(const nlohmann::json& j, const char* key, double fallback, const std::string& where = "") {
  const nlohmann::json* v = Find(j, key);
  return v ? Number(*v, where + key) : fallback;
}

std::int32_t OptInt(const nlohmann::json& j, const char* key, std::int32_t fallback, const std::string& where = "") {
  const nlohmann::json* v = Find(j, key);
  if (!v) return fallback;
  if (!v->is_number_integer()) Bad(where + key, fmt::format("not an integer ({})", v->dump()));
  const auto x = v->get<std::int64_t>();
  if (x < std::numeric_limits<std::int32_t>::min() || x > std::numeric_limits<std::int32_t>::max()) {
    Bad(where + key, fmt::format("{} is out of range", x));
  }
  return static_cast<std::int32_t>(x);
}

std::string OptString(const nlohmann::json& j, const char* key, const std::string& fallback = "") {
  const nlohmann::json* v = Find(j, key);
  if (!v) return fallback;
  if (!v->is_string()) Bad(key, fmt::format("not a string ({})", v->type_name()));
  return v->get<std::string>();
}

const nlohmann::json& Required(const nlohmann::json& j, const char* key) {
  const nlohmann::json* v = Find(j, key);
  if (!v) Bad(key, "missing");
  return *v;
}

const nlohmann::json& ArrayOf(const nlohmann::json& j, const char* key, size_t size, const char* what) {
  const nlohmann::json& v = Required(j, key);
  if (!v.is_array()) Bad(key, fmt::format("not an array ({})", v.type_name()));
  if (v.size() != size) Bad(key, fmt::format("{} entries, expected {} ({})", v.size(), size, what));
  return v;
}

std::vector<double> Row(const nlohmann::json& v, size_t n, const std::string& key) {
  if (!v.is_array()) Bad(key, fmt::format("not an array ({})", v.type_name()));
  if (v.size() != n) Bad(key, fmt::format("{} entries, expected one per joint ({})", v.size(), n));
  std::vector<double> row;
  row.reserve(n);
  for (size_t k = 0; k < n; ++k) {
    const double x = Number(v[k], fmt::format("{}[{}]", key, k));
    if (!std::isfinite(x)) Bad(fmt::format("{}[{}]", key, k), "not finite");
    row.push_back(x);
  }
  return row;
}

std::vector<std::vector<double>> Rows(const nlohmann::json& j, const char* key, size_t count, size_t n, const char* what) {
  const nlohmann::json& a = ArrayOf(j, key, count, what);
  std::vector<std::vector<double>> rows;
  rows.reserve(count);
  for (size_t i = 0; i < count; ++i) rows.push_back(Row(a[i], n, fmt::format("{}[{}]", key, i)));
  return rows;
}

std::vector<std::string> Strings(const nlohmann::json& v, const std::string& key) {
  if (!v.is_array()) Bad(key, fmt::format("not an array ({})", v.type_name()));
  std::vector<std::string> names;
  for (size_t k = 0; k < v.size(); ++k) {
    if (!v[k].is_string()) Bad(fmt::format("{}[{}]", key, k), "not a string");
    names.push_back(v[k].get<std::string>());
  }
  return names;
}

}  // namespace

insat::plan_t PlanJsonToMessage(const nlohmann::json& j) {
  if (!j.is_object()) throw PlanJsonError(fmt::format("a plan.json document is a JSON object, not {}", j.type_name()));
  const std::string format = OptString(j, "format");
  if (format != "insat-plan/1") {
    Bad("format", format.empty() ? "missing (not a plan.json: docs/plan-format.md)" : fmt::format("'{}', expected 'insat-plan/1'", format));
  }
  insat::plan_t m{};
  m.utime = NowMicros();
  const std::string status = OptString(j, "status");
  const auto code = StatusFromName(status);
  if (!code) Bad("status", status.empty() ? std::string("missing") : fmt::format("'{}' is not a plan status", status));
  m.status = *code;
  m.message = OptString(j, "message");
  m.task_id = OptString(j, "task_id");
  m.scenario = OptString(j, "scenario");
  m.scenario_path = OptString(j, "scenario_file");
  m.scenario_xml = OptString(j, "scenario_xml");
  m.payload_mass = OptNumber(j, "payload_mass", -1.0);
  m.threads = OptInt(j, "threads", 0);
  m.queue_time = OptNumber(j, "queue_time_s", 0.0);

  static const nlohmann::json kEmpty = nlohmann::json::object();
  const nlohmann::json* options = Find(j, "options");
  if (options && !options->is_object()) Bad("options", "not an object");
  const nlohmann::json& o = options ? *options : kEmpty;
  m.settings = options && !o.empty() ? o.dump() : std::string();
  const nlohmann::json* stats = Find(j, "stats");
  if (stats && !stats->is_object()) Bad("stats", "not an object");
  const nlohmann::json& st = stats ? *stats : kEmpty;
  m.expansions = OptInt(st, "expansions", 0, "stats.");
  m.generated = OptInt(st, "generated", 0, "stats.");
  m.pruned = OptInt(st, "pruned", 0, "stats.");
  m.optimizations = OptInt(st, "optimizations", 0, "stats.");
  m.optimizations_succeeded = OptInt(st, "optimizations_succeeded", 0, "stats.");
  m.best_heuristic = OptNumber(st, "best_heuristic", 0.0, "stats.");
  m.optimization_time = OptNumber(st, "optimization_seconds", 0.0, "stats.");
  m.search_time = OptNumber(st, "search_seconds", 0.0, "stats.");
  m.planning_time = OptNumber(j, "planning_time_s", OptNumber(st, "wall_seconds", 0.0, "stats."));
  m.max_torque_ratio = OptNumber(j, "max_torque_ratio", 0.0);
  m.goal_error = OptNumber(j, "goal_error", 0.0);
  m.contact_fraction = OptNumber(j, "contact_fraction", 0.0);
  m.effort = OptNumber(j, "effort", 0.0);

  // The trajectory.
  m.joint_names = Strings(Required(j, "joint_names"), "joint_names");
  const size_t n = m.joint_names.size();
  m.num_joints = static_cast<std::int32_t>(n);
  m.torque_limit = Row(Required(j, "torque_limit"), n, "torque_limit");
  m.dt = Number(Required(j, "dt"), "dt");
  const nlohmann::json& u = Required(j, "u");
  if (!u.is_array()) Bad("u", fmt::format("not an array ({})", u.type_name()));
  const size_t intervals = u.size();
  const nlohmann::json& t = Required(j, "t");
  if (!t.is_array()) Bad("t", fmt::format("not an array ({})", t.type_name()));
  const size_t states = t.size();
  if (m.status == insat::plan_t::SOLVED) {
    if (n == 0) Bad("joint_names", "empty in a solved plan");
    if (intervals == 0) Bad("u", "empty in a solved plan");
    if (states != intervals + 1) Bad("t", fmt::format("{} states for {} intervals (expected T+1 = {})", states, intervals, intervals + 1));
    if (!(std::isfinite(m.dt) && m.dt > 0.0)) Bad("dt", fmt::format("{} is not a positive control interval", m.dt));
  } else if (states > 0 && states != intervals + 1) {
    Bad("t", fmt::format("{} states for {} intervals (expected T+1 = {})", states, intervals, intervals + 1));
  }
  for (size_t i = 0; i < states; ++i) m.t.push_back(Number(t[i], fmt::format("t[{}]", i)));
  m.q = Rows(j, "q", states, n, "one per state, as t");
  m.qd = Rows(j, "qd", states, n, "one per state, as t");
  m.u = Rows(j, "u", intervals, n, "one per interval");
  m.num_states = static_cast<std::int32_t>(states);
  m.num_intervals = static_cast<std::int32_t>(intervals);
  m.torque_headroom = OptNumber(o, "torque_headroom", 0.0, "options.");
  if (const nlohmann::json* feedback = Find(j, "feedback")) {
    if (!feedback->is_object() || OptString(*feedback, "type") != kFeedbackType) {
      Bad("feedback", fmt::format("must be {{\"type\": \"{}\", \"K\": [...]}}", kFeedbackType));
    }
    const nlohmann::json& K = ArrayOf(*feedback, "K", intervals, "feedback.K: one gain per interval");
    for (size_t i = 0; i < intervals; ++i) {
      const std::string key = fmt::format("feedback.K[{}]", i);
      if (!K[i].is_array() || K[i].size() != n) Bad(key, fmt::format("must have {} rows (one per joint)", n));
      std::vector<std::vector<double>> rows;
      for (size_t r = 0; r < n; ++r) {
        const nlohmann::json& row = K[i][r];
        const std::string row_key = fmt::format("{}[{}]", key, r);
        if (!row.is_array() || row.size() != 2 * n) Bad(row_key, fmt::format("must have {} entries ([q; qd])", 2 * n));
        std::vector<double> values;
        for (size_t c = 0; c < 2 * n; ++c) {
          const double x = Number(row[c], fmt::format("{}[{}]", row_key, c));
          if (!std::isfinite(x)) Bad(fmt::format("{}[{}]", row_key, c), "not finite");
          values.push_back(x);
        }
        rows.push_back(std::move(values));
      }
      m.K.push_back(std::move(rows));
    }
  }
  m.num_gains = static_cast<std::int32_t>(m.K.size());
  m.state_size = m.num_gains > 0 ? static_cast<std::int32_t>(2 * n) : 0;
  if (const nlohmann::json* robustness = Find(j, "robustness")) {
    m.robustness = robustness->is_string() ? robustness->get<std::string>() : robustness->dump();
  }

  // Contact: names per interval → bits of the surface list.
  const nlohmann::json* surfaces = Find(j, "contact_surfaces");
  if (surfaces) m.surface_names = Strings(*surfaces, "contact_surfaces");
  const nlohmann::json* contact = Find(j, "contact");
  if (contact || intervals > 0) {
    const nlohmann::json& c = ArrayOf(j, "contact", intervals, "one per interval, as u");
    for (size_t i = 0; i < intervals; ++i) {
      const std::string key = fmt::format("contact[{}]", i);
      std::uint64_t mask = 0;
      for (const std::string& name : Strings(c[i], key)) {
        auto it = std::find(m.surface_names.begin(), m.surface_names.end(), name);
        if (it == m.surface_names.end()) {
          if (surfaces) Bad(key, fmt::format("surface '{}' is not one of contact_surfaces", name));
          m.surface_names.push_back(name);
          it = m.surface_names.end() - 1;
        }
        const auto bit = static_cast<size_t>(it - m.surface_names.begin());
        if (bit >= 64) Bad(key, "more than 64 contact surfaces");
        mask |= std::uint64_t{1} << bit;
      }
      m.contact.push_back(static_cast<std::int64_t>(mask));
    }
  }
  m.num_surfaces = static_cast<std::int32_t>(m.surface_names.size());
  return m;
}

}  // namespace insat::service
