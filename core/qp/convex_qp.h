#pragma once
// A sparse convex quadratic program with a diagonal Hessian, the shape of SCvx's subproblem:
//
//   minimize    ½ Σ_i h_i z_i² + gᵀ z + c0
//   subject to  z_lo ≤ z ≤ z_hi,   c_lo ≤ A z ≤ c_hi        (rows with c_lo = c_hi are equalities)
//
// and the interface of a solver for it. Infinite bounds are ±kInfinity.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace insat {

inline constexpr double kInfinity = 1e20;

struct ConvexQp {
  Eigen::VectorXd hessian_diagonal;  ///< h ≥ 0, size n
  Eigen::VectorXd gradient;          ///< g, size n
  double constant = 0.0;             ///< c0
  Eigen::VectorXd lower, upper;      ///< variable bounds, size n
  std::vector<Eigen::Triplet<double>> constraint_entries;  ///< A as (row, col, value) triplets
  Eigen::VectorXd constraint_lower, constraint_upper;      ///< row bounds, size m

  int num_variables() const { return static_cast<int>(gradient.size()); }
  int num_constraints() const { return static_cast<int>(constraint_lower.size()); }
  double Objective(const Eigen::VectorXd& z) const {
    return 0.5 * z.dot(hessian_diagonal.cwiseProduct(z)) + gradient.dot(z) + constant;
  }
};

enum class QpStatus { kSolved, kInfeasible, kIterationLimit, kNumericalError };

struct QpSolution {
  QpStatus status = QpStatus::kNumericalError;
  Eigen::VectorXd z;
  double objective = 0.0;
  int iterations = 0;
  std::string message;
};

/// Solves ConvexQp instances. One instance is used by one thread at a time.
class ConvexQpSolver {
 public:
  virtual ~ConvexQpSolver() = default;
  /// `initial` (optional, size n) is a starting point hint.
  QpSolution Solve(const ConvexQp& qp, const Eigen::VectorXd* initial = nullptr);

 private:
  virtual QpSolution DoSolve(const ConvexQp& qp, const Eigen::VectorXd* initial) = 0;
};

}  // namespace insat
