#include "core/dynamics/linearization.h"

#include <algorithm>

#include <catch2/catch.hpp>

#include "test_paths.h"

using namespace insat;

namespace {
struct Fixture {
  std::shared_ptr<const Scenario> scenario =
      std::make_shared<const Scenario>(Scenario::Load(test::TestModelPath("two_link_table")));
  ContactDynamics dynamics{scenario};
  // Hovering ~3 cm above the table, moving down towards it: virtual forces in range, no MuJoCo contact.
  Eigen::VectorXd x = (Eigen::VectorXd(4) << -0.25, 0.1, -0.2, 0.3).finished();
  Eigen::VectorXd u = (Eigen::VectorXd(2) << 9.0, 2.5).finished();
  std::vector<VirtualContactParameters> theta;
  Fixture() : theta(dynamics.num_pairs(), VirtualContactParameters{15.0, 2.0, 0.5}) {}

  Eigen::VectorXd F(const Eigen::VectorXd& xx, const Eigen::VectorXd& uu, const std::vector<VirtualContactParameters>& th) {
    DynamicsMemory memory = dynamics.InitialMemory();
    Eigen::VectorXd next;
    dynamics.Step(xx, uu, th, memory, next);
    return next;
  }
};
LinearizationOptions Differences(double epsilon, bool centered) {
  LinearizationOptions options;
  options.epsilon = epsilon;
  options.centered = centered;
  return options;
}
}  // namespace

TEST_CASE("interval linearization predicts rollout differences", "[linearization]") {
  Fixture f;
  IntervalJacobians J;
  IntervalReport report;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, f.dynamics.InitialMemory(), {}, J, &report);
  REQUIRE(report.max_virtual_force > 0.0);
  REQUIRE(J.A.rows() == 4);
  REQUIRE(J.B.cols() == 2);
  REQUIRE(J.C.cols() == 3 * f.dynamics.num_pairs());
  CHECK(J.C.cwiseAbs().maxCoeff() > 0.0);

  // Perturb everything at once by a small step and compare with the rollout difference; then halve
  // the step: the error of a correct first-order model shrinks quadratically (≥ 3× per halving).
  auto residual = [&](double scale, double* actual_norm) {
    const Eigen::VectorXd dx = scale * (Eigen::VectorXd(4) << 2e-4, -1e-4, 3e-4, -2e-4).finished();
    const Eigen::VectorXd du = scale * (Eigen::VectorXd(2) << 1e-2, -2e-2).finished();
    std::vector<VirtualContactParameters> theta2 = f.theta;
    Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(J.C.cols());
    for (int p = 0; p < f.dynamics.num_pairs(); ++p) {
      dtheta.segment(3 * p, 3) << scale * 0.05, scale * 0.02, scale * 0.01;
      theta2[p].k += dtheta[3 * p];
      theta2[p].b += dtheta[3 * p + 1];
      theta2[p].mu += dtheta[3 * p + 2];
    }
    const Eigen::VectorXd actual = f.F(f.x + dx, f.u + du, theta2) - J.x_next;
    const Eigen::VectorXd predicted = J.A * dx + J.B * du + J.C * dtheta;
    *actual_norm = actual.norm();
    return (predicted - actual).norm();
  };
  double a1 = 0, a2 = 0, a4 = 0;
  const double e1 = residual(1.0, &a1), e2 = residual(0.5, &a2), e4 = residual(0.25, &a4);
  INFO("relative errors " << e1 / a1 << " " << e2 / a2 << " " << e4 / a4);
  REQUIRE(a1 > 1e-5);
  CHECK(e1 <= 2e-3 * a1);
  CHECK(e1 / e2 >= 3.0);
  CHECK(e2 / e4 >= 3.0);
}

TEST_CASE("forward and central differences agree and memory is left untouched", "[linearization]") {
  Fixture f;
  DynamicsMemory memory = f.dynamics.InitialMemory();
  memory.qacc_warmstart << 0.1, -0.2;
  const DynamicsMemory before = memory;
  IntervalJacobians forward, central;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, Differences(1e-6, false), forward);
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, Differences(1e-5, true), central);
  CHECK(memory.qacc_warmstart == before.qacc_warmstart);
  CHECK((forward.A - central.A).norm() <= 1e-4 * central.A.norm());
  CHECK((forward.B - central.B).norm() <= 1e-4 * central.B.norm());
  IntervalReport report;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, Differences(1e-5, true), central, &report);
  const int in_range = static_cast<int>(std::count(report.pair_in_range.begin(), report.pair_in_range.end(), 1));
  REQUIRE(in_range > 0);
  CHECK(in_range < f.dynamics.num_pairs());  // the columns of far pairs were skipped
  CHECK(central.rollouts == 1 + 2 * (4 + 2 + 3 * in_range));
}

TEST_CASE("bundled Jacobians: the finite differences where smooth, repeatable by their seed", "[linearization]") {
  Fixture f;
  const DynamicsMemory memory = f.dynamics.InitialMemory();
  IntervalJacobians central, bundled, again, other;
  IntervalReport report;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, Differences(1e-5, true), central, &report);
  const int in_range = static_cast<int>(std::count(report.pair_in_range.begin(), report.pair_in_range.end(), 1));
  LinearizationOptions smoothed = Differences(1e-5, true);
  smoothed.bundle_samples = 12;
  smoothed.bundle_scale = (Eigen::VectorXd(6) << 1e-5, 1e-5, 1e-4, 1e-4, 1e-4, 1e-4).finished();
  smoothed.bundle_seed = 7;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, smoothed, bundled);
  // At perturbations this small the interval is linear: the least-squares fit is the Jacobian.
  CHECK((bundled.A - central.A).norm() <= 1e-3 * central.A.norm());
  CHECK((bundled.B - central.B).norm() <= 1e-3 * central.B.norm());
  CHECK(bundled.C == central.C);  // θ's columns stay finite differences
  CHECK(bundled.rollouts == 1 + 2 * 12 + 2 * 3 * in_range);
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, smoothed, again);
  CHECK(again.A == bundled.A);
  CHECK(again.B == bundled.B);
  smoothed.bundle_seed = 8;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, smoothed, other);
  CHECK(other.A != bundled.A);

  // At a step's scale (200× larger) the fit is the interval's average slope there; where the interval is
  // smooth, as here, it still predicts a step of that scale to 1 % (the finite differences do better here;
  // across MuJoCo's contact kinks they are one side's slope: docs/BENCHMARKS.md, "Twenty-fifth session").
  smoothed.bundle_scale *= 200.0;
  smoothed.bundle_samples = 48;
  LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, smoothed, bundled);
  const Eigen::VectorXd dx = (Eigen::VectorXd(4) << 2e-3, -1e-3, 2e-2, -2e-2).finished();
  const Eigen::VectorXd du = (Eigen::VectorXd(2) << 2e-2, -1e-2).finished();
  const Eigen::VectorXd actual = f.F(f.x + dx, f.u + du, f.theta) - f.F(f.x - dx, f.u - du, f.theta);
  const double fd_error = (2.0 * (central.A * dx + central.B * du) - actual).norm();
  const double bundled_error = (2.0 * (bundled.A * dx + bundled.B * du) - actual).norm();
  INFO("fd " << fd_error << " bundled " << bundled_error << " of " << actual.norm());
  CHECK(bundled_error <= 0.01 * actual.norm());
  CHECK(fd_error <= 0.01 * actual.norm());

  smoothed.bundle_samples = 5;  // fewer pairs than states + torques: under-determined
  CHECK_THROWS_WITH(LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, smoothed, other),
                    Catch::Contains("bundle_samples"));
  smoothed.bundle_samples = 12;
  smoothed.bundle_scale.resize(4);
  CHECK_THROWS_WITH(LinearizeInterval(f.dynamics, f.x, f.u, f.theta, memory, smoothed, other),
                    Catch::Contains("bundle_scale"));
}

TEST_CASE("pairs out of the detection range get exactly zero columns and cost no rollouts", "[linearization]") {
  Fixture f;
  Eigen::VectorXd high = f.x;
  high[0] = 1.2;  // arm raised far above the table
  high[2] = high[3] = 0.0;
  IntervalJacobians J;
  IntervalReport report;
  LinearizeInterval(f.dynamics, high, f.u, f.theta, f.dynamics.InitialMemory(), {}, J, &report);
  CHECK(J.C.isZero(0.0));
  CHECK(J.rollouts == 1 + 4 + 2);
}

TEST_CASE("free-space dynamics and linearization along a trajectory", "[linearization]") {
  Fixture f;
  // The free-space copy ignores the table: a link pressed into it falls through.
  const std::unique_ptr<ContactDynamics> free = MakeFreeSpaceDynamics(f.dynamics);
  CHECK((free->model().opt.disableflags & mjDSBL_CONTACT) != 0);
  CHECK((f.dynamics.model().opt.disableflags & mjDSBL_CONTACT) == 0);
  const std::vector<Eigen::VectorXd> u(12, Eigen::VectorXd::Zero(2));  // no torque: the arm drops onto the table
  const RolloutResult with_table = Rollout(f.dynamics, f.x, u);
  const RolloutResult without = Rollout(*free, f.x, u);
  CHECK((with_table.x.back() - without.x.back()).cwiseAbs().maxCoeff() > 1e-3);

  // LinearizeAlong is LinearizeInterval at every interval from the initial memory, virtual forces off.
  std::vector<IntervalJacobians> along;
  const int rollouts = LinearizeAlong(*free, without.x, u, {}, along);
  REQUIRE(along.size() == u.size());
  int expected = 0;
  const std::vector<VirtualContactParameters> off(static_cast<size_t>(free->num_pairs()));
  for (size_t i = 0; i < u.size(); ++i) {
    IntervalJacobians one;
    LinearizeInterval(*free, without.x[i], u[i], off, free->InitialMemory(), {}, one);
    CHECK(along[i].A == one.A);
    CHECK(along[i].B == one.B);
    expected += one.rollouts;
  }
  CHECK(rollouts == expected);

  // composed_substep: one substep's Jacobian, taken at the interval's middle, composed over the
  // interval matches the whole interval differenced to second order in the state's change over it
  // (the arm falls freely here, up to 3 rad/s: 0.56 % on A; at the interval's start it is 4.8 %),
  // at a fraction of the rollouts.
  std::vector<IntervalJacobians> composed;
  LinearizationOptions cheap;
  cheap.composed_substep = true;
  const int composed_rollouts = LinearizeAlong(*free, without.x, u, cheap, composed);
  REQUIRE(composed.size() == u.size());
  double worst_a = 0.0, worst_b = 0.0;
  int substep_rollouts = 0;
  for (size_t i = 0; i < u.size(); ++i) {
    worst_a = std::max(worst_a, (composed[i].A - along[i].A).norm() / along[i].A.norm());
    worst_b = std::max(worst_b, (composed[i].B - along[i].B).norm() / along[i].B.norm());
    substep_rollouts += composed[i].rollouts;
  }
  INFO("relative differences to the whole interval differenced: A " << worst_a << ", B " << worst_b);
  CHECK(worst_a < 0.01);
  CHECK(worst_b < 0.01);
  CHECK(worst_a > 0.0);  // a different computation, not the same one
  const int substeps = free->options().substeps;
  CHECK(substep_rollouts == static_cast<int>(u.size()) * (substeps / 2 + 4 + 2 + 1));  // to the middle, then N = 2 joints
  CHECK(composed_rollouts == (substep_rollouts + substeps - 1) / substeps);
  CHECK(composed_rollouts * 3 < rollouts);

  const std::vector<Eigen::MatrixXd> K = TrackingGains(along, 0.01, 0.1, f.scenario->limits().torque);
  REQUIRE(K.size() == u.size());
  CHECK(K.front().rows() == 2);
  CHECK(K.front().cols() == 4);
  CHECK(K.front().allFinite());
  CHECK_THROWS_AS(LinearizeAlong(*free, {f.x}, u, {}, along), std::invalid_argument);

  // The law with memory: without a cost on the torque step it is TrackingGains' law; with one, it
  // reacts to a state error with a smaller first torque and keeps part of its last correction.
  const MemoryTrackingGains plain = TrackingGainsWithMemory(along, 0.01, 0.1, f.scenario->limits().torque, 0.0);
  REQUIRE(plain.state.size() == u.size());
  for (size_t i = 0; i < u.size(); ++i) {
    CHECK((plain.state[i] - K[i]).cwiseAbs().maxCoeff() <= 1e-9 * K[i].cwiseAbs().maxCoeff());
    CHECK(plain.previous[i].cwiseAbs().maxCoeff() == 0.0);
  }
  const MemoryTrackingGains smooth = TrackingGainsWithMemory(along, 0.01, 0.1, f.scenario->limits().torque, 100.0);
  CHECK(smooth.state.front().rows() == 2);
  CHECK(smooth.state.front().cols() == 4);
  CHECK(smooth.previous.front().rows() == 2);
  CHECK(smooth.previous.front().cols() == 2);
  // On the linear model from a 0.01 rad error: the law with memory steps its torque by less.
  auto largest_step = [&](const MemoryTrackingGains& law) {
    Eigen::VectorXd dx = Eigen::VectorXd::Zero(4), du_before = Eigen::VectorXd::Zero(2);
    dx[0] = 0.01;
    double step = 0.0;
    for (size_t i = 0; i < u.size(); ++i) {
      const Eigen::VectorXd du = law.state[i] * dx + law.previous[i] * du_before;
      step = std::max(step, (du - du_before).cwiseAbs().maxCoeff());
      dx = along[i].A * dx + along[i].B * du;
      du_before = du;
    }
    return step;
  };
  CHECK(largest_step(smooth) < 0.5 * largest_step(plain));
  CHECK_THROWS_AS(TrackingGainsWithMemory(along, 0.01, 0.1, f.scenario->limits().torque, -1.0), std::invalid_argument);
}

TEST_CASE("acceleration torque units: the torque that alone gives a joint its acceleration limit", "[linearization]") {
  Fixture f;
  const Scenario& s = *f.scenario;
  const int n = s.dof();
  const Eigen::VectorXd q = f.x.head(n);
  // Independently by inverse dynamics at rest: τ(q̈_lim,j e_j) − τ(0) = M e_j q̈_lim,j, whose j-th entry is
  // M_jj q̈_lim,j.
  const mjModel& m = s.model();
  MjDataPtr d = MakeData(m);
  auto inverse = [&](const Eigen::VectorXd& qacc) {
    std::copy_n(q.data(), n, d->qpos);
    std::fill_n(d->qvel, m.nv, 0.0);
    std::copy_n(qacc.data(), n, d->qacc);
    mj_inverse(&m, d.get());
    return Eigen::Map<const Eigen::VectorXd>(d->qfrc_inverse, n).eval();
  };
  const Eigen::VectorXd bias = inverse(Eigen::VectorXd::Zero(n));
  Eigen::VectorXd raw(n);  // M_jj q̈_lim,j, uncapped
  for (int j = 0; j < n; ++j) raw[j] = inverse(Eigen::VectorXd::Unit(n, j) * s.limits().acceleration[j])[j] - bias[j];
  for (const double scale : {0.01, 1.0, 2.0}) {
    const Eigen::VectorXd units = AccelerationTorqueUnits(s, q, scale);
    REQUIRE(units.size() == n);
    for (int j = 0; j < n; ++j) CHECK(units[j] == Approx(std::min(s.limits().torque[j], scale * raw[j])).epsilon(1e-9));
  }
  CHECK((AccelerationTorqueUnits(s, q, 0.01).array() < s.limits().torque.array()).all());  // a small scale is not capped
  CHECK(AccelerationTorqueUnits(s, q, 1e9) == s.limits().torque);  // capped at the torque limits
  CHECK_THROWS_AS(AccelerationTorqueUnits(s, q, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(AccelerationTorqueUnits(s, Eigen::VectorXd::Zero(n + 1), 1.0), std::invalid_argument);
}
