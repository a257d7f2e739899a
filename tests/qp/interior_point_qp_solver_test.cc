#include "core/qp/interior_point_qp_solver.h"

#include <random>

#include <catch2/catch.hpp>

#include "core/qp/ipopt_qp_solver.h"

using namespace insat;

namespace {
// A random feasible QP of SCvx's shape: diagonal PSD Hessian (some zeros), free and bounded variables,
// equality rows and one- and two-sided inequality rows, built around a known feasible point.
ConvexQp RandomQp(std::mt19937& rng, int n, int m_eq, int m_in) {
  std::normal_distribution<double> N01;
  std::uniform_real_distribution<double> U01;
  ConvexQp qp;
  qp.hessian_diagonal.resize(n);
  qp.gradient.resize(n);
  qp.lower.resize(n);
  qp.upper.resize(n);
  Eigen::VectorXd x0(n);
  for (int i = 0; i < n; ++i) {
    x0[i] = N01(rng);
    qp.hessian_diagonal[i] = U01(rng) < 0.3 ? 0.0 : U01(rng) * 5.0;
    qp.gradient[i] = 3.0 * N01(rng);
    const double kind = U01(rng);
    qp.lower[i] = kind < 0.3 ? -kInfinity : x0[i] - U01(rng);
    qp.upper[i] = kind > 0.6 ? kInfinity : x0[i] + U01(rng);
    if (qp.hessian_diagonal[i] == 0.0) {  // keep the QP bounded: zero curvature needs bounds
      qp.lower[i] = x0[i] - 1.0;
      qp.upper[i] = x0[i] + 1.0;
    }
  }
  const int m = m_eq + m_in;
  qp.constraint_lower.resize(m);
  qp.constraint_upper.resize(m);
  for (int j = 0; j < m; ++j) {
    double ax = 0.0;
    for (int k = 0; k < 4; ++k) {
      const int col = static_cast<int>(U01(rng) * n) % n;
      const double a = N01(rng);
      qp.constraint_entries.emplace_back(j, col, a);
      ax += a * x0[col];
    }
    if (j < m_eq) {
      qp.constraint_lower[j] = qp.constraint_upper[j] = ax;
    } else {
      const double kind = U01(rng);
      qp.constraint_lower[j] = kind < 0.3 ? -kInfinity : ax - U01(rng);
      qp.constraint_upper[j] = kind > 0.7 ? kInfinity : ax + U01(rng);
    }
  }
  return qp;
}

double MaxViolation(const ConvexQp& qp, const Eigen::VectorXd& z) {
  Eigen::VectorXd az = Eigen::VectorXd::Zero(qp.num_constraints());
  for (const auto& t : qp.constraint_entries) az[t.row()] += t.value() * z[t.col()];
  double v = 0.0;
  for (int i = 0; i < qp.num_variables(); ++i) v = std::max({v, qp.lower[i] - z[i], z[i] - qp.upper[i]});
  for (int j = 0; j < qp.num_constraints(); ++j) {
    v = std::max({v, qp.constraint_lower[j] - az[j], az[j] - qp.constraint_upper[j]});
  }
  return v;
}
}  // namespace

TEST_CASE("interior-point QP solver agrees with Ipopt on random SCvx-shaped QPs", "[qp]") {
  std::mt19937 rng(7);
  InteriorPointQpSolver dut;
  IpoptQpSolver reference;
  for (int trial = 0; trial < 20; ++trial) {
    INFO("trial " << trial);
    const ConvexQp qp = RandomQp(rng, 60, 15, 25);
    const QpSolution ours = dut.Solve(qp);
    const QpSolution ipopt = reference.Solve(qp);
    REQUIRE(ipopt.status == QpStatus::kSolved);
    REQUIRE(ours.status == QpStatus::kSolved);
    CHECK(MaxViolation(qp, ours.z) <= 1e-7);
    CHECK(ours.objective == Approx(ipopt.objective).epsilon(1e-6).margin(1e-6));
  }
}

TEST_CASE("interior-point QP solver: a bound problem with a known answer", "[qp]") {
  // min ½(x0² + x1²) − 2 x0 − 2 x1   s.t.  x0 + x1 = 1,  x0 ≤ 0.2,  x1 free  ->  x = (0.2, 0.8)
  ConvexQp qp;
  qp.hessian_diagonal = Eigen::Vector2d(1, 1);
  qp.gradient = Eigen::Vector2d(-2, -2);
  qp.lower = Eigen::Vector2d(-kInfinity, -kInfinity);
  qp.upper = Eigen::Vector2d(0.2, kInfinity);
  qp.constraint_entries = {{0, 0, 1.0}, {0, 1, 1.0}};
  qp.constraint_lower = Eigen::VectorXd::Constant(1, 1.0);
  qp.constraint_upper = Eigen::VectorXd::Constant(1, 1.0);
  const QpSolution s = InteriorPointQpSolver().Solve(qp);
  REQUIRE(s.status == QpStatus::kSolved);
  CHECK(s.z[0] == Approx(0.2).margin(1e-7));
  CHECK(s.z[1] == Approx(0.8).margin(1e-7));
}
