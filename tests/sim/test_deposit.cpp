// The sequential deposition (deposit.hpp) against what such a packing must be:
//  - no grain overlaps another, the floor or a wall (by more than 1e-9 d);
//  - every grain rests stably on what was there before it: on the floor, or with gravity
//    balanced by non-negative normal forces from its supports (earlier grains and walls
//    within 1e-7 d): two of them in 2D, three in 3D (a frictionless rest);
//  - in 3D, away from the walls, the floor and the top, the packing fraction of
//    Visscher-Bolsterli packings, 0.582 (Visscher & Bolsterli 1972; Jullien & Meakin 1987
//    find 0.5819 for the same rule), within 0.56-0.60, and six contacts a grain (three
//    supports each: 2 x 3).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "siloflow/sim/deposit.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::deposit_silo;
using siloflow::sim::Particles;
using siloflow::sim::SimSpec;
using siloflow::sim::Vec3;

SimSpec silo(int dim, double H_d, long n, double poly) {
  SimSpec s;
  s.geometry.dim = dim;
  s.geometry.silo_radius_d = H_d;
  s.geometry.aperture_radius_d = 2.0;
  s.particles.count = n;
  s.particles.diameter = 1e-3;
  s.particles.polydispersity = poly;
  return s;
}

// Is +z (the support gravity needs) a non-negative combination of the normals? Tries every
// pair (least squares, within 1e-6) and, in 3D, every triple (Cramer's rule).
bool balanced(const std::vector<Vec3>& n, bool q2) {
  const double eps = -1e-9;
  for (const Vec3& a : n)
    if (a.z > 1.0 - 1e-9) return true;  // the floor alone
  for (std::size_t i = 0; i < n.size(); ++i)
    for (std::size_t j = i + 1; j < n.size(); ++j) {
      {  // a pair: +z in their plane (exactly so in 2D; in 3D at the bottom of the circle both touch)
        const double aa = dot(n[i], n[i]), ab = dot(n[i], n[j]), bb = dot(n[j], n[j]);
        const double det = aa * bb - ab * ab;
        if (std::fabs(det) > 1e-12) {
          const double zi = n[i].z, zj = n[j].z;
          const double li = (zi * bb - ab * zj) / det, lj = (aa * zj - ab * zi) / det;
          const Vec3 rest = Vec3{0, 0, 1} - n[i] * li - n[j] * lj;
          if (li >= eps && lj >= eps && norm(rest) < 1e-6) return true;
        }
      }
      if (q2) continue;
      for (std::size_t k = j + 1; k < n.size(); ++k) {
        const Vec3 &a = n[i], &b = n[j], &c = n[k];
        const double det = dot(a, cross(b, c));
        if (std::fabs(det) < 1e-12) continue;
        const Vec3 z{0, 0, 1};
        const double la = dot(z, cross(b, c)) / det, lb = dot(a, cross(z, c)) / det, lc = dot(a, cross(b, z)) / det;
        if (la >= eps && lb >= eps && lc >= eps) return true;
      }
    }
  return false;
}

struct Report {
  double worst_overlap = 0.0;  // [d]
  std::size_t unstable = 0;    // grains not at a stable rest
  std::size_t first_unstable = 0;
  double bulk_fraction = 0.0;  // 3D: packing fraction in the bulk
  double bulk_contacts = 0.0;  // grain-grain contacts per bulk grain
};

Report inspect(const SimSpec& s, const Particles& g) {
  const bool q2 = s.geometry.dim == 2;
  const double d = s.particles.diameter, H = s.silo_radius(), gap = 1e-7 * d;
  Report rep;
  double top = 0.0;
  for (double z : g.z) top = std::max(top, z);
  std::vector<int> contacts(g.size(), 0);
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Vec3 pi = g.position(i);
    const double ri = g.radius[i];
    std::vector<Vec3> normals;  // of the supports: earlier grains and walls
    if (pi.z - ri < gap) normals.push_back({0, 0, 1});
    rep.worst_overlap = std::max(rep.worst_overlap, (ri - pi.z) / d);
    const double out = q2 ? std::fabs(pi.x) + ri - H : std::hypot(pi.x, pi.y) + ri - H;
    rep.worst_overlap = std::max(rep.worst_overlap, out / d);
    if (out > -gap) {
      const double rho = q2 ? std::fabs(pi.x) : std::hypot(pi.x, pi.y);
      normals.push_back(q2 ? Vec3{-pi.x / rho, 0, 0} : Vec3{-pi.x / rho, -pi.y / rho, 0});
    }
    for (std::size_t j = 0; j < g.size(); ++j) {
      if (j == i) continue;
      const Vec3 dv = pi - g.position(j);
      if (std::fabs(dv.z) > 2 * d) continue;
      const double dist = norm(dv), need = ri + g.radius[j];
      if (dist - need > gap) continue;
      rep.worst_overlap = std::max(rep.worst_overlap, (need - dist) / d);
      ++contacts[i];
      if (j < i) normals.push_back(dv * (1.0 / dist));
    }
    if (!balanced(normals, q2)) {
      if (rep.unstable++ == 0) rep.first_unstable = i;
    }
  }
  if (!q2) {  // the bulk: 2 d from the wall, 3 d from the floor and 4 d from the top
    const double rb = H - 2 * d, z0 = 3 * d, z1 = top - 4 * d;
    double vol = 0.0;
    std::size_t in = 0, c = 0;
    for (std::size_t i = 0; i < g.size(); ++i)
      if (std::hypot(g.x[i], g.y[i]) < rb && g.z[i] > z0 && g.z[i] < z1) {
        vol += 4.0 / 3.0 * std::numbers::pi * std::pow(g.radius[i], 3);
        ++in;
        c += std::size_t(contacts[i]);
      }
    rep.bulk_fraction = vol / (std::numbers::pi * rb * rb * (z1 - z0));
    rep.bulk_contacts = in ? double(c) / in : 0.0;
  }
  return rep;
}

// Deposits s's grains (rng seeded with `seed`) into g and checks what every deposited
// packing must be: no overlap, every grain at rest.
Report deposited_at_rest(const SimSpec& s, std::uint64_t seed, Particles& g) {
  std::mt19937_64 rng(seed);
  g = deposit_silo(s, rng);
  const Report r = inspect(s, g);
  EXPECT_LT(r.worst_overlap, 1e-9);
  EXPECT_EQ(r.unstable, 0u) << "first: grain " << r.first_unstable << " at z = " << g.z[r.first_unstable];
  return r;
}

TEST(Deposit, ThreeDimensionalIsAStableVisscherBolsterliPacking) {
  const SimSpec s = silo(3, 8.0, 6000, 0.0);
  Particles g;
  const Report r = deposited_at_rest(s, 3, g);
  ASSERT_EQ(g.size(), 6000u);
  RecordProperty("bulk_fraction", std::to_string(r.bulk_fraction));
  std::printf("bulk: packing fraction %.4f, %.3f contacts per grain\n", r.bulk_fraction, r.bulk_contacts);
  EXPECT_GT(r.bulk_fraction, 0.56);
  EXPECT_LT(r.bulk_fraction, 0.60);
  EXPECT_GT(r.bulk_contacts, 5.7);
  EXPECT_LT(r.bulk_contacts, 6.3);
  for (std::size_t i = 0; i < g.size(); ++i) ASSERT_EQ(norm(g.velocity(i)), 0.0);
}

TEST(Deposit, TwoDimensionalPolydisperseRestsOnTwoSupports) {
  const SimSpec s = silo(2, 20.0, 1500, 0.2);
  Particles g;
  deposited_at_rest(s, 5, g);
  ASSERT_EQ(g.size(), 1500u);
  double rmin = 1, rmax = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    ASSERT_EQ(g.y[i], 0.0);
    rmin = std::min(rmin, g.radius[i]);
    rmax = std::max(rmax, g.radius[i]);
  }
  EXPECT_LT(rmin, 0.42e-3);  // diameters spread over d (1 +- 0.2)
  EXPECT_GT(rmax, 0.58e-3);
}

TEST(Deposit, PolydisperseThreeDimensionalIsStableToo) {
  const SimSpec s = silo(3, 5.0, 1500, 0.3);
  Particles g;
  deposited_at_rest(s, 9, g);
  ASSERT_EQ(g.size(), 1500u);
}

TEST(Deposit, RefusesANonSilo) {
  SimSpec s = silo(3, 5.0, 10, 0.0);
  s.geometry.kind = siloflow::sim::GeometryKind::floor;
  std::mt19937_64 rng(1);
  EXPECT_THROW(deposit_silo(s, rng), std::invalid_argument);
}

}  // namespace
