#pragma once
// The planner's settings, one table: every setting a user can give INSAT (insat-plan's flags, the
// "options" of plan.json, a settings file) has one row here — its key, its command-line flag, unit,
// allowed values, help text and the InsatOptions field it sets — and nowhere else. The command line
// is generated from the table (client/settings_flags.h), plan.json records every row's resolved
// value (SettingsJson), and ApplySettings is the one place that refuses an unknown key or a bad value,
// naming the key, the value and what is allowed.
//
// Names: the flag is "--" + the key with '_' → '-'; a boolean whose default is true is switched off
// with "--no-" + key (e.g. bracing_refinement: --no-bracing-refinement).

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/baseline/baseline_planner.h"
#include "core/search/insat_planner.h"

namespace insat {

/// What a task runs with: the planner's options and the task's time limit; which planner (INSAT, or
/// the paper's baseline with its own options: `"planner": "baseline"`).
struct PlannerConfiguration {
  InsatOptions options = InsatOptions::Defaults();
  double time_limit = 600.0;  ///< [s]
  enum class Planner { kInsat, kBaseline };
  Planner planner = Planner::kInsat;
  BaselineOptions baseline;   ///< kBaseline's
};

/// The planner a configuration names, on `scenario` (`runner`: INSAT's workers; the baseline is
/// single-threaded and ignores it). Throws std::invalid_argument on options its constructor refuses.
std::unique_ptr<Planner> MakePlanner(const PlannerConfiguration& configuration, std::shared_ptr<const Scenario> scenario,
                                     std::shared_ptr<TaskRunner> runner = nullptr);

struct PlannerSetting {
  enum class Type { kBool, kInt, kNumber, kChoice };
  std::string key;    ///< JSON key (plan.json "options", settings files)
  Type type = Type::kNumber;
  std::string unit;   ///< "rad", "s", "m", "" (a count, a fraction, a flag)
  std::string help;
  double min = 0.0, max = 0.0;       ///< kInt, kNumber: allowed range (inclusive)
  std::vector<std::string> choices;  ///< kChoice: allowed values
  /// The value in a configuration (bool, integer, number or string).
  std::function<nlohmann::json(const PlannerConfiguration&)> get;
  /// Sets the value (already checked against the range or choices).
  std::function<void(PlannerConfiguration&, const nlohmann::json&)> set;

  std::string flag() const;            ///< "--max-projection"; "--no-bracing-refinement" for a bool on by default
  std::string allowed() const;         ///< "in [0, 0.1]", "one of lattice, sampling", "true or false"
  /// Throws std::invalid_argument "setting KEY: VALUE is not allowed (ALLOWED)" unless `value` fits.
  void Check(const nlohmann::json& value) const;
};

/// Every setting, in the order of `insat-plan --help`. Defaults: InsatOptions::Defaults() (plus
/// time_limit 600 s).
const std::vector<PlannerSetting>& PlannerSettings();

/// The row of `key`, or nullptr.
const PlannerSetting* FindPlannerSetting(const std::string& key);

/// Every setting's value in `configuration` (one key per row): plan.json's "options".
nlohmann::json SettingsJson(const PlannerConfiguration& configuration);

/// Applies `settings` (an object of KEY: VALUE, any subset of the rows) over `configuration`, then
/// validates the whole (InsatOptions::Validate). Throws std::invalid_argument naming the key and the
/// value: an unknown key, a value of the wrong type or outside what is allowed. `configuration` is
/// unchanged when it throws.
void ApplySettings(const nlohmann::json& settings, PlannerConfiguration& configuration);

/// The settings of a plan.json (its "options"), or of a settings file (an object of settings, or a
/// plan.json): the object to give ApplySettings. Keys a plan.json holds that are no settings are
/// not in it; a settings file (no "format") is returned as it is, for ApplySettings to check.
nlohmann::json SettingsOf(const nlohmann::json& document);

/// SettingsOf the JSON document in `file`. Throws std::invalid_argument "--settings FILE: …" naming
/// what is wrong (unreadable, not JSON, not a settings object or plan.json).
nlohmann::json ReadSettingsFile(const std::string& file);

/// The table as markdown (key, flag, unit, default, allowed, help): `insat-plan --list-settings`.
std::string SettingsMarkdown();

}  // namespace insat
