#pragma once
// The command-line flags of the planner's settings, generated from their one table
// (core/settings/planner_settings.h): one flag per setting, its help text with the unit, default and what is
// allowed. What the command line gives is collected as a settings object, checked and applied by
// ApplySettings like a settings file's or an LCM task's.

#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/settings/planner_settings.h"

namespace insat {

/// Adds every setting's flag to `app` (in the option group `group`); what the command line gives
/// lands in `given` (KEY: VALUE), for ApplySettings.
inline void AddSettingFlags(CLI::App& app, nlohmann::json& given, const std::string& group = "Planner settings") {
  const nlohmann::json defaults = SettingsJson(PlannerConfiguration{});
  given = nlohmann::json::object();
  for (const PlannerSetting& s : PlannerSettings()) {
    const std::string unit = s.unit.empty() ? "" : fmt::format(" [{}]", s.unit);
    const std::string key = s.key;
    CLI::Option* option = nullptr;
    switch (s.type) {
      case PlannerSetting::Type::kBool: {
        const bool on_by_default = defaults[key].get<bool>();
        option = app.add_flag_callback(
            s.flag(), [&given, key, on_by_default] { given[key] = !on_by_default; },
            fmt::format("{} (setting {}: {} by default)", s.help, key, on_by_default ? "on" : "off"));
        break;
      }
      case PlannerSetting::Type::kChoice:
        option = app.add_option_function<std::string>(
            s.flag(), [&given, key](const std::string& v) { given[key] = v; },
            fmt::format("{} (setting {}; {}; default {})", s.help, key, s.allowed(), defaults[key].get<std::string>()));
        break;
      case PlannerSetting::Type::kInt:
      case PlannerSetting::Type::kNumber:
        option = app.add_option_function<double>(
            s.flag(), [&given, key](double v) { given[key] = v; },
            fmt::format("{}{} (setting {}; {}; default {})", s.help, unit, key, s.allowed(), defaults[key].dump()));
        break;
    }
    option->group(group);
  }
}

}  // namespace insat
