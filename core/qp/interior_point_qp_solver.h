#pragma once
// ConvexQpSolver by a primal-dual interior-point method (Mehrotra predictor-corrector) written for
// SCvx's subproblem shape: a diagonal Hessian and sparse, time-banded constraints. Inequality rows
// become equality rows with bounded slacks, so every iteration solves one sparse quasi-definite KKT
// system [D + δI, Eᵀ; E, −δI] with Eigen's SimplicialLDLT (symbolic analysis once per QP).
//
// Why beside Ipopt: Debian's Ipopt uses MUMPS, which is not thread-safe, so IpoptQpSolver serializes
// every solve on a process-wide lock; this solver has no global state and runs in parallel workers.
// The two are cross-checked on the same problems in tests/qp/interior_point_qp_solver_test.cc.
//
// Threading: an instance is used by one thread at a time; instances are independent.

#include "core/qp/convex_qp.h"

namespace insat {

struct InteriorPointQpOptions {
  double tolerance = 1e-8;      ///< relative primal/dual residual and complementarity gap
  int max_iterations = 100;
  double regularization = 1e-8; ///< δ of the quasi-definite KKT matrix (chosen on QPs dumped from SCvx
                                ///< runs: 1e-9 loses the direction, 1e-7 and above slow convergence)
  int refinement_steps = 20;    ///< at most this many refinement steps against the unregularized system
};

class InteriorPointQpSolver final : public ConvexQpSolver {
 public:
  explicit InteriorPointQpSolver(const InteriorPointQpOptions& options = {}) : options_(options) {}

 private:
  QpSolution DoSolve(const ConvexQp& qp, const Eigen::VectorXd* initial) override;
  InteriorPointQpOptions options_;
};

}  // namespace insat
