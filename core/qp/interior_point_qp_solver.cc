#include "core/qp/interior_point_qp_solver.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <vector>

#include <Eigen/SparseCholesky>
#include <fmt/format.h>

namespace insat {
namespace {

bool Finite(double bound) { return std::abs(bound) < kInfinity; }

const bool kTrace = std::getenv("INSAT_IPM_TRACE") != nullptr;  // diagnostics, read once

// Largest α ∈ (0, 1] with s + α·ds ≥ (1 − τ)·s for every s > 0 (fraction to the boundary).
double StepToBoundary(const Eigen::VectorXd& s, const Eigen::VectorXd& ds, const std::vector<char>& active,
                      double tau) {
  double alpha = 1.0;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (active[i] && ds[i] < 0.0) alpha = std::min(alpha, -tau * s[i] / ds[i]);
  }
  return alpha;
}

}  // namespace

QpSolution InteriorPointQpSolver::DoSolve(const ConvexQp& qp, const Eigen::VectorXd* initial) {
  const int n = qp.num_variables();
  const int m = qp.num_constraints();

  // ---- Standard form: variables v = [z; s] (s: one slack per inequality row) ----
  //   min ½ vᵀ Q v + cᵀ v   s.t.  E v = r,   lo ≤ v ≤ hi
  std::vector<int> slack_of_row(m, -1);
  int num_slacks = 0;
  for (int j = 0; j < m; ++j) {
    if (qp.constraint_lower[j] != qp.constraint_upper[j]) slack_of_row[j] = num_slacks++;
  }
  const int nv = n + num_slacks;
  Eigen::VectorXd Q = Eigen::VectorXd::Zero(nv), c = Eigen::VectorXd::Zero(nv);
  Q.head(n) = qp.hessian_diagonal;
  c.head(n) = qp.gradient;
  Eigen::VectorXd lo(nv), hi(nv), r = Eigen::VectorXd::Zero(m);
  lo.head(n) = qp.lower;
  hi.head(n) = qp.upper;
  std::vector<Eigen::Triplet<double>> e_entries = qp.constraint_entries;
  for (int j = 0; j < m; ++j) {
    if (slack_of_row[j] < 0) {
      r[j] = qp.constraint_lower[j];
    } else {
      const int k = n + slack_of_row[j];
      e_entries.emplace_back(j, k, -1.0);
      lo[k] = qp.constraint_lower[j];
      hi[k] = qp.constraint_upper[j];
    }
  }
  Eigen::SparseMatrix<double> E(m, nv);
  E.setFromTriplets(e_entries.begin(), e_entries.end());
  const Eigen::SparseMatrix<double> Et = E.transpose();

  std::vector<char> has_lo(nv), has_hi(nv);
  for (int i = 0; i < nv; ++i) {
    has_lo[i] = Finite(lo[i]);
    has_hi[i] = Finite(hi[i]);
    if (has_lo[i] && has_hi[i] && lo[i] > hi[i]) {
      return {QpStatus::kInfeasible, Eigen::VectorXd::Zero(n), 0.0, 0, "a lower bound exceeds its upper bound"};
    }
  }

  // ---- Starting point: strictly inside the bounds ----
  Eigen::VectorXd v = Eigen::VectorXd::Zero(nv);
  if (initial) v.head(n) = *initial;
  if (num_slacks > 0) {
    const Eigen::VectorXd Az = E.leftCols(n) * v.head(n);
    for (int j = 0; j < m; ++j) {
      if (slack_of_row[j] >= 0) v[n + slack_of_row[j]] = Az[j];
    }
  }
  for (int i = 0; i < nv; ++i) {
    if (has_lo[i] && has_hi[i]) {
      const double width = hi[i] - lo[i];
      const double margin = std::min(1.0, 0.25 * width);
      v[i] = width > 0 ? std::clamp(v[i], lo[i] + margin, hi[i] - margin) : lo[i];
    } else if (has_lo[i]) {
      v[i] = std::max(v[i], lo[i] + 1.0);
    } else if (has_hi[i]) {
      v[i] = std::min(v[i], hi[i] - 1.0);
    }
  }
  // Fixed variables (lo == hi) are held exactly; they take no barrier.
  std::vector<char> fixed(nv, 0);
  for (int i = 0; i < nv; ++i) {
    if (has_lo[i] && has_hi[i] && lo[i] == hi[i]) {
      fixed[i] = 1;
      has_lo[i] = has_hi[i] = 0;
    }
  }
  Eigen::VectorXd zl = Eigen::VectorXd::Zero(nv), zu = Eigen::VectorXd::Zero(nv), y = Eigen::VectorXd::Zero(m);
  int num_bounds = 0;
  // Bound multipliers start where they would balance the linear cost (an L1 slack with cost 300
  // needs z_l ≈ 300), never below 1: a start far from dual feasibility stalls Mehrotra's method.
  for (int i = 0; i < nv; ++i) {
    if (has_lo[i]) zl[i] = std::max(1.0, c[i] + Q[i] * v[i]), ++num_bounds;
    if (has_hi[i]) zu[i] = std::max(1.0, -(c[i] + Q[i] * v[i])), ++num_bounds;
  }

  // ---- KKT matrix pattern: [D + δ, Eᵀ; E, −δ], D diagonal ----
  const double delta = options_.regularization;
  std::vector<Eigen::Triplet<double>> k_entries;
  k_entries.reserve(nv + m + 2 * e_entries.size());
  for (int i = 0; i < nv; ++i) k_entries.emplace_back(i, i, 1.0);
  for (int j = 0; j < m; ++j) k_entries.emplace_back(nv + j, nv + j, -delta);
  for (const auto& t : e_entries) {
    k_entries.emplace_back(nv + t.row(), t.col(), t.value());
    k_entries.emplace_back(t.col(), nv + t.row(), t.value());
  }
  Eigen::SparseMatrix<double> K(nv + m, nv + m);
  K.setFromTriplets(k_entries.begin(), k_entries.end());
  K.makeCompressed();
  std::vector<double*> diagonal(nv);
  for (int i = 0; i < nv; ++i) diagonal[i] = &K.coeffRef(i, i);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> ldlt;
  ldlt.analyzePattern(K);

  const double scale_p = 1.0 + r.lpNorm<Eigen::Infinity>();
  const double scale_d = 1.0 + c.lpNorm<Eigen::Infinity>();
  Eigen::VectorXd sl(nv), su(nv), D(nv);
  QpSolution out;
  out.status = QpStatus::kIterationLimit;
  double last_residual = std::numeric_limits<double>::infinity();
  int stalled = 0;

  auto solve_kkt = [&](const Eigen::VectorXd& rhs_v, const Eigen::VectorXd& rhs_y, Eigen::VectorXd& dv,
                       Eigen::VectorXd& dy) {
    Eigen::VectorXd rhs(nv + m);
    rhs << rhs_v, rhs_y;
    Eigen::VectorXd sol = ldlt.solve(rhs);
    // Iterative refinement against the unregularized system [D, Eᵀ; E, 0], until its residual is at
    // rounding level: the regularization δ and the wide range of D (bound-hugging variables) make a
    // single solve too inaccurate for the primal residual to converge.
    const double target = 1e-13 * (1.0 + rhs.lpNorm<Eigen::Infinity>());
    for (int k = 0; k < options_.refinement_steps; ++k) {
      Eigen::VectorXd res(nv + m);
      res.head(nv) = rhs_v - D.cwiseProduct(sol.head(nv)) - Et * sol.tail(m);
      res.tail(m) = rhs_y - E * sol.head(nv);
      for (int i = 0; i < nv; ++i) {
        if (fixed[i]) res[i] = 0.0;  // a fixed variable's row is D·Δv = 0 with D = 1e20
      }
      if (res.lpNorm<Eigen::Infinity>() <= target) break;
      sol += ldlt.solve(res);
    }
    dv = sol.head(nv);
    dy = -sol.tail(m);  // the system was symmetrized with −Δy
  };

  for (int it = 0; it < options_.max_iterations; ++it) {
    for (int i = 0; i < nv; ++i) {
      sl[i] = has_lo[i] ? v[i] - lo[i] : 1.0;
      su[i] = has_hi[i] ? hi[i] - v[i] : 1.0;
    }
    const Eigen::VectorXd rd = Q.cwiseProduct(v) + c - Et * y - zl + zu;  // dual residual
    const Eigen::VectorXd rp = E * v - r;                                 // primal residual
    double gap = 0.0;
    for (int i = 0; i < nv; ++i) {
      if (has_lo[i]) gap += sl[i] * zl[i];
      if (has_hi[i]) gap += su[i] * zu[i];
    }
    const double mu = num_bounds > 0 ? gap / num_bounds : 0.0;
    Eigen::VectorXd rd_free = rd;
    for (int i = 0; i < nv; ++i) {
      if (fixed[i]) rd_free[i] = 0.0;  // a fixed variable's multiplier absorbs its dual residual
    }
    out.iterations = it;
    last_residual = std::max({rp.lpNorm<Eigen::Infinity>() / scale_p, rd_free.lpNorm<Eigen::Infinity>() / scale_d, mu});
    if (!std::isfinite(last_residual)) last_residual = std::numeric_limits<double>::infinity();
    if (kTrace) {
      fmt::print(stderr, "ipm {:3d} rp {:.3e} rd {:.3e} mu {:.3e}\n", it, rp.lpNorm<Eigen::Infinity>() / scale_p,
                 rd_free.lpNorm<Eigen::Infinity>() / scale_d, mu);
    }
    if (rp.lpNorm<Eigen::Infinity>() <= options_.tolerance * scale_p &&
        rd_free.lpNorm<Eigen::Infinity>() <= options_.tolerance * scale_d && mu <= options_.tolerance) {
      out.status = QpStatus::kSolved;
      break;
    }

    // D = Q + Σ, with Σ = z_l/s_l + z_u/s_u; fixed variables get a huge weight (Δv = 0).
    for (int i = 0; i < nv; ++i) {
      double sigma = 0.0;
      if (has_lo[i]) sigma += zl[i] / sl[i];
      if (has_hi[i]) sigma += zu[i] / su[i];
      D[i] = fixed[i] ? 1e20 : Q[i] + sigma;
      *diagonal[i] = D[i] + delta;
    }
    ldlt.factorize(K);
    if (ldlt.info() != Eigen::Success) {
      out.status = QpStatus::kNumericalError;
      out.message = "KKT factorization failed";
      break;
    }

    // Right-hand side for a centering target σμ and second-order terms (corrector).
    Eigen::VectorXd dv, dy, dzl(nv), dzu(nv);
    auto direction = [&](double target, const Eigen::VectorXd* corr_l, const Eigen::VectorXd* corr_u) {
      Eigen::VectorXd rhs_v = -rd;
      for (int i = 0; i < nv; ++i) {
        if (fixed[i]) {
          rhs_v[i] = 0.0;
          continue;
        }
        if (has_lo[i]) rhs_v[i] += (target - (corr_l ? (*corr_l)[i] : 0.0)) / sl[i] - zl[i];
        if (has_hi[i]) rhs_v[i] -= (target - (corr_u ? (*corr_u)[i] : 0.0)) / su[i] - zu[i];
      }
      solve_kkt(rhs_v, -rp, dv, dy);
      for (int i = 0; i < nv; ++i) {
        dzl[i] = has_lo[i] ? (target - (corr_l ? (*corr_l)[i] : 0.0) - sl[i] * zl[i] - zl[i] * dv[i]) / sl[i] : 0.0;
        dzu[i] = has_hi[i] ? (target - (corr_u ? (*corr_u)[i] : 0.0) - su[i] * zu[i] + zu[i] * dv[i]) / su[i] : 0.0;
      }
    };
    auto max_step = [&](double tau) {
      double alpha = StepToBoundary(sl, dv, has_lo, tau);
      alpha = std::min(alpha, StepToBoundary(su, -dv, has_hi, tau));
      alpha = std::min(alpha, StepToBoundary(zl, dzl, has_lo, tau));
      alpha = std::min(alpha, StepToBoundary(zu, dzu, has_hi, tau));
      return alpha;
    };

    // Predictor (affine scaling), then Mehrotra's centering and corrector.
    direction(0.0, nullptr, nullptr);
    const double alpha_aff = max_step(1.0);
    double gap_aff = 0.0;
    for (int i = 0; i < nv; ++i) {
      if (has_lo[i]) gap_aff += (sl[i] + alpha_aff * dv[i]) * (zl[i] + alpha_aff * dzl[i]);
      if (has_hi[i]) gap_aff += (su[i] - alpha_aff * dv[i]) * (zu[i] + alpha_aff * dzu[i]);
    }
    const double mu_aff = num_bounds > 0 ? gap_aff / num_bounds : 0.0;
    const double sigma = mu > 0 ? std::pow(mu_aff / mu, 3) : 0.0;
    Eigen::VectorXd corr_l = dv.cwiseProduct(dzl), corr_u = (-dv).cwiseProduct(dzu);
    direction(sigma * mu, &corr_l, &corr_u);
    const double alpha = max_step(0.995);
    if (!std::isfinite(alpha) || !dv.allFinite() || !dy.allFinite()) {
      out.status = QpStatus::kNumericalError;
      out.message = "non-finite search direction";
      break;
    }
    // A stalled method (a blocking bound keeps every step tiny) fails fast so that the caller can
    // fall back to another solver instead of spending the iteration budget.
    stalled = alpha < 1e-6 ? stalled + 1 : 0;
    if (stalled >= 5) {
      out.status = QpStatus::kNumericalError;
      out.message = "stalled at a blocking bound";
      break;
    }
    v += alpha * dv;
    y += alpha * dy;
    zl += alpha * dzl;
    zu += alpha * dzu;
    for (int i = 0; i < nv; ++i) {
      if (fixed[i]) v[i] = lo[i];
    }
  }
  if (out.status != QpStatus::kSolved && last_residual <= 1e-6) {
    out.status = QpStatus::kSolved;  // acceptable level, like Ipopt's Solved_To_Acceptable_Level
  }
  out.z = v.head(n);
  out.objective = qp.Objective(out.z);
  out.message = fmt::format("interior point: {} after {} iterations",
                            out.status == QpStatus::kSolved ? "solved" : "not converged", out.iterations);
  return out;
}

}  // namespace insat
