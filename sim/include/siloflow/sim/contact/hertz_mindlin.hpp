#pragma once
// Hertz-Mindlin contact law with tangential history and Coulomb friction: the
// model of LIGGGHTS `pair gran model hertz tangential history` and of LAMMPS
// `granular hertz/material ... tangential mindlin`. This header is the primary
// documentation of the law.
//
// Symbols (SI): delta overlap [m] (> 0 in contact), n unit normal pointing from
// the partner (particle j or the wall) to particle i, v_rel velocity of i relative
// to the partner at the contact point [m/s], R* = R_i R_j/(R_i + R_j) [m] (R_i for
// a wall), m* = m_i m_j/(m_i + m_j) [kg] (m_i for a wall), Y*, G* effective
// moduli [Pa] (material.hpp), eta_n, eta_t dimensionless damping (damping.hpp),
// mu friction coefficient, xi the tangential displacement history [m].
//
//   S_n = 2 Y* sqrt(R* delta),   k_n = 4/3 Y* sqrt(R* delta),
//   S_t = 8 G* sqrt(R* delta),   k_t = S_t,
//   gamma_n = eta_n sqrt(S_n m*),   gamma_t = eta_t sqrt(S_t m*)
//   F_n = (k_n delta - gamma_n v_n) n,           v_n = v_rel . n
//   xi  <- rotate(xi) + v_t dt,                  v_t = v_rel - v_n n
//          (rotate: project xi onto the current tangent plane, keeping |xi|)
//   F_t = -k_t xi - gamma_t v_t                  if k_t |xi| <= mu |F_n|  (stick)
//   F_t = -mu |F_n| xi/|xi|,  xi <- -F_t/k_t     otherwise               (slip)
//
// F = F_n + F_t acts on i; -F on j. The torque on i is (-(R_i - delta/2) n) x F.
// As in LIGGGHTS, F_n is not clipped at zero (a slightly attractive force may act
// at the very end of a damped contact); the Coulomb limit uses |F_n|. The elastic
// energy stored in the normal spring is 8/15 Y* sqrt(R*) delta^(5/2).
#include <cmath>

#include "siloflow/sim/vec3.hpp"

namespace siloflow::sim::contact {

struct ContactGeometry {
  double delta;  // overlap [m], > 0
  Vec3 n;        // unit normal, partner -> i
  Vec3 v_rel;    // velocity of i relative to partner at the contact point [m/s]
  double R_eff;  // [m]
  double m_eff;  // [kg]
};

struct HertzMindlin {
  static constexpr bool kRolling = false;  // no rolling torque (rolling.hpp adds one)
  struct Params {
    double Y_eff;  // [Pa]
    double G_eff;  // [Pa]
    double eta_n;  // [-]
    double eta_t;  // [-]
    double mu;     // [-]
  };
  Params p;

  HertzMindlin() = default;
  explicit HertzMindlin(const Params& q)
      : p(q),
        kn_per_root((4.0 / 3.0) * q.Y_eff),
        kt_per_root(8.0 * q.G_eff),
        gn_per_q(q.eta_n * std::sqrt(2.0 * q.Y_eff)),
        gt_per_q(q.eta_t * std::sqrt(8.0 * q.G_eff)) {}

  // Force on i [N]; updates the history xi [m] in place.
  Vec3 force(const ContactGeometry& c, Vec3& xi, double dt) const {
    const double sqrt_Rd = std::sqrt(c.R_eff * c.delta);
    const double k_n = kn_per_root * sqrt_Rd;
    const double k_t = kt_per_root * sqrt_Rd;
    // sqrt(S m*) = sqrt(2 Y* m*) (R* delta)^(1/4), likewise for S_t = k_t
    const double q = std::sqrt(sqrt_Rd * c.m_eff);
    const double gamma_n = gn_per_q * q;
    const double gamma_t = gt_per_q * q;

    const double v_n = dot(c.v_rel, c.n);
    const double F_n = k_n * c.delta - gamma_n * v_n;
    const Vec3 v_t = c.v_rel - v_n * c.n;

    // keep the history in the tangent plane as the contact rotates
    const double xi2 = dot(xi, xi);
    if (xi2 > 0.0) {
      const Vec3 proj = xi - dot(xi, c.n) * c.n;
      const double p2 = dot(proj, proj);
      xi = p2 > 0.0 ? proj * std::sqrt(xi2 / p2) : Vec3{};
    }
    xi += v_t * dt;

    Vec3 F_t = -k_t * xi;
    const double Ft_spring2 = k_t * k_t * dot(xi, xi);
    const double Ft_max = p.mu * std::fabs(F_n);
    if (Ft_spring2 > Ft_max * Ft_max) {
      const double Ft_spring = std::sqrt(Ft_spring2);
      F_t = F_t * (Ft_max / Ft_spring);
      xi = F_t * (-1.0 / k_t);
    } else {
      F_t -= gamma_t * v_t;
    }
    return F_n * c.n + F_t;
  }

  double elastic_energy(double delta, double R_eff) const {
    return (8.0 / 15.0) * p.Y_eff * std::sqrt(R_eff) * delta * delta * std::sqrt(delta);
  }

  // The constant factors of the formulas above, computed once (the same products in the
  // same order as written out, so the results are bit for bit those of the formulas):
  // k_n = (4/3 Y*) sqrt(R* delta), k_t = (8 G*) sqrt(R* delta),
  // gamma_n = (eta_n sqrt(2 Y*)) q, gamma_t = (eta_t sqrt(8 G*)) q, q = (R* delta)^(1/4) sqrt(m*).
  double kn_per_root = 0, kt_per_root = 0, gn_per_q = 0, gt_per_q = 0;
};

}  // namespace siloflow::sim::contact
