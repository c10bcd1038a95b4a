// Conservation laws of the integrated system.
//
//  Energy: with e = 1 and mu = 0 the Hertz contacts are conservative (elastic
//  energy 8/15 Y* sqrt(R*) delta^(5/2)), gravity too, and velocity Verlet is
//  symplectic, so the total kinetic + gravitational + elastic energy of a dense,
//  rattling packing in a closed silo shows no drift: over 1e5 steps (dt = t_c/200)
//  it changes by less than 1e-4 of itself, and by less than 1e-4 of the kinetic +
//  elastic energy (the part that moves).
//  Momentum: without walls or gravity every pair force acts as F on i and -F on j,
//  and the torques c_i x F, c_j x (-F) make the total angular momentum
//  sum(x x m v + I w) constant as well (the contact point c_i + x_i = c_j + x_j is
//  shared), with friction and damping on. Both are conserved to round-off: within
//  1e-12 of the sum of the magnitudes of the terms, over 8000 steps
//  (dt = t_c/100) of a colliding cloud, with 1 and 2 threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <ostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "siloflow/sim/contact/material.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::GeometryKind;
using siloflow::sim::Particles;
using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;
using siloflow::sim::Vec3;
namespace contact = siloflow::sim::contact;

// Hertz contact time of two grains of diameter d, material m, at relative speed v.
double pair_contact_time(const contact::Material& m, double d, double v) {
  const double r = 0.5 * d;
  const double mass = m.density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double m_eff = 0.5 * mass, R_eff = 0.5 * r;
  const double Y_eff = contact::mix(m, m, 1.0, 0.0).Y_eff;
  return 2.868 * std::pow(m_eff * m_eff / (R_eff * Y_eff * Y_eff * v), 0.2);
}

std::int64_t contacts(const Particles& p) {
  std::int64_t c = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) c += norm(p.position(i) - p.position(j)) < p.radius[i] + p.radius[j];
  return c;
}

// ---------------------------------------------------------------------------
// Energy in a closed silo.
//
// The packings are dense by construction, every grain touching its neighbours
// and the walls at the start, so the contacts last (no settling run needed):
//  quasi-2D: a hexagonal crystal of 7 (and 7 shifted by d/2) grains per row
//            between walls 7.5 d apart;
//  3D:       the densest packing in a cylinder of diameter 2 d: pairs of grains
//            across the axis, each layer turned by 90 degrees, d/sqrt(2) apart.
// Gravity compresses them; small random velocities make them rattle.

struct EnergyCase {
  int dim;
  int layers;
};

Particles dense_packing(const SimSpec& s, int layers) {
  const double d = s.d(), r = 0.5 * d, rho = s.material.particle.density;
  const double H = s.silo_radius();
  Particles p;
  std::int64_t id = 0;
  for (int k = 0; k < layers; ++k) {
    if (s.geometry.dim == 2) {
      const double z = r + k * d * std::sqrt(3.0) / 2.0;
      const double x0 = -H + r + (k % 2) * r;
      for (int i = 0; i < 7; ++i) p.add(id++, {x0 + i * d, 0, z}, {}, {}, r, rho);
    } else {
      const double z = r + k * d / std::sqrt(2.0);
      const double c = k % 2 == 0 ? r : 0.0, e = k % 2 == 0 ? 0.0 : r;
      p.add(id++, {c, e, z}, {}, {}, r, rho);
      p.add(id++, {-c, -e, z}, {}, {}, r, rho);
    }
  }
  return p;
}

void PrintTo(const EnergyCase& c, std::ostream* os) { *os << "dim " << c.dim << ", " << c.layers << " layers"; }

class EnergyConservation : public ::testing::TestWithParam<EnergyCase> {};

TEST_P(EnergyConservation, ElasticFrictionlessPackingHasNoDrift) {
  const EnergyCase& c = GetParam();
  SimSpec s;
  s.geometry.kind = GeometryKind::silo;
  s.geometry.dim = c.dim;
  // see dense_packing; 3D: H = d (validate() wants H > d: the pairs touch the wall)
  s.geometry.silo_radius_d = c.dim == 2 ? 3.75 : 1.0 + 1e-9;
  s.geometry.aperture_radius_d = 0.75;  // stays closed: a box
  s.particles.diameter = 1e-3;
  s.particles.polydispersity = 0.0;
  s.material.particle = {7.2e7, 0.2, 2500.0};  // the soft grains of the quick presets
  s.material.wall = s.material.particle;
  s.material.restitution = s.material.wall_restitution = 1.0;
  s.material.friction = s.material.wall_friction = 0.0;
  s.run.gravity = 9.81;
  s.run.threads = 1;
  // impacts at sqrt(g d) compress a contact more than anything in this test does
  s.run.dt = pair_contact_time(s.material.particle, s.d(), std::sqrt(s.run.gravity * s.d())) / 200.0;
  siloflow::sim::validate(s);

  Particles grains = dense_packing(s, c.layers);
  const std::int64_t n = static_cast<std::int64_t>(grains.size());
  std::mt19937_64 rng(7);
  const double v_random = 1e-3;  // [m/s] per component
  std::normal_distribution<double> gauss(0.0, v_random);
  for (std::size_t i = 0; i < grains.size(); ++i) {
    grains.vx[i] = gauss(rng);
    grains.vz[i] = gauss(rng);
    if (c.dim == 3) grains.vy[i] = gauss(rng);
  }
  Simulation sim(s, std::move(grains));
  auto total = [&] { return sim.kinetic_energy() + sim.potential_energy() + sim.elastic_energy(); };
  const double E0 = total();
  const double K0 = sim.kinetic_energy();

  const std::int64_t steps = 100'000, every = 250;
  double max_dev = 0.0, max_active = 0.0, max_elastic = 0.0, min_kinetic = K0, max_kinetic = K0;
  std::int64_t min_contacts = n * 10;
  for (std::int64_t k = 0; k < steps; k += every) {
    sim.run_steps(every);
    max_dev = std::max(max_dev, std::fabs(total() - E0));
    max_active = std::max(max_active, sim.kinetic_energy() + sim.elastic_energy());
    max_elastic = std::max(max_elastic, sim.elastic_energy());
    min_kinetic = std::min(min_kinetic, sim.kinetic_energy());
    max_kinetic = std::max(max_kinetic, sim.kinetic_energy());
    if (k % (10 * every) == 0) min_contacts = std::min(min_contacts, contacts(sim.particles()));
  }
  // a dense packing that stays in contact while energy moves between the terms
  EXPECT_GT(min_contacts, n / 2) << "too few grain-grain contacts for a dense packing of " << n;
  EXPECT_GT(max_kinetic - min_kinetic, 0.2 * K0) << "kinetic energy hardly changed";
  EXPECT_GT(max_elastic, 0.2 * K0) << "contacts stored hardly any energy";
  EXPECT_LT(max_dev / E0, 1e-4) << "total energy drifted by " << max_dev << " J of " << E0 << " J over " << steps
                                << " steps";
  // stricter: against the energy that moves (kinetic + elastic), not the
  // gravitational energy of the column
  EXPECT_LT(max_dev / max_active, 1e-4) << "total energy drifted by " << max_dev << " J; kinetic + elastic up to "
                                        << max_active << " J";
  // nothing left the closed silo
  for (std::size_t i = 0; i < sim.particles().size(); ++i)
    ASSERT_FALSE(sim.walls().outside(sim.particles().position(i), 0.05 * s.d())) << "grain " << i << " escaped";
}

INSTANTIATE_TEST_SUITE_P(ClosedSilo, EnergyConservation, ::testing::Values(EnergyCase{2, 10}, EnergyCase{3, 35}),
                         [](const auto& info) { return "dim" + std::to_string(info.param.dim); });

// ---------------------------------------------------------------------------
// Linear and angular momentum in free space.

struct MomentumCase {
  double friction;
  double restitution;
  int threads;
  double rolling = 0.0;  // mu_r (contact.law hertz_mindlin_rolling): torques T_r on i, -T_r on j
};

void PrintTo(const MomentumCase& c, std::ostream* os) {
  *os << "mu " << c.friction << ", e " << c.restitution << ", threads " << c.threads << ", mu_r " << c.rolling;
}

class MomentumConservation : public ::testing::TestWithParam<MomentumCase> {};

TEST_P(MomentumConservation, ConservedToRoundOffThroughCollisions) {
  const MomentumCase& c = GetParam();
  SimSpec s;
  s.geometry.kind = GeometryKind::none;
  s.geometry.dim = 3;
  s.particles.diameter = 1e-3;
  s.particles.polydispersity = 0.2;
  s.material.particle = {7.2e7, 0.2, 2500.0};
  s.material.restitution = c.restitution;
  s.material.friction = c.friction;
  s.material.rolling_friction = c.rolling;
  if (c.rolling > 0) s.contact.law = "hertz_mindlin_rolling";
  s.run.gravity = 0.0;
  s.run.threads = c.threads;
  const double v_scale = 0.5;  // [m/s]
  s.run.dt = pair_contact_time(s.material.particle, 0.8e-3, 2.0 * v_scale) / 100.0;
  siloflow::sim::validate(s);

  // a cloud of polydisperse grains on a jittered lattice, contracting towards the
  // centre with random velocities and spins: many collisions, off-centre ones too
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Particles p;
  const double a = 1.3e-3;
  std::int64_t id = 0;
  for (int ix = -2; ix <= 2; ++ix)
    for (int iy = -2; iy <= 2; ++iy)
      for (int iz = -2; iz <= 2; ++iz) {
        const Vec3 x{ix * a + 0.1 * a * u(rng), iy * a + 0.1 * a * u(rng), iz * a + 0.1 * a * u(rng)};
        const Vec3 v = x * (-v_scale / (2.0 * a)) + Vec3{u(rng), u(rng), u(rng)} * (0.5 * v_scale);
        const Vec3 w = Vec3{u(rng), u(rng), u(rng)} * (v_scale / 1e-3);
        p.add(id++, x, v, w, 0.5e-3 * (1.0 + 0.2 * u(rng)), 2500.0);
      }
  Simulation sim(s, std::move(p));
  const auto& q = sim.particles();

  auto momentum = [&] {
    Vec3 P{};
    for (std::size_t i = 0; i < q.size(); ++i) P += q.mass[i] * q.velocity(i);
    return P;
  };
  auto angular_momentum = [&] {
    Vec3 L{};
    for (std::size_t i = 0; i < q.size(); ++i)
      L += cross(q.position(i), q.mass[i] * q.velocity(i)) + q.inertia[i] * q.omega(i);
    return L;
  };
  // scales for "round-off": the sums of the magnitudes of the terms
  double P_scale = 0.0, L_scale = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    P_scale += q.mass[i] * norm(q.velocity(i));
    L_scale += norm(cross(q.position(i), q.mass[i] * q.velocity(i))) + q.inertia[i] * norm(q.omega(i));
  }
  const Vec3 P0 = momentum(), L0 = angular_momentum();
  std::vector<Vec3> p_start(q.size());
  for (std::size_t i = 0; i < q.size(); ++i) p_start[i] = q.mass[i] * q.velocity(i);

  const std::int64_t steps = 8'000;
  std::int64_t max_contacts = 0;
  double max_dP = 0.0, max_dL = 0.0;
  for (std::int64_t k = 0; k < steps; k += 100) {
    sim.run_steps(100);
    max_dP = std::max(max_dP, norm(momentum() - P0));
    max_dL = std::max(max_dL, norm(angular_momentum() - L0));
    max_contacts = std::max(max_contacts, contacts(q));
  }
  // the collisions exchanged a lot of momentum between grains
  double exchanged = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i) exchanged += norm(q.mass[i] * q.velocity(i) - p_start[i]);
  ASSERT_GT(max_contacts, 20) << "the cloud never became a colliding packing";
  ASSERT_GT(exchanged, 0.3 * P_scale) << "too little momentum exchanged to test anything";

  EXPECT_LT(max_dP / P_scale, 1e-12) << "linear momentum changed by " << max_dP << " kg m/s (scale " << P_scale << ")";
  EXPECT_LT(max_dL / L_scale, 1e-12) << "angular momentum changed by " << max_dL << " kg m^2/s (scale " << L_scale
                                     << ")";
}

INSTANTIATE_TEST_SUITE_P(FreeSpace, MomentumConservation,
                         ::testing::Values(MomentumCase{0.0, 1.0, 1}, MomentumCase{0.5, 0.8, 1},
                                           MomentumCase{0.5, 0.5, 2}, MomentumCase{0.5, 0.8, 1, 0.3},
                                           MomentumCase{0.5, 0.8, 2, 0.3}),
                         [](const auto& info) {
                           std::ostringstream n;
                           n << "mu" << std::lround(info.param.friction * 10) << "_e"
                             << std::lround(info.param.restitution * 10) << "_threads" << info.param.threads;
                           if (info.param.rolling > 0) n << "_rolling" << std::lround(info.param.rolling * 10);
                           return n.str();
                         });

}  // namespace
