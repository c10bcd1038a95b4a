// The SIMD contact kernel (contact_batch.hpp) must be the scalar Hertz-Mindlin law bit
// for bit, on every instruction set compiled in: per contact (sticking, slipping, a
// history to rotate, none, one normal to the contact) against contact::HertzMindlin,
// and over whole runs (a collapsing heap in 3D on 1 and 2 threads, a quasi-2D one)
// against the scalar pair loop (run.simd = false).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "siloflow/sim/contact/hertz_mindlin.hpp"
#include "siloflow/sim/contact_batch.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::ContactBatch;
using siloflow::sim::GeometryKind;
using siloflow::sim::Particles;
using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;
using siloflow::sim::Vec3;
namespace contact = siloflow::sim::contact;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Restores the best instruction set when a test ends, whatever it forced.
struct BestTargetAfter {
  ~BestTargetAfter() { siloflow::sim::force_contact_kernel_target(0); }
};

TEST(ContactBatch, SeveralInstructionSetsAreCompiledIn) {
  const auto targets = siloflow::sim::contact_kernel_targets();
  std::string names;
  for (auto t : targets) names += std::string(siloflow::sim::contact_kernel_target_name(t)) + " ";
  std::cout << "contact kernel: " << siloflow::sim::contact_kernel_target() << " (supported: " << names << ")\n";
#if defined(__x86_64__)
  EXPECT_GE(targets.size(), 2u) << "x86-64 has at least SSE4 or AVX2 beside the scalar lanes: " << names;
#endif
}

// Made-up contacts, as the pair loop would batch them: overlaps up to 2 % of a
// diameter, random velocities and spins, histories from none to far beyond the
// Coulomb limit (so both branches and both history cases run), unequal grains; or
// equal ones, which the kernel takes with their one radius and mass (GrainSizes).
void expect_each_contact_is_the_scalar_law(bool equal_grains) {
  BestTargetAfter restore;
  const double d = 1e-3;
  const contact::HertzMindlin law({3.75e10, 1.5e10, 0.2, 0.2, 0.5});
  const double dt = 5e-7;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  Particles p;
  const int grains = 64;
  for (int g = 0; g < grains; ++g)
    p.add(g, {0, 0, 0}, {u(rng), u(rng), u(rng)}, {300 * u(rng), 300 * u(rng), 300 * u(rng)},
          0.5 * d * (equal_grains ? 1.0 : 1 + 0.1 * u(rng)), 2500.0);
  const auto sizes = siloflow::sim::GrainSizes::of(p);
  ASSERT_EQ(sizes.uniform, equal_grains);
  const std::size_t n = 125;  // not a multiple of any lane count: the last lanes are padding
  std::vector<Vec3> hist(n);
  ContactBatch b;
  b.n = n;
  for (std::size_t c = 0; c < n; ++c) {
    const int i = static_cast<int>(c % grains), j = static_cast<int>((c * 7 + 3) % grains);
    Vec3 nrm{u(rng), u(rng), u(rng)};
    nrm = nrm * (1.0 / norm(nrm));
    const double dist = p.radius[i] + p.radius[j] - 0.02 * d * u01(rng);
    b.i[c] = i;
    b.j[c] = j == i ? (j + 1) % grains : j;
    b.k[c] = static_cast<std::int64_t>(c);
    b.dx[c] = dist * nrm.x;
    b.dy[c] = dist * nrm.y;
    b.dz[c] = dist * nrm.z;
    b.d2[c] = b.dx[c] * b.dx[c] + b.dy[c] * b.dy[c] + b.dz[c] * b.dz[c];
    const int kind = static_cast<int>(c % 5);  // none, small, large, along the normal, tiny
    const Vec3 h{u(rng), u(rng), u(rng)};
    hist[c] = kind == 0 ? Vec3{} : kind == 1 ? h * 1e-9 : kind == 2 ? h * 1e-5 : kind == 3 ? nrm * 1e-7 : h * 1e-13;
  }
  // the scalar law, as pair_loop computes it
  std::vector<Vec3> F(n), Ti(n), Tj(n), X(n);
  int slipping = 0;
  for (std::size_t c = 0; c < n; ++c) {
    const std::size_t i = b.i[c], j = b.j[c];
    const double ri = p.radius[i], rj = p.radius[j];
    const double rsum = ri + rj, dist = std::sqrt(b.d2[c]), delta = rsum - dist, inv = 1.0 / dist;
    const Vec3 nrm{b.dx[c] * inv, b.dy[c] * inv, b.dz[c] * inv};
    const double li = ri - 0.5 * delta, lj = rj - 0.5 * delta;
    const Vec3 w_sum{li * p.wx[i] + lj * p.wx[j], li * p.wy[i] + lj * p.wy[j], li * p.wz[i] + lj * p.wz[j]};
    const Vec3 v_rel = Vec3{p.vx[i] - p.vx[j], p.vy[i] - p.vy[j], p.vz[i] - p.vz[j]} - cross(w_sum, nrm);
    const contact::ContactGeometry g{delta, nrm, v_rel, ri * rj / rsum,
                                     p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j])};
    X[c] = hist[c];
    F[c] = law.force(g, X[c], dt);
    const double kt = law.kt_per_root * std::sqrt(g.R_eff * delta);
    slipping += std::fabs(norm(X[c]) * kt - law.p.mu * std::fabs(dot(F[c], nrm))) < 1e-9 * norm(F[c]);
    const Vec3 nxF = cross(nrm, F[c]);
    Ti[c] = -li * nxF;
    Tj[c] = -lj * nxF;
  }
  EXPECT_GT(slipping, 10) << "some contacts must slip";
  EXPECT_LT(slipping, static_cast<int>(n) - 10) << "some contacts must stick";
  for (auto target : siloflow::sim::contact_kernel_targets()) {
    SCOPED_TRACE(siloflow::sim::contact_kernel_target_name(target));
    siloflow::sim::force_contact_kernel_target(target);
    ContactBatch run = b;
    siloflow::sim::hertz_mindlin_batch(law, p, hist.data(), run, dt, sizes);
    for (std::size_t c = 0; c < n; ++c) {
      const double got[12] = {run.fx[c],  run.fy[c],  run.fz[c],  run.tix[c], run.tiy[c], run.tiz[c],
                              run.tjx[c], run.tjy[c], run.tjz[c], run.xix[c], run.xiy[c], run.xiz[c]};
      const double want[12] = {F[c].x,  F[c].y,  F[c].z,  Ti[c].x, Ti[c].y, Ti[c].z,
                               Tj[c].x, Tj[c].y, Tj[c].z, X[c].x,  X[c].y,  X[c].z};
      for (int q = 0; q < 12; ++q)
        ASSERT_TRUE(same_bits(got[q], want[q]))
            << "contact " << c << " output " << q << ": " << got[q] << " against " << want[q];
    }
  }
}

TEST(ContactBatch, EachContactIsTheScalarLawBitForBitOnEveryInstructionSet) {
  expect_each_contact_is_the_scalar_law(false);
}
TEST(ContactBatch, EachContactOfEqualGrainsIsTheScalarLawBitForBitOnEveryInstructionSet) {
  expect_each_contact_is_the_scalar_law(true);
}

TEST(ContactBatch, GrainSizesAreUniformOnlyIfEveryRadiusAndMassIsTheSame) {
  Particles p;
  EXPECT_FALSE(siloflow::sim::GrainSizes::of(p).uniform);
  for (int g = 0; g < 5; ++g) p.add(g, {0, 0, 0}, {}, {}, 5e-4, 2500.0);
  const auto same = siloflow::sim::GrainSizes::of(p);
  EXPECT_TRUE(same.uniform);
  EXPECT_EQ(same.radius, 5e-4);
  EXPECT_EQ(same.mass, p.mass[0]);
  Particles other = p, heavier = p;
  other.radius[4] = std::nextafter(5e-4, 1.0);
  heavier.mass[2] *= 1.0 + 1e-15;
  EXPECT_FALSE(siloflow::sim::GrainSizes::of(other).uniform);
  EXPECT_FALSE(siloflow::sim::GrainSizes::of(heavier).uniform);
}

// Whole runs: a loose jittered stack collapsing on a floor (every contact begins,
// slides and ends; the list is rebuilt and the grains re-ordered), with the SIMD law
// on every instruction set against the scalar pair loop: every array bit for bit.
// Grains of one size take the kernels' uniform path (GrainSizes).
void expect_runs_bit_identical(int dim, int threads, bool monodisperse = false) {
  BestTargetAfter restore;
  const double d = 1e-3, r = 0.5 * d;
  SimSpec s;
  s.geometry.kind = GeometryKind::floor;
  s.geometry.dim = dim;
  s.particles.diameter = d;
  s.material.particle = {7.2e7, 0.2, 2500.0};
  s.material.wall = s.material.particle;
  s.run.threads = threads;
  s.run.sort_every = 2;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-0.1 * d, 0.1 * d);
  Particles p;
  std::int64_t id = 0;
  const int layers = dim == 3 ? 6 : 20, across = dim == 3 ? 8 : 30;
  for (int c = 0; c < layers; ++c)
    for (int a = 0; a < across; ++a)
      for (int e = 0; e < (dim == 3 ? across : 1); ++e)
        p.add(id++, {a * 1.05 * d + u(rng), dim == 3 ? e * 1.05 * d + u(rng) : 0.0, (layers - c) * 1.05 * d + u(rng)},
              {}, {}, monodisperse ? r : r * (1.0 + 0.5 * u(rng) / d), 2500.0);
  ASSERT_EQ(siloflow::sim::GrainSizes::of(p).uniform, monodisperse);
  SimSpec scalar = s;
  scalar.run.simd = false;
  siloflow::sim::validate(s);
  siloflow::sim::validate(scalar);
  const int steps = 6000;
  Simulation want(scalar, p);
  const Particles& a = want.particles();
  double largest_force = 0;  // over the run: the jittered stack flies apart, then falls and settles
  for (int k = 0; k < steps; ++k) {
    want.step();
    if (k % 100 == 0)
      for (std::size_t i = 0; i < a.size(); ++i) largest_force = std::max(largest_force, std::fabs(a.fz[i]));
  }
  ASSERT_GT(largest_force, 0.0) << "the grains must touch";
  ASSERT_GT(want.neighbor_list().builds(), 3) << "the stack must move enough to rebuild";
  for (auto target : siloflow::sim::contact_kernel_targets()) {
    SCOPED_TRACE(siloflow::sim::contact_kernel_target_name(target));
    siloflow::sim::force_contact_kernel_target(target);
    Simulation got(s, p);
    for (int k = 0; k < steps; ++k) got.step();
    const Particles& b = got.particles();
    ASSERT_EQ(b.id, a.id);
    const siloflow::sim::Array<double> Particles::*arrays[] = {
        &Particles::x,  &Particles::y,  &Particles::z,  &Particles::vx, &Particles::vy,
        &Particles::vz, &Particles::wx, &Particles::wy, &Particles::wz, &Particles::fx,
        &Particles::fy, &Particles::fz, &Particles::tx, &Particles::ty, &Particles::tz};
    for (auto m : arrays)
      for (std::size_t i = 0; i < a.size(); ++i)
        ASSERT_TRUE(same_bits((a.*m)[i], (b.*m)[i])) << "grain " << i << ": " << (a.*m)[i] << " against " << (b.*m)[i];
    const auto& la = want.neighbor_list();
    const auto& lb = got.neighbor_list();
    ASSERT_EQ(la.entries(), lb.entries());
    for (std::uint32_t k = 0; k < la.entries(); ++k) {
      ASSERT_TRUE(same_bits(la.history(k).x, lb.history(k).x)) << "history " << k;
      ASSERT_TRUE(same_bits(la.history(k).z, lb.history(k).z)) << "history " << k;
    }
  }
}

TEST(ContactBatch, A3DHeapRunsBitForBitAsWithTheScalarLoop) { expect_runs_bit_identical(3, 1); }
TEST(ContactBatch, A3DHeapOnTwoThreadsRunsBitForBitAsWithTheScalarLoop) { expect_runs_bit_identical(3, 2); }
TEST(ContactBatch, AQuasi2DHeapRunsBitForBitAsWithTheScalarLoop) { expect_runs_bit_identical(2, 1); }
TEST(ContactBatch, A3DHeapOfEqualGrainsRunsBitForBitAsWithTheScalarLoop) { expect_runs_bit_identical(3, 1, true); }
TEST(ContactBatch, A3DHeapOfEqualGrainsOnTwoThreadsRunsBitForBitAsWithTheScalarLoop) {
  expect_runs_bit_identical(3, 2, true);
}

}  // namespace
