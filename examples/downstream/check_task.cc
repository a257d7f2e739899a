// Checks a planning task as insat-server would, with the installed service library: a task_t for
// planar_ledge's last phase, encoded and decoded by the generated LCM type, then PrepareTask (the
// server's checks and defaults). Prints what the server would plan. Usage: check_task [SCENARIO]
#include <cstdio>
#include <vector>

#include "insat/task_t.hpp"
#include "server/channels.h"
#include "server/messages.h"

int main(int argc, char** argv) {
  insat::task_t task;
  task.task_id = "downstream-example";
  task.scenario_path = argc > 1 ? argv[1] : "planar_ledge";  // a name: looked up in the scenario directory
  task.num_joints = 5;  // every array holds num_joints values; has_start/has_goal say which are used
  task.has_start = true;
  task.start_q = {-1.5707963, 0, 0, -0.6, 0};
  task.start_qd.assign(5, 0.0);
  task.has_goal = false;  // the scenario's goal keyframe
  task.goal_q.assign(5, 0.0);
  task.goal_qd.assign(5, 0.0);
  task.payload_mass = -1.0;  // the scenario's payload
  task.threads = 0;          // the server's
  task.settings = R"({"time_limit": 120})";
  std::vector<unsigned char> bytes(static_cast<size_t>(task.getEncodedSize()));
  if (task.encode(bytes.data(), 0, static_cast<int>(bytes.size())) < 0) return 2;
  insat::task_t received;
  if (received.decode(bytes.data(), 0, static_cast<int>(bytes.size())) < 0) return 2;

  insat::service::ServiceDefaults defaults;
  defaults.scenario_dir = INSAT_SCENARIO_DIR;
  insat::service::ScenarioCache cache;
  try {
    const insat::service::PreparedTask prepared = insat::service::PrepareTask(received, defaults, cache);
    std::printf("task %s (%zu bytes on channel %s): scenario %s, %d joints, time limit %.0f s\n", prepared.task_id.c_str(),
                bytes.size(), insat::service::Channels{}.task.c_str(), prepared.scenario_path.c_str(), prepared.scenario->dof(),
                prepared.configuration.time_limit);
  } catch (const insat::service::TaskRejected& e) {
    std::printf("task rejected (status %d): %s\n", e.status(), e.what());
    return 1;
  }
  return 0;
}
