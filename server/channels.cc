#include "server/channels.h"

#include <stdexcept>

namespace insat::service {
namespace {
std::vector<std::pair<std::string, std::string*>> Fields(Channels& c) {
  return {{"INSAT_TASK", &c.task},
          {"INSAT_ACK", &c.ack},
          {"INSAT_PLAN", &c.plan},
          {"INSAT_PROGRESS", &c.progress},
          {"INSAT_CANCEL", &c.cancel},
          {"INSAT_PLAN_REQUEST", &c.plan_request},
          {"INSAT_SERVER_STATUS", &c.server_status},
          {"ROBOT_COMMAND", &c.robot_command},
          {"ROBOT_STATUS", &c.robot_status},
          {"ROBOT_EXECUTION", &c.robot_execution}};
}
}  // namespace

Channels Channels::Make(const std::string& prefix, const std::vector<std::string>& overrides) {
  Channels c;
  for (auto& [key, field] : Fields(c)) *field = prefix + key;
  for (const std::string& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == o.size()) {
      throw std::invalid_argument("channel override '" + o + "' is not KEY=NAME (e.g. INSAT_TASK=MY_TASKS)");
    }
    const std::string key = o.substr(0, eq), name = o.substr(eq + 1);
    bool found = false;
    for (auto& [k, field] : Fields(c)) {
      if (k == key) {
        *field = name;
        found = true;
      }
    }
    if (!found) throw std::invalid_argument("unknown channel '" + key + "' in override '" + o + "'");
  }
  return c;
}

std::vector<std::pair<std::string, std::string>> Channels::List() const {
  Channels copy = *this;
  std::vector<std::pair<std::string, std::string>> list;
  for (auto& [key, field] : Fields(copy)) list.emplace_back(key, *field);
  return list;
}

}  // namespace insat::service
