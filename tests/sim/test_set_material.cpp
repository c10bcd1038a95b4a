// Simulation::set_material (the benchmark's preparation raises E with it) must be the
// restart path without the restart: a run continued from its state under the new spec
// (a fresh Simulation, then restore) and the same run told set_material end bit for bit
// the same. And a deposited packing (deposit.hpp) touches the silo's side wall at zero
// overlap: such a grain must get no wall contact, where the rounding of rho once gave it a
// negative overlap and a NaN force.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "siloflow/sim/deposit.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"
#include "siloflow/sim/walls.hpp"

namespace {

using siloflow::sim::GeometryKind;
using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;
using siloflow::sim::Vec3;

SimSpec small_silo(double E) {
  SimSpec s;
  s.geometry.kind = GeometryKind::silo;
  s.geometry.dim = 3;
  s.geometry.silo_radius_d = 4.0;
  s.geometry.aperture_radius_d = 1.5;
  s.particles.count = 400;
  s.particles.diameter = 1e-3;
  s.material.particle = {E, 0.2, 2500.0};
  s.material.wall = s.material.particle;
  s.run.threads = 1;
  s.run.dt = siloflow::sim::safe_time_step(s);
  return s;
}

TEST(SetMaterial, EqualsContinuingFromTheStateUnderTheNewSpec) {
  const SimSpec soft = small_silo(7.2e7), stiff = small_silo(7.2e8);
  std::mt19937_64 rng(2);
  Simulation a(soft, siloflow::sim::deposit_silo(soft, rng), /*aperture_open=*/true);
  a.run_steps(2000);
  Simulation::State st = a.state();
  Simulation b(stiff, st.grains);
  b.restore(std::move(st));
  a.set_material(stiff);
  EXPECT_EQ(a.dt(), b.dt());
  EXPECT_LT(a.dt(), soft.run.dt) << "the stiffer spec's step";
  a.run_steps(3000);
  b.run_steps(3000);
  const auto &p = a.particles(), &q = b.particles();
  ASSERT_EQ(p.size(), q.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_EQ(p.x[i], q.x[i]) << "grain " << i;
    ASSERT_EQ(p.z[i], q.z[i]) << "grain " << i;
    ASSERT_EQ(p.vz[i], q.vz[i]) << "grain " << i;
    ASSERT_EQ(p.wx[i], q.wx[i]) << "grain " << i;
  }
  EXPECT_GT(a.max_speed(), 0.05) << "the silo must discharge through the test";
}

TEST(SetMaterial, AGrainTouchingTheSideWallExactlyHasNoWallContact) {
  SimSpec s = small_silo(7.2e10);
  s.geometry.silo_radius_d = 10.0;  // H - (H - r) rounds to r (1 + 1e-15) here: the edge exists
  const auto walls = siloflow::sim::Walls::of(s, false);
  const double r = 0.5e-3, inner = s.silo_radius() - r;
  // centres at distance H - r from the axis as rounding leaves them: some have x^2 + y^2 >
  // (H - r)^2 and r - (H - rho) <= 0
  int edge = 0;
  for (int k = 0; k < 20000; ++k) {
    const double a = 2 * std::numbers::pi * k / 20000.0;
    const Vec3 c{inner * std::cos(a), inner * std::sin(a), 0.01};
    const double rho2 = c.x * c.x + c.y * c.y;
    if (rho2 > inner * inner && r - (s.silo_radius() - std::sqrt(rho2)) <= 0.0) ++edge;
    walls.for_each_contact(c, r, [&](int, double delta, const Vec3&) {
      ASSERT_GT(delta, 0.0) << "a wall contact must overlap, at angle " << a;
    });
  }
  EXPECT_GT(edge, 0) << "no centre at the rounding edge: the check above tested nothing";
}

TEST(SetMaterial, ADepositedPackingStepsWithoutNaN) {
  SimSpec s = small_silo(7.2e7);
  s.geometry.silo_radius_d = 10.0;  // as above: grains touching the wall at the rounding edge
  s.particles.count = 1500;
  std::mt19937_64 rng(4);
  Simulation sim(s, siloflow::sim::deposit_silo(s, rng));
  sim.run_steps(200);
  const auto& p = sim.particles();
  for (std::size_t i = 0; i < p.size(); ++i)
    ASSERT_TRUE(std::isfinite(p.x[i] + p.y[i] + p.z[i] + p.vx[i] + p.vy[i] + p.vz[i])) << "grain " << i;
}

}  // namespace
