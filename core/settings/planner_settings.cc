#include "core/settings/planner_settings.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace insat {
namespace {

using Json = nlohmann::json;
using Type = PlannerSetting::Type;

// Rows from an accessor to the field: one lambda serves get and set.
template <typename Access>
PlannerSetting Number(std::string key, std::string unit, double min, double max, std::string help, Access access) {
  PlannerSetting s{std::move(key), Type::kNumber, std::move(unit), std::move(help), min, max, {}, nullptr, nullptr};
  s.get = [access](const PlannerConfiguration& c) { return Json(access(c)); };
  s.set = [access](PlannerConfiguration& c, const Json& v) { access(c) = v.get<double>(); };
  return s;
}

template <typename Access>
PlannerSetting Int(std::string key, std::string unit, double min, double max, std::string help, Access access) {
  PlannerSetting s{std::move(key), Type::kInt, std::move(unit), std::move(help), min, max, {}, nullptr, nullptr};
  s.get = [access](const PlannerConfiguration& c) { return Json(access(c)); };
  s.set = [access](PlannerConfiguration& c, const Json& v) {
    using T = std::remove_reference_t<decltype(access(c))>;  // the field's own type
    access(c) = static_cast<T>(v.get<double>());
  };
  return s;
}

template <typename Access>
PlannerSetting Bool(std::string key, std::string help, Access access) {
  PlannerSetting s{std::move(key), Type::kBool, "", std::move(help), 0, 0, {}, nullptr, nullptr};
  s.get = [access](const PlannerConfiguration& c) { return Json(access(c)); };
  s.set = [access](PlannerConfiguration& c, const Json& v) { access(c) = v.get<bool>(); };
  return s;
}

// A choice between two values of an enum (or any field): names[i] ↔ values[i].
template <typename T, typename Access>
PlannerSetting Choice(std::string key, std::vector<std::string> names, std::vector<T> values, std::string help, Access access) {
  PlannerSetting s{std::move(key), Type::kChoice, "", std::move(help), 0, 0, names, nullptr, nullptr};
  s.get = [access, names, values](const PlannerConfiguration& c) {
    const T v = access(c);
    for (size_t i = 0; i < values.size(); ++i) {
      if (values[i] == v) return Json(names[i]);
    }
    return Json(names.front());
  };
  s.set = [access, names, values](PlannerConfiguration& c, const Json& v) {
    for (size_t i = 0; i < names.size(); ++i) {
      if (names[i] == v.get<std::string>()) access(c) = values[i];
    }
  };
  return s;
}

std::vector<PlannerSetting> MakeTable() {
  std::vector<PlannerSetting> t;
  // The search (Alg. 1).
  t.push_back(Number("epsilon", "", 0, 1e6, "heuristic weight ε of Key = g + ε·h",
                     [](auto& c) -> auto& { return c.options.epsilon; }));
  t.push_back(Int("greedy_interleave", "", 0, 1000,
                  "every this-th expansion takes the open node of lowest h instead of lowest Key (0: never; 2: alternate)",
                  [](auto& c) -> auto& { return c.options.greedy_interleave; }));
  t.push_back(Number("resolution", "rad", 1e-3, 3.2, "lattice resolution δ per joint",
                     [](auto& c) -> auto& { return c.options.lattice.resolution; }));
  t.push_back(Number("beta", "m", 0, 0.1, "β of Eq. 7: a lattice node within this of a surface is projected onto it",
                     [](auto& c) -> auto& { return c.options.lattice.surface_band; }));
  t.push_back(Number("time_limit", "s", 1e-3, 1e7, "planning time limit",
                     [](auto& c) -> auto& { return c.time_limit; }));
  t.push_back(Int("max_expansions", "", 0, 1e9, "stop after this many expansions (0: no limit)",
                  [](auto& c) -> auto& { return c.options.max_expansions; }));
  t.push_back(Bool("pair_successors",
                   "also the successors q ± δ(e_j − e_j+1) of neighbouring joints (a long arm's translation in a narrow passage)",
                   [](auto& c) -> auto& { return c.options.lattice.neighbour_pair_successors; }));
  t.push_back(Number("max_projection", "rad", 0, 3.2, "a contact projection may move a successor at most this far (max-norm; 0: resolution/2)",
                     [](auto& c) -> auto& { return c.options.lattice.max_projection_distance; }));
  t.push_back(Number("max_segment", "rad", 0, 100, "skip ancestors farther than this from a successor (max-norm; 0: 2.5 × resolution)",
                     [](auto& c) -> auto& { return c.options.max_segment_distance; }));
  t.push_back(Number("waypoint_tolerance", "rad", 0, 1.6,
                     "an edge to a lattice node other than the goal validates within this of it (max-norm; 0: resolution/4; < resolution/2)",
                     [](auto& c) -> auto& { return c.options.waypoint_tolerance; }));
  t.push_back(Int("max_attempts", "", 0, 1e6, "ancestors tried per successor (0: all within max_segment)",
                  [](auto& c) -> auto& { return c.options.max_segment_attempts; }));
  // The trajectory optimizer (SCvx).
  t.push_back(Int("segment_iterations", "", 0, 1000, "SCvx iteration budget of one segment O (0: the braced seed, tracked)",
                  [](auto& c) -> auto& { return c.options.segment.max_iterations; }));
  t.push_back(Int("whole_iterations", "", 0, 1000, "SCvx iteration budget of the warm-started whole trajectory O_w",
                  [](auto& c) -> auto& { return c.options.whole.max_iterations; }));
  t.push_back(Int("plan_iterations", "", 0, 1000,
                  "SCvx iterations on the whole plan after the search and the bracing refinement, keeping the validated "
                  "iterate of lowest effort (0: none)",
                  [](auto& c) -> auto& { return c.options.plan_iterations; }));
  t.push_back(Number("plan_motion_headroom", "", 0.05, 1,
                     "SCvx on the plan: its iterates' velocities and accelerations within this fraction of the limits (margin "
                     "for the perturbed replays)",
                     [](auto& c) -> auto& { return c.options.plan_motion_headroom; }));
  t.push_back(Int("plan_pinned_iterations", "", 0, 1000,
                  "then SCvx again from that plan for this many iterations, its trust region shrunk only where a step went "
                  "wrong (plan_pin_window) and its steps only to kept plans (0: one pass)",
                  [](auto& c) -> auto& { return c.options.plan_pinned_iterations; }));
  t.push_back(Int("plan_pin_window", "", 1, 1000,
                  "the pinned pass: a rejected or refused step shrinks the trust region at the state where it went wrong and "
                  "this many intervals before it",
                  [](auto& c) -> auto& { return c.options.plan_pin_window; }));
  t.push_back(Int("plan_free_space_iterations", "", 0, 1000,
                  "then SCvx again from that plan for this many iterations with its contact phases kept as they are and its "
                  "free-space phases stepped in a larger trust region (plan_free_space_trust; 0: no such pass)",
                  [](auto& c) -> auto& { return c.options.plan_free_space_iterations; }));
  t.push_back(Number("plan_free_space_trust", "", 1, 100,
                     "the free-space pass: its trust region away from the contacts as a multiple of SCvx's",
                     [](auto& c) -> auto& { return c.options.plan_free_space_trust; }));
  t.push_back(Number("plan_goal_backoff", "", 0, 0.9,
                     "the free-space pass: its QP aims this fraction of the goal band inside it (the merit counts the band)",
                     [](auto& c) -> auto& { return c.options.plan_goal_backoff; }));
  t.push_back(Number("plan_limit_backoff", "", 0, 0.5,
                     "the free-space pass: its QP's velocity and acceleration rows this fraction inside the motion headroom "
                     "(the merit counts the headroom)",
                     [](auto& c) -> auto& { return c.options.plan_limit_backoff; }));
  // The heuristic and the static path.
  t.push_back(Choice<InsatOptions::Heuristic>(
      "heuristic", {"euclidean", "static-path"}, {InsatOptions::Heuristic::kEuclidean, InsatOptions::Heuristic::kStaticPath},
      "h: the paper's Euclidean distance to the goal, or the experience-graph heuristic of a static path searched first",
      [](auto& c) -> auto& { return c.options.heuristic; }));
  t.push_back(Number("static_eps", "", 1, 1e6, "ε of the static path search",
                     [](auto& c) -> auto& { return c.options.static_path_epsilon; }));
  t.push_back(Choice<SearchDirection>("static_direction", {"forward", "backward"}, {SearchDirection::kForward, SearchDirection::kBackward},
                                      "static path search from the start, or from the goal (for goals in a narrow passage)",
                                      [](auto& c) -> auto& { return c.options.static_path_direction; }));
  t.push_back(Int("static_expansions", "", 1, 1e9, "budget of the lattice static path search",
                  [](auto& c) -> auto& { return c.options.static_path_max_expansions; }));
  t.push_back(Number("static_contact_cost", "rad", 0, 1e6,
                     "static path search: added per step that ends in contact (0: path length alone; > 0 prefers free space)",
                     [](auto& c) -> auto& { return c.options.static_path_contact_cost; }));
  t.push_back(Choice<InsatOptions::StaticPathSearch>(
      "static_search", {"portfolio", "lattice", "sampling"},
      {InsatOptions::StaticPathSearch::kPortfolio, InsatOptions::StaticPathSearch::kLattice, InsatOptions::StaticPathSearch::kSampling},
      "how the static path is searched: weighted A* on INSAT's lattice, a bidirectional RRT with constrained straight steps, or "
      "the portfolio: the lattice path, the lattice path preferring free space, then sampled paths, each round handing on to the "
      "next when its search stalls (static_stall)",
      [](auto& c) -> auto& { return c.options.static_path_search; }));
  t.push_back(Number("static_free_cost", "rad", 0, 1e6, "portfolio: the contact cost of its second lattice path (see static_contact_cost)",
                     [](auto& c) -> auto& { return c.options.static_path_free_space_cost; }));
  t.push_back(Number("coarse_factor", "", 1, 10,
                     "portfolio: its rounds again on a lattice this many times coarser (resolution, waypoint tolerance and max "
                     "segment scaled; 1: none)",
                     [](auto& c) -> auto& { return c.options.coarse_lattice_factor; }));
  t.push_back(Int("static_samples", "", 1, 1e9, "sampling static search: its budget of samples",
                  [](auto& c) -> auto& { return c.options.static_rrt.max_samples; }));
  t.push_back(Number("static_step", "rad", 1e-4, 1, "sampling static search: max-norm of one step",
                     [](auto& c) -> auto& { return c.options.static_rrt.step; }));
  t.push_back(Number("static_snap", "m", 0, 1,
                     "sampling static search: a free-space step over the torque limit is put down on a surface this near (0: never)",
                     [](auto& c) -> auto& { return c.options.static_rrt.snap_distance; }));
  t.push_back(Number("static_torque_ratio", "", 0.01, 1, "sampling static search: its nodes' static torque at most this fraction of a limit",
                     [](auto& c) -> auto& { return c.options.static_rrt.max_torque_ratio; }));
  t.push_back(Int("static_seed", "", 0, 9007199254740992.0, "sampling static search: the seed of its samples",
                  [](auto& c) -> auto& { return c.options.static_rrt.seed; }));
  t.push_back(Int("static_restarts", "", 0, 1000,
                  "sampling static search and the portfolio: sampled paths beyond the first (seeds static_seed, +1, ...), each "
                  "searched in its own round",
                  [](auto& c) -> auto& { return c.options.static_path_restarts; }));
  t.push_back(Int("static_stall", "", 1, 1e9,
                  "a round's patience [expansions without a lower best h] before it hands on to the next round, doubled at each "
                  "hand-on; the round resumes on its next turn",
                  [](auto& c) -> auto& { return c.options.static_path_stall_expansions; }));
  t.push_back(Bool("path_successors", "experience-graph shortcut successors: each expansion also tries the static path's next node (the portfolio's sampled paths always)",
                   [](auto& c) -> auto& { return c.options.static_path_successors; }));
  t.push_back(Number("static_inflation", "", 1, 1e6, "experience-graph inflation: cost per rad off the static path",
                     [](auto& c) -> auto& { return c.options.static_path_inflation; }));
  // Bookkeeping that changes no plan.
  t.push_back(Bool("reuse_attempts",
                   "take an ancestor-walk attempt's earlier result where an identical one ran before (the plan is the same)",
                   [](auto& c) -> auto& { return c.options.reuse_attempts; }));
  PlannerSetting full = Bool("full_replays",
                             "replay every failing candidate to its end (default: stop a validation replay at its first violated "
                             "limit; the verdicts, and so the plan, are the same; for measuring)",
                             [](auto& c) -> auto& { return c.options.segment.validation.stop_at_first_violation; });
  full.get = [](const PlannerConfiguration& c) { return Json(!c.options.segment.validation.stop_at_first_violation); };
  full.set = [](PlannerConfiguration& c, const Json& v) {
    for (ScvxOptions* s : {&c.options.segment, &c.options.whole}) s->validation.stop_at_first_violation = !v.get<bool>();
  };
  t.push_back(std::move(full));
  // After the search.
  t.push_back(Bool("bracing_refinement",
                   "RefineBracing on the search's plan: the surfaces it touches carry load where that validates with lower effort",
                   [](auto& c) -> auto& { return c.options.bracing_refinement; }));
  // Plans are policies (issue 16).
  t.push_back(Number("torque_headroom", "", 0.05, 1,
                     "the planned feed-forward stays within this fraction of each torque limit; the rest is the feedback law's",
                     [](auto& c) -> auto& { return c.options.torque_headroom; }));
  t.push_back(Number("motion_headroom", "", 0.05, 1,
                     "the planned velocities and accelerations stay within this fraction of their limits",
                     [](auto& c) -> auto& { return c.options.motion_headroom; }));
  t.push_back(Number("onset_window", "s", 0, 0.1,
                     "Eq. 8c's exception: the acceleration is not bounded within this long from a contact onset (an impact)",
                     [](auto& c) -> auto& { return c.options.onset_window; }));
  t.push_back(Number("acceleration_window", "s", 0, 0.2,
                     "the acceleration is checked as its mean over this long (one control interval or 0: Eq. 8c as stated; "
                     "plan.json reports the per-interval figure either way)",
                     [](auto& c) -> auto& { return c.options.acceleration_window; }));
  t.push_back(Number("torque_step_limit", "", 0, 2,
                     "the largest torque step between control intervals, a fraction of each limit (0: unbounded); tracked "
                     "torques are slew-limited to it",
                     [](auto& c) -> auto& { return c.options.torque_step_limit; }));
  t.push_back(Number("seed_smoothing", "s", 0, 1,
                     "the cold seeds' feed-forward averaged over this long (0: none; under a torque-step bound it keeps "
                     "the slew-limited tracking from lagging the braced seed)",
                     [](auto& c) -> auto& { return c.options.seed_smoothing; }));
  t.push_back(Bool("robustness",
                   "replay the plan found in closed loop under perturbations (start offset, payload, friction, plan.json read "
                   "back); a plan that fails is not solved",
                   [](auto& c) -> auto& { return c.options.robustness.enabled; }));
  t.push_back(Number("robust_start_offset", "rad", 0, 0.1, "perturbed replays: start offset per joint (0: none)",
                     [](auto& c) -> auto& { return c.options.robustness.start_offset; }));
  t.push_back(Int("robust_start_patterns", "", 0, 4, "perturbed replays: sign patterns of the start offset (+, −, + −, − +)",
                  [](auto& c) -> auto& { return c.options.robustness.start_patterns; }));
  t.push_back(Number("robust_payload", "", 0, 0.99, "perturbed replays: payload mass change, relative, ± (0: none)",
                     [](auto& c) -> auto& { return c.options.robustness.payload_mass_change; }));
  t.push_back(Number("robust_friction", "", 0, 0.99, "perturbed replays: friction change, relative, ± (0: none)",
                     [](auto& c) -> auto& { return c.options.robustness.friction_change; }));
  t.push_back(Bool("robust_plan_file", "perturbed replays: also the plan read back from its plan.json text",
                   [](auto& c) -> auto& { return c.options.robustness.plan_file; }));
  t.push_back(Bool("robust_stop_at_first_failure", "perturbed replays: end at the first that fails (the verdict is the same)",
                   [](auto& c) -> auto& { return c.options.robustness.stop_at_first_failure; }));
  // Which planner: INSAT, or the paper's baseline (docs/baseline.md) with its own settings.
  t.push_back(Choice<PlannerConfiguration::Planner>(
      "planner", {"insat", "baseline"}, {PlannerConfiguration::Planner::kInsat, PlannerConfiguration::Planner::kBaseline},
      "INSAT, or the paper's baseline (RRT-Connect + direct collocation, contact as collision; the baseline_ settings)",
      [](auto& c) -> auto& { return c.planner; }));
  PlannerSetting scale = Number("baseline_torque_scale", "", 0, 1e6,
                                "baseline: scale the torque limits (1: the real ones; 0: none); the result reports max |u|/u_lim "
                                "against the real ones",
                                [](auto& c) -> auto& { return c.baseline.torque_limit_scale; });
  scale.get = [](const PlannerConfiguration& c) {
    const double v = c.baseline.torque_limit_scale;
    return Json(std::isfinite(v) ? v : 0.0);
  };
  scale.set = [](PlannerConfiguration& c, const Json& v) {
    const double x = v.get<double>();
    c.baseline.torque_limit_scale = x == 0.0 ? std::numeric_limits<double>::infinity() : x;
  };
  t.push_back(std::move(scale));
  t.push_back(Number("baseline_rrt_time", "s", 1e-3, 1e6, "baseline: RRT-Connect's share of the time",
                     [](auto& c) -> auto& { return c.baseline.rrt_time; }));
  t.push_back(Number("baseline_rrt_range", "rad", 0, 100, "baseline: RRT-Connect's range (0: OMPL's default)",
                     [](auto& c) -> auto& { return c.baseline.rrt_range; }));
  t.push_back(Int("baseline_seed", "", 0, 4294967295.0, "baseline: the seed of RRT-Connect's random numbers",
                  [](auto& c) -> auto& { return c.baseline.seed; }));
  t.push_back(Choice<BaselineOptions::EndpointContact>(
      "baseline_endpoint_contact", {"refuse", "allow"},
      {BaselineOptions::EndpointContact::kRefuse, BaselineOptions::EndpointContact::kAllowResting},
      "baseline: refuse a start or goal in contact (the paper's), or allow them to rest on a contact surface",
      [](auto& c) -> auto& { return c.baseline.endpoint_contact; }));
  PlannerSetting stop = Bool("stop_on_fragile",
                             "end with no_path naming the perturbation when the plan found fails its perturbed replays (default: "
                             "search on for another)",
                             [](auto& c) -> auto& { return c.options.search_on_fragile; });
  stop.get = [](const PlannerConfiguration& c) { return Json(!c.options.search_on_fragile); };
  stop.set = [](PlannerConfiguration& c, const Json& v) { c.options.search_on_fragile = !v.get<bool>(); };
  t.push_back(std::move(stop));
  return t;
}

}  // namespace

std::string PlannerSetting::flag() const {
  std::string name = key;
  for (char& c : name) {
    if (c == '_') c = '-';
  }
  const bool on_by_default = type == Type::kBool && get && get(PlannerConfiguration{}).get<bool>();
  return (on_by_default ? "--no-" : "--") + name;
}

std::string PlannerSetting::allowed() const {
  switch (type) {
    case Type::kBool: return "true or false";
    case Type::kChoice: {
      std::string s = "one of ";
      for (size_t i = 0; i < choices.size(); ++i) s += (i ? ", " : "") + choices[i];
      return s;
    }
    case Type::kInt: return fmt::format("an integer in [{:g}, {:g}]", min, max);
    case Type::kNumber: return fmt::format("a number in [{:g}, {:g}]", min, max);
  }
  return "";
}

void PlannerSetting::Check(const nlohmann::json& value) const {
  bool ok = false;
  switch (type) {
    case Type::kBool: ok = value.is_boolean(); break;
    case Type::kChoice:
      if (value.is_string()) {
        for (const std::string& c : choices) ok = ok || c == value.get<std::string>();
      }
      break;
    case Type::kInt:
      if (value.is_number()) {
        const double x = value.get<double>();
        ok = std::isfinite(x) && x == std::floor(x) && x >= min && x <= max;
      }
      break;
    case Type::kNumber:
      if (value.is_number()) {
        const double x = value.get<double>();
        ok = std::isfinite(x) && x >= min && x <= max;
      }
      break;
  }
  if (!ok) throw std::invalid_argument(fmt::format("setting {}: {} is not allowed ({})", key, value.dump(), allowed()));
}

const std::vector<PlannerSetting>& PlannerSettings() {
  static const std::vector<PlannerSetting> table = MakeTable();
  return table;
}

const PlannerSetting* FindPlannerSetting(const std::string& key) {
  for (const PlannerSetting& s : PlannerSettings()) {
    if (s.key == key) return &s;
  }
  return nullptr;
}

nlohmann::json SettingsJson(const PlannerConfiguration& configuration) {
  Json j = Json::object();
  for (const PlannerSetting& s : PlannerSettings()) {
    j[s.key] = s.get(configuration);
  }
  return j;
}

void ApplySettings(const nlohmann::json& settings, PlannerConfiguration& configuration) {
  if (!settings.is_object()) {
    throw std::invalid_argument(fmt::format("settings must be a JSON object of KEY: VALUE, not {}", settings.type_name()));
  }
  PlannerConfiguration next = configuration;
  for (const auto& [key, value] : settings.items()) {
    const PlannerSetting* s = FindPlannerSetting(key);
    if (!s) throw std::invalid_argument(fmt::format("unknown setting '{}' (insat-plan --list-settings lists them)", key));
    s->Check(value);
    s->set(next, value);
  }
  try {
    next.options.Validate();
    next.baseline.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("settings: {}", e.what()));
  }
  configuration = std::move(next);
}

std::unique_ptr<Planner> MakePlanner(const PlannerConfiguration& configuration, std::shared_ptr<const Scenario> scenario,
                                     std::shared_ptr<TaskRunner> runner) {
  if (configuration.planner == PlannerConfiguration::Planner::kBaseline) {
    return std::make_unique<BaselinePlanner>(std::move(scenario), configuration.baseline);
  }
  return std::make_unique<InsatPlanner>(std::move(scenario), configuration.options, std::move(runner));
}

nlohmann::json SettingsOf(const nlohmann::json& document) {
  if (!document.is_object()) {
    throw std::invalid_argument(fmt::format("a settings file is a JSON object (or a plan.json), not {}", document.type_name()));
  }
  if (!document.contains("format")) return document;  // a settings file: every key must be a setting
  if (document["format"] != "insat-plan/1") {
    throw std::invalid_argument(fmt::format("format {} is not a plan.json (insat-plan/1)", document["format"].dump()));
  }
  const auto options = document.find("options");
  if (options == document.end() || !options->is_object()) throw std::invalid_argument("the plan.json has no \"options\" object");
  return *options;
}

nlohmann::json ReadSettingsFile(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument(fmt::format("--settings {}: cannot read it", file));
  std::stringstream text;
  text << in.rdbuf();
  try {
    return SettingsOf(nlohmann::json::parse(text.str()));
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(fmt::format("--settings {}: not JSON ({})", file, e.what()));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("--settings {}: {}", file, e.what()));
  }
}

std::string SettingsMarkdown() {
  const Json defaults = SettingsJson(PlannerConfiguration{});
  std::string md = "| key | flag | unit | default | allowed | what it does |\n|---|---|---|---|---|---|\n";
  for (const PlannerSetting& s : PlannerSettings()) {
    md += fmt::format("| `{}` | `{}` | {} | `{}` | {} | {} |\n", s.key, s.flag(), s.unit.empty() ? "—" : s.unit, defaults[s.key].dump(),
                      s.allowed(), s.help);
  }
  return md;
}

}  // namespace insat
