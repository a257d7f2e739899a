#pragma once
// The per-worker context of multithreaded INSAT (design card: "a worker pool, each worker with its
// own MuJoCo model copy"): a private mjModel copy, its mjData (inside ContactDynamics) and a scratch
// mjData for static checks. One thread uses a WorkerContext at a time; nothing in it is shared.

#include <memory>

#include "core/contact_dynamics.h"
#include "core/mujoco_support.h"
#include "core/scenario.h"

namespace insat {

class WorkerContext {
 public:
  /// Copies the scenario's model (mj_copyModel) and builds the dynamics on the copy.
  WorkerContext(std::shared_ptr<const Scenario> scenario, const ContactDynamicsOptions& options = {});

  WorkerContext(const WorkerContext&) = delete;
  WorkerContext& operator=(const WorkerContext&) = delete;

  const Scenario& scenario() const { return *scenario_; }
  const mjModel& model() const { return *model_; }
  ContactDynamics& dynamics() { return dynamics_; }
  mjData& scratch_data() { return *scratch_; }

 private:
  std::shared_ptr<const Scenario> scenario_;
  std::shared_ptr<const mjModel> model_;  // this worker's own copy
  ContactDynamics dynamics_;
  MjDataPtr scratch_;
};

}  // namespace insat
