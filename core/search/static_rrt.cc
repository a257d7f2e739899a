#include "core/search/static_rrt.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

namespace insat {

void StaticRrtOptions::Validate() const {
  if (!(step > 0.0) || !std::isfinite(step)) throw std::invalid_argument("StaticRrtOptions: step must be > 0");
  if (max_samples < 1 || max_extension_steps < 1) {
    throw std::invalid_argument("StaticRrtOptions: max_samples and max_extension_steps must be >= 1");
  }
  if (!(snap_distance >= 0.0) || !(max_projection > 0.0)) {
    throw std::invalid_argument("StaticRrtOptions: snap_distance must be >= 0 and max_projection > 0");
  }
  if (!(max_torque_ratio > 0.0 && max_torque_ratio <= 1.0)) throw std::invalid_argument("StaticRrtOptions: max_torque_ratio must be in (0, 1]");
  if (shortcut_attempts < 0) throw std::invalid_argument("StaticRrtOptions: shortcut_attempts must be >= 0");
  if (!(spacing >= step)) throw std::invalid_argument("StaticRrtOptions: spacing must be >= step");
}

namespace {

struct Tree {
  std::vector<Eigen::VectorXd> q;
  std::vector<int> parent;
  int Add(Eigen::VectorXd x, int p) {
    q.push_back(std::move(x));
    parent.push_back(p);
    return static_cast<int>(q.size()) - 1;
  }
  int Nearest(const Eigen::VectorXd& x) const {
    int best = 0;
    double d_best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < q.size(); ++i) {
      const double d = (q[i] - x).squaredNorm();
      if (d < d_best) {
        d_best = d;
        best = static_cast<int>(i);
      }
    }
    return best;
  }
  /// Root … i.
  std::vector<Eigen::VectorXd> PathTo(int i) const {
    std::vector<Eigen::VectorXd> out;
    for (int a = i; a >= 0; a = parent[static_cast<size_t>(a)]) out.push_back(q[static_cast<size_t>(a)]);
    std::reverse(out.begin(), out.end());
    return out;
  }
};

double MaxNorm(const Eigen::VectorXd& v) { return v.cwiseAbs().maxCoeff(); }

class Search {
 public:
  Search(const Lattice& lattice, mjData& scratch, const StaticRrtOptions& options, StaticPath& stats)
      : lattice_(lattice), scratch_(scratch), options_(options), stats_(stats) {}

  /// One constrained step from `from` towards `to` (reaching it where it is within one step).
  std::optional<Eigen::VectorXd> Step(const Eigen::VectorXd& from, const Eigen::VectorXd& to) {
    const Eigen::VectorXd dir = to - from;
    const double m = MaxNorm(dir);
    const Eigen::VectorXd next = m <= options_.step ? to : Eigen::VectorXd(from + dir * (options_.step / m));
    const LatticeConfiguration c = lattice_.EvaluateOrSnap(next, scratch_, options_.snap_distance, options_.max_torque_ratio);
    ++stats_.evaluations;
    if (!c.valid() || c.torque_ratio > options_.max_torque_ratio) return std::nullopt;
    if (MaxNorm(c.q - next) > options_.max_projection) return std::nullopt;
    // The projection must not undo the step: the node gets nearer the target.
    if ((c.q - to).norm() >= (from - to).norm() - 1e-3 * options_.step && MaxNorm(c.q - to) > 1e-9) return std::nullopt;
    return c.q;
  }

  /// Grows `tree` from its node nearest `target` towards it, at most `max_steps` steps. Returns the
  /// last node added (or the nearest node if none) and whether it is `target`.
  std::pair<int, bool> Extend(Tree& tree, const Eigen::VectorXd& target, int max_steps) {
    int i = tree.Nearest(target);
    if (MaxNorm(tree.q[static_cast<size_t>(i)] - target) <= 1e-9) return {i, true};
    for (int k = 0; k < max_steps; ++k) {
      std::optional<Eigen::VectorXd> next = Step(tree.q[static_cast<size_t>(i)], target);
      if (!next) return {i, false};
      const bool reached = MaxNorm(*next - target) <= 1e-9;
      i = tree.Add(std::move(*next), i);
      if (reached) return {i, true};
    }
    return {i, false};
  }

  /// The straight constrained motion from a to b (its nodes after a, b last), if it reaches b.
  std::optional<std::vector<Eigen::VectorXd>> Straight(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    std::vector<Eigen::VectorXd> out;
    Eigen::VectorXd q = a;
    const int limit = static_cast<int>(std::ceil(4.0 * MaxNorm(b - a) / options_.step)) + 4;
    for (int k = 0; k < limit; ++k) {
      std::optional<Eigen::VectorXd> next = Step(q, b);
      if (!next) return std::nullopt;
      q = *next;
      out.push_back(q);
      if (MaxNorm(q - b) <= 1e-9) return out;
    }
    return std::nullopt;
  }

 private:
  const Lattice& lattice_;
  mjData& scratch_;
  const StaticRrtOptions& options_;
  StaticPath& stats_;
};

double Length(const std::vector<Eigen::VectorXd>& q, size_t from, size_t to) {
  double length = 0.0;
  for (size_t k = from; k < to; ++k) length += (q[k + 1] - q[k]).norm();
  return length;
}

}  // namespace

StaticPath FindStaticPathRrt(const Lattice& lattice, mjData& scratch, const StaticRrtOptions& options,
                             const std::function<bool()>& stop) {
  options.Validate();
  const auto t0 = std::chrono::steady_clock::now();
  const Scenario& scenario = lattice.scenario();
  const JointLimits& limits = scenario.limits();
  StaticPath path;
  Search search(lattice, scratch, options, path);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto sample = [&] {
    Eigen::VectorXd q(scenario.dof());
    for (Eigen::Index j = 0; j < q.size(); ++j) q[j] = limits.q_min[j] + unit(rng) * (limits.q_max[j] - limits.q_min[j]);
    return q;
  };

  Tree from_start, from_goal;
  from_start.Add(scenario.start().q, -1);
  from_goal.Add(scenario.goal().q, -1);
  std::vector<Eigen::VectorXd> found;
  // RRT-Connect: extend one tree towards a sample, connect the other to the new node, swap.
  Tree* a = &from_start;
  Tree* b = &from_goal;
  for (int n = 0; n < options.max_samples && found.empty(); ++n) {
    if (stop && stop()) {
      path.outcome = StaticPath::Outcome::kStopped;
      break;
    }
    ++path.expansions;
    const Eigen::VectorXd target = sample();
    const size_t before = a->q.size();
    const auto [ia, reached_sample] = search.Extend(*a, target, options.max_extension_steps);
    if (a->q.size() > before) {
      const Eigen::VectorXd joint = a->q[static_cast<size_t>(ia)];
      const auto [ib, connected] = search.Extend(*b, joint, std::numeric_limits<int>::max());
      if (connected) {
        std::vector<Eigen::VectorXd> start_side = from_start.PathTo(a == &from_start ? ia : ib);
        std::vector<Eigen::VectorXd> goal_side = from_goal.PathTo(a == &from_goal ? ia : ib);
        found = std::move(start_side);
        for (size_t k = goal_side.size() - 1; k-- > 0;) found.push_back(goal_side[k]);  // the joint node once
      }
    }
    std::swap(a, b);
  }

  if (!found.empty()) {
    // Shortcuts: replace a stretch by the straight constrained motion between its ends.
    std::uniform_int_distribution<size_t> pick;
    for (int k = 0; k < options.shortcut_attempts && found.size() > 2; ++k) {
      if (stop && stop()) break;
      size_t i = pick(rng) % found.size(), j = pick(rng) % found.size();
      if (i > j) std::swap(i, j);
      if (j < i + 2) continue;
      std::optional<std::vector<Eigen::VectorXd>> straight = search.Straight(found[i], found[j]);
      if (!straight) continue;
      double length = (straight->front() - found[i]).norm();  // the straight motion's, found[i] … found[j]
      for (size_t k = 0; k + 1 < straight->size(); ++k) length += ((*straight)[k + 1] - (*straight)[k]).norm();
      if (length >= Length(found, i, j)) continue;
      std::vector<Eigen::VectorXd> shorter(found.begin(), found.begin() + static_cast<std::ptrdiff_t>(i) + 1);
      shorter.insert(shorter.end(), straight->begin(), straight->end());
      shorter.insert(shorter.end(), found.begin() + static_cast<std::ptrdiff_t>(j) + 1, found.end());
      found = std::move(shorter);
    }
    // Nodes at most `spacing` apart: from each kept node, the last one of the run within spacing
    // that the straight constrained motion from the kept node reaches (the steps between them are
    // then dropped; the motion between kept nodes is still a checked one).
    std::vector<Eigen::VectorXd> kept{found.front()};
    size_t k = 0;
    while (k + 1 < found.size()) {
      size_t last = k + 1;
      while (last + 1 < found.size() && MaxNorm(found[last + 1] - found[k]) <= options.spacing * (1.0 + 1e-9)) ++last;
      size_t next = last;
      while (next > k + 1 && !search.Straight(found[k], found[next])) --next;
      kept.push_back(found[next]);
      k = next;
    }
    path.q = std::move(kept);  // ends with the goal tree's root, q_goal
    path.cost_to_go = StaticPath::CostToGo(path.q);
    path.outcome = StaticPath::Outcome::kFound;
  } else if (path.outcome != StaticPath::Outcome::kStopped) {
    path.outcome = StaticPath::Outcome::kBudget;
  }
  path.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return path;
}

}  // namespace insat
