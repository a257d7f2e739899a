// The planner's settings table (core/settings/planner_settings.h): one name per setting, a check for each,
// every setting round-trips through JSON, and bad settings are refused naming the key and the value.
#include <cmath>

#include <catch2/catch.hpp>

#include <set>

#include "core/settings/planner_settings.h"

using namespace insat;
using Json = nlohmann::json;

namespace {
// A valid value of `s` other than its default.
Json OtherValue(const PlannerSetting& s, const Json& current) {
  switch (s.type) {
    case PlannerSetting::Type::kBool: return !current.get<bool>();
    case PlannerSetting::Type::kChoice: return s.choices[s.choices[0] == current.get<std::string>() ? 1 : 0];
    case PlannerSetting::Type::kInt: return current.get<double>() + 1 <= s.max ? current.get<double>() + 1 : current.get<double>() - 1;
    case PlannerSetting::Type::kNumber: {
      const double x = current.get<double>();
      return x + 0.01 <= s.max ? x + 0.01 : x - 0.01;
    }
  }
  return current;
}
}  // namespace

TEST_CASE("every setting has one key and one flag, and the defaults are InsatOptions::Defaults()") {
  std::set<std::string> keys, flags;
  for (const PlannerSetting& s : PlannerSettings()) {
    INFO(s.key);
    CHECK(keys.insert(s.key).second);
    CHECK(flags.insert(s.flag()).second);
    CHECK_FALSE(s.help.empty());
    CHECK(FindPlannerSetting(s.key) == &s);
  }
  CHECK(FindPlannerSetting("no_such_setting") == nullptr);
  CHECK(FindPlannerSetting("bracing_refinement")->flag() == "--no-bracing-refinement");
  CHECK(FindPlannerSetting("waypoint_tolerance")->flag() == "--waypoint-tolerance");
  const Json defaults = SettingsJson(PlannerConfiguration{});
  CHECK(defaults.size() == PlannerSettings().size());
  const InsatOptions d = InsatOptions::Defaults();
  CHECK(defaults["segment_iterations"] == d.segment.max_iterations);
  CHECK(defaults["torque_headroom"] == d.torque_headroom);
  CHECK(defaults["time_limit"] == 600.0);
  CHECK(defaults["heuristic"] == "static-path");  // issue 17: the static path portfolio by default
  CHECK(defaults["static_search"] == "portfolio");
  // Every row's default is allowed by its own check.
  for (const PlannerSetting& s : PlannerSettings()) CHECK_NOTHROW(s.Check(defaults[s.key]));
}

TEST_CASE("every setting round-trips through JSON: changed alone, it is read back and changes only itself") {
  const Json defaults = SettingsJson(PlannerConfiguration{});
  for (const PlannerSetting& s : PlannerSettings()) {
    INFO(s.key);
    PlannerConfiguration c;
    const Json value = OtherValue(s, defaults[s.key]);
    // waypoint_tolerance must stay below resolution/2: check a change the whole configuration allows.
    Json change = {{s.key, value}};
    if (s.key == "resolution") change[s.key] = 0.25;
    REQUIRE_NOTHROW(ApplySettings(change, c));
    const Json after = SettingsJson(c);
    CHECK(after[s.key] == change[s.key]);
    for (const auto& [key, v] : after.items()) {
      if (key != s.key) CHECK(v == defaults[key]);
    }
    // And back: the JSON alone gives the same configuration.
    PlannerConfiguration again;
    ApplySettings(after, again);
    CHECK(SettingsJson(again) == after);
  }
}

TEST_CASE("bad settings are refused naming the key, the value and what is allowed, and nothing is changed") {
  PlannerConfiguration c;
  const Json before = SettingsJson(c);
  CHECK_THROWS_WITH(ApplySettings(Json{{"torque_hedroom", 0.9}}, c), Catch::Contains("unknown setting 'torque_hedroom'"));
  CHECK_THROWS_WITH(ApplySettings(Json{{"torque_headroom", 1.5}}, c),
                    Catch::Contains("torque_headroom") && Catch::Contains("1.5") && Catch::Contains("[0.05, 1]"));
  CHECK_THROWS_WITH(ApplySettings(Json{{"torque_headroom", "high"}}, c), Catch::Contains("torque_headroom: \"high\""));
  CHECK_THROWS_WITH(ApplySettings(Json{{"segment_iterations", 2.5}}, c), Catch::Contains("an integer"));
  CHECK_THROWS_WITH(ApplySettings(Json{{"heuristic", "manhattan"}}, c), Catch::Contains("one of euclidean, static-path"));
  CHECK_THROWS_WITH(ApplySettings(Json{{"bracing_refinement", 1}}, c), Catch::Contains("true or false"));
  CHECK_THROWS_WITH(ApplySettings(Json{{"time_limit", -1}}, c), Catch::Contains("time_limit"));
  CHECK_THROWS_WITH(ApplySettings(Json::array(), c), Catch::Contains("JSON object"));
  // A combination the whole refuses: the waypoint tolerance at least half the resolution.
  CHECK_THROWS_WITH(ApplySettings(Json{{"resolution", 0.2}, {"waypoint_tolerance", 0.15}}, c), Catch::Contains("waypoint_tolerance"));
  // A partly valid object changes nothing either.
  CHECK_THROWS(ApplySettings(Json{{"epsilon", 3.0}, {"nonsense", 1}}, c));
  CHECK(SettingsJson(c) == before);
}

TEST_CASE("a plan.json's options are its settings, a baseline plan's too") {
  PlannerConfiguration c;
  c.options.torque_headroom = 0.9;
  const Json plan = {{"format", "insat-plan/1"}, {"options", SettingsJson(c)}};
  CHECK(SettingsOf(plan) == SettingsJson(c));
  // The baseline's plan records the same table ("planner": "baseline" and its baseline_ rows).
  PlannerConfiguration b;
  ApplySettings(Json{{"planner", "baseline"}, {"baseline_torque_scale", 0}, {"baseline_endpoint_contact", "allow"}}, b);
  CHECK(b.planner == PlannerConfiguration::Planner::kBaseline);
  CHECK(std::isinf(b.baseline.torque_limit_scale));  // 0: no torque limit
  CHECK(b.baseline.endpoint_contact == BaselineOptions::EndpointContact::kAllowResting);
  const Json baseline_plan = {{"format", "insat-plan/1"}, {"planner", "baseline"}, {"options", SettingsJson(b)}};
  PlannerConfiguration again;
  ApplySettings(SettingsOf(baseline_plan), again);
  CHECK(SettingsJson(again) == SettingsJson(b));
  CHECK(SettingsJson(b)["baseline_torque_scale"] == 0.0);
  CHECK_THROWS_WITH(ApplySettings(Json{{"planner", "rrt"}}, again), Catch::Contains("planner"));
  CHECK_THROWS_WITH(ApplySettings(Json{{"baseline_rrt_time", 0}}, again), Catch::Contains("baseline_rrt_time"));
  CHECK_THROWS_WITH(SettingsOf(Json{{"format", "other/2"}}), Catch::Contains("not a plan.json"));
  const Json file = {{"epsilon", 3.0}};
  CHECK(SettingsOf(file) == file);
  CHECK(SettingsMarkdown().find("| `torque_headroom` | `--torque-headroom` |") != std::string::npos);
}
