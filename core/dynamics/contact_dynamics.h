#pragma once
// Manipulator dynamics with contact (paper Eq. 2–3): one control interval x[i+1] = f(x[i], u[i], θ[i])
// is `substeps` MuJoCo steps with constant joint torques u, and, at every substep, the virtual
// contact forces of Eq. 4–6 applied as generalized forces (qfrc_applied = J_Γᵀ Γ) for every
// candidate pair (robot geom × contact surface) that MuJoCo reports within the detection range.
//
// Each substep is mj_step1 → virtual forces from the fresh contact list → mj_step2, which is
// exactly mj_step for the Euler integrator: with every θ = 0 a rollout is bit-for-bit plain MuJoCo
// (tests/dynamics/contact_dynamics_test.cc).
//
// Hidden state. MuJoCo carries two things across steps besides [q, q̇]: the solver's warm start
// (qacc_warmstart) and, for Eq. 6, the last constraint normal force Ω^N of each pair (used one
// substep late, since Ω of a substep is known only after its constraint solve). Both live in
// DynamicsMemory, which Step reads and updates, so f is a pure function of (x, u, θ, memory) and a
// linearization can replay an interval from the same memory (as mjd_transitionFD does).
//
// Threading: a ContactDynamics owns its mjData and is used by one thread at a time; the model is
// shared read-only (each planner worker holds its own copy, InsatPlanner::Worker).

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"
#include "core/dynamics/virtual_contact_model.h"

namespace insat {

struct ContactDynamicsOptions {
  int substeps = 10;                         ///< MuJoCo steps per control interval (dt = substeps·timestep)
  VirtualContactConstants virtual_contact;   ///< Eq. 4–5 shape constants
  double surface_band = 0.005;               ///< β [m] (Eq. 7): deeper penetration of a surface is not contact
  double touch_distance = 0.002;             ///< dist ≤ this [m] counts as touching a surface
  void Validate(double detection_range) const;
};

/// Hidden simulator state carried between intervals (see the header comment).
struct DynamicsMemory {
  Eigen::VectorXd qacc_warmstart;  ///< size N
  Eigen::VectorXd normal_force;    ///< Ω^N per candidate pair [N]
};

/// What happened during one control interval (worst over its substeps).
struct IntervalReport {
  double max_surface_penetration = 0.0;  ///< deepest penetration of a contact surface [m], ≥ 0
  bool collision = false;                ///< a robot geom penetrated a geom that is not a contact surface
  int collision_robot_geom = -1, collision_other_geom = -1;
  std::uint64_t surfaces_touched = 0;    ///< bit s: contact_surface_geoms()[s] touched (dist ≤ touch_distance)
  std::uint64_t surfaces_in_contact = 0; ///< bit s: contact_surface_geoms()[s] really in contact (dist ≤ 0)
  double max_velocity_ratio = 0.0;       ///< max |q̇|/q̇_lim over the joints at every substep's end
  double max_virtual_force = 0.0;        ///< largest |Γ| applied at one pair [N]
  double max_contact_normal_force = 0.0; ///< largest MuJoCo Ω^N at one pair [N]
  std::vector<char> pair_in_range;       ///< per candidate pair: reported within the detection range
  double nearest_pair_distance = std::numeric_limits<double>::infinity();  ///< smallest MuJoCo dist of a candidate pair's contact [m] (∞: none in range)
  std::vector<char> pair_in_contact;     ///< per candidate pair (robot geom, surface geom): really in contact (dist ≤ 0)
  bool numerical_error = false;          ///< MuJoCo flagged a bad ctrl/qacc/qpos/qvel (state then invalid)
  std::string warning;                   ///< MuJoCo's warning text when numerical_error
};

class ContactDynamics {
 public:
  /// `model` must be `scenario`'s model or a copy of it (same sizes); it is shared read-only.
  ContactDynamics(std::shared_ptr<const Scenario> scenario, std::shared_ptr<const mjModel> model,
                  const ContactDynamicsOptions& options = {});
  /// Uses the scenario's own model.
  explicit ContactDynamics(std::shared_ptr<const Scenario> scenario, const ContactDynamicsOptions& options = {});

  ContactDynamics(const ContactDynamics&) = delete;
  ContactDynamics& operator=(const ContactDynamics&) = delete;
  ContactDynamics(ContactDynamics&&) = default;

  int dof() const { return n_; }
  int state_size() const { return 2 * n_; }
  int num_pairs() const { return static_cast<int>(pairs_.size()); }
  int num_virtual_parameters() const { return kVirtualParametersPerPair * num_pairs(); }
  double timestep() const { return model_->opt.timestep; }
  double control_interval() const { return options_.substeps * model_->opt.timestep; }  ///< dt [s]
  const ContactDynamicsOptions& options() const { return options_; }
  const Scenario& scenario() const { return *scenario_; }
  const std::shared_ptr<const Scenario>& shared_scenario() const { return scenario_; }
  const mjModel& model() const { return *model_; }
  const std::shared_ptr<const mjModel>& shared_model() const { return model_; }
  mjData& data() { return *data_; }

  /// Memory for the first interval of a trajectory: zero warm start, zero Ω^N.
  DynamicsMemory InitialMemory() const;

  /// One control interval. x: size 2N [q; q̇]; u: size N [N·m]; theta: num_pairs() entries, or
  /// empty for all-zero. Updates `memory` and writes x_next (size 2N). `report` may be null.
  void Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, std::span<const VirtualContactParameters> theta,
            DynamicsMemory& memory, Eigen::VectorXd& x_next, IntervalReport* report = nullptr);

 private:
  // Adds the generalized virtual force J_Γᵀ Γ to qfrc_applied at the state in data() after
  // mj_step1; returns the largest |Γ| of a pair.
  double AccumulateVirtualForces(std::span<const VirtualContactParameters> theta, const Eigen::VectorXd& normal_force,
                                 IntervalReport* report);
  void RecordContacts(DynamicsMemory& memory, IntervalReport* report);
  int PairIndex(int geom1, int geom2) const { return pair_lookup_[geom1 * model_->ngeom + geom2]; }

  std::shared_ptr<const Scenario> scenario_;
  std::shared_ptr<const mjModel> model_;
  ContactDynamicsOptions options_;
  MjDataPtr data_;
  int n_ = 0;
  std::vector<ContactPair> pairs_;
  std::vector<int> pair_lookup_;      // ngeom × ngeom → pair index or -1 (both orders)
  std::vector<int> surface_index_;    // geom → index in contact_surface_geoms or -1
  // Scratch, sized once.
  std::vector<int> nearest_contact_;  // per pair: index of its closest contact this substep
  std::vector<mjtNum> jacp_;          // 3 × N
};

/// States and reports of a rollout: x[0] = x0, x[i+1] = f(x[i], u[i], θ[i]).
struct RolloutResult {
  std::vector<Eigen::VectorXd> x;          ///< T+1 states [q; q̇]
  std::vector<Eigen::VectorXd> u;          ///< the torques applied, one per interval rolled out [N·m]
  std::vector<IntervalReport> reports;     ///< T interval reports
  std::vector<DynamicsMemory> memory;      ///< T memories at the start of each interval (if recorded)
  int numerical_error_interval = -1;       ///< first interval with a numerical error, or -1
  int stopped_interval = -1;               ///< the interval after which a stop test ended the rollout, or -1
  int intervals = 0;                       ///< T the rollout was asked for (x has fewer states if it ended early)
};

/// Asked after interval i (x[i + 1] and reports[i] just computed): true ends the rollout there.
using RolloutStopTest = std::function<bool(const RolloutResult& rollout, int interval)>;

/// The torque of interval i from the state x_i that the rollout reached (a feedback law; an open-loop
/// sequence ignores x_i).
using ControlLaw = std::function<Eigen::VectorXd(int interval, const Eigen::VectorXd& x)>;

/// Rolls out `intervals` intervals from x0 with zero initial memory, interval i applying law(i, x_i)
/// (RolloutResult::u); theta, record_memory and stop as below.
RolloutResult Rollout(ContactDynamics& dynamics, const Eigen::VectorXd& x0, int intervals, const ControlLaw& law,
                      const std::vector<std::vector<VirtualContactParameters>>& theta = {}, bool record_memory = false,
                      const RolloutStopTest& stop = {});

/// Rolls out T = u.size() intervals from x0 with zero initial memory (open loop). `theta` is empty (no
/// virtual forces) or has T entries of num_pairs() parameters each. With `stop`, the rollout ends
/// early where it says so (RolloutResult::stopped_interval; x then has fewer than T + 1 states).
RolloutResult Rollout(ContactDynamics& dynamics, const Eigen::VectorXd& x0, const std::vector<Eigen::VectorXd>& u,
                      const std::vector<std::vector<VirtualContactParameters>>& theta = {}, bool record_memory = false,
                      const RolloutStopTest& stop = {});

/// [q; q̇] of a State.
Eigen::VectorXd StackState(const State& x);

/// The same scenario and options on a copy of `dynamics`' model with MuJoCo's contacts disabled
/// (mjDSBL_CONTACT): the free-space dynamics, e.g. for tracking gains that do not see contacts.
std::unique_ptr<ContactDynamics> MakeFreeSpaceDynamics(const ContactDynamics& dynamics);

}  // namespace insat
