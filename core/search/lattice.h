#pragma once
// The low-dimensional graph of INSAT (paper Sec. V-A): joint angles on a lattice of resolution δ
// around the start, 2N successors (±δ per joint), every new node checked for joint limits, collision,
// contact (Eq. 7, with the projection of paper Fig. 3) and static torque limits (free space: gravity
// compensation with the payload; in contact: the bracing check of core/dynamics/static_torque.h).
//
// Contact projection: a configuration that penetrates a contact surface deeper than β is pushed back
// out along the contact normals (least-norm joint steps, δq = J_nᵀ (J_n J_nᵀ + λI)⁻¹ (d* − d), d* =
// −β/2 the middle of the band) until it lies in the surface band X^S: it becomes a contact
// configuration. Penetrating any geom that is not a contact surface discards the configuration.
//
// Thread-safety: a Lattice is immutable after construction and may be shared; every call takes the
// caller's mjData as scratch (one per thread).

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "core/dynamics/scenario.h"
#include "core/dynamics/static_torque.h"

namespace insat {

struct LatticeOptions {
  double resolution = 0.2;        ///< δ [rad] per joint
  double surface_band = 0.005;    ///< β [m] (Eq. 7); keep equal to ContactDynamicsOptions::surface_band
  int projection_iterations = 25; ///< Gauss–Newton steps of the contact projection
  double projection_max_step = 0.1;  ///< [rad] max-norm of one projection step
  /// [rad] max-norm: a projection that moves the configuration farther than this from the raw
  /// successor fails (0: no bound)
  double max_projection_distance = 0.0;
  BracingOptions bracing;         ///< the in-contact static check (its touch_distance defines "in contact")
  /// A node must be held (gravity, braced where it touches a surface) within this fraction of every
  /// torque limit; the planner sets its torque headroom here (InsatOptions::torque_headroom).
  double torque_fraction = 1.0;
  /// Also the 2(N−1) successors q ± δ·(e_j − e_{j+1}) of neighbouring joints: for a chain of parallel
  /// axes, a step that turns one link and turns the next one back translates the rest of the arm
  /// (by δ times the link's length) without turning it, the fine coordinated motion of a long arm in
  /// a narrow passage that single-joint steps cannot make without sweeping the tip far.
  bool neighbour_pair_successors = false;
  void Validate() const;
};

/// Why a configuration is not a node of the graph (kValid: it is).
enum class LatticeVerdict { kValid, kJointLimit, kCollision, kProjectionFailed, kTorqueLimit };
std::string_view ToString(LatticeVerdict verdict);

struct LatticeConfiguration {
  Eigen::VectorXd q;                 ///< the configuration (projected onto X^S if it penetrated)
  LatticeVerdict verdict = LatticeVerdict::kValid;
  std::string reason;                ///< why not valid, in words
  bool projected = false;            ///< the contact projection moved it
  bool in_contact = false;           ///< touches a contact surface (dist ≤ bracing.touch_distance)
  double max_penetration = 0.0;      ///< deepest contact-surface penetration after projection [m]
  double torque_ratio = 0.0;         ///< static max |u|/τ_lim (braced when in contact)
  bool valid() const { return verdict == LatticeVerdict::kValid; }
};

class Lattice {
 public:
  using Cell = std::vector<int>;  ///< integer coordinates k: q ≈ q_start + δ·k

  Lattice(std::shared_ptr<const Scenario> scenario, const LatticeOptions& options = {});

  const LatticeOptions& options() const { return options_; }
  const Scenario& scenario() const { return *scenario_; }

  /// The lattice cell of q (nearest lattice point).
  Cell CellOf(const Eigen::VectorXd& q) const;
  /// The 2N raw successors q ± δ·e_j, in the fixed order +e_0, −e_0, +e_1, −e_1, …; with
  /// neighbour_pair_successors then q ± δ·(e_j − e_{j+1}), j = 0 … N−2, in the same order.
  std::vector<Eigen::VectorXd> Successors(const Eigen::VectorXd& q) const;
  /// Joint limits, collision, contact projection and static torque at q.
  LatticeConfiguration Evaluate(const Eigen::VectorXd& q, mjData& scratch) const;
  /// Evaluate, and where q is in free space with a static torque ratio above `max_torque_ratio` (or
  /// fails the torque check) while a contact surface lies within `reach` [m] of the robot: q moved
  /// onto that nearest surface first (least-norm joint steps along its normal, like the projection,
  /// to the middle of the band), then Evaluate of the result — the arm put down on the surface it
  /// hangs just above, so it can be braced there (returned where that is valid, with `projected`;
  /// otherwise the first verdict). Used by the sampling static path search (core/search/static_rrt.h), whose
  /// straight steps leave a sliding contact as often as they press into it. `reach` 0: Evaluate.
  LatticeConfiguration EvaluateOrSnap(const Eigen::VectorXd& q, mjData& scratch, double reach,
                                      double max_torque_ratio = 1.0) const;
  /// The gradients d(dist)/dq (rows) of the robot's contacts with the surfaces at q within the touch
  /// distance (bracing.touch_distance): a joint step in their null space keeps every such contact
  /// (core/dynamics/surface_contacts.h).
  Eigen::MatrixXd SurfaceContactGradients(const Eigen::VectorXd& q, mjData& scratch) const;
  /// h(q) = ‖q − q_goal‖ (paper Sec. V-A).
  double Heuristic(const Eigen::VectorXd& q) const;
  /// Within one lattice step of the goal (max-norm ≤ δ): the next segment targets x^G exactly.
  bool NearGoal(const Eigen::VectorXd& q) const;

 private:
  struct Contacts {
    double deepest_surface = 0.0;  ///< most negative dist with a surface (0 if none penetrate)
    bool collision = false;
    std::string collision_name;
    bool touching = false;
  };
  /// q into d (at rest) and its kinematics and contacts (mj_fwdPosition).
  void Pose(const Eigen::VectorXd& q, mjData& d) const;
  /// q += step, scaled down to projection_max_step (max-norm); false if the step is not finite.
  bool TakeStep(Eigen::VectorXd& q, Eigen::VectorXd step) const;
  Contacts Inspect(const Eigen::VectorXd& q, mjData& d) const;
  bool Project(Eigen::VectorXd& q, mjData& d) const;
  /// Moves q so that its robot–surface pair nearest within `reach` lies in the band (EvaluateOrSnap).
  bool Snap(Eigen::VectorXd& q, mjData& d, double reach) const;

  std::shared_ptr<const Scenario> scenario_;
  LatticeOptions options_;
};

/// A path over the lattice between statically feasible nodes (no dynamics), found by weighted A*
/// with g = joint-space path length and h = ‖q − q_goal‖ (FindStaticPath).
struct StaticPath {
  enum class Outcome { kFound, kExhausted, kBudget, kStopped } outcome = Outcome::kBudget;
  std::vector<Eigen::VectorXd> q;  ///< start … a node within one step of the goal, then q_goal
  std::vector<double> cost_to_go;  ///< path length from q[k] to the goal [rad]
  int expansions = 0;
  int evaluations = 0;  ///< Lattice::Evaluate calls (lattice points are evaluated once)
  double seconds = 0.0;
  /// Experience-graph heuristic (Phillips et al., RSS 2012): min_k (inflation·‖q − q_k‖ + cost_to_go_k).
  double Heuristic(const Eigen::VectorXd& q, double inflation) const;
  /// The index of the path node nearest q (Euclidean; the first of equals).
  size_t Nearest(const Eigen::VectorXd& q) const;
  /// Joint-space path length from each node of a path to its end (cost_to_go of that path).
  static std::vector<double> CostToGo(const std::vector<Eigen::VectorXd>& q);
};

/// Weighted A* over the lattice with Lattice::Evaluate as the only check (limits, collision,
/// projection, static torque): whether, and how, the goal is connected to the start by statically
/// feasible configurations. Stops after max_expansions or when `stop` says so (checked every 256).
/// `contact_cost` [rad] is added to every step that ends in contact with a surface (0: path length
/// alone): where free space and contact both connect, it prefers free space (sliding and pivoting
/// edges are the hardest for the trajectory optimizer), where only contact does, it still uses it.
///
/// `direction` kBackward searches from the goal towards the start (on a lattice anchored at the goal,
/// h = ‖q − q_start‖) and returns the path reversed, start … goal, like kForward. Where the goal lies
/// in a narrow passage (a tube the arm must lie in) the forward search fills the wide space in front
/// of the passage's mouth, while the backward one starts in the passage, where few successors are
/// valid, and leaves it along the way that works.
enum class SearchDirection { kForward, kBackward };
StaticPath FindStaticPath(const Lattice& lattice, mjData& scratch, double epsilon, int max_expansions,
                          const std::function<bool()>& stop = {}, double contact_cost = 0.0,
                          SearchDirection direction = SearchDirection::kForward);

}  // namespace insat
