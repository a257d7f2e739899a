#include "core/baseline/collocation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <stdexcept>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <fmt/format.h>

#include "core/dynamics/static_torque.h"
#include "core/optimization/inverse_dynamics_optimizer.h"
#include "core/qp/ipopt_lock.h"

namespace insat {

void CollocationOptions::Validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("CollocationOptions: " + what); };
  if (!(torque_scale > 0.0)) fail("torque_scale must be > 0 (+inf: no torque bound)");
  if (!(torque_fraction > 0.0 && torque_fraction <= 1.0)) fail("torque_fraction must be in (0, 1]");
  if (!(velocity_fraction > 0.0 && velocity_fraction <= 1.0)) fail("velocity_fraction must be in (0, 1]");
  if (!(acceleration_fraction > 0.0 && acceleration_fraction <= 1.0)) fail("acceleration_fraction must be in (0, 1]");
  if (max_iterations < 1) fail("max_iterations must be >= 1");
  if (!(max_seconds > 0.0)) fail("max_seconds must be > 0");
  if (!(tolerance > 0.0)) fail("tolerance must be > 0");
  if (!(finite_difference_step > 0.0)) fail("finite_difference_step must be > 0");
}

namespace {

constexpr double kIpoptInfinity = 2e19;
// A bound of the transcription holds if |value| ≤ bound·(1 + slack): the bounds sit below the real
// limits (the fractions of CollocationOptions), and the validator alone judges the plan.
constexpr double kBoundSlack = 1e-3;

// The transcription as an Ipopt TNLP (0-based indices).
class CollocationTnlp final : public Ipopt::TNLP {
 public:
  CollocationTnlp(DirectCollocation& owner, const CollocationProblem& pb, const CollocationOptions& opt,
                  const StopCondition& stop)
      : owner_(owner), pb_(pb), opt_(opt), stop_(stop), lim_(owner.scenario().limits()) {
    n_ = owner.scenario().dof();
    K_ = static_cast<int>(pb.initial.size()) - 1;
    free_ = K_ - 2;
    knots_ = pb.initial;
    knots_.front() = pb.start.q;
    knots_[K_ - 1] = pb.goal;
    knots_[K_] = pb.goal;
    best_ = knots_;
  }

  int Var(int k) const { return (k >= 1 && k <= K_ - 2) ? (k - 1) * n_ : -1; }
  int rows_torque() const { return K_ * n_; }
  int rows_velocity() const { return (K_ - 1) * n_; }
  int rows_acceleration() const { return K_ * n_; }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac, Ipopt::Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = free_ * n_;
    m = rows_torque() + rows_velocity() + rows_acceleration();
    BuildStructure();
    nnz_jac = static_cast<Ipopt::Index>(rows_.size());
    nnz_h = opt_.gauss_newton_hessian ? BuildHessianStructure() : 0;
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    const bool tube = pb_.tube > 0.0 && std::isfinite(pb_.tube);
    for (int k = 1; k <= K_ - 2; ++k) {
      for (int j = 0; j < n_; ++j) {
        double lo = lim_.q_min[j], hi = lim_.q_max[j];
        if (tube) {
          lo = std::max(lo, pb_.initial[k][j] - pb_.tube);
          hi = std::min(hi, pb_.initial[k][j] + pb_.tube);
        }
        if (lo > hi) lo = hi = std::clamp(pb_.initial[k][j], lim_.q_min[j], lim_.q_max[j]);
        x_l[Var(k) + j] = lo;
        x_u[Var(k) + j] = hi;
      }
    }
    const double ub = std::isfinite(opt_.torque_scale) ? opt_.torque_scale * opt_.torque_fraction : kIpoptInfinity;
    int r = 0;
    for (; r < rows_torque(); ++r) g_l[r] = -ub, g_u[r] = ub;
    for (int i = 0; i < rows_velocity(); ++i, ++r) g_l[r] = -opt_.velocity_fraction, g_u[r] = opt_.velocity_fraction;
    for (int i = 0; i < rows_acceleration(); ++i, ++r) g_l[r] = -opt_.acceleration_fraction, g_u[r] = opt_.acceleration_fraction;
    return true;
  }

  bool get_starting_point(Ipopt::Index, bool, Ipopt::Number* x, bool, Ipopt::Number*, Ipopt::Number*, Ipopt::Index,
                          bool, Ipopt::Number*) override {
    for (int k = 1; k <= K_ - 2; ++k) {
      for (int j = 0; j < n_; ++j) x[Var(k) + j] = std::clamp(pb_.initial[k][j], lim_.q_min[j], lim_.q_max[j]);
    }
    return true;
  }

  bool eval_f(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Number& f) override {
    Update(x, new_x);
    f = 0.0;
    for (int k = 0; k < K_; ++k) f += pb_.dt * u_[k].cwiseQuotient(lim_.torque).squaredNorm();
    return true;
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number* grad) override {
    Update(x, new_x);
    UpdateJacobian();
    std::fill_n(grad, n, 0.0);
    for (int k = 0; k < K_; ++k) {
      const Eigen::VectorXd w = 2.0 * pb_.dt * u_[k].cwiseQuotient(lim_.torque.cwiseProduct(lim_.torque));
      for (int s = 0; s < 3; ++s) {
        const int var = Var(k - 1 + s);
        if (var < 0) continue;
        const Eigen::VectorXd g = D_[k][s].transpose() * w;
        for (int j = 0; j < n_; ++j) grad[var + j] += g[j];
      }
    }
    return true;
  }

  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Index, Ipopt::Number* g) override {
    Update(x, new_x);
    int r = 0;
    for (int k = 0; k < K_; ++k) {
      for (int j = 0; j < n_; ++j) g[r++] = u_[k][j] / lim_.torque[j];
    }
    for (int k = 1; k <= K_ - 1; ++k) {
      for (int j = 0; j < n_; ++j) g[r++] = v_[k][j] / lim_.velocity[j];
    }
    for (int k = 0; k < K_; ++k) {
      for (int j = 0; j < n_; ++j) g[r++] = a_[k][j] / lim_.acceleration[j];
    }
    return true;
  }

  bool eval_jac_g(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Index, Ipopt::Index nele, Ipopt::Index* rows,
                  Ipopt::Index* cols, Ipopt::Number* values) override {
    if (values == nullptr) {
      for (int e = 0; e < nele; ++e) rows[e] = rows_[e], cols[e] = cols_[e];
      return true;
    }
    Update(x, new_x);
    UpdateJacobian();
    int e = 0;
    for (int k = 0; k < K_; ++k) {  // torque rows, in BuildStructure's order
      for (int j = 0; j < n_; ++j) {
        for (int s = 0; s < 3; ++s) {
          if (Var(k - 1 + s) < 0) continue;
          for (int c = 0; c < n_; ++c) values[e++] = D_[k][s](j, c) / lim_.torque[j];
        }
      }
    }
    for (; e < nele; ++e) values[e] = linear_values_[e - torque_entries_];
    return true;
  }

  // Gauss–Newton Hessian of the effort, Σ_k 2 dt J_kᵀ diag(1/u_lim²) J_k (J_k = ∂u_k/∂q): the
  // curvature of the constraints is left out (the torque rows bind only where a limit is reached).
  bool eval_h(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index nele, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    if (!opt_.gauss_newton_hessian) return false;
    if (values == nullptr) {
      for (int e = 0; e < nele; ++e) rows[e] = h_rows_[e], cols[e] = h_cols_[e];
      return true;
    }
    Update(x, new_x);
    UpdateJacobian();
    std::fill_n(values, nele, 0.0);
    const Eigen::VectorXd w = lim_.torque.cwiseProduct(lim_.torque).cwiseInverse();
    for (int k = 0; k < K_; ++k) {
      for (int s1 = 0; s1 < 3; ++s1) {
        for (int s2 = 0; s2 <= s1; ++s2) {
          const int ka = k - 1 + s1, kb = k - 1 + s2;  // ka ≥ kb
          if (Var(ka) < 0 || Var(kb) < 0) continue;
          const Eigen::MatrixXd B = 2.0 * pb_.dt * obj_factor * D_[k][s1].transpose() * w.asDiagonal() * D_[k][s2];
          int e = h_offset_[static_cast<size_t>(kb) * 3 + static_cast<size_t>(ka - kb)];
          for (int r = 0; r < n_; ++r) {
            for (int c = 0; c < n_; ++c) {
              if (ka == kb && c > r) continue;
              values[e++] += B(r, c);
            }
          }
        }
      }
    }
    return true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index, Ipopt::Number, Ipopt::Number inf_pr, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Index,
                             const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    (void)inf_pr;
    return !stop_.ShouldStop();
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    Update(x, true);
    best_ = knots_;
  }

  const std::vector<Eigen::VectorXd>& final_knots() const { return best_; }

 private:
  void BuildStructure() {
    rows_.clear();
    cols_.clear();
    linear_values_.clear();
    int r = 0;
    for (int k = 0; k < K_; ++k) {
      for (int j = 0; j < n_; ++j, ++r) {
        for (int s = 0; s < 3; ++s) {
          const int var = Var(k - 1 + s);
          if (var < 0) continue;
          for (int c = 0; c < n_; ++c) rows_.push_back(r), cols_.push_back(var + c);
        }
      }
    }
    torque_entries_ = static_cast<int>(rows_.size());
    auto add = [&](int row, int knot, int j, double value) {
      const int var = Var(knot);
      if (var < 0) return;
      rows_.push_back(row);
      cols_.push_back(var + j);
      linear_values_.push_back(value);
    };
    const double dt = pb_.dt;
    for (int k = 1; k <= K_ - 1; ++k) {  // v_k = (q_k − q_{k−1}) / dt
      for (int j = 0; j < n_; ++j, ++r) {
        add(r, k, j, 1.0 / (dt * lim_.velocity[j]));
        add(r, k - 1, j, -1.0 / (dt * lim_.velocity[j]));
      }
    }
    for (int k = 0; k < K_; ++k) {  // a_k = (q_{k+1} − 2 q_k + q_{k−1}) / dt² (k = 0: ((q_1 − q_0)/dt − v_0)/dt)
      for (int j = 0; j < n_; ++j, ++r) {
        const double s = 1.0 / (dt * dt * lim_.acceleration[j]);
        add(r, k + 1, j, s);
        if (k >= 1) {
          add(r, k, j, -2.0 * s);
          add(r, k - 1, j, s);
        }
      }
    }
  }

  int BuildHessianStructure() {
    h_rows_.clear();
    h_cols_.clear();
    h_offset_.assign(static_cast<size_t>(K_ + 1) * 3, -1);
    for (int kb = 1; kb <= K_ - 2; ++kb) {
      for (int d = 0; d <= 2; ++d) {
        const int ka = kb + d;
        if (Var(ka) < 0) continue;
        h_offset_[static_cast<size_t>(kb) * 3 + static_cast<size_t>(d)] = static_cast<int>(h_rows_.size());
        for (int r = 0; r < n_; ++r) {
          for (int c = 0; c < n_; ++c) {
            if (d == 0 && c > r) continue;
            h_rows_.push_back(Var(ka) + r);
            h_cols_.push_back(Var(kb) + c);
          }
        }
      }
    }
    return static_cast<int>(h_rows_.size());
  }

  void Update(const Ipopt::Number* x, bool new_x) {
    if (!new_x && have_values_) return;
    for (int k = 1; k <= K_ - 2; ++k) knots_[k] = Eigen::Map<const Eigen::VectorXd>(x + Var(k), n_);
    ComputeDerivatives(knots_, pb_.start.qd, pb_.dt, v_, a_);
    u_.resize(K_);
    for (int k = 0; k < K_; ++k) u_[k] = owner_.InverseDynamics(knots_[k], v_[k], a_[k]);
    have_values_ = true;
    have_jacobian_ = false;
  }

 public:
  static void ComputeDerivatives(const std::vector<Eigen::VectorXd>& q, const Eigen::VectorXd& v0, double dt,
                                 std::vector<Eigen::VectorXd>& v, std::vector<Eigen::VectorXd>& a) {
    const int K = static_cast<int>(q.size()) - 1;
    v.resize(K + 1);
    a.resize(K);
    v[0] = v0;
    for (int k = 1; k <= K; ++k) v[k] = (q[k] - q[k - 1]) / dt;
    for (int k = 0; k < K; ++k) a[k] = (v[k + 1] - v[k]) / dt;
  }

 private:
  // D_[k][s] = ∂u_k/∂q_{k−1+s}, s = 0, 1, 2.
  void UpdateJacobian() {
    if (have_jacobian_) return;
    D_.resize(K_);
    const InverseDynamicsFunction id = [this](const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& a) {
      return owner_.InverseDynamics(q, v, a);
    };
    for (int k = 0; k < K_; ++k) {  // at k = 0, q_0 is fixed: D_[0][1] is never used
      InverseDynamicsStencil(id, knots_[k], v_[k], a_[k], u_[k], opt_.finite_difference_step, pb_.dt, k == 0, D_[k]);
    }
    have_jacobian_ = true;
  }

  DirectCollocation& owner_;
  const CollocationProblem& pb_;
  const CollocationOptions& opt_;
  const StopCondition& stop_;
  const JointLimits& lim_;
  int n_ = 0, K_ = 0, free_ = 0;
  std::vector<Eigen::VectorXd> knots_, best_, v_, a_, u_;
  std::vector<std::vector<Eigen::MatrixXd>> D_;
  std::vector<int> rows_, cols_, h_rows_, h_cols_, h_offset_;
  std::vector<double> linear_values_;
  int torque_entries_ = 0;
  bool have_values_ = false, have_jacobian_ = false;
};

void Track(LimitUse& use, const Eigen::VectorXd& value, const Eigen::VectorXd& limit, int knot) {
  for (int j = 0; j < value.size(); ++j) {
    const double r = std::abs(value[j]) / limit[j];
    if (r > use.ratio) use = {r, j, knot, value[j]};
  }
}

}  // namespace

DirectCollocation::DirectCollocation(std::shared_ptr<const Scenario> scenario) : scenario_(std::move(scenario)) {
  InstallMujocoErrorHandlers();
  model_ = CopyModel(scenario_->model());
  model_->opt.disableflags |= mjDSBL_CONTACT | mjDSBL_CONSTRAINT;
  data_ = MakeData(*model_);
}

DirectCollocation::~DirectCollocation() = default;

Eigen::VectorXd DirectCollocation::InverseDynamics(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                                   const Eigen::VectorXd& a) {
  return MujocoInverseDynamics(*model_, *data_, q, v, a);
}

std::string DescribeLimitUse(const Scenario& scenario, const LimitUse& use, const char* what, const char* unit,
                             double limit, double dt) {
  if (use.joint < 0) return fmt::format("no {} used", what);
  return fmt::format("{} needs {:.3f}x its {} limit ({:.2f} of {:.2f} {}) at t = {:.2f} s",
                     scenario.joint_names()[static_cast<size_t>(use.joint)], use.ratio, what, std::abs(use.value), limit,
                     unit, use.knot * dt);
}

CollocationResult DirectCollocation::Solve(const CollocationProblem& pb, const CollocationOptions& opt,
                                           const StopCondition& stop) {
  opt.Validate();
  const int n = scenario_->dof();
  const int K = static_cast<int>(pb.initial.size()) - 1;
  if (K < 4) throw std::invalid_argument("DirectCollocation: at least 5 knots are needed");
  if (pb.start.q.size() != n || pb.start.qd.size() != n || pb.goal.size() != n || !(pb.dt > 0.0)) {
    throw std::invalid_argument("DirectCollocation: bad problem sizes or dt");
  }
  const auto t0 = std::chrono::steady_clock::now();
  Ipopt::SmartPtr<CollocationTnlp> tnlp = new CollocationTnlp(*this, pb, opt, stop);
  Ipopt::ApplicationReturnStatus status = Ipopt::Solve_Succeeded;
  int iterations = 0;
  if (pb.optimize) {
    std::lock_guard<std::mutex> lock(IpoptLock());
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    auto& o = *app->Options();
    const char* print = std::getenv("INSAT_IPOPT_PRINT");
    o.SetIntegerValue("print_level", print ? std::atoi(print) : opt.print_level);
    o.SetStringValue("sb", "yes");
    o.SetStringValue("hessian_approximation", opt.gauss_newton_hessian ? "exact" : "limited-memory");
    o.SetNumericValue("tol", opt.tolerance);
    o.SetNumericValue("constr_viol_tol", 1e-6);
    // The effort stagnates long before the dual infeasibility reaches tol (finite-difference
    // gradients, Gauss–Newton Hessian): stop at an acceptable point whose objective has settled;
    // the bounds must hold as tightly as for a converged one.
    o.SetNumericValue("acceptable_tol", 1e-2);
    o.SetIntegerValue("acceptable_iter", 5);
    o.SetNumericValue("acceptable_obj_change_tol", 1e-5);
    o.SetNumericValue("acceptable_constr_viol_tol", 1e-6);
    o.SetIntegerValue("max_iter", opt.max_iterations);
    o.SetNumericValue("max_cpu_time", opt.max_seconds);
    o.SetStringValue("mu_strategy", "adaptive");
    o.SetStringValue("jac_d_constant", "no");
    if (app->Initialize() != Ipopt::Solve_Succeeded) throw std::runtime_error("Ipopt failed to initialize");
    status = app->OptimizeTNLP(Ipopt::GetRawPtr(tnlp));
    if (IsValid(app->Statistics())) iterations = app->Statistics()->IterationCount();
  }

  CollocationResult r;
  r.ipopt_status = pb.optimize ? IpoptStatusName(static_cast<int>(status)) : std::string("not run (the initial knots evaluated)");
  r.iterations = iterations;
  r.q = pb.optimize ? tnlp->final_knots() : pb.initial;
  r.q.front() = pb.start.q;
  r.q[static_cast<size_t>(K) - 1] = r.q[static_cast<size_t>(K)] = pb.goal;
  std::vector<Eigen::VectorXd> a;
  CollocationTnlp::ComputeDerivatives(r.q, pb.start.qd, pb.dt, r.qd, a);
  const JointLimits& lim = scenario_->limits();
  r.u.resize(K);
  for (int k = 0; k < K; ++k) {
    r.u[k] = InverseDynamics(r.q[k], r.qd[k], a[k]);
    r.effort += pb.dt * r.u[k].cwiseQuotient(lim.torque).squaredNorm();
    Track(r.torque, r.u[k], lim.torque, k);
    Track(r.acceleration, a[k], lim.acceleration, k);
  }
  for (int k = 1; k <= K; ++k) Track(r.velocity, r.qd[k], lim.velocity, k);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Which bound is violated most (relative to the bound the transcription imposed)?
  const double torque_bound = opt.torque_scale * opt.torque_fraction;
  struct Excess {
    double factor;
    std::string text;
  };
  std::vector<Excess> excess;
  auto check = [&](const LimitUse& use, double bound, const char* what, const char* unit, const Eigen::VectorXd& limit) {
    if (use.joint < 0 || !std::isfinite(bound)) return;
    if (use.ratio > bound * (1.0 + kBoundSlack)) {
      excess.push_back({use.ratio / bound, DescribeLimitUse(*scenario_, use, what, unit, limit[use.joint], pb.dt)});
    }
  };
  check(r.torque, torque_bound, "torque", "N·m", lim.torque);
  check(r.velocity, opt.velocity_fraction, "velocity", "rad/s", lim.velocity);
  check(r.acceleration, opt.acceleration_fraction, "acceleration", "rad/s²", lim.acceleration);
  std::sort(excess.begin(), excess.end(), [](const Excess& x, const Excess& y) { return x.factor > y.factor; });
  const bool converged = status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level;
  const bool usable = status != Ipopt::User_Requested_Stop && status != Ipopt::Diverging_Iterates &&
                      status != Ipopt::Error_In_Step_Computation;
  bool finite = true;
  for (const auto& u : r.u) finite &= u.allFinite();
  r.solved = finite && usable && excess.empty();
  const std::string bounds =
      fmt::format("bounds: {} of u_lim, {} of the velocity and {} of the acceleration limits",
                  std::isfinite(torque_bound) ? fmt::format("{:.3g}x", torque_bound) : std::string("no bound"),
                  opt.velocity_fraction, opt.acceleration_fraction);
  if (r.solved) {
    r.message = fmt::format("collocation ({} knots, {:.2f} s, Ipopt: {}, {} iterations, {:.2f} s): effort {:.4g}; {}",
                            K + 1, K * pb.dt, r.ipopt_status, iterations, r.seconds, r.effort,
                            DescribeLimitUse(*scenario_, r.torque, "torque", "N·m",
                                             lim.torque[std::max(0, r.torque.joint)], pb.dt));
    if (!converged) r.message += " (not converged: the last iterate is feasible and used)";
  } else {
    std::string why = excess.empty() ? std::string("no usable iterate") : excess.front().text;
    for (size_t i = 1; i < excess.size(); ++i) why += "; " + excess[i].text;
    r.message = fmt::format("collocation infeasible ({} knots, {:.2f} s, Ipopt: {} after {} iterations): at its last iterate {} ({})", K + 1,
                            K * pb.dt, r.ipopt_status, iterations, why, bounds);
  }
  return r;
}

}  // namespace insat
