#include "core/optimization/inverse_dynamics_optimizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <stdexcept>
#include <tuple>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <fmt/format.h>

#include "core/dynamics/static_torque.h"
#include "core/qp/ipopt_lock.h"

namespace insat {

void InverseDynamicsOptions::Validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("InverseDynamicsOptions: " + what); };
  if (!(consistency_weight > 0.0 && std::isfinite(consistency_weight))) fail("consistency_weight must be > 0");
  if (!(tube > 0.0)) fail("tube must be > 0");
  if (!(torque_fraction > 0.0 && torque_fraction <= 1.0)) fail("torque_fraction must be in (0, 1]");
  if (!(velocity_fraction > 0.0 && velocity_fraction <= 1.0)) fail("velocity_fraction must be in (0, 1]");
  if (!(acceleration_fraction > 0.0 && acceleration_fraction <= 1.0)) fail("acceleration_fraction must be in (0, 1]");
  if (acceleration_window < 1) fail("acceleration_window must be >= 1");
  if (!(freeze_mismatch >= 0.0)) fail("freeze_mismatch must be >= 0 (0: none frozen)");
  if (freeze_window < 0) fail("freeze_window must be >= 0");
  if (max_iterations < 0) fail("max_iterations must be >= 0");
  if (!(max_seconds > 0.0)) fail("max_seconds must be > 0");
  if (!(finite_difference_step > 0.0)) fail("finite_difference_step must be > 0");
  if (!(contact_smoothing >= 0.0 && contact_smoothing < 1.0)) fail("contact_smoothing must be in [0, 1)");
}

namespace {

// The transcription as an Ipopt TNLP (0-based indices). Knots s = 0 … N on the timestep grid h;
// variables z = [q_1 … q_F, ū_0 … ū_{T−1}] (F = N − hold·S: the hold's knots are fixed).
class InverseDynamicsTnlp final : public Ipopt::TNLP {
 public:
  InverseDynamicsTnlp(InverseDynamicsOptimizer& owner, std::vector<Eigen::VectorXd> knots, const Trajectory& plan, int S,
                      int hold, const InverseDynamicsOptions& opt, const StopCondition& stop)
      : owner_(owner), opt_(opt), stop_(stop), lim_(owner.scenario().limits()), initial_(knots), knots_(std::move(knots)),
        u_(plan.u), v0_(owner.scenario().start().qd) {
    n_ = owner.scenario().dof();
    S_ = S;
    T_ = static_cast<int>(plan.u.size());
    N_ = T_ * S_;
    F_ = N_ - hold * S_;
    h_ = owner.scenario().model().opt.timestep;
    dt_ = h_ * S_;
    best_q_ = knots_;
    best_u_ = u_;
    plan_u_ = plan.u;
    // The hold is the plan's: its knots are fixed, its torques are the plan's (the scenario's contacts
    // validated them; a smoothed model's would not hold it there), its dynamics terms dropped.
    frozen_step_.assign(N_, 0);
    frozen_interval_.assign(T_, 0);
    frozen_knot_.assign(N_ + 1, 0);
    for (int s = F_ + 1; s < N_; ++s) frozen_step_[s] = 1;
    for (int k = T_ - hold; k < T_; ++k) frozen_interval_[k] = 1;
  }

  int Q(int s) const { return (s >= 1 && s <= F_) ? (s - 1) * n_ : -1; }
  int U(int k) const { return F_ * n_ + k * n_; }
  int Interval(int s) const { return std::min(s / S_, T_ - 1); }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac, Ipopt::Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = F_ * n_ + T_ * n_;
    BuildRows();
    m = static_cast<Ipopt::Index>(row_lo_.size());
    nnz_jac = static_cast<Ipopt::Index>(jac_rows_.size());
    nnz_h = BuildHessianStructure();
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    for (int s = 1; s <= F_; ++s) {
      for (int j = 0; j < n_; ++j) {
        const double tube = frozen_knot_[s] ? 0.0 : opt_.tube;
        double lo = std::max(lim_.q_min[j], initial_[s][j] - tube), hi = std::min(lim_.q_max[j], initial_[s][j] + tube);
        if (lo > hi) lo = hi = std::clamp(initial_[s][j], lim_.q_min[j], lim_.q_max[j]);
        x_l[Q(s) + j] = lo;
        x_u[Q(s) + j] = hi;
      }
    }
    for (int k = 0; k < T_; ++k) {
      for (int j = 0; j < n_; ++j) {
        x_l[U(k) + j] = -opt_.torque_fraction * lim_.torque[j];
        x_u[U(k) + j] = opt_.torque_fraction * lim_.torque[j];
        if (frozen_interval_[k]) x_l[U(k) + j] = x_u[U(k) + j] = plan_u_[k][j];  // the plan's, as validated
      }
    }
    for (int r = 0; r < m; ++r) g_l[r] = row_lo_[r], g_u[r] = row_hi_[r];
    return true;
  }

  bool get_starting_point(Ipopt::Index, bool, Ipopt::Number* x, bool, Ipopt::Number*, Ipopt::Number*, Ipopt::Index,
                          bool, Ipopt::Number*) override {
    for (int s = 1; s <= F_; ++s) {
      for (int j = 0; j < n_; ++j) {
        x[Q(s) + j] = std::clamp(initial_[s][j], lim_.q_min[j], lim_.q_max[j]);
      }
    }
    for (int k = 0; k < T_; ++k) {
      for (int j = 0; j < n_; ++j) {
        const double bound = opt_.torque_fraction * lim_.torque[j];
        x[U(k) + j] = frozen_interval_[k] ? plan_u_[k][j] : std::clamp(u_[k][j], -bound, bound);
      }
    }
    return true;
  }

  bool eval_f(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Number& f) override {
    Update(x, new_x);
    f = Objective();
    return std::isfinite(f);
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number* grad) override {
    Update(x, new_x);
    UpdateJacobian();
    std::fill_n(grad, n, 0.0);
    const Eigen::VectorXd w2 = lim_.torque.cwiseProduct(lim_.torque).cwiseInverse();
    for (int k = 0; k < T_; ++k) {
      const Eigen::VectorXd g = 2.0 * dt_ * u_[k].cwiseProduct(w2);
      for (int j = 0; j < n_; ++j) grad[U(k) + j] += g[j];
    }
    const double c = 2.0 * opt_.consistency_weight * h_;
    for (int s = 0; s < N_; ++s) {
      if (frozen_step_[s]) continue;
      const int k = Interval(s);
      const Eigen::VectorXd e = c * (id_[s] - u_[k]).cwiseProduct(w2);
      for (int j = 0; j < n_; ++j) grad[U(k) + j] -= e[j];
      for (int d = 0; d < 3; ++d) {
        const int var = Q(s - 1 + d);
        if (var < 0) continue;
        const Eigen::VectorXd g = D_[s][d].transpose() * e;
        for (int j = 0; j < n_; ++j) grad[var + j] += g[j];
      }
    }
    return true;
  }

  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Index m, Ipopt::Number* g) override {
    Update(x, new_x);
    // Every row is linear: its entries times the positions (fixed knots included) it names.
    std::fill_n(g, m, 0.0);
    for (size_t e = 0; e < row_terms_.size(); ++e) {
      const RowTerm& t = row_terms_[e];
      g[t.row] += t.value * knots_[t.knot][t.joint];
    }
    for (int r = 0; r < m; ++r) g[r] += row_constant_[r];
    return true;
  }

  bool eval_jac_g(Ipopt::Index, const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index nele, Ipopt::Index* rows,
                  Ipopt::Index* cols, Ipopt::Number* values) override {
    if (values == nullptr) {
      for (int e = 0; e < nele; ++e) rows[e] = jac_rows_[e], cols[e] = jac_cols_[e];
    } else {
      for (int e = 0; e < nele; ++e) values[e] = jac_values_[e];
    }
    return true;
  }

  // Gauss–Newton: 2 Σ Jᵀ J of the two least-squares terms.
  bool eval_h(Ipopt::Index, const Ipopt::Number* x, bool new_x, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index nele, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    if (values == nullptr) {
      for (int e = 0; e < nele; ++e) rows[e] = h_rows_[e], cols[e] = h_cols_[e];
      return true;
    }
    Update(x, new_x);
    UpdateJacobian();
    std::fill_n(values, nele, 0.0);
    const Eigen::VectorXd w2 = lim_.torque.cwiseProduct(lim_.torque).cwiseInverse();
    const double c = 2.0 * opt_.consistency_weight * h_ * obj_factor;
    for (int k = 0; k < T_; ++k) {  // ū_k ū_k: the effort's diagonal
      const int e = h_u_offset_[k];
      for (int j = 0; j < n_; ++j) values[e + j] += 2.0 * dt_ * obj_factor * w2[j];
    }
    for (int s = 0; s < N_; ++s) {
      if (frozen_step_[s]) continue;
      const int k = Interval(s);
      const int e = h_u_offset_[k];  // ū_k ū_k: diagonal
      for (int j = 0; j < n_; ++j) values[e + j] += c * w2[j];
      for (int d1 = 0; d1 < 3; ++d1) {
        const int a = s - 1 + d1;
        if (Q(a) < 0) continue;
        // (ū_k, q_a): −c diag(w2) D_s[d1]
        const Eigen::MatrixXd C = -c * w2.asDiagonal() * D_[s][d1];
        AddBlock(values, UqOffset(k, a), C, false);
        for (int d2 = 0; d2 <= d1; ++d2) {
          const int b = s - 1 + d2;  // a ≥ b
          if (Q(b) < 0) continue;
          const Eigen::MatrixXd B = c * D_[s][d1].transpose() * w2.asDiagonal() * D_[s][d2];
          AddBlock(values, qq_offset_[static_cast<size_t>(b) * 3 + static_cast<size_t>(a - b)], B, a == b);
        }
      }
    }
    return true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Index,
                             const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    return !stop_.ShouldStop();
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    Update(x, true);
    if (std::getenv("INSAT_ID_TRACE") != nullptr) {  // diagnostics: how far the knots moved
      double worst = 0;
      int at = 0;
      for (int s = 1; s <= F_; ++s) {
        const double e = (knots_[s] - initial_[s]).cwiseAbs().maxCoeff();
        if (e > worst) worst = e, at = s;
      }
      fmt::print(stderr, "[id] final: largest |q - q0| {:.4g} rad at step {} of {} ({} free)\n", worst, at, N_, F_);
    }
    best_q_ = knots_;
    best_u_ = u_;
  }

  // Diagnostics (INSAT_ID_GRADIENT_CHECK): the gradient along a pseudo-random direction against the
  // centred difference of the objective, printed for steps 1e-4 … 1e-8.
  void GradientCheck(int nvar) {
    std::vector<double> z(nvar), g(nvar), d(nvar), zp(nvar);
    for (int s = 1; s <= F_; ++s) std::copy_n(knots_[s].data(), n_, z.data() + Q(s));
    for (int k = 0; k < T_; ++k) std::copy_n(u_[k].data(), n_, z.data() + U(k));
    unsigned state = 12345;  // a fixed pseudo-random direction: 1 mrad per position, 1 N·m per torque
    for (int i = 0; i < nvar; ++i) {
      state = state * 1103515245u + 12345u;
      d[i] = (((state >> 16) % 2001) / 1000.0 - 1.0) * (i < F_ * n_ ? 1e-3 : 1.0);
    }
    eval_grad_f(nvar, z.data(), true, g.data());
    double gd = 0.0;
    for (int i = 0; i < nvar; ++i) gd += g[i] * d[i];
    auto f_at = [&](double step) {
      for (int i = 0; i < nvar; ++i) zp[i] = z[i] + step * d[i];
      double f = 0.0;
      eval_f(nvar, zp.data(), true, f);
      return f;
    };
    for (double eps : {1e-2, 1e-4, 1e-6, 1e-8}) {
      const double fm = f_at(-eps);
      const std::vector<Eigen::VectorXd> id_minus = id_;
      const double fp = f_at(eps);
      std::vector<std::pair<double, int>> jumps;  // per step: |ID(+) − ID(−)|/u_lim / 2ε
      for (int t = 0; t < N_; ++t) jumps.emplace_back((id_[t] - id_minus[t]).cwiseQuotient(lim_.torque).cwiseAbs().maxCoeff() / (2 * eps), t);
      std::sort(jumps.rbegin(), jumps.rend());
      fmt::print(stderr, "[id] gradient check: eps {:g}: (f+ - f-)/2eps {:.6g}, grad.d {:.6g}; |dID|/u_lim/eps largest {:.3g} at {}, {:.3g} at {}, {:.3g} at {}, median {:.3g}\n", eps,
                 (fp - fm) / (2 * eps), gd, jumps[0].first, jumps[0].second, jumps[1].first, jumps[1].second, jumps[2].first, jumps[2].second, jumps[N_ / 2].first);
    }
    f_at(0.0);  // back at z
  }

  const std::vector<Eigen::VectorXd>& final_knots() const { return best_q_; }
  const std::vector<Eigen::VectorXd>& final_torques() const { return best_u_; }

  /// (effort, max |ID − ū|/u_lim) at the current values.
  std::pair<double, double> Figures() const {
    double effort = 0.0, worst = 0.0;
    for (int k = 0; k < T_; ++k) effort += dt_ * u_[k].cwiseQuotient(lim_.torque).squaredNorm();
    for (int s = 0; s < N_; ++s) {
      if (!frozen_step_[s]) worst = std::max(worst, Mismatch(s));
    }
    return {effort, worst};
  }
  double Mismatch(int s) const { return (id_[s] - u_[Interval(s)]).cwiseQuotient(lim_.torque).cwiseAbs().maxCoeff(); }
  /// Freezes, at the current values, every step whose inverse dynamics misses its torque by more than
  /// `mismatch` of a limit, and `window` steps on each side: their knots and their intervals' torques
  /// are fixed, their dynamics terms dropped. Returns the number of steps frozen.
  int FreezeMismatched(double mismatch, int window) {
    std::vector<char> bad(N_, 0);
    for (int s = 0; s < N_; ++s) bad[s] = Mismatch(s) > mismatch;
    int count = 0;
    for (int s = 0; s < N_; ++s) {
      bool near = false;
      for (int t = std::max(0, s - window); t <= std::min(N_ - 1, s + window) && !near; ++t) near = bad[t];
      if (!near) continue;
      frozen_step_[s] = 1;
      frozen_interval_[Interval(s)] = 1;
      for (int a = std::max(0, s - 1); a <= std::min(N_, s + 1); ++a) frozen_knot_[a] = 1;
      ++count;
    }
    return count;
  }
  void EvaluateAt(const std::vector<Eigen::VectorXd>& q, const std::vector<Eigen::VectorXd>& u) {
    knots_ = q;
    u_ = u;
    ComputeInverseDynamics();
    have_values_ = true;
    have_jacobian_ = false;
  }

 private:
  struct RowTerm {
    int row, knot, joint;
    double value;
  };

  double Objective() const {
    double f = 0.0;
    for (int k = 0; k < T_; ++k) f += dt_ * u_[k].cwiseQuotient(lim_.torque).squaredNorm();
    double c = 0.0;
    for (int s = 0; s < N_; ++s) {
      if (!frozen_step_[s]) c += (id_[s] - u_[Interval(s)]).cwiseQuotient(lim_.torque).squaredNorm();
    }
    return f + opt_.consistency_weight * h_ * c;
  }

  // v_s = (q_s − q_{s−1})/h as terms of row r, scaled by `scale` (v_0 is the start's: a constant).
  void AddVelocity(int r, int s, double scale, int joint) {
    if (s == 0) {
      row_constant_[r] += scale * v0_[joint];
      return;
    }
    row_terms_.push_back({r, s, joint, scale / h_});
    row_terms_.push_back({r, s - 1, joint, -scale / h_});
  }

  void BuildRows() {
    row_lo_.clear(), row_hi_.clear(), row_constant_.clear(), row_terms_.clear();
    auto new_row = [&](double bound) {
      row_lo_.push_back(-bound);
      row_hi_.push_back(bound);
      row_constant_.push_back(0.0);
      return static_cast<int>(row_lo_.size()) - 1;
    };
    for (int s = 1; s <= std::min(F_ + 1, N_); ++s) {  // |v_s| ≤ fraction·q̇_lim, every step whose v moves
      for (int j = 0; j < n_; ++j) AddVelocity(new_row(opt_.velocity_fraction), s, 1.0 / lim_.velocity[j], j);
    }
    const int W = opt_.acceleration_window;
    for (int k = 0; k + W <= T_; ++k) {  // (v_{(k+W)S} − v_{kS}) / (W dt), a mean over W intervals
      if (k * S_ - 1 > F_) break;  // both ends fixed
      for (int j = 0; j < n_; ++j) {
        const double scale = 1.0 / (W * dt_ * lim_.acceleration[j]);
        const int r = new_row(opt_.acceleration_fraction);
        AddVelocity(r, (k + W) * S_, scale, j);
        AddVelocity(r, k * S_, -scale, j);
      }
    }
    // Terms on fixed knots become constants of eval_g (they stay terms); the Jacobian takes the rest,
    // merged per (row, variable).
    jac_rows_.clear(), jac_cols_.clear(), jac_values_.clear();
    std::vector<std::tuple<int, int, double>> entries;
    for (const RowTerm& t : row_terms_) {
      if (Q(t.knot) >= 0) entries.emplace_back(t.row, Q(t.knot) + t.joint, t.value);
    }
    std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) {
      return std::tie(std::get<0>(a), std::get<1>(a)) < std::tie(std::get<0>(b), std::get<1>(b));
    });
    for (const auto& [r, c, v] : entries) {
      if (!jac_rows_.empty() && jac_rows_.back() == r && jac_cols_.back() == c) {
        jac_values_.back() += v;
      } else {
        jac_rows_.push_back(r), jac_cols_.push_back(c), jac_values_.push_back(v);
      }
    }
  }

  int UqOffset(int k, int a) const { return uq_offset_[k] + (a - uq_first_[k]) * n_ * n_; }

  int BuildHessianStructure() {
    h_rows_.clear(), h_cols_.clear();
    auto block = [&](int row0, int col0, bool lower) {
      const int offset = static_cast<int>(h_rows_.size());
      for (int r = 0; r < n_; ++r) {
        for (int c = 0; c < n_; ++c) {
          if (lower && c > r) continue;
          h_rows_.push_back(row0 + r), h_cols_.push_back(col0 + c);
        }
      }
      return offset;
    };
    qq_offset_.assign(static_cast<size_t>(N_ + 1) * 3, -1);
    for (int b = 1; b <= F_; ++b) {
      for (int d = 0; d <= 2; ++d) {
        const int a = b + d;
        if (Q(a) < 0) continue;
        qq_offset_[static_cast<size_t>(b) * 3 + static_cast<size_t>(d)] = block(Q(a), Q(b), d == 0);
      }
    }
    uq_offset_.assign(T_, -1), uq_first_.assign(T_, 0), h_u_offset_.assign(T_, -1);
    for (int k = 0; k < T_; ++k) {
      // ū_k meets the knots s − 1 … s + 1 of its steps s = kS … kS + S − 1 (the last interval's
      // id_ runs to N − 1 only).
      const int first = std::max(1, k * S_ - 1), last = std::min(F_, (k + 1) * S_);
      uq_first_[k] = first;
      uq_offset_[k] = static_cast<int>(h_rows_.size());
      for (int a = first; a <= last; ++a) block(U(k), Q(a), false);
      h_u_offset_[k] = static_cast<int>(h_rows_.size());
      for (int j = 0; j < n_; ++j) h_rows_.push_back(U(k) + j), h_cols_.push_back(U(k) + j);
    }
    return static_cast<int>(h_rows_.size());
  }

  void AddBlock(Ipopt::Number* values, int offset, const Eigen::MatrixXd& B, bool lower) const {
    int e = offset;
    for (int r = 0; r < n_; ++r) {
      for (int c = 0; c < n_; ++c) {
        if (lower && c > r) continue;
        values[e++] += B(r, c);
      }
    }
  }

  void Update(const Ipopt::Number* x, bool new_x) {
    if (!new_x && have_values_) return;
    for (int s = 1; s <= F_; ++s) knots_[s] = Eigen::Map<const Eigen::VectorXd>(x + Q(s), n_);
    for (int k = 0; k < T_; ++k) u_[k] = Eigen::Map<const Eigen::VectorXd>(x + U(k), n_);
    ComputeInverseDynamics();
    have_values_ = true;
    have_jacobian_ = false;
  }

  Eigen::VectorXd Velocity(int s) const { return s == 0 ? v0_ : Eigen::VectorXd((knots_[s] - knots_[s - 1]) / h_); }

  void ComputeInverseDynamics() {
    id_.resize(N_);
    for (int s = 0; s < N_; ++s) {
      const Eigen::VectorXd v = Velocity(s), a = (Velocity(s + 1) - v) / h_;
      id_[s] = owner_.InverseDynamics(knots_[s], v, a);
    }
  }

  // D_[s][d] = ∂ID_s/∂q_{s−1+d}, d = 0, 1, 2 (the transcription's stencil on the timestep grid).
  void UpdateJacobian() {
    if (have_jacobian_) return;
    D_.resize(N_);
    const InverseDynamicsFunction id = [this](const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& a) {
      return owner_.InverseDynamics(q, v, a);
    };
    for (int s = 0; s < N_; ++s) {
      const Eigen::VectorXd v = Velocity(s), a = (Velocity(s + 1) - v) / h_;
      InverseDynamicsStencil(id, knots_[s], v, a, id_[s], opt_.finite_difference_step, h_, s == 0, D_[s]);
    }
    have_jacobian_ = true;
  }

  InverseDynamicsOptimizer& owner_;
  const InverseDynamicsOptions& opt_;
  const StopCondition& stop_;
  const JointLimits& lim_;
  const std::vector<Eigen::VectorXd> initial_;
  std::vector<Eigen::VectorXd> knots_, u_, id_, best_q_, best_u_, plan_u_;
  std::vector<char> frozen_step_, frozen_interval_, frozen_knot_;  // FreezeMismatched
  Eigen::VectorXd v0_;
  int n_ = 0, S_ = 1, T_ = 0, N_ = 0, F_ = 0;
  double h_ = 0.0, dt_ = 0.0;
  std::vector<std::vector<Eigen::MatrixXd>> D_;
  std::vector<double> row_lo_, row_hi_, row_constant_, jac_values_;
  std::vector<RowTerm> row_terms_;
  std::vector<int> jac_rows_, jac_cols_, h_rows_, h_cols_, qq_offset_, uq_offset_, uq_first_, h_u_offset_;
  bool have_values_ = false, have_jacobian_ = false;
};

}  // namespace

void InverseDynamicsStencil(const InverseDynamicsFunction& id, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                            const Eigen::VectorXd& a, const Eigen::VectorXd& u0, double epsilon, double delta, bool first,
                            std::vector<Eigen::MatrixXd>& D) {
  const int n = static_cast<int>(q.size());
  Eigen::MatrixXd Uq(n, n), Uv(n, n), Ua(n, n);
  Eigen::VectorXd qe = q, ve = v, ae = a;
  for (int c = 0; c < n; ++c) {
    ae[c] += epsilon;
    Ua.col(c) = (id(qe, ve, ae) - u0) / epsilon;
    ae[c] = a[c];
    ve[c] += epsilon;
    Uv.col(c) = (id(qe, ve, ae) - u0) / epsilon;
    ve[c] = v[c];
    qe[c] += epsilon;
    Uq.col(c) = (id(qe, ve, ae) - u0) / epsilon;
    qe[c] = q[c];
  }
  D.resize(3);
  const double i2 = 1.0 / (delta * delta);
  if (first) {  // v_0 given: a_0 = ((q_1 − q_0)/Δ − v_0)/Δ
    D[0].setZero(n, n);
    D[1] = Uq - Ua * i2;
    D[2] = Ua * i2;
  } else {
    D[0] = -Uv / delta + Ua * i2;
    D[1] = Uq + Uv / delta - 2.0 * Ua * i2;
    D[2] = Ua * i2;
  }
}

InverseDynamicsOptimizer::InverseDynamicsOptimizer(std::shared_ptr<const Scenario> scenario) : scenario_(std::move(scenario)) {
  InstallMujocoErrorHandlers();
  model_ = CopyModel(scenario_->model());
  data_ = MakeData(*model_);
}

void InverseDynamicsOptimizer::SmoothContacts(double d0) {
  const mjModel& real = scenario_->model();
  auto smooth = [d0](mjtNum* solimp, const mjtNum* scenario) { solimp[0] = d0 > 0.0 ? d0 : scenario[0]; };
  for (int g = 0; g < model_->ngeom; ++g) smooth(model_->geom_solimp + mjNIMP * g, real.geom_solimp + mjNIMP * g);
  for (int p = 0; p < model_->npair; ++p) smooth(model_->pair_solimp + mjNIMP * p, real.pair_solimp + mjNIMP * p);
}

InverseDynamicsOptimizer::~InverseDynamicsOptimizer() = default;

Eigen::VectorXd InverseDynamicsOptimizer::InverseDynamics(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                                          const Eigen::VectorXd& a) {
  return MujocoInverseDynamics(*model_, *data_, q, v, a);
}

int InverseDynamicsOptimizer::substeps(const Trajectory& plan) const {
  const double h = scenario_->model().opt.timestep;
  const int S = static_cast<int>(std::lround(plan.dt / h));
  if (S < 1 || std::abs(S * h - plan.dt) > 1e-9) {
    throw std::invalid_argument(fmt::format("InverseDynamicsOptimizer: the plan's dt {} is not a multiple of the timestep {}", plan.dt, h));
  }
  return S;
}

std::vector<Eigen::VectorXd> InverseDynamicsOptimizer::ReplayPositions(const Trajectory& plan,
                                                                      std::vector<Eigen::VectorXd>* velocities) const {
  const mjModel& m = scenario_->model();
  const int n = scenario_->dof(), S = substeps(plan);
  MjDataPtr d = MakeData(m);
  std::copy_n(scenario_->start().q.data(), n, d->qpos);
  std::copy_n(scenario_->start().qd.data(), n, d->qvel);
  std::vector<Eigen::VectorXd> q{scenario_->start().q};
  if (velocities != nullptr) *velocities = {scenario_->start().qd};
  for (const Eigen::VectorXd& u : plan.u) {
    std::copy_n(u.data(), n, d->ctrl);
    for (int s = 0; s < S; ++s) {
      mj_step(&m, d.get());
      q.emplace_back(Eigen::Map<const Eigen::VectorXd>(d->qpos, n));
      if (velocities != nullptr) velocities->emplace_back(Eigen::Map<const Eigen::VectorXd>(d->qvel, n));
    }
  }
  return q;
}

InverseDynamicsResult InverseDynamicsOptimizer::Optimize(const Trajectory& plan, int hold, const InverseDynamicsOptions& opt,
                                                         const StopCondition& stop) {
  return Optimize(plan, ReplayPositions(plan), hold, opt, stop);
}

InverseDynamicsResult InverseDynamicsOptimizer::Optimize(const Trajectory& plan, const std::vector<Eigen::VectorXd>& positions, int hold,
                                                         const InverseDynamicsOptions& opt, const StopCondition& stop) {
  opt.Validate();
  SmoothContacts(opt.contact_smoothing);
  const int n = scenario_->dof(), T = plan.intervals(), S = substeps(plan);
  if (hold < 1 || hold >= T) throw std::invalid_argument("InverseDynamicsOptimizer: hold must be in [1, intervals)");
  if (positions.size() != static_cast<size_t>(T * S + 1)) {
    throw std::invalid_argument(fmt::format("InverseDynamicsOptimizer: {} positions for {} intervals of {} steps", positions.size(), T, S));
  }
  const auto t0 = std::chrono::steady_clock::now();
  Ipopt::SmartPtr<InverseDynamicsTnlp> tnlp = new InverseDynamicsTnlp(*this, positions, plan, S, hold, opt, stop);
  InverseDynamicsResult r;
  tnlp->EvaluateAt(positions, plan.u);
  if (opt.freeze_mismatch > 0.0) r.frozen_steps = tnlp->FreezeMismatched(opt.freeze_mismatch, opt.freeze_window);
  std::tie(r.effort_before, r.consistency_before) = tnlp->Figures();
  if (std::getenv("INSAT_ID_GRADIENT_CHECK") != nullptr) {
    Ipopt::Index nv, m, nj, nh;
    Ipopt::TNLP::IndexStyleEnum style;
    tnlp->get_nlp_info(nv, m, nj, nh, style);
    tnlp->GradientCheck(nv);
  }
  Ipopt::ApplicationReturnStatus status = Ipopt::Solve_Succeeded;
  if (opt.max_iterations > 0) {
    std::lock_guard<std::mutex> lock(IpoptLock());
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    auto& o = *app->Options();
    const char* print = std::getenv("INSAT_IPOPT_PRINT");
    o.SetIntegerValue("print_level", print ? std::atoi(print) : opt.print_level);
    o.SetStringValue("sb", "yes");
    o.SetStringValue("hessian_approximation", "exact");
    o.SetNumericValue("tol", 1e-6);
    o.SetNumericValue("acceptable_tol", 1e-2);
    o.SetIntegerValue("acceptable_iter", 5);
    o.SetNumericValue("acceptable_obj_change_tol", 1e-5);
    o.SetIntegerValue("max_iter", opt.max_iterations);
    o.SetNumericValue("max_cpu_time", opt.max_seconds);
    // A warm start from a validated plan: a small barrier from the first iteration, the start kept
    // where it is (Ipopt's default pushes it 1 % into the interior and raises μ, which moves every
    // knot at once and costs dozens of iterations to undo).
    o.SetStringValue("mu_strategy", "monotone");
    o.SetNumericValue("mu_init", 1e-4);
    o.SetNumericValue("bound_push", 1e-6);
    o.SetNumericValue("bound_frac", 1e-6);
    o.SetNumericValue("slack_bound_push", 1e-6);
    o.SetNumericValue("slack_bound_frac", 1e-6);
    o.SetStringValue("jac_d_constant", "yes");
    if (app->Initialize() != Ipopt::Solve_Succeeded) throw std::runtime_error("Ipopt failed to initialize");
    status = app->OptimizeTNLP(Ipopt::GetRawPtr(tnlp));
    if (IsValid(app->Statistics())) r.iterations = app->Statistics()->IterationCount();
    r.ipopt_status = IpoptStatusName(static_cast<int>(status));
    tnlp->EvaluateAt(tnlp->final_knots(), tnlp->final_torques());
  } else {
    r.ipopt_status = "not run";
  }
  std::tie(r.effort_after, r.consistency_after) = tnlp->Figures();
  r.q = tnlp->final_knots();
  r.reference = plan;
  const double h = scenario_->model().opt.timestep;
  for (int k = 0; k <= T; ++k) {
    const int s = k * S;
    r.reference.x[k].head(n) = r.q[s];
    r.reference.x[k].tail(n) = s == 0 ? scenario_->start().qd : Eigen::VectorXd((r.q[s] - r.q[s - 1]) / h);
  }
  r.reference.u = tnlp->final_torques();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace insat
