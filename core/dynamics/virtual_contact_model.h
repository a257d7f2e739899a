#pragma once
// The tunable smooth virtual contact model of the paper (Sec. IV-1, Eq. 4–6).
//
// Virtual forces Γ exist only inside trajectory optimization, so that gradients exist before
// contact is made; with every parameter k = b = μ = 0 they vanish exactly and the dynamics are
// plain MuJoCo (Eq. 3 with Γ = 0).
//
// Conventions (the paper's signs are ambiguous; these are ours, used everywhere in core/):
//  - ψ  [m]   signed distance of a candidate pair, > 0 when apart, < 0 when penetrating;
//  - ψ̇ [m/s] its rate dψ/dt (> 0 separating). The paper's Eq. 4 writes +b·sig(−α_b ψ)·ψ̇ with ψ̇
//    the *pre-impact* (approach) velocity; with ψ̇ = dψ/dt the damper that resists penetration is
//    −b·sig(−α_b ψ)·ψ̇, which is what VirtualNormalForce computes;
//  - the friction coefficient of Eq. 5 is evaluated at the tangential slip speed |v_t| of the
//    contact point, and the virtual friction force of Eq. 6 opposes the slip (DESIGN.md §3);
//  - the optimizer's friction parameter μ_n scales the Eq. 5 curve: μ_n(v) = (μ_n/μ̄)·Eq5(v; μ̄),
//    so μ_n = μ̄ gives exactly Eq. 5 and μ_n = 0 gives no virtual friction.

#include <cmath>

namespace insat {

/// Shape constants of Eq. 4–5 (not optimized). Defaults are ours, tuned for arms of ~1 m.
struct VirtualContactConstants {
  double alpha_k = 75.0;                    ///< α_k [1/m]: decay of the virtual spring, Eq. 4
  double alpha_b = 75.0;                    ///< α_b [1/m]: sharpness of the damping window, Eq. 4
  double mu_static = 0.8;                   ///< μ_s, Eq. 5
  double mu_kinetic = 0.6;                  ///< μ_k, Eq. 5
  double slip_velocity_threshold = 0.05;    ///< ψ̇_thres [m/s]: slip speed that breaks stiction, Eq. 5
  double rho = 1e-3;                        ///< ρ → 0+: virtual friction coefficient at ψ̇_thres, Eq. 5
  double slip_regularization = 1e-3;        ///< [m/s] smooths the slip direction v_t/|v_t| at rest

  /// μ̄ = (μ_s + μ_k)/2 (Eq. 5).
  double mu_bar() const { return 0.5 * (mu_static + mu_kinetic); }
  /// α_μ = ψ̇_thres / ln(ρ / (2μ̄ − ρ)) (Eq. 5); negative.
  double alpha_mu() const { return slip_velocity_threshold / std::log(rho / (2.0 * mu_bar() - rho)); }

  /// Throws std::invalid_argument unless every constant is finite and in range, and the virtual
  /// forces have decayed to < 1% at the detection range (so the cut-off there is negligible).
  void Validate(double detection_range) const;
};

/// The optimized virtual parameters of one candidate pair (all ≥ 0).
struct VirtualContactParameters {
  double k = 0.0;   ///< virtual stiffness [N]: force at ψ = 0
  double b = 0.0;   ///< virtual damping [N·s/m]
  double mu = 0.0;  ///< virtual friction coefficient scale [-]
  bool is_zero() const { return k == 0.0 && b == 0.0 && mu == 0.0; }
};

/// Number of optimized parameters per candidate pair (k, b, μ).
inline constexpr int kVirtualParametersPerPair = 3;

/// Logistic sigmoid sig(z) = 1/(1 + e^{−z}), evaluated without overflow.
double Sigmoid(double z);

/// Eq. 4: Γ^N = k·e^{−α_k ψ} − b·sig(−α_b ψ)·ψ̇ (ψ̇ = dψ/dt, see the header comment) [N].
double VirtualNormalForce(const VirtualContactConstants& c, const VirtualContactParameters& p, double psi,
                          double psi_dot);

/// Eq. 5 with μ̄ from the constants: μ(v) = μ̄ − |2μ̄/(1 + e^{v/α_μ}) − μ̄|. Even in v;
/// μ(0) = μ̄, μ(±ψ̇_thres) = ρ, μ → 0 as |v| → ∞.
double FrictionCoefficientCurve(const VirtualContactConstants& c, double slip_speed);

/// The virtual friction coefficient of a pair: (p.mu / μ̄) · FrictionCoefficientCurve (Eq. 5).
double VirtualFrictionCoefficient(const VirtualContactConstants& c, const VirtualContactParameters& p,
                                  double slip_speed);

}  // namespace insat
