#pragma once
// Material of particles and walls, and the mixing rule for a contact pair.
//
// Effective moduli of a pair (a, b) (Hertz / Mindlin; same rule as LIGGGHTS):
//   1/Y* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b                      [Pa]
//   1/G* = 2 (2 - nu_a)(1 + nu_a)/E_a + 2 (2 - nu_b)(1 + nu_b)/E_b  [Pa]
// A wall contact uses the same rule with the wall's (E, nu); restitution and
// friction are properties of the pair, configured for particle-particle and
// particle-wall contacts separately (the wall ones default to the particles').
namespace siloflow::sim::contact {

struct Material {
  double youngs_modulus = 7.2e10;  // E [Pa]
  double poisson = 0.2;            // nu [-]
  double density = 2500.0;         // rho [kg/m^3] (unused for walls)
};

struct PairMaterial {
  double Y_eff = 0.0;        // Y* [Pa]
  double G_eff = 0.0;        // G* [Pa]
  double restitution = 1.0;  // e in (0, 1]
  double friction = 0.0;     // mu >= 0 (Coulomb)
  double rolling = 0.0;      // mu_r >= 0, rolling friction (laws with a rolling torque: rolling.hpp)
};

inline PairMaterial mix(const Material& a, const Material& b, double restitution, double friction,
                        double rolling = 0.0) {
  const double inv_Y =
      (1.0 - a.poisson * a.poisson) / a.youngs_modulus + (1.0 - b.poisson * b.poisson) / b.youngs_modulus;
  const double inv_G = 2.0 * (2.0 - a.poisson) * (1.0 + a.poisson) / a.youngs_modulus +
                       2.0 * (2.0 - b.poisson) * (1.0 + b.poisson) / b.youngs_modulus;
  return {1.0 / inv_Y, 1.0 / inv_G, restitution, friction, rolling};
}

}  // namespace siloflow::sim::contact
