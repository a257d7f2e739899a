#pragma once
// insat-client execute PLAN.json: a stored plan.json (docs/plan-format.md) sent to insat-bridge as
// a plan_t on the plan channel, and the bridge's ROBOT_EXECUTION for it awaited, printed (per-joint
// RMS executed torque) and written as EXECUTION.json (client/robot/README.md, "insat-client execute").
#include <string>

#include "server/channels.h"

namespace insat::service {

struct ExecuteArgs {
  std::string plan_file;
  std::string lcm_url = kDefaultLcmUrl;
  Channels channels;
  std::string task_id;          ///< "" = <file stem>-<local time>-<pid>
  bool wait = false;            ///< wait for the bridge's ROBOT_EXECUTION
  double timeout = 0.0;         ///< [s] of that wait (0: 30 s + twice the plan's duration)
  double bridge_timeout = 5.0;  ///< [s] to hear the bridge's ROBOT_STATUS before sending anything
  std::string out;              ///< EXECUTION.json ("" = none); needs wait
};

/// Exit codes of `execute`: 0 executed and completed, 1 bad input (file, not a solved plan), 8 no
/// bridge heard or no outcome within the timeout, 9 refused by the bridge, 10 executed but not
/// completed (a fault, or the bridge was stopped), 130 interrupted.
int RunExecute(const ExecuteArgs& args);

}  // namespace insat::service
