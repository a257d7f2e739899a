#include "core/dynamics/contact_dynamics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "core/dynamics/surface_contacts.h"

namespace insat {

void ContactDynamicsOptions::Validate(double detection_range) const {
  if (substeps < 1) throw std::invalid_argument(fmt::format("substeps must be >= 1, got {}", substeps));
  if (!(surface_band > 0)) throw std::invalid_argument("surface_band (beta) must be > 0");
  if (!(touch_distance >= 0 && touch_distance < detection_range)) {
    throw std::invalid_argument("touch_distance must be in [0, contact detection range)");
  }
  virtual_contact.Validate(detection_range);
}

ContactDynamics::ContactDynamics(std::shared_ptr<const Scenario> scenario, const ContactDynamicsOptions& options)
    : ContactDynamics(scenario, scenario ? scenario->shared_model() : nullptr, options) {}

ContactDynamics::ContactDynamics(std::shared_ptr<const Scenario> scenario, std::shared_ptr<const mjModel> model,
                                 const ContactDynamicsOptions& options)
    : scenario_(std::move(scenario)), model_(std::move(model)), options_(options) {
  if (!scenario_ || !model_) throw std::invalid_argument("ContactDynamics: null scenario or model");
  const mjModel& m = *model_;
  const mjModel& ref = scenario_->model();
  if (m.nq != ref.nq || m.nv != ref.nv || m.nu != ref.nu || m.ngeom != ref.ngeom) {
    throw std::invalid_argument("ContactDynamics: model is not a copy of the scenario's model");
  }
  options_.Validate(scenario_->options().contact_detection_range);
  n_ = scenario_->dof();
  pairs_ = scenario_->contact_pairs();
  const auto& surfaces = scenario_->contact_surface_geoms();
  if (surfaces.size() > 64) throw std::invalid_argument("at most 64 contact surfaces are supported");
  pair_lookup_.assign(static_cast<size_t>(m.ngeom) * m.ngeom, -1);
  for (size_t p = 0; p < pairs_.size(); ++p) {
    pair_lookup_[pairs_[p].robot_geom * m.ngeom + pairs_[p].surface_geom] = static_cast<int>(p);
    pair_lookup_[pairs_[p].surface_geom * m.ngeom + pairs_[p].robot_geom] = static_cast<int>(p);
  }
  surface_index_.assign(m.ngeom, -1);
  for (size_t s = 0; s < surfaces.size(); ++s) surface_index_[surfaces[s]] = static_cast<int>(s);
  nearest_contact_.assign(pairs_.size(), -1);
  jacp_.assign(3 * static_cast<size_t>(m.nv), 0.0);
  data_ = MakeData(m);
}

DynamicsMemory ContactDynamics::InitialMemory() const {
  return {Eigen::VectorXd::Zero(n_), Eigen::VectorXd::Zero(num_pairs())};
}

void ContactDynamics::Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                           std::span<const VirtualContactParameters> theta, DynamicsMemory& memory,
                           Eigen::VectorXd& x_next, IntervalReport* report) {
  if (x.size() != 2 * n_ || u.size() != n_) {
    throw std::invalid_argument(fmt::format("ContactDynamics::Step: x has size {} (want {}), u has size {} (want {})",
                                            x.size(), 2 * n_, u.size(), n_));
  }
  if (!theta.empty() && static_cast<int>(theta.size()) != num_pairs()) {
    throw std::invalid_argument(fmt::format("ContactDynamics::Step: theta has {} pairs, want {}", theta.size(),
                                            num_pairs()));
  }
  if (memory.qacc_warmstart.size() != n_ || memory.normal_force.size() != num_pairs()) memory = InitialMemory();
  const mjModel* m = model_.get();
  mjData* d = data_.get();
  if (report) {
    *report = IntervalReport{};
    report->pair_in_range.assign(pairs_.size(), 0);
    report->pair_in_contact.assign(pairs_.size(), 0);
  }
  std::copy_n(x.data(), n_, d->qpos);
  std::copy_n(x.data() + n_, n_, d->qvel);
  std::copy_n(u.data(), n_, d->ctrl);
  std::copy_n(memory.qacc_warmstart.data(), n_, d->qacc_warmstart);
  auto bad_count = [d] {
    return d->warning[mjWARN_BADQACC].number + d->warning[mjWARN_BADQPOS].number +
           d->warning[mjWARN_BADQVEL].number + d->warning[mjWARN_BADCTRL].number;
  };
  const int bad_before = bad_count();
  const bool apply_virtual = std::any_of(theta.begin(), theta.end(), [](const auto& p) { return !p.is_zero(); });

  for (int s = 0; s < options_.substeps; ++s) {
    mj_step1(m, d);
    std::fill_n(d->qfrc_applied, m->nv, 0.0);
    if (apply_virtual || report) {
      AccumulateVirtualForces(apply_virtual ? theta : std::span<const VirtualContactParameters>{},
                              memory.normal_force, report);
    }
    mj_step2(m, d);
    RecordContacts(memory, report);
    if (report) {  // |q̇| ≤ q̇_lim at every substep, not only at the interval's end
      const Eigen::Map<const Eigen::VectorXd> qvel(d->qvel, n_);
      report->max_velocity_ratio =
          std::max(report->max_velocity_ratio, qvel.cwiseAbs().cwiseQuotient(scenario_->limits().velocity).maxCoeff());
    }
    if (bad_count() != bad_before) {
      if (report) {
        report->numerical_error = true;
        report->warning = LastMujocoWarning().empty() ? "MuJoCo flagged a bad ctrl/qacc/qpos/qvel value"
                                                      : LastMujocoWarning();
      }
      break;
    }
  }
  std::copy_n(d->qacc_warmstart, n_, memory.qacc_warmstart.data());
  x_next.resize(2 * n_);
  std::copy_n(d->qpos, n_, x_next.data());
  std::copy_n(d->qvel, n_, x_next.data() + n_);
}

double ContactDynamics::AccumulateVirtualForces(std::span<const VirtualContactParameters> theta,
                                                const Eigen::VectorXd& normal_force, IntervalReport* report) {
  const mjModel* m = model_.get();
  mjData* d = data_.get();
  std::fill(nearest_contact_.begin(), nearest_contact_.end(), -1);
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const int p = PairIndex(c.geom1, c.geom2);
    if (p < 0) continue;
    int& best = nearest_contact_[p];
    if (best < 0 || c.dist < d->contact[best].dist) best = i;
  }
  const auto& vc = options_.virtual_contact;
  double max_force = 0.0;
  Eigen::Map<const Eigen::VectorXd> qvel(d->qvel, m->nv);
  Eigen::Map<Eigen::VectorXd> qfrc(d->qfrc_applied, m->nv);
  for (size_t p = 0; p < pairs_.size(); ++p) {
    const int i = nearest_contact_[p];
    if (i < 0) continue;
    if (report) {
      report->pair_in_range[p] = 1;
      report->nearest_pair_distance = std::min(report->nearest_pair_distance, static_cast<double>(d->contact[i].dist));
    }
    if (theta.empty() || theta[p].is_zero()) continue;
    const mjContact& c = d->contact[i];
    const int robot_geom = pairs_[p].robot_geom;
    const Eigen::Vector3d normal = NormalIntoRobot(c, robot_geom);
    const ContactPointJacobian jac = ContactJacobian(*m, *d, c, robot_geom, jacp_);
    const Eigen::Vector3d velocity = jac * qvel;         // of the robot point at the contact
    const double psi_dot = normal.dot(velocity);          // dψ/dt
    const Eigen::Vector3d slip = velocity - psi_dot * normal;
    const double slip_speed = slip.norm();
    const double gamma_n = VirtualNormalForce(vc, theta[p], c.dist, psi_dot);  // Eq. 4
    const double mu = VirtualFrictionCoefficient(vc, theta[p], slip_speed);   // Eq. 5
    // Eq. 6: Γ^f = μ_n (Γ^N + Ω^N), opposing the slip (direction smoothed at rest).
    const Eigen::Vector3d friction =
        -mu * (gamma_n + normal_force[p]) / std::sqrt(slip_speed * slip_speed + vc.slip_regularization * vc.slip_regularization) *
        slip;
    const Eigen::Vector3d force = gamma_n * normal + friction;
    qfrc.noalias() += jac.transpose() * force;  // Eq. 3: generalized virtual force J_Γᵀ Γ
    max_force = std::max(max_force, force.norm());
  }
  if (report) report->max_virtual_force = std::max(report->max_virtual_force, max_force);
  return max_force;
}

void ContactDynamics::RecordContacts(DynamicsMemory& memory, IntervalReport* report) {
  const mjModel* m = model_.get();
  const mjData* d = data_.get();
  memory.normal_force.setZero();
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const bool robot1 = scenario_->is_robot_geom(c.geom1), robot2 = scenario_->is_robot_geom(c.geom2);
    if (robot1 == robot2) continue;  // robot–robot is filtered out by the models; world–world never moves
    const int robot = robot1 ? c.geom1 : c.geom2;
    const int other = robot1 ? c.geom2 : c.geom1;
    const int surface = surface_index_[other];
    if (surface >= 0) {
      const int p = PairIndex(c.geom1, c.geom2);
      if (c.efc_address >= 0) {
        mjtNum wrench[6];
        mj_contactForce(m, d, i, wrench);
        if (p >= 0) memory.normal_force[p] += wrench[0];
      }
      if (report) {
        if (c.dist <= options_.touch_distance) report->surfaces_touched |= (std::uint64_t{1} << surface);
        if (c.dist <= 0.0) report->surfaces_in_contact |= (std::uint64_t{1} << surface);
        if (c.dist <= 0.0 && p >= 0) report->pair_in_contact[static_cast<size_t>(p)] = 1;
        report->max_surface_penetration = std::max(report->max_surface_penetration, -c.dist);
      }
    } else if (c.dist < 0.0 && report && !report->collision) {
      report->collision = true;
      report->collision_robot_geom = robot;
      report->collision_other_geom = other;
    }
  }
  if (report) report->max_contact_normal_force = std::max(report->max_contact_normal_force, memory.normal_force.size() ? memory.normal_force.maxCoeff() : 0.0);
}

RolloutResult Rollout(ContactDynamics& dynamics, const Eigen::VectorXd& x0, int intervals, const ControlLaw& law,
                      const std::vector<std::vector<VirtualContactParameters>>& theta, bool record_memory,
                      const RolloutStopTest& stop) {
  if (!theta.empty() && static_cast<int>(theta.size()) != intervals) {
    throw std::invalid_argument(fmt::format("Rollout: {} intervals but {} virtual parameter sets", intervals, theta.size()));
  }
  RolloutResult result;
  const auto T = static_cast<size_t>(std::max(0, intervals));
  result.x.reserve(T + 1);
  result.u.reserve(T);
  result.reports.resize(T);
  result.x.push_back(x0);
  result.intervals = static_cast<int>(T);
  DynamicsMemory memory = dynamics.InitialMemory();
  Eigen::VectorXd next;
  for (size_t i = 0; i < T; ++i) {
    std::span<const VirtualContactParameters> th;
    if (!theta.empty()) th = theta[i];
    if (record_memory) result.memory.push_back(memory);
    result.u.push_back(law(static_cast<int>(i), result.x.back()));
    dynamics.Step(result.x.back(), result.u.back(), th, memory, next, &result.reports[i]);
    result.x.push_back(next);
    if (result.reports[i].numerical_error) {
      result.numerical_error_interval = static_cast<int>(i);
      break;
    }
    if (stop && stop(result, static_cast<int>(i))) {
      result.stopped_interval = static_cast<int>(i);
      break;
    }
  }
  return result;
}

RolloutResult Rollout(ContactDynamics& dynamics, const Eigen::VectorXd& x0, const std::vector<Eigen::VectorXd>& u,
                      const std::vector<std::vector<VirtualContactParameters>>& theta, bool record_memory,
                      const RolloutStopTest& stop) {
  return Rollout(
      dynamics, x0, static_cast<int>(u.size()), [&](int i, const Eigen::VectorXd&) { return u[static_cast<size_t>(i)]; },
      theta, record_memory, stop);
}

Eigen::VectorXd StackState(const State& x) {
  Eigen::VectorXd s(x.q.size() + x.qd.size());
  s << x.q, x.qd;
  return s;
}

std::unique_ptr<ContactDynamics> MakeFreeSpaceDynamics(const ContactDynamics& dynamics) {
  MjModelPtr copy = CopyModel(dynamics.model());
  copy->opt.disableflags |= mjDSBL_CONTACT;
  return std::make_unique<ContactDynamics>(dynamics.shared_scenario(),
                                           std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{}),
                                           dynamics.options());
}

}  // namespace insat
