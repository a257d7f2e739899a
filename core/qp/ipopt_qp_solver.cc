#include "core/qp/ipopt_qp_solver.h"

#include <chrono>
#include <cstdlib>
#include <mutex>
#include <stdexcept>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <fmt/format.h>

#include "core/qp/ipopt_lock.h"

namespace insat {

QpSolution ConvexQpSolver::Solve(const ConvexQp& qp, const Eigen::VectorXd* initial) {
  const int n = qp.num_variables(), m = qp.num_constraints();
  auto fail = [](const std::string& what) { throw std::invalid_argument("ConvexQpSolver: " + what); };
  if (qp.hessian_diagonal.size() != n || qp.lower.size() != n || qp.upper.size() != n) fail("variable sizes differ");
  if (qp.constraint_upper.size() != m) fail("constraint bound sizes differ");
  if ((qp.hessian_diagonal.array() < 0).any()) fail("the Hessian must be positive semidefinite");
  for (const auto& t : qp.constraint_entries) {
    if (t.row() < 0 || t.row() >= m || t.col() < 0 || t.col() >= n) fail("constraint entry out of range");
  }
  if (initial && initial->size() != n) fail("initial point has the wrong size");
  return DoSolve(qp, initial);
}

std::mutex& IpoptLock() {
  static std::mutex mutex;
  return mutex;
}

std::string IpoptStatusName(int status) {
  switch (static_cast<Ipopt::ApplicationReturnStatus>(status)) {
    case Ipopt::Solve_Succeeded: return "solve succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "solved to acceptable level";
    case Ipopt::Infeasible_Problem_Detected: return "infeasible problem detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "search direction too small";
    case Ipopt::Diverging_Iterates: return "diverging iterates";
    case Ipopt::User_Requested_Stop: return "stopped (time limit or cancel)";
    case Ipopt::Feasible_Point_Found: return "feasible point found";
    case Ipopt::Maximum_Iterations_Exceeded: return "maximum iterations exceeded";
    case Ipopt::Restoration_Failed: return "restoration failed";
    case Ipopt::Error_In_Step_Computation: return "error in step computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "maximum CPU time exceeded";
    default: return fmt::format("Ipopt status {}", status);
  }
}

namespace {

// The QP as an Ipopt TNLP. Indices are 0-based (C style).
class QpTnlp final : public Ipopt::TNLP {
 public:
  QpTnlp(const ConvexQp& qp, const Eigen::VectorXd* initial) : qp_(qp), initial_(initial) {}

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac, Ipopt::Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = qp_.num_variables();
    m = qp_.num_constraints();
    nnz_jac = static_cast<Ipopt::Index>(qp_.constraint_entries.size());
    nnz_h = n;
    style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    for (int i = 0; i < n; ++i) {
      x_l[i] = qp_.lower[i];
      x_u[i] = qp_.upper[i];
    }
    for (int j = 0; j < m; ++j) {
      g_l[j] = qp_.constraint_lower[j];
      g_u[j] = qp_.constraint_upper[j];
    }
    return true;
  }
  bool get_starting_point(Ipopt::Index n, bool, Ipopt::Number* x, bool, Ipopt::Number*, Ipopt::Number*, Ipopt::Index,
                          bool, Ipopt::Number*) override {
    for (int i = 0; i < n; ++i) {
      const double guess = initial_ ? (*initial_)[i] : 0.0;
      x[i] = std::min(std::max(guess, qp_.lower[i]), qp_.upper[i]);
    }
    return true;
  }
  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number& f) override {
    f = qp_.Objective(Eigen::Map<const Eigen::VectorXd>(x, n));
    return true;
  }
  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad) override {
    for (int i = 0; i < n; ++i) grad[i] = qp_.hessian_diagonal[i] * x[i] + qp_.gradient[i];
    return true;
  }
  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    std::fill_n(g, m, 0.0);
    for (const auto& t : qp_.constraint_entries) g[t.row()] += t.value() * x[t.col()];
    return true;
  }
  bool eval_jac_g(Ipopt::Index, const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index nele, Ipopt::Index* rows,
                  Ipopt::Index* cols, Ipopt::Number* values) override {
    if (values == nullptr) {
      for (int k = 0; k < nele; ++k) {
        rows[k] = qp_.constraint_entries[k].row();
        cols[k] = qp_.constraint_entries[k].col();
      }
    } else {
      for (int k = 0; k < nele; ++k) values[k] = qp_.constraint_entries[k].value();
    }
    return true;
  }
  bool eval_h(Ipopt::Index n, const Ipopt::Number*, bool, Ipopt::Number obj_factor, Ipopt::Index, const Ipopt::Number*,
              bool, Ipopt::Index, Ipopt::Index* rows, Ipopt::Index* cols, Ipopt::Number* values) override {
    if (values == nullptr) {
      for (int i = 0; i < n; ++i) rows[i] = cols[i] = i;
    } else {
      for (int i = 0; i < n; ++i) values[i] = obj_factor * qp_.hessian_diagonal[i];
    }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn status, Ipopt::Index n, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*,
                         Ipopt::Number obj_value, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    solver_status = status;
    z = Eigen::Map<const Eigen::VectorXd>(x, n);
    objective = obj_value;
  }

  Ipopt::SolverReturn solver_status = Ipopt::INTERNAL_ERROR;
  Eigen::VectorXd z;
  double objective = 0.0;

 private:
  const ConvexQp& qp_;
  const Eigen::VectorXd* initial_;
};

}  // namespace

struct IpoptQpSolver::Impl {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
};

IpoptQpSolver::IpoptQpSolver(const IpoptQpOptions& options) : impl_(std::make_unique<Impl>()) {
  std::lock_guard<std::mutex> lock(IpoptLock());
  impl_->app = IpoptApplicationFactory();
  auto& o = *impl_->app->Options();
  o.SetIntegerValue("print_level", std::getenv("INSAT_IPOPT_PRINT") ? std::atoi(std::getenv("INSAT_IPOPT_PRINT")) : options.print_level);
  o.SetStringValue("sb", "yes");
  o.SetNumericValue("tol", options.tolerance);
  o.SetIntegerValue("max_iter", options.max_iterations);
  o.SetStringValue("hessian_constant", "yes");
  o.SetStringValue("jac_c_constant", "yes");
  o.SetStringValue("jac_d_constant", "yes");
  o.SetStringValue("mu_strategy", "adaptive");
  o.SetNumericValue("bound_push", 1e-6);
  o.SetNumericValue("bound_frac", 1e-6);
  if (impl_->app->Initialize() != Ipopt::Solve_Succeeded) throw std::runtime_error("Ipopt failed to initialize");
}

IpoptQpSolver::~IpoptQpSolver() {
  std::lock_guard<std::mutex> lock(IpoptLock());
  impl_.reset();
}

QpSolution IpoptQpSolver::DoSolve(const ConvexQp& qp, const Eigen::VectorXd* initial) {
  Ipopt::SmartPtr<QpTnlp> tnlp = new QpTnlp(qp, initial);
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(IpoptLock());
  lock_wait_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const Ipopt::ApplicationReturnStatus status = impl_->app->OptimizeTNLP(tnlp);
  int iterations = 0;
  if (Ipopt::IsValid(impl_->app->Statistics())) iterations = impl_->app->Statistics()->IterationCount();
  lock.unlock();

  QpSolution s;
  s.z = tnlp->z.size() == qp.num_variables() ? tnlp->z : Eigen::VectorXd::Zero(qp.num_variables());
  s.objective = qp.Objective(s.z);
  s.iterations = iterations;
  switch (status) {
    case Ipopt::Solve_Succeeded:
    case Ipopt::Solved_To_Acceptable_Level:
      s.status = QpStatus::kSolved;
      break;
    case Ipopt::Infeasible_Problem_Detected:
      s.status = QpStatus::kInfeasible;
      break;
    case Ipopt::Maximum_Iterations_Exceeded:
      s.status = QpStatus::kIterationLimit;
      break;
    default:
      s.status = QpStatus::kNumericalError;
  }
  s.message = fmt::format("Ipopt: {} after {} iterations", IpoptStatusName(static_cast<int>(status)), iterations);
  return s;
}

}  // namespace insat
