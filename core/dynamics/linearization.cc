#include "core/dynamics/linearization.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <random>
#include <vector>

#include <Eigen/Cholesky>

namespace insat {

namespace {

// One interval's rollouts about a nominal point, each from the nominal DynamicsMemory.
struct IntervalProbe {
  ContactDynamics& dynamics;
  std::span<const VirtualContactParameters> theta;
  const DynamicsMemory& memory;
  DynamicsMemory scratch;
  int rollouts = 0;
  Eigen::VectorXd f_plus, f_minus;  // Difference's buffers

  void Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, std::span<const VirtualContactParameters> th,
            Eigen::VectorXd& f) {
    scratch = memory;
    dynamics.Step(x, u, th, scratch, f);
    ++rollouts;
  }
  void Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& f) { Step(x, u, theta, f); }
};

// The difference quotient of `evaluate(h, f)` (f = x' at the parameter moved by h) into `column`:
// one-sided against the nominal x_next, or central; f_plus, f_minus: the caller's buffers (no
// allocation per column).
template <class Evaluate>
void Difference(Evaluate&& evaluate, double h, bool centered, const Eigen::VectorXd& x_next, Eigen::VectorXd& f_plus,
                Eigen::VectorXd& f_minus, Eigen::Ref<Eigen::VectorXd> column) {
  evaluate(+h, f_plus);
  if (!centered) {
    column = (f_plus - x_next) / h;
    return;
  }
  evaluate(-h, f_minus);
  column = (f_plus - f_minus) / (2.0 * h);
}

// A and B by finite differences of size options.epsilon, one column a rollout (two if centered).
void FiniteDifferenceJacobians(IntervalProbe& probe, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                               const LinearizationOptions& options, IntervalJacobians& out) {
  const int nx = static_cast<int>(x.size()), nu = static_cast<int>(u.size());
  const double eps = options.epsilon;
  Eigen::VectorXd xp = x;
  for (int j = 0; j < nx; ++j) {
    Difference(
        [&](double h, Eigen::VectorXd& f) {
          xp[j] = x[j] + h;
          probe.Step(xp, u, f);
        },
        eps, options.centered, out.x_next, probe.f_plus, probe.f_minus, out.A.col(j));
    xp[j] = x[j];
  }
  // MuJoCo clamps ctrl to ctrlrange, so a perturbation past the limit sees no effect: at a
  // saturated torque, difference inwards (one-sided) instead.
  const mjModel& m = probe.dynamics.model();
  Eigen::VectorXd up = u;
  for (int j = 0; j < nu; ++j) {
    const bool limited = m.actuator_ctrllimited[j];
    const double lo = m.actuator_ctrlrange[2 * j], hi = m.actuator_ctrlrange[2 * j + 1];
    const bool room_up = !limited || u[j] + eps <= hi, room_down = !limited || u[j] - eps >= lo;
    const bool inwards = !(options.centered ? (room_up && room_down) : room_up);
    Difference(
        [&](double h, Eigen::VectorXd& f) {
          up[j] = u[j] + h;
          probe.Step(x, up, f);
        },
        inwards && !room_up ? -eps : eps, options.centered && !inwards, out.x_next, probe.f_plus, probe.f_minus, out.B.col(j));
    up[j] = u[j];
  }
}

// A and B of the interval smoothed over N(0, diag(bundle_scale²)) perturbations of (x, u)
// (LinearizationOptions::bundle_samples): with z = S w, w ~ N(0, I), and the antithetic differences
// d_s = (f(z̄ + z_s) − f(z̄ − z_s))/2 (their even part, the curvature, cancels), [A B] = D Wᵀ (W Wᵀ)⁻¹ S⁻¹
// over the samples' columns D = [d_s], W = [w_s]: the least-squares linear map of the perturbations.
void BundledJacobians(IntervalProbe& probe, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                      const LinearizationOptions& options, IntervalJacobians& out) {
  const int nx = static_cast<int>(x.size()), nu = static_cast<int>(u.size()), nz = nx + nu;
  const int M = options.bundle_samples;
  if (options.bundle_scale.size() != nz || !(options.bundle_scale.array() > 0).all())
    throw std::invalid_argument("LinearizeInterval: bundle_scale needs one positive entry per state and torque");
  if (M < nz) throw std::invalid_argument("LinearizeInterval: bundle_samples must be at least the states + torques");
  std::mt19937_64 rng(options.bundle_seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd W(nz, M), D(nx, M);
  Eigen::VectorXd xp(nx), up(nu), f_plus(nx), f_minus(nx);
  for (int s = 0; s < M; ++s) {
    for (int k = 0; k < nz; ++k) W(k, s) = normal(rng);
    const Eigen::VectorXd z = options.bundle_scale.cwiseProduct(W.col(s));
    xp = x + z.head(nx);
    up = u + z.tail(nu);
    probe.Step(xp, up, f_plus);
    xp = x - z.head(nx);
    up = u - z.tail(nu);
    probe.Step(xp, up, f_minus);
    D.col(s) = 0.5 * (f_plus - f_minus);
  }
  const Eigen::MatrixXd J =
      (W * W.transpose()).ldlt().solve(W * D.transpose()).transpose() * options.bundle_scale.cwiseInverse().asDiagonal();
  out.A = J.leftCols(nx);
  out.B = J.rightCols(nu);
}

}  // namespace

void LinearizeInterval(ContactDynamics& dynamics, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                       std::span<const VirtualContactParameters> theta, const DynamicsMemory& memory,
                       const LinearizationOptions& options, IntervalJacobians& out, IntervalReport* nominal_report) {
  if (!(options.epsilon > 0)) throw std::invalid_argument("LinearizeInterval: epsilon must be > 0");
  const int nx = dynamics.state_size(), nu = dynamics.dof(), np = dynamics.num_pairs();
  out.A.resize(nx, nx);
  out.B.resize(nx, nu);
  out.C.setZero(nx, kVirtualParametersPerPair * np);

  IntervalProbe probe{dynamics, theta, memory, memory, 0, Eigen::VectorXd(nx), Eigen::VectorXd(nx)};
  IntervalReport report;
  dynamics.Step(x, u, theta, probe.scratch, out.x_next, &report);
  ++probe.rollouts;

  if (options.bundle_samples > 0) {
    BundledJacobians(probe, x, u, options, out);
  } else {
    FiniteDifferenceJacobians(probe, x, u, options, out);
  }
  if (np > 0) {
    std::vector<VirtualContactParameters> tp(theta.begin(), theta.end());
    if (tp.empty()) tp.assign(np, VirtualContactParameters{});
    for (int p = 0; p < np; ++p) {
      if (!report.pair_in_range[p]) continue;
      for (int k = 0; k < kVirtualParametersPerPair; ++k) {
        double VirtualContactParameters::*field = k == 0 ? &VirtualContactParameters::k
                                                  : k == 1 ? &VirtualContactParameters::b
                                                           : &VirtualContactParameters::mu;
        const double nominal = tp[p].*field;
        Difference(
            [&](double h, Eigen::VectorXd& f) {
              tp[p].*field = nominal + h;
              probe.Step(x, u, tp, f);
            },
            options.epsilon * std::max(1.0, std::abs(nominal)), options.centered, out.x_next, probe.f_plus, probe.f_minus,
            out.C.col(kVirtualParametersPerPair * p + k));
        tp[p].*field = nominal;
      }
    }
  }
  out.rollouts = probe.rollouts;
  if (nominal_report) *nominal_report = std::move(report);
}

namespace {

// LinearizeAlong with options.composed_substep (linearization.h).
int LinearizeAlongComposed(ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x, const std::vector<Eigen::VectorXd>& u,
                           const LinearizationOptions& options, std::vector<IntervalJacobians>& out) {
  const int S = dynamics.options().substeps;
  ContactDynamicsOptions one_step = dynamics.options();
  one_step.substeps = 1;
  ContactDynamics substep(dynamics.shared_scenario(), dynamics.shared_model(), one_step);
  const std::vector<VirtualContactParameters> no_theta(static_cast<size_t>(dynamics.num_pairs()));
  const DynamicsMemory memory = substep.InitialMemory();
  LinearizationOptions per_substep = options;
  per_substep.composed_substep = false;
  out.resize(u.size());
  int substep_rollouts = 0;
  IntervalJacobians J;  // one substep's
  Eigen::VectorXd x_mid, x_next;
  for (size_t i = 0; i < u.size(); ++i) {
    // At the interval's middle: the product of the substeps' Jacobians along the interval is then
    // matched to second order in the state's change over it (from the interval's start, to first
    // order: 4.8 % vs 0.56 % on a falling two-link arm, tests/dynamics/linearization_test.cc).
    DynamicsMemory mid_memory = memory;
    x_mid = x[i];
    for (int k = 0; k < S / 2; ++k) {
      substep.Step(x_mid, u[i], no_theta, mid_memory, x_next);
      x_mid.swap(x_next);
      ++substep_rollouts;
    }
    LinearizeInterval(substep, x_mid, u[i], no_theta, mid_memory, per_substep, J);
    substep_rollouts += J.rollouts;
    // S substeps with the same torque: δx_{k+1} = A_s δx_k + B_s δu, so A = A_s^S and
    // B = Σ_{k<S} A_s^k B_s (Horner).
    IntervalJacobians& Ji = out[i];
    Ji.A = J.A;
    Ji.B = J.B;
    for (int k = 1; k < S; ++k) {
      Ji.A = J.A * Ji.A;
      Ji.B = J.A * Ji.B + J.B;
    }
    Ji.C.resize(J.C.rows(), 0);
    Ji.x_next.resize(0);
    Ji.rollouts = J.rollouts + S / 2;  // substep rollouts
  }
  return (substep_rollouts + S - 1) / S;
}

}  // namespace

int LinearizeAlong(ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x, const std::vector<Eigen::VectorXd>& u,
                   const LinearizationOptions& options, std::vector<IntervalJacobians>& out) {
  if (x.size() < u.size()) throw std::invalid_argument("LinearizeAlong: fewer states than torques");
  if (options.composed_substep) return LinearizeAlongComposed(dynamics, x, u, options, out);
  const std::vector<VirtualContactParameters> no_theta(static_cast<size_t>(dynamics.num_pairs()));
  const DynamicsMemory memory = dynamics.InitialMemory();
  out.resize(u.size());
  int rollouts = 0;
  for (size_t i = 0; i < u.size(); ++i) {
    LinearizeInterval(dynamics, x[i], u[i], no_theta, memory, options, out[i]);
    rollouts += out[i].rollouts;
  }
  return rollouts;
}

namespace {

// The tracking LQR's weights: Q = diag(1/position_scale², 1/velocity_scale²) on the state error and
// R = diag(1/u_lim²) on the torque.
Eigen::MatrixXd StateWeight(Eigen::Index n, double position_scale, double velocity_scale) {
  Eigen::VectorXd q(2 * n);
  q << Eigen::VectorXd::Constant(n, 1.0 / (position_scale * position_scale)),
      Eigen::VectorXd::Constant(n, 1.0 / (velocity_scale * velocity_scale));
  return q.asDiagonal();
}
Eigen::MatrixXd TorqueWeight(const Eigen::VectorXd& torque_limit) { return torque_limit.cwiseInverse().cwiseAbs2().asDiagonal(); }

}  // namespace

std::vector<Eigen::MatrixXd> TrackingGains(const std::vector<IntervalJacobians>& J, double position_scale,
                                           double velocity_scale, const Eigen::VectorXd& torque_limit) {
  const Eigen::MatrixXd Q = StateWeight(torque_limit.size(), position_scale, velocity_scale);
  const Eigen::MatrixXd R = TorqueWeight(torque_limit);
  std::vector<Eigen::MatrixXd> K(J.size());
  Eigen::MatrixXd P = Q;
  for (int i = static_cast<int>(J.size()) - 1; i >= 0; --i) {
    const Eigen::MatrixXd& A = J[static_cast<size_t>(i)].A;
    const Eigen::MatrixXd& B = J[static_cast<size_t>(i)].B;
    const Eigen::MatrixXd BtP = B.transpose() * P;
    Eigen::MatrixXd& Ki = K[static_cast<size_t>(i)];
    Ki = -(R + BtP * B).ldlt().solve(BtP * A);
    P = Q + A.transpose() * P * (A + B * Ki);
    P = 0.5 * (P + P.transpose());
  }
  return K;
}

MemoryTrackingGains TrackingGainsWithMemory(const std::vector<IntervalJacobians>& J, double position_scale, double velocity_scale,
                                            const Eigen::VectorXd& torque_limit, double step_weight) {
  if (!(step_weight >= 0.0)) throw std::invalid_argument("TrackingGainsWithMemory: step_weight must be >= 0");
  const Eigen::Index n = torque_limit.size(), nx = 2 * n, nz = 3 * n;
  const Eigen::MatrixXd Q = StateWeight(n, position_scale, velocity_scale);
  const Eigen::MatrixXd R = TorqueWeight(torque_limit);
  const Eigen::MatrixXd S = step_weight * R;
  // z = [δx; δu_{i−1}], z' = Az z + Bz δu_i; the cost zᵀQz z + δuᵀRz δu + 2 zᵀN δu.
  Eigen::MatrixXd Qz = Eigen::MatrixXd::Zero(nz, nz);
  Qz.topLeftCorner(nx, nx) = Q;
  Qz.bottomRightCorner(n, n) = S;
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(nz, n);
  N.bottomRows(n) = -S;
  const Eigen::MatrixXd Rz = R + S;
  Eigen::MatrixXd Az = Eigen::MatrixXd::Zero(nz, nz), Bz = Eigen::MatrixXd::Zero(nz, n);
  Bz.bottomRows(n).setIdentity();
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(nz, nz);
  P.topLeftCorner(nx, nx) = Q;  // the terminal cost: TrackingGains' Q on the state
  MemoryTrackingGains K;
  K.state.resize(J.size());
  K.previous.resize(J.size());
  for (int i = static_cast<int>(J.size()) - 1; i >= 0; --i) {
    Az.topLeftCorner(nx, nx) = J[static_cast<size_t>(i)].A;
    Bz.topRows(nx) = J[static_cast<size_t>(i)].B;
    const Eigen::MatrixXd G = Bz.transpose() * P * Az + N.transpose();
    const Eigen::MatrixXd Ki = -(Rz + Bz.transpose() * P * Bz).ldlt().solve(G);
    P = Qz + Az.transpose() * P * Az + G.transpose() * Ki;
    P = 0.5 * (P + P.transpose());
    K.state[static_cast<size_t>(i)] = Ki.leftCols(nx);
    K.previous[static_cast<size_t>(i)] = Ki.rightCols(n);
  }
  return K;
}

Eigen::VectorXd AccelerationLimitTorques(const mjModel& model, const Eigen::VectorXd& q, const JointLimits& limits) {
  const int n = static_cast<int>(q.size());
  MjDataPtr d = MakeData(model);
  std::copy_n(q.data(), n, d->qpos);
  mj_forward(&model, d.get());
  std::vector<mjtNum> mass(static_cast<size_t>(model.nv) * model.nv);
  mj_fullM(&model, mass.data(), d->qM);
  Eigen::VectorXd torque(n);
  for (int j = 0; j < n; ++j) torque[j] = mass[static_cast<size_t>(j) * model.nv + j] * limits.acceleration[j];
  return torque;
}

Eigen::VectorXd AccelerationTorqueUnits(const Scenario& scenario, const Eigen::VectorXd& q, double scale) {
  if (!(scale > 0.0)) throw std::invalid_argument("AccelerationTorqueUnits: scale must be > 0");
  if (q.size() != scenario.dof()) throw std::invalid_argument("AccelerationTorqueUnits: q must have one entry per joint");
  const JointLimits& lim = scenario.limits();
  return (scale * AccelerationLimitTorques(scenario.model(), q, lim)).cwiseMin(lim.torque);
}

std::vector<Eigen::MatrixXd> TrackingGainsAlong(ContactDynamics& dynamics, const std::vector<Eigen::VectorXd>& x,
                                                const std::vector<Eigen::VectorXd>& u, const LinearizationOptions& options,
                                                double position_scale, double velocity_scale, int* rollouts) {
  std::vector<IntervalJacobians> jac;
  const int spent = LinearizeAlong(dynamics, x, u, options, jac);
  if (rollouts != nullptr) *rollouts += spent;
  return TrackingGains(jac, position_scale, velocity_scale, dynamics.scenario().limits().torque);
}

}  // namespace insat
