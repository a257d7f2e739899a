#pragma once
// A sampling static path search for INSAT's heuristic: a bidirectional RRT over the configurations
// that Lattice::Evaluate accepts (limits, collision, contact projection, static torque), with
// constrained extension as in CBiRRT (Berenson et al., ICRA 2009, the paper's ref. [10]): a tree
// grows towards a sample in straight joint-space steps, and every step is checked and, where it
// presses into a contact surface or hangs just above one, projected onto the surface band X^S
// (Lattice::EvaluateOrSnap). A step is kept when it is a valid configuration whose projection moved
// it little.
//
// Why: the lattice search (FindStaticPath) moves one joint by δ per step. A long arm entering a
// narrow passage (hyper9_tube_step: a 1 m, 9-joint arm sliding its tip into a 0.35 m high tube)
// needs many joints turning together by small amounts, which single-joint lattice steps can only
// approximate with large sweeps of the tip. Straight steps in joint space are coordinated motions.
//
// The result is a StaticPath like FindStaticPath's: start … goal, statically feasible nodes at most
// `spacing` apart (max-norm), for the experience-graph heuristic and INSAT's path successors. It is
// no dynamic plan: INSAT's trajectory optimization and MuJoCo validation decide every edge.
//
// Deterministic: the samples come from a fixed-seed generator and the search is serial, so the path
// depends on the scenario and the options alone (never on timing or the thread count).

#include <cstdint>
#include <functional>

#include <mujoco/mujoco.h>

#include "core/search/lattice.h"

namespace insat {

struct StaticRrtOptions {
  double step = 0.05;             ///< [rad] max-norm of one extension step
  int max_samples = 20000;        ///< samples (each extends one tree and connects the other)
  int max_extension_steps = 40;   ///< steps of one extension towards a sample (connections: unlimited)
  double snap_distance = 0.03;    ///< [m] a free-space step that fails the torque check is put down
                                  ///< on a surface this near (0: never)
  double max_projection = 0.1;    ///< [rad] max-norm: a step moved farther than this by its projection fails
  /// A step whose static torque (free space; braced in contact) needs more than this fraction of a
  /// limit fails (a free-space one is first put down on a surface within snap_distance): a path
  /// along the torque limit leaves its edges no torque to accelerate with, and touching down from a
  /// hold at the limit is the edge the trajectory optimizer cannot make.
  double max_torque_ratio = 0.95;
  int shortcut_attempts = 300;    ///< random shortcuts tried on the path found
  double spacing = 0.2;           ///< [rad] max-norm between consecutive nodes of the returned path
                                  ///< (InsatPlanner uses its lattice resolution δ)
  std::uint64_t seed = 1;         ///< the sampler's seed
  void Validate() const;
};

/// The bidirectional constrained RRT from the lattice's start to its goal (see the file comment).
/// Outcome kFound with the path; kBudget after max_samples; kStopped when `stop` says so (checked
/// every sample). `expansions` counts samples, `evaluations` the Lattice checks.
StaticPath FindStaticPathRrt(const Lattice& lattice, mjData& scratch, const StaticRrtOptions& options,
                             const std::function<bool()>& stop = {});

}  // namespace insat
