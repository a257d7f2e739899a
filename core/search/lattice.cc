#include "core/search/lattice.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <limits>
#include <map>
#include <queue>
#include <tuple>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/surface_contacts.h"

namespace insat {

void LatticeOptions::Validate() const {
  if (!(resolution > 0.0) || !std::isfinite(resolution)) throw std::invalid_argument("LatticeOptions: resolution must be > 0");
  if (!(surface_band > 0.0)) throw std::invalid_argument("LatticeOptions: surface_band (beta) must be > 0");
  if (projection_iterations < 1) throw std::invalid_argument("LatticeOptions: projection_iterations must be >= 1");
  if (!(projection_max_step > 0.0)) throw std::invalid_argument("LatticeOptions: projection_max_step must be > 0");
  if (!(max_projection_distance >= 0.0)) throw std::invalid_argument("LatticeOptions: max_projection_distance must be >= 0");
  if (!(torque_fraction > 0.0 && torque_fraction <= 1.0)) throw std::invalid_argument("LatticeOptions: torque_fraction must be in (0, 1]");
}

std::string_view ToString(LatticeVerdict verdict) {
  switch (verdict) {
    case LatticeVerdict::kValid: return "valid";
    case LatticeVerdict::kJointLimit: return "joint limit";
    case LatticeVerdict::kCollision: return "collision";
    case LatticeVerdict::kProjectionFailed: return "contact projection failed";
    case LatticeVerdict::kTorqueLimit: return "static torque limit";
  }
  return "unknown";
}

Lattice::Lattice(std::shared_ptr<const Scenario> scenario, const LatticeOptions& options)
    : scenario_(std::move(scenario)), options_(options) {
  if (!scenario_) throw std::invalid_argument("Lattice: null scenario");
  options_.Validate();
}

Lattice::Cell Lattice::CellOf(const Eigen::VectorXd& q) const {
  const Eigen::VectorXd& q0 = scenario_->start().q;
  Cell cell(static_cast<size_t>(q.size()));
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    cell[static_cast<size_t>(j)] = static_cast<int>(std::lround((q[j] - q0[j]) / options_.resolution));
  }
  return cell;
}

std::vector<Eigen::VectorXd> Lattice::Successors(const Eigen::VectorXd& q) const {
  std::vector<Eigen::VectorXd> out;
  out.reserve(2 * static_cast<size_t>(q.size()));
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    for (const double sign : {1.0, -1.0}) {
      Eigen::VectorXd s = q;
      s[j] += sign * options_.resolution;
      out.push_back(std::move(s));
    }
  }
  if (options_.neighbour_pair_successors) {
    for (Eigen::Index j = 0; j + 1 < q.size(); ++j) {
      for (const double sign : {1.0, -1.0}) {
        Eigen::VectorXd s = q;
        s[j] += sign * options_.resolution;
        s[j + 1] -= sign * options_.resolution;
        out.push_back(std::move(s));
      }
    }
  }
  return out;
}

double Lattice::Heuristic(const Eigen::VectorXd& q) const { return (q - scenario_->goal().q).norm(); }

bool Lattice::NearGoal(const Eigen::VectorXd& q) const {
  return (q - scenario_->goal().q).cwiseAbs().maxCoeff() <= options_.resolution * (1.0 + 1e-9);
}

void Lattice::Pose(const Eigen::VectorXd& q, mjData& d) const {
  const mjModel& m = scenario_->model();
  std::copy_n(q.data(), m.nq, d.qpos);
  std::fill_n(d.qvel, m.nv, 0.0);
  mj_fwdPosition(&m, &d);
}

Eigen::MatrixXd Lattice::SurfaceContactGradients(const Eigen::VectorXd& q, mjData& d) const {
  return insat::SurfaceContactGradients(*scenario_, q, d, options_.bracing.touch_distance);
}

bool Lattice::TakeStep(Eigen::VectorXd& q, Eigen::VectorXd step) const {
  const double largest = step.cwiseAbs().maxCoeff();
  if (!std::isfinite(largest)) return false;
  if (largest > options_.projection_max_step) step *= options_.projection_max_step / largest;
  q += step;
  return true;
}

Lattice::Contacts Lattice::Inspect(const Eigen::VectorXd& q, mjData& d) const {
  const mjModel& m = scenario_->model();
  Pose(q, d);
  Contacts c;
  for (int i = 0; i < d.ncon; ++i) {
    const mjContact& con = d.contact[i];
    const bool r1 = scenario_->is_robot_geom(con.geom1), r2 = scenario_->is_robot_geom(con.geom2);
    if (r1 == r2) continue;
    const int other = r1 ? con.geom2 : con.geom1;
    if (scenario_->is_contact_surface(other)) {
      c.deepest_surface = std::min(c.deepest_surface, static_cast<double>(con.dist));
      c.touching |= con.dist <= options_.bracing.touch_distance;
    } else if (con.dist < 0.0) {
      c.collision = true;
      const char* a = mj_id2name(&m, mjOBJ_GEOM, r1 ? con.geom1 : con.geom2);
      const char* b = mj_id2name(&m, mjOBJ_GEOM, other);
      c.collision_name = fmt::format("{} penetrates {}", a ? a : "robot geom", b ? b : "an obstacle");
    }
  }
  return c;
}

bool Lattice::Project(Eigen::VectorXd& q, mjData& d) const {
  const int n = scenario_->dof();
  const double beta = options_.surface_band, target = -0.5 * beta;
  std::vector<mjtNum> jacp;  // SurfaceDistanceGradient's
  for (int iter = 0; iter < options_.projection_iterations; ++iter) {
    Pose(q, d);
    // Rows: the surface contacts deeper than the band's middle; d(dist)/dq = n_outᵀ J(contact point).
    std::vector<Eigen::VectorXd> rows;
    std::vector<double> rhs;
    double deepest = 0.0;
    for (int i = 0; i < d.ncon; ++i) {
      const mjContact& con = d.contact[i];
      const bool r1 = scenario_->is_robot_geom(con.geom1), r2 = scenario_->is_robot_geom(con.geom2);
      if (r1 == r2) continue;
      if (!scenario_->is_contact_surface(r1 ? con.geom2 : con.geom1)) continue;
      deepest = std::min(deepest, static_cast<double>(con.dist));
      if (con.dist >= target) continue;
      rows.push_back(SurfaceDistanceGradient(*scenario_, con, d, jacp));
      rhs.push_back(target - con.dist);
    }
    if (-deepest <= beta) return true;  // inside X^S (or free)
    Eigen::MatrixXd A(static_cast<Eigen::Index>(rows.size()), n);
    Eigen::VectorXd b(static_cast<Eigen::Index>(rows.size()));
    for (size_t r = 0; r < rows.size(); ++r) {
      A.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
      b[static_cast<Eigen::Index>(r)] = rhs[r];
    }
    // Least-norm step with a little damping (contacts of one capsule on a face are nearly parallel rows).
    const Eigen::MatrixXd AAt = A * A.transpose() + 1e-6 * Eigen::MatrixXd::Identity(A.rows(), A.rows());
    if (!TakeStep(q, A.transpose() * AAt.ldlt().solve(b))) return false;
  }
  return false;
}

bool Lattice::Snap(Eigen::VectorXd& q, mjData& d, double reach) const {
  const double beta = options_.surface_band, target = -0.5 * beta;
  std::vector<mjtNum> jacp;  // SurfaceDistanceGradient's
  for (int iter = 0; iter < options_.projection_iterations; ++iter) {
    Pose(q, d);
    // The nearest robot–surface pair (MuJoCo reports them up to the surfaces' margin).
    int nearest = -1;
    for (int i = 0; i < d.ncon; ++i) {
      const mjContact& con = d.contact[i];
      const bool r1 = scenario_->is_robot_geom(con.geom1), r2 = scenario_->is_robot_geom(con.geom2);
      if (r1 == r2 || !scenario_->is_contact_surface(r1 ? con.geom2 : con.geom1)) continue;
      if (nearest < 0 || con.dist < d.contact[nearest].dist) nearest = i;
    }
    if (nearest < 0) return false;
    const mjContact& con = d.contact[nearest];
    if (iter == 0 && con.dist > reach) return false;
    if (con.dist <= 0.0 && con.dist >= -beta) return true;  // in the band
    const Eigen::VectorXd row = SurfaceDistanceGradient(*scenario_, con, d, jacp);  // d(dist)/dq
    const double norm2 = row.squaredNorm();
    if (!(norm2 > 1e-12)) return false;
    if (!TakeStep(q, row * ((target - con.dist) / norm2))) return false;  // least-norm, to the band's middle
  }
  return false;
}

LatticeConfiguration Lattice::EvaluateOrSnap(const Eigen::VectorXd& q, mjData& scratch, double reach,
                                              double max_torque_ratio) const {
  LatticeConfiguration c = Evaluate(q, scratch);
  const bool overloaded = c.verdict == LatticeVerdict::kTorqueLimit || (c.valid() && c.torque_ratio > max_torque_ratio);
  if (reach <= 0.0 || !overloaded || c.in_contact) return c;
  Eigen::VectorXd snapped = q;
  if (!Snap(snapped, scratch, reach)) return c;
  if (options_.max_projection_distance > 0 && (snapped - q).cwiseAbs().maxCoeff() > options_.max_projection_distance) return c;
  LatticeConfiguration s = Evaluate(snapped, scratch);
  if (!s.valid()) return c;
  s.projected = true;
  return s;
}

LatticeConfiguration Lattice::Evaluate(const Eigen::VectorXd& q_in, mjData& scratch) const {
  InstallMujocoErrorHandlers();
  const JointLimits& lim = scenario_->limits();
  LatticeConfiguration c;
  c.q = q_in;
  auto outside = [&](const Eigen::VectorXd& q) {
    for (Eigen::Index j = 0; j < q.size(); ++j) {
      if (!(q[j] >= lim.q_min[j] && q[j] <= lim.q_max[j])) {
        return fmt::format("{} = {:.4f} outside [{:.4f}, {:.4f}]", scenario_->joint_names()[static_cast<size_t>(j)],
                           q[j], lim.q_min[j], lim.q_max[j]);
      }
    }
    return std::string();
  };
  if (std::string why = outside(c.q); !why.empty()) {
    c.verdict = LatticeVerdict::kJointLimit;
    c.reason = std::move(why);
    return c;
  }
  Contacts contacts = Inspect(c.q, scratch);
  if (contacts.collision) {
    c.verdict = LatticeVerdict::kCollision;
    c.reason = contacts.collision_name;
    return c;
  }
  if (-contacts.deepest_surface > options_.surface_band) {
    // Paper Fig. 3: push the configuration back out to the surface band.
    const Eigen::VectorXd raw = c.q;
    if (!Project(c.q, scratch)) {
      c.verdict = LatticeVerdict::kProjectionFailed;
      c.reason = fmt::format("still {:.4f} m inside a contact surface after {} projection steps",
                             -Inspect(c.q, scratch).deepest_surface, options_.projection_iterations);
      return c;
    }
    c.projected = true;
    if (options_.max_projection_distance > 0 && (c.q - raw).cwiseAbs().maxCoeff() > options_.max_projection_distance) {
      // The projection is a correction onto the surface next to the lattice point, not a jump
      // across the configuration space (least-norm steps along the normals can travel far where a
      // joint barely moves the contact).
      c.verdict = LatticeVerdict::kProjectionFailed;
      c.reason = fmt::format("the contact projection moved it {:.3f} rad (> {:.3f})", (c.q - raw).cwiseAbs().maxCoeff(),
                             options_.max_projection_distance);
      return c;
    }
    if (std::string why = outside(c.q); !why.empty()) {
      c.verdict = LatticeVerdict::kJointLimit;
      c.reason = "projected onto the surface: " + why;
      return c;
    }
    contacts = Inspect(c.q, scratch);
    if (contacts.collision) {
      c.verdict = LatticeVerdict::kCollision;
      c.reason = "projected onto the surface: " + contacts.collision_name;
      return c;
    }
  }
  c.in_contact = contacts.touching;
  c.max_penetration = std::max(0.0, -contacts.deepest_surface);
  // A node must be held within torque_fraction of every limit (the planner's headroom: the rest is
  // the feedback law's), braced where it touches a surface.
  const double fraction = options_.torque_fraction;
  // (the tolerances of CheckStaticTorque's and CheckBracingTorque's own verdicts at fraction 1)
  const auto beyond = [&](double ratio) { return ratio > fraction; };
  const auto beyond_braced = [&](double ratio) { return ratio > fraction * (1.0 + 1e-6); };
  const std::string limit_text = fraction < 1.0 ? fmt::format("{:.2f}x", fraction) : std::string("1x");
  const StaticTorqueCheck free_space = CheckStaticTorque(*scenario_, scratch, c.q);
  if (c.in_contact && !beyond(free_space.worst_ratio)) {
    // Zero contact force lies in every friction cone: gravity alone within the limits is braced
    // feasible as well, without the bracing QP (the ratio is then the free-space one, an upper bound).
    c.torque_ratio = free_space.worst_ratio;
  } else if (c.in_contact) {
    const BracingTorqueCheck braced = CheckBracingTorque(*scenario_, scratch, c.q, options_.bracing);
    c.torque_ratio = braced.worst_ratio;
    if (!braced.message.empty() || beyond_braced(braced.worst_ratio)) {
      c.verdict = LatticeVerdict::kTorqueLimit;
      c.reason = fmt::format("braced static torque {:.3f}x a limit (nodes hold within {})", braced.worst_ratio, limit_text);
    }
  } else {
    c.torque_ratio = free_space.worst_ratio;
    if (beyond(free_space.worst_ratio)) {
      c.verdict = LatticeVerdict::kTorqueLimit;
      c.reason = fmt::format("gravity torque of {} is {:.3f}x its limit (nodes hold within {})",
                             scenario_->joint_names()[static_cast<size_t>(free_space.worst_joint)], free_space.worst_ratio,
                             limit_text);
    }
  }
  return c;
}

size_t StaticPath::Nearest(const Eigen::VectorXd& x) const {
  size_t nearest = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < q.size(); ++k) {
    const double d = (x - q[k]).norm();
    if (d < best) {
      best = d;
      nearest = k;
    }
  }
  return nearest;
}

double StaticPath::Heuristic(const Eigen::VectorXd& x, double inflation) const {
  double best = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < q.size(); ++k) best = std::min(best, inflation * (x - q[k]).norm() + cost_to_go[k]);
  return best;
}

std::vector<double> StaticPath::CostToGo(const std::vector<Eigen::VectorXd>& q) {
  std::vector<double> cost(q.size(), 0.0);
  for (size_t k = q.size() - 1; k-- > 0;) cost[k] = cost[k + 1] + (q[k + 1] - q[k]).norm();
  return cost;
}

StaticPath FindStaticPath(const Lattice& lattice, mjData& scratch, double epsilon, int max_expansions,
                          const std::function<bool()>& stop, double contact_cost, SearchDirection direction) {
  if (direction == SearchDirection::kBackward) {
    const Scenario& forward = lattice.scenario();
    const Lattice reversed(std::make_shared<const Scenario>(forward.WithStartGoal(forward.goal(), forward.start())),
                           lattice.options());
    StaticPath path = FindStaticPath(reversed, scratch, epsilon, max_expansions, stop, contact_cost, SearchDirection::kForward);
    if (path.outcome == StaticPath::Outcome::kFound) {
      // goal … a node within one step of the start, start  →  start … goal; path length to the goal.
      std::reverse(path.q.begin(), path.q.end());
      // Its unprojected nodes lie on the goal's lattice (q_goal + δ·k), a constant offset from the
      // forward one (q_start + δ·k) that the experience-graph heuristic would charge, × inflation, at
      // every node of the forward search: move them onto the forward lattice, the nearest point,
      // rounding the same way at every node (projected nodes lie on neither and stay).
      const double delta = lattice.options().resolution;
      const Eigen::VectorXd& q_start = forward.start().q;
      const Eigen::VectorXd& q_goal = forward.goal().q;
      for (size_t k = 1; k + 1 < path.q.size(); ++k) {
        Eigen::VectorXd& q = path.q[k];
        const Eigen::ArrayXd steps = (q - q_goal).array() / delta;
        if (((steps - steps.round()).abs() > 1e-9).any()) continue;  // projected
        q = (q_start.array() + delta * ((q - q_start).array() / delta + 0.5).floor()).matrix();
      }
      path.cost_to_go = StaticPath::CostToGo(path.q);
    }
    return path;
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Scenario& scenario = lattice.scenario();
  StaticPath path;
  struct Node {
    Eigen::VectorXd q;
    double g;
    int parent;
    bool closed;
    bool on_lattice;  // q is a lattice point (the start, or reached without projection from one)
  };
  // Lattice::Evaluate of a lattice point depends on its cell alone: a successor q ± δe_j of a node
  // on the lattice is evaluated once and the outcome reused when another neighbour generates it
  // (up to 2N times otherwise). Successors of projected nodes lie off the lattice: always evaluated.
  struct Evaluated {
    bool valid;
    bool projected;
    Eigen::VectorXd q;
    bool in_contact = false;
  };
  std::map<Lattice::Cell, Evaluated> evaluated;
  std::vector<Node> nodes;
  std::map<Lattice::Cell, int> index;
  using Entry = std::tuple<double, std::int64_t, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  std::int64_t order = 0;
  nodes.push_back({scenario.start().q, 0.0, -1, false, true});
  index[lattice.CellOf(scenario.start().q)] = 0;
  open.emplace(epsilon * lattice.Heuristic(scenario.start().q), order++, 0);
  int goal_node = -1;
  while (!open.empty()) {
    if (path.expansions >= max_expansions) break;
    if (stop && path.expansions % 256 == 0 && stop()) {
      path.outcome = StaticPath::Outcome::kStopped;
      break;
    }
    const auto [key, o, s] = open.top();
    open.pop();
    if (nodes[static_cast<size_t>(s)].closed) continue;
    nodes[static_cast<size_t>(s)].closed = true;
    ++path.expansions;
    if (lattice.NearGoal(nodes[static_cast<size_t>(s)].q)) {
      goal_node = s;
      break;
    }
    const bool parent_on_lattice = nodes[static_cast<size_t>(s)].on_lattice;
    for (const Eigen::VectorXd& succ : lattice.Successors(nodes[static_cast<size_t>(s)].q)) {
      Evaluated c;
      if (parent_on_lattice) {
        const Lattice::Cell raw = lattice.CellOf(succ);
        auto hit = evaluated.find(raw);
        if (hit == evaluated.end()) {
          const LatticeConfiguration e = lattice.Evaluate(succ, scratch);
          ++path.evaluations;
          hit = evaluated.emplace(raw, Evaluated{e.valid(), e.projected, e.valid() ? e.q : Eigen::VectorXd(), e.in_contact}).first;
        }
        c = hit->second;
      } else {
        const LatticeConfiguration e = lattice.Evaluate(succ, scratch);
        ++path.evaluations;
        c = {e.valid(), e.projected, e.q, e.in_contact};
      }
      if (!c.valid) continue;
      const double g =
          nodes[static_cast<size_t>(s)].g + (c.q - nodes[static_cast<size_t>(s)].q).norm() + (c.in_contact ? contact_cost : 0.0);
      const bool on_lattice = parent_on_lattice && !c.projected;
      const Lattice::Cell cell = lattice.CellOf(c.q);
      auto it = index.find(cell);
      int id;
      if (it == index.end()) {
        id = static_cast<int>(nodes.size());
        nodes.push_back({c.q, g, s, false, on_lattice});
        index.emplace(cell, id);
      } else {
        id = it->second;
        Node& n = nodes[static_cast<size_t>(id)];
        if (n.closed || n.g <= g) continue;
        n = {c.q, g, s, false, on_lattice};
      }
      open.emplace(g + epsilon * lattice.Heuristic(c.q), order++, id);
    }
  }
  if (goal_node >= 0) {
    path.outcome = StaticPath::Outcome::kFound;
    for (int a = goal_node; a >= 0; a = nodes[static_cast<size_t>(a)].parent) path.q.push_back(nodes[static_cast<size_t>(a)].q);
    std::reverse(path.q.begin(), path.q.end());
    path.q.push_back(scenario.goal().q);
    path.cost_to_go = StaticPath::CostToGo(path.q);
  } else if (open.empty() && path.outcome != StaticPath::Outcome::kStopped) {
    path.outcome = StaticPath::Outcome::kExhausted;
  }
  path.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return path;
}

}  // namespace insat
