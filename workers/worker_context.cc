#include "workers/worker_context.h"

namespace insat {

namespace {
std::shared_ptr<const mjModel> OwnCopy(const Scenario& scenario) {
  MjModelPtr copy = CopyModel(scenario.model());
  return std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{});
}
}  // namespace

WorkerContext::WorkerContext(std::shared_ptr<const Scenario> scenario, const ContactDynamicsOptions& options)
    : scenario_(std::move(scenario)),
      model_(OwnCopy(*scenario_)),
      dynamics_(scenario_, model_, options),
      scratch_(MakeData(*model_)) {}

}  // namespace insat
