#pragma once
// A planning scenario: one MJCF file (robot + environment + payload) in the scenario file
// contract of DESIGN.md §4, loaded and validated once.
//
// Contract (checked by Scenario::Load, every violation is a ScenarioError naming the file):
//  - loads with plain MuJoCo; only hinge joints, nq == nv == nu; every joint limited;
//  - one motor actuator per joint in joint order, gear 1, ctrllimited, symmetric ctrlrange = the
//    joint's torque limit [N·m];
//  - keyframes `start` and `goal` (qpos, qvel) inside the joint limits and velocity limits;
//  - custom numerics `insat_velocity_limit` [rad/s] and `insat_acceleration_limit` [rad/s²],
//    one positive value per joint; custom text `insat_contact_surfaces`: the environment geoms the
//    robot may brace on (any other environment geom penetrated is a collision);
//  - optional custom text `insat_payload_body` naming the payload body (welded to the robot).
//
// The loaded model is immutable and shared (shared_ptr<const mjModel>); workers take their own
// copy. Loading sets margin = gap = ScenarioOptions::contact_detection_range on the contact
// surface geoms, so that near contacts (0 < dist < range) are reported by MuJoCo's collision
// detection for the virtual contact model while producing no contact force: the physics of the
// loaded model equals that of the file.
//
// Thread safety: a Scenario is immutable after construction; all const methods are safe from any
// thread.

#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

namespace insat {

/// An error in a scenario file or in a state given for it; the message names the file.
class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Full-D planning state x = [q, q̇] (paper Sec. III). q: size N, rad; qd: size N, rad/s.
struct State {
  Eigen::VectorXd q;
  Eigen::VectorXd qd;
  /// The torque applied over the interval that reached this state (a trajectory's final state: its
  /// last torque), or empty where none is known (a start at rest). A trajectory from this state
  /// takes its first torque step from it (ValidationOptions::torque_step_limit).
  Eigen::VectorXd torque = {};
};

/// Per-joint limits of the robot (all vectors of size N).
struct JointLimits {
  Eigen::VectorXd q_min, q_max;    ///< joint range [rad]
  Eigen::VectorXd velocity;        ///< |q̇| ≤ velocity [rad/s]
  Eigen::VectorXd acceleration;    ///< |q̈| ≤ acceleration [rad/s²]
  Eigen::VectorXd torque;          ///< |u| ≤ torque [N·m]
};

/// A candidate pair of the virtual contact model: a robot geom against a contact surface geom.
struct ContactPair {
  int robot_geom = -1;
  int surface_geom = -1;
};

struct ScenarioOptions {
  /// Distance [m] up to which robot–surface proximity is reported (geom margin = gap).
  double contact_detection_range = 0.08;
  void Validate() const;
};

class Scenario {
 public:
  /// Loads and validates a scenario file. Throws ScenarioError (naming the file) on any problem.
  static Scenario Load(const std::filesystem::path& file, const ScenarioOptions& options = {});

  /// Loads MJCF text (e.g. received inline over LCM). `name` labels errors; relative <include>s
  /// are resolved against `include_directory`.
  static Scenario LoadFromString(const std::string& xml, const std::string& name,
                                 const std::filesystem::path& include_directory,
                                 const ScenarioOptions& options = {});

  /// A copy whose payload body has mass `kg` (inertia scaled with it; 0 removes the payload).
  /// Throws ScenarioError if the scenario has no payload body or kg is negative / not finite.
  Scenario WithPayloadMass(double kg) const;

  /// A copy whose body `body` has its mass and inertia scaled by `scale` (> 0, finite).
  Scenario WithBodyMassScale(int body, double scale) const;

  /// A copy with every friction coefficient scaled by `scale` (sliding, torsional and rolling, of every
  /// geom and explicit contact pair: MuJoCo's contact friction is the larger of the two geoms', so
  /// each contact's friction scales by `scale`). Throws ScenarioError unless scale is finite and > 0.
  Scenario WithFrictionScale(double scale) const;

  /// A copy with other start and/or goal states, validated like the keyframes.
  Scenario WithStartGoal(const std::optional<State>& start, const std::optional<State>& goal) const;

  const std::string& name() const { return name_; }
  const std::string& source() const { return source_; }  ///< file path or label
  const mjModel& model() const { return *model_; }
  std::shared_ptr<const mjModel> shared_model() const { return model_; }
  const ScenarioOptions& options() const { return options_; }

  int dof() const { return dof_; }  ///< N: joints = actuators
  const JointLimits& limits() const { return limits_; }
  const State& start() const { return start_; }
  const State& goal() const { return goal_; }
  const std::vector<std::string>& joint_names() const { return joint_names_; }

  /// Environment geoms the robot may brace on (paper: the obstacle surface X^S).
  const std::vector<int>& contact_surface_geoms() const { return surface_geoms_; }
  /// Geoms attached to moving bodies (robot links and payload).
  const std::vector<int>& robot_geoms() const { return robot_geoms_; }
  /// Robot geom × contact surface pairs that MuJoCo's collision filter lets collide.
  const std::vector<ContactPair>& contact_pairs() const { return contact_pairs_; }
  bool is_robot_geom(int geom) const;
  bool is_contact_surface(int geom) const;

  std::optional<int> payload_body() const { return payload_body_; }
  /// Payload mass [kg] (0 without a payload body).
  double payload_mass() const;

  /// Throws ScenarioError unless `x` has size N, is finite, and lies within joint (and, when
  /// `check_velocity`, velocity) limits. `what` names the state in the message ("start", ...).
  void ValidateState(const State& x, const std::string& what, bool check_velocity = true) const;

 private:
  Scenario() = default;
  static Scenario FromModel(std::shared_ptr<mjModel> model, std::string source,
                            const ScenarioOptions& options);
  [[noreturn]] void Fail(const std::string& problem) const;
  Scenario ScaledBodyMass(int body, double scale) const;

  std::string name_, source_;
  ScenarioOptions options_;
  std::shared_ptr<const mjModel> model_;
  int dof_ = 0;
  JointLimits limits_;
  State start_, goal_;
  std::vector<std::string> joint_names_;
  std::vector<int> surface_geoms_, robot_geoms_;
  std::vector<ContactPair> contact_pairs_;
  std::vector<char> geom_is_robot_, geom_is_surface_;
  std::optional<int> payload_body_;
};

/// Where a scenario named on a command line or in a task is: `name` as given (relative to the working
/// directory), then, for a relative name, in each of `directories` as given and with ".xml" appended
/// ("planar_ledge" → DIR/planar_ledge.xml). `tried` lists every candidate, in order, for the message
/// of a name that is nowhere.
struct ScenarioLookup {
  std::optional<std::filesystem::path> file;  ///< the first candidate that is a regular file, as found (lexically normal)
  std::vector<std::filesystem::path> tried;
  std::string Tried() const;                  ///< the candidates, comma-separated
};
ScenarioLookup FindScenarioFile(const std::string& name, const std::vector<std::filesystem::path>& directories);

/// Where the robots/ and scenarios/ this program came with are: $INSAT_DATA_DIR if set; else the
/// installation's share/insat, found from the running executable (<prefix>/bin/../share/insat, so an
/// installed tree may be moved); else the source tree's configs/ (a program run from its build folder).
std::filesystem::path DataDirectory();
/// DataDirectory()/"scenarios": where a scenario name (planar_ledge) is looked up by default.
std::filesystem::path DefaultScenarioDirectory();

}  // namespace insat
