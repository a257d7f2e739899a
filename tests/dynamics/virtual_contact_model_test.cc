#include "core/dynamics/virtual_contact_model.h"

#include <cmath>

#include <catch2/catch.hpp>

using namespace insat;

TEST_CASE("Eq. 5: friction coefficient curve properties", "[virtual_contact]") {
  VirtualContactConstants c;
  c.mu_static = 0.9;
  c.mu_kinetic = 0.5;
  c.slip_velocity_threshold = 0.04;
  c.rho = 1e-3;
  const double mu_bar = 0.7;
  REQUIRE(c.mu_bar() == Approx(mu_bar));
  REQUIRE(c.alpha_mu() < 0.0);

  SECTION("mu(0) = mu_bar") { CHECK(FrictionCoefficientCurve(c, 0.0) == Approx(mu_bar).epsilon(1e-14)); }
  SECTION("mu(+-threshold) = rho") {
    CHECK(FrictionCoefficientCurve(c, c.slip_velocity_threshold) == Approx(c.rho).epsilon(1e-9));
    CHECK(FrictionCoefficientCurve(c, -c.slip_velocity_threshold) == Approx(c.rho).epsilon(1e-9));
  }
  SECTION("equals the literal form of Eq. 5") {
    for (double v : {-0.2, -0.05, -0.01, 0.0, 0.002, 0.03, 0.04, 0.06, 0.1}) {
      const double literal = mu_bar - std::abs(2.0 * mu_bar / (1.0 + std::exp(v / c.alpha_mu())) - mu_bar);
      CHECK(FrictionCoefficientCurve(c, v) == Approx(literal).epsilon(1e-9).margin(1e-15));
    }
  }
  SECTION("even in the slip velocity") {
    for (double v : {1e-4, 0.003, 0.02, 0.1, 0.7, 5.0}) {
      CHECK(FrictionCoefficientCurve(c, v) == Approx(FrictionCoefficientCurve(c, -v)).epsilon(1e-12));
    }
  }
  SECTION("decreasing in |v| and vanishing as |v| -> infinity") {
    double previous = FrictionCoefficientCurve(c, 0.0);
    for (double v = 0.001; v < 1.0; v += 0.001) {
      const double mu = FrictionCoefficientCurve(c, v);
      CHECK(mu < previous);
      CHECK(mu > 0.0);
      previous = mu;
    }
    CHECK(FrictionCoefficientCurve(c, 10.0) < 1e-12);
    CHECK(FrictionCoefficientCurve(c, 1e6) == 0.0);  // no overflow, no NaN
    CHECK(FrictionCoefficientCurve(c, -1e6) == 0.0);
  }
  SECTION("the pair's mu parameter scales the curve; mu = 0 gives none") {
    VirtualContactParameters p{0.0, 0.0, mu_bar};
    CHECK(VirtualFrictionCoefficient(c, p, 0.01) == Approx(FrictionCoefficientCurve(c, 0.01)));
    p.mu = 0.35;
    CHECK(VirtualFrictionCoefficient(c, p, 0.01) == Approx(0.5 * FrictionCoefficientCurve(c, 0.01)));
    p.mu = 0.0;
    CHECK(VirtualFrictionCoefficient(c, p, 0.0) == 0.0);
  }
}

TEST_CASE("Eq. 4: virtual normal force values", "[virtual_contact]") {
  VirtualContactConstants c;
  c.alpha_k = 50.0;
  c.alpha_b = 80.0;
  const VirtualContactParameters p{10.0, 4.0, 0.0};
  SECTION("spring only at rest: k e^{-alpha_k psi}") {
    CHECK(VirtualNormalForce(c, p, 0.0, 0.0) == Approx(10.0));
    CHECK(VirtualNormalForce(c, p, 0.02, 0.0) == Approx(10.0 * std::exp(-1.0)));
    CHECK(VirtualNormalForce(c, p, -0.01, 0.0) == Approx(10.0 * std::exp(0.5)));
  }
  SECTION("damper resists approach: -b sig(-alpha_b psi) dpsi/dt") {
    // Approaching (dpsi/dt < 0) at psi = 0: sigmoid(0) = 1/2, force rises by b/2 * 0.3.
    CHECK(VirtualNormalForce(c, p, 0.0, -0.3) == Approx(10.0 + 0.5 * 4.0 * 0.3));
    const double psi = 0.01, rate = -0.2;
    const double expected = 10.0 * std::exp(-0.5) - 4.0 * (1.0 / (1.0 + std::exp(0.8))) * rate;
    CHECK(VirtualNormalForce(c, p, psi, rate) == Approx(expected).epsilon(1e-12));
  }
  SECTION("vanishes with k = b = 0") {
    const VirtualContactParameters zero{};
    CHECK(VirtualNormalForce(c, zero, 0.0, -1.0) == 0.0);
    CHECK(VirtualNormalForce(c, zero, -0.05, 3.0) == 0.0);
  }
  SECTION("sigmoid is stable at extremes") {
    CHECK(Sigmoid(800.0) == 1.0);
    CHECK(Sigmoid(-800.0) == 0.0);
    CHECK(Sigmoid(0.0) == 0.5);
  }
}

TEST_CASE("VirtualContactConstants::Validate", "[virtual_contact]") {
  VirtualContactConstants c;
  CHECK_NOTHROW(c.Validate(0.08));
  CHECK_THROWS_WITH(c.Validate(0.01), Catch::Contains("detection range"));
  c.rho = 2.0;
  CHECK_THROWS_WITH(c.Validate(0.08), Catch::Contains("rho"));
  c = VirtualContactConstants{};
  c.mu_kinetic = 1.0;
  CHECK_THROWS_WITH(c.Validate(0.08), Catch::Contains("mu_static"));
}
