#include "core/dynamics/virtual_contact_model.h"

#include <stdexcept>

#include <fmt/format.h>

namespace insat {

void VirtualContactConstants::Validate(double detection_range) const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("VirtualContactConstants: " + what);
  };
  require(std::isfinite(alpha_k) && alpha_k > 0, fmt::format("alpha_k must be > 0, got {}", alpha_k));
  require(std::isfinite(alpha_b) && alpha_b > 0, fmt::format("alpha_b must be > 0, got {}", alpha_b));
  require(mu_static >= mu_kinetic && mu_kinetic >= 0 && std::isfinite(mu_static),
          fmt::format("need mu_static >= mu_kinetic >= 0, got {} and {}", mu_static, mu_kinetic));
  require(slip_velocity_threshold > 0 && std::isfinite(slip_velocity_threshold),
          fmt::format("slip_velocity_threshold must be > 0, got {}", slip_velocity_threshold));
  require(rho > 0 && rho < mu_bar(), fmt::format("need 0 < rho < mu_bar = {}, got {}", mu_bar(), rho));
  require(slip_regularization > 0, "slip_regularization must be > 0");
  // The model only sees pairs MuJoCo reports (dist < detection range); beyond it Γ is cut to 0.
  require(std::exp(-alpha_k * detection_range) < 0.01 && Sigmoid(-alpha_b * detection_range) < 0.01,
          fmt::format("alpha_k = {} and alpha_b = {} leave > 1% of the virtual force at the detection range "
                      "{} m; raise them or the range",
                      alpha_k, alpha_b, detection_range));
}

double Sigmoid(double z) {
  if (z >= 0) return 1.0 / (1.0 + std::exp(-z));
  const double e = std::exp(z);
  return e / (1.0 + e);
}

double VirtualNormalForce(const VirtualContactConstants& c, const VirtualContactParameters& p, double psi,
                          double psi_dot) {
  // Eq. 4 (damper sign for ψ̇ = dψ/dt, see header).
  return p.k * std::exp(-c.alpha_k * psi) - p.b * Sigmoid(-c.alpha_b * psi) * psi_dot;
}

double FrictionCoefficientCurve(const VirtualContactConstants& c, double slip_speed) {
  // Eq. 5: μ̄ − |2μ̄/(1 + e^z) − μ̄| with z = v/α_μ. Since 2μ̄/(1 + e^z) − μ̄ = −μ̄·tanh(z/2), this is
  // μ̄(1 − tanh|z/2|) = 2μ̄/(1 + e^{|z|}): the same function without the cancellation that the
  // literal form suffers for large |v| (tests/dynamics/virtual_contact_model_test.cc compares both).
  return 2.0 * c.mu_bar() / (1.0 + std::exp(std::abs(slip_speed / c.alpha_mu())));
}

double VirtualFrictionCoefficient(const VirtualContactConstants& c, const VirtualContactParameters& p,
                                  double slip_speed) {
  if (p.mu == 0.0) return 0.0;
  return (p.mu / c.mu_bar()) * FrictionCoefficientCurve(c, slip_speed);
}

}  // namespace insat
