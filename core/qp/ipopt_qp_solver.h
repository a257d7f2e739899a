#pragma once
// ConvexQpSolver backed by Ipopt (interior point, MUMPS), told that the problem is a QP: constant
// Jacobians and a constant (diagonal) Hessian, so it evaluates them once per solve.
//
// Threading: MUMPS, Ipopt's linear solver in Debian, is not thread-safe (shared Fortran module
// state; coin-or/Ipopt#733). Every IpoptQpSolver of a process therefore serializes its Ipopt calls
// on the process's one Ipopt lock (core/qp/ipopt_lock.h, shared with the baseline's collocation);
// the time spent waiting is reported so its cost is visible.

#include <memory>

#include "core/qp/convex_qp.h"

namespace insat {

struct IpoptQpOptions {
  double tolerance = 1e-8;
  int max_iterations = 300;
  int print_level = 0;
};

class IpoptQpSolver final : public ConvexQpSolver {
 public:
  explicit IpoptQpSolver(const IpoptQpOptions& options = {});
  ~IpoptQpSolver() override;
  /// Seconds this solver spent waiting for the process-wide Ipopt lock.
  double lock_wait_seconds() const { return lock_wait_seconds_; }

 private:
  QpSolution DoSolve(const ConvexQp& qp, const Eigen::VectorXd* initial) override;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double lock_wait_seconds_ = 0.0;
};

}  // namespace insat
