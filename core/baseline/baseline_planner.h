#pragma once
// The paper's baseline (Sec. VI: "a sequential combination of bi-directional RRT and direct
// collocation"), behind the same Planner interface as INSAT:
//   1. RRT-Connect (OMPL's, libompl-dev) in joint space, in which EVERY contact is a collision: a
//      configuration is valid only if no robot geom comes within collision_margin of any
//      environment geom, the contact surfaces included (MuJoCo's collision detection on a model
//      copy whose environment geoms carry that margin);
//   2. OMPL's path simplification (shortcuts, B-spline smoothing; validity kept) and a time
//      parameterization of the path: rest to rest on each straight segment, minimum jerk, peaking at
//      speed_fraction of the velocity and acceleration limits (the initial guess lies on the path);
//   3. direct collocation with Ipopt (core/baseline/collocation.h: minimum effort Σ dt‖u/u_lim‖², torque,
//      velocity, acceleration and joint-range bounds, knots kept in a tube around the path);
//      longer durations are tried while it is infeasible, narrower tubes (and finally the
//      time-parameterized path itself) when the optimum touches anything: the collocation has no
//      collision constraints of its own;
//      (torque limits lifted entirely: the feedback is clamped at 10 × u_lim)
//   4. the collocated torques replayed in plain MuJoCo through ValidateTrajectory, open loop, and,
//      if that does not validate, tracked with M(q)-PD feedback (the realized torques are then the
//      plan; the validator replays them open loop, which reproduces the tracked run exactly). The
//      replay must also stay out of contact. kSolved only for a plan that validates.
// It reports failure honestly: a start or goal in contact is kInvalidStart / kInvalidGoal (the
// baseline treats contact as collision; the message also says whether the configuration could be
// held in free space); a goal that cannot be held at rest within the torque limits, or a
// collocation that stays infeasible, is kNoPath naming the limit and by how much it is exceeded.
//
// Torque limits lifted (BaselineOptions::torque_limit_scale > 1 or +inf, the TRR comparison of
// paper Fig. 8): the collocation bounds |u| by scale·u_lim, the replay model does not clamp ctrl,
// and the plan is validated against the lifted torque limits (every other check unchanged); the
// result message and last_report() give max |u|/u_lim against the REAL limits, and
// PlanResult::validation.max_torque_ratio is that real ratio.
//
// Threading: a BaselinePlanner is a single-thread object (Plan runs on the caller's thread; OMPL's
// validity checker is called from it only). Deterministic for a given seed.

#include <memory>
#include <string>

#include "core/baseline/collocation.h"
#include "core/dynamics/contact_dynamics.h"
#include "core/plan/planner.h"
#include "core/optimization/trajectory_validator.h"

namespace insat {

struct BaselineOptions {
  // ---- RRT-Connect (OMPL) ----
  double rrt_range = 0.5;              ///< max extension [rad, L2]; 0: OMPL's default (0.2 × space extent: several rad
                                       ///< for the Gen3, too long for the shelf's confinement)
  double rrt_time = 10.0;              ///< [s] the RRT's share of the time (the rest is the collocation's)
  /// The RRT samples the box spanned by start and goal, widened by this [rad] per joint (within the
  /// joint range; +inf: the whole range). The Gen3's ±2π joints otherwise make paths wander.
  double sampling_padding = 1.5;
  double collision_check_step = 0.02;  ///< [rad, L2] resolution of motion checks
  double collision_margin = 0.005;     ///< [m] a robot geom within this of ANY environment geom is in collision
  unsigned seed = 1;                   ///< seed of the RRT's, sampler's and simplifier's random numbers
  double simplify_time = 2.0;          ///< [s] OMPL PathSimplifier::simplify (0: no simplification)
  /// kRefuse (the paper's baseline): a start or goal touching anything is refused. kAllowResting:
  /// the start and goal may rest on contact surfaces (within the band β, as the keyframes do), and
  /// configurations within endpoint_radius of them may touch those same surfaces, never pressing
  /// deeper than at the endpoint (+0.5 mm): for the TRR
  /// comparison on scenarios whose keyframes rest on a surface. Elsewhere contact stays collision.
  enum class EndpointContact { kRefuse, kAllowResting };
  EndpointContact endpoint_contact = EndpointContact::kRefuse;
  double endpoint_radius = 0.15;       ///< [rad, max-norm]

  // ---- time parameterization and collocation ----
  double speed_fraction = 0.5;         ///< the initial guess peaks at this fraction of the velocity limits
  double min_duration = 1.0;           ///< [s] of the motion (before the goal hold)
  double max_duration = 40.0;          ///< [s] no longer durations are tried (the first is what the path needs)
  int duration_retries = 3;            ///< longer durations tried while the collocation is infeasible ...
  double duration_growth = 1.5;        ///< ... each this factor longer
  double tube = 0.25;                  ///< [rad] knots stay within this of the time-parameterized path
  int tube_retries = 2;                ///< narrower tubes (÷4 each) when the optimum touches something; after
                                       ///< them the path itself, time-parameterized, without optimization
  double torque_limit_scale = 1.0;     ///< 1: the real limits; > 1 or +inf: lifted (see the header comment)
  CollocationOptions collocation;      ///< its torque_scale is set from torque_limit_scale
  // ---- replay ----
  double tracking_frequency = 10.0;    ///< [rad/s] PD bandwidth of the tracked replay (M(q)-scaled, critically damped)
  int goal_hold_intervals = 5;         ///< the plan holds x^G this many intervals (as INSAT's)
  ContactDynamicsOptions dynamics;     ///< control interval dt = substeps × timestep, β
  ValidationOptions validation;
  void Validate() const;
};

/// What the last Plan call did (for messages, benchmarks and the TRR comparison).
struct BaselineReport {
  bool rrt_solved = false;
  double rrt_seconds = 0.0, simplify_seconds = 0.0, collocation_seconds = 0.0;
  int rrt_tree_states = 0;             ///< states in both RRT-Connect trees
  int path_states_raw = 0, path_states = 0;  ///< waypoints before / after simplification
  double path_length = 0.0;            ///< [rad, L2] after simplification
  int collocations = 0;                ///< Ipopt solves
  double duration = 0.0;               ///< [s] of the last collocated motion (without the hold)
  std::string replay;                  ///< "open-loop" or "tracked" (solved only)
  double max_torque_ratio = 0.0;       ///< max |u|/u_lim against the REAL limits (returned plan, else last collocation)
  int worst_torque_joint = -1;
  double torque_limit_scale = 1.0;
};

/// The model the baseline's plans are replayed and validated on: the scenario's, with MuJoCo's ctrl
/// clamping off where the torque limits are lifted, and the contact surfaces' detection margin
/// (Scenario adds contact_detection_range to their margin and gap, for the virtual contact model the
/// baseline does not use) cut to options.dynamics.touch_distance, margin − gap (where MuJoCo's contact
/// constraint starts) unchanged, so MuJoCo's contact dynamics are the same; but MuJoCo 2.2's box–box collider, run on
/// boxes up to 8 cm apart, returns phantom contacts as deep as a box is wide for nearly parallel faces
/// (google-deepmind/mujoco#3476, fixed upstream in 2026): one ejected the payload from the shelf in
/// a lifted gen3_shelf_to_table replay (docs/results.md).
MjModelPtr BaselineReplayModel(const Scenario& scenario, const BaselineOptions& options);

class BaselinePlanner final : public Planner {
 public:
  explicit BaselinePlanner(std::shared_ptr<const Scenario> scenario, const BaselineOptions& options = {});
  ~BaselinePlanner() override;
  BaselinePlanner(const BaselinePlanner&) = delete;
  BaselinePlanner& operator=(const BaselinePlanner&) = delete;

  PlanResult Plan(const StopCondition& stop = {}, const ProgressCallback& progress = {}) override;

  const BaselineReport& last_report() const { return report_; }
  const BaselineOptions& options() const { return options_; }

 private:
  struct Impl;
  std::shared_ptr<const Scenario> scenario_;
  BaselineOptions options_;
  BaselineReport report_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace insat
