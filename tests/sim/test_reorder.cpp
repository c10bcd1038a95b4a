// Re-ordering the grains along a Morton curve (morton.hpp) is for speed only: it
// must keep neighbours near in the arrays, carry every pair and its tangential
// history (negated where a pair's grains swap order), and leave the physics as it
// was. Checked on a shuffled lattice, on a random packing with made-up histories,
// and on a sliding contact whose grains swap places in the arrays during it: bit
// for bit the trajectory of the run that never re-orders.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <numeric>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "siloflow/sim/contact/material.hpp"
#include "siloflow/sim/morton.hpp"
#include "siloflow/sim/neighbor_list.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::GeometryKind;
using siloflow::sim::NeighborList;
using siloflow::sim::Particles;
using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;
using siloflow::sim::Vec3;
namespace contact = siloflow::sim::contact;

TEST(Reorder, MortonOrderIsAPermutationThatKeepsNeighboursNearInTheArrays) {
  // a 20 x 20 x 20 cubic lattice of spacing d, stored in random order
  const double d = 1e-3;
  const int L = 20;
  std::vector<Vec3> sites;
  for (int a = 0; a < L; ++a)
    for (int b = 0; b < L; ++b)
      for (int c = 0; c < L; ++c) sites.push_back({a * d, b * d, c * d});
  std::mt19937_64 rng(3);
  std::shuffle(sites.begin(), sites.end(), rng);
  Particles p;
  for (std::size_t i = 0; i < sites.size(); ++i) p.add(static_cast<std::int64_t>(i), sites[i], {}, {}, 0.5 * d, 2500);
  auto mean_index_gap = [&](const Particles& q) {  // over the lattice's nearest-neighbour pairs
    NeighborList list(0.05 * d);
    list.build(q);
    double sum = 0;
    for (std::uint32_t i = 0; i < list.owners(); ++i)
      for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) sum += list.partner(k) - i;
    EXPECT_EQ(list.entries(), 3u * L * L * (L - 1)) << "every nearest-neighbour bond listed once";
    return sum / static_cast<double>(list.entries());
  };
  const double shuffled = mean_index_gap(p);

  const auto order = siloflow::sim::morton_order(p, d, 3);
  std::vector<std::uint32_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (std::uint32_t k = 0; k < sorted.size(); ++k) ASSERT_EQ(sorted[k], k) << "not a permutation";
  const auto inv = siloflow::sim::inverse_permutation(order);
  for (std::uint32_t k = 0; k < order.size(); ++k) ASSERT_EQ(inv[order[k]], k);

  Particles q = p;
  q.permute(order);
  for (std::size_t k = 0; k < q.size(); ++k) {
    ASSERT_EQ(q.id[k], p.id[order[k]]);
    ASSERT_EQ(q.z[k], p.z[order[k]]);
  }
  const double morton = mean_index_gap(q);
  // shuffled: about N / 3 = 2,700; along a Z curve a bond spans a few hundred places
  // at most (the 8^3 blocks' faces), most far fewer
  EXPECT_GT(shuffled, 2000.0);
  EXPECT_LT(morton, shuffled / 10.0) << "shuffled " << shuffled << ", Morton " << morton;
}

TEST(Reorder, PermutedListHoldsTheSamePairsAndHistoriesUnderTheNewIndices) {
  // a random loose packing; every listed pair gets a made-up history, then the grains
  // are re-ordered: pairs by id must be the same, each stored under its lower new index,
  // rows ascending, and a pair's history seen from its lower-index grain
  const double d = 1e-3;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 8 * d);
  Particles p;
  for (int i = 0; i < 400; ++i) p.add(i, {u(rng), u(rng), u(rng)}, {}, {}, 0.5 * d, 2500);
  NeighborList list(0.2 * d);
  list.build(p);
  std::map<std::pair<std::int64_t, std::int64_t>, Vec3> before;  // (id a, id b), a < b: history of a vs b
  std::normal_distribution<double> n01;
  for (std::uint32_t i = 0; i < list.owners(); ++i)
    for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) {
      const Vec3 xi{n01(rng), n01(rng), n01(rng)};
      list.history(k) = xi;
      const std::int64_t a = p.id[i], b = p.id[list.partner(k)];
      before[{std::min(a, b), std::max(a, b)}] = a < b ? xi : -xi;
    }
  ASSERT_GT(before.size(), 500u);

  const auto order = siloflow::sim::morton_order(p, d, 3);
  const auto new_of_old = siloflow::sim::inverse_permutation(order);
  Particles q = p;
  q.permute(order);
  list.permute(new_of_old);
  std::size_t seen = 0, swapped = 0;
  for (std::uint32_t i = 0; i < list.owners(); ++i)
    for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) {
      const std::uint32_t j = list.partner(k);
      ASSERT_GT(j, i) << "a pair stored under its higher index";
      if (k > list.begin(i)) { ASSERT_LT(list.partner(k - 1), j) << "row " << i << " not ascending"; }
      const std::int64_t a = q.id[i], b = q.id[j];
      const auto it = before.find({std::min(a, b), std::max(a, b)});
      ASSERT_NE(it, before.end()) << "pair (" << a << ", " << b << ") was not listed before";
      const Vec3 want = a < b ? it->second : -it->second;
      ASSERT_EQ(list.history(k).x, want.x);
      ASSERT_EQ(list.history(k).y, want.y);
      ASSERT_EQ(list.history(k).z, want.z);
      swapped += a > b;
      ++seen;
    }
  EXPECT_EQ(seen, before.size());
  EXPECT_GT(swapped, seen / 10) << "the test must swap many pairs";
  // the build positions moved with their grains: nothing moved, so no rebuild is due
  EXPECT_FALSE(list.needs_rebuild(q));
}

// Two grains slide over each other while a third, far away, runs fast enough to force
// a list build every few steps; with run.sort_every = 1 every build re-orders, and the
// two grains swap places in the arrays during the contact. One pair and no walls: the
// run must be bit for bit the one that never re-orders.
TEST(Reorder, ASlidingContactIsUnchangedWhenItsGrainsSwapPlacesDuringIt) {
  const double d = 1e-3, r = 0.5 * d, rho = 2500.0;
  SimSpec s;
  s.geometry.kind = GeometryKind::none;
  s.particles.diameter = d;
  s.material.particle = {7.2e7, 0.2, rho};
  s.material.restitution = 0.7;
  s.material.friction = 0.3;
  s.run.gravity = 0.0;
  s.run.threads = 1;
  const double v = 0.2;
  const double m = rho * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double Y_eff = contact::mix(s.material.particle, s.material.particle, 1.0, 0.0).Y_eff;
  const double t_c = 2.868 * std::pow((0.25 * m * m) / (0.5 * r * Y_eff * Y_eff * v), 0.2);
  s.run.dt = t_c / 200.0;
  const double skin = s.run.skin_d * d;
  // Grain 1 at rest; grain 0 to its lower right (line of centres 30 degrees below the
  // horizontal), coming in at 60 degrees to that line, spinning. The runner (grain 2)
  // sets the cells' corner and moves down and along -x, so the cell boundaries sweep
  // past the pair in x and z: grain 0's key is now the larger, now the smaller, and the
  // two swap places in the arrays back and forth during the contact.
  const double ph = 30.0 * std::numbers::pi / 180.0, th = 60.0 * std::numbers::pi / 180.0;
  const Vec3 c1{0.0, 0.0, -0.2 * d};
  const Vec3 line{std::cos(ph), 0.0, -std::sin(ph)};  // from grain 1 to grain 0
  const Vec3 tangent{std::sin(ph), 0.0, std::cos(ph)};
  const Vec3 v0 = v * (-std::cos(th) * line + std::sin(th) * tangent);
  Particles p;
  p.add(0, c1 + (d + 2.0 * v * s.run.dt) * line, v0, {0, 50.0, 0}, r, rho);
  p.add(1, c1, {}, {}, r, rho);
  p.add(2, {-6 * d, -6 * d, -6 * d}, {-0.2 * skin / s.run.dt, 0, -0.15 * skin / s.run.dt}, {}, r, rho);

  SimSpec sorted = s;
  sorted.run.sort_every = 1;
  s.run.sort_every = 0;
  siloflow::sim::validate(s);
  siloflow::sim::validate(sorted);
  Simulation plain(s, p), resorted(sorted, p);
  auto index_of = [](const Particles& q, std::int64_t id) {
    return static_cast<std::size_t>(std::find(q.id.begin(), q.id.end(), id) - q.id.begin());
  };
  int order_changes = 0, contact_steps = 0;
  bool zero_first = true;
  for (int step = 0; step < 600; ++step) {
    plain.step();
    resorted.step();
    const auto& a = plain.particles();
    const auto& b = resorted.particles();
    ASSERT_EQ(a.id, siloflow::sim::Array<std::int64_t>({0, 1, 2})) << "sort_every = 0 keeps the order";
    const bool now_zero_first = index_of(b, 0) < index_of(b, 1);
    const bool touching = norm(a.position(0) - a.position(1)) < 2.0 * r;
    contact_steps += touching;
    if (now_zero_first != zero_first && touching) ++order_changes;
    zero_first = now_zero_first;
    for (std::int64_t id = 0; id < 3; ++id) {
      const std::size_t i = index_of(a, id), k = index_of(b, id);
      ASSERT_LT(k, 3u);
      ASSERT_EQ(a.x[i], b.x[k]) << "step " << step << ", grain " << id;
      ASSERT_EQ(a.z[i], b.z[k]) << "step " << step << ", grain " << id;
      ASSERT_EQ(a.vx[i], b.vx[k]) << "step " << step << ", grain " << id;
      ASSERT_EQ(a.vz[i], b.vz[k]) << "step " << step << ", grain " << id;
      ASSERT_EQ(a.wy[i], b.wy[k]) << "step " << step << ", grain " << id;
    }
  }
  EXPECT_GT(contact_steps, 100) << "the contact must last";
  EXPECT_GE(order_changes, 1) << "grains 0 and 1 must swap places in the arrays while touching";
  EXPECT_GT(resorted.neighbor_list().builds(), 50) << "the runner must force builds";
}

// Many grains: a 3D heap settling on a floor, re-ordered at every build against never.
// Forces are then summed in another order, so the runs part at the rounding level and
// granular chaos amplifies it; over a short run they must still agree far below a
// grain's size.
TEST(Reorder, AHeapSettlesTheSameWithAndWithoutReordering) {
  const double d = 1e-3, r = 0.5 * d;
  SimSpec s;
  s.geometry.kind = GeometryKind::floor;
  s.particles.diameter = d;
  s.material.particle = {7.2e7, 0.2, 2500.0};
  s.material.wall = s.material.particle;
  s.run.threads = 1;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.1 * d, 0.1 * d);
  Particles p;
  std::int64_t id = 0;
  for (int c = 0; c < 6; ++c)  // a loose 8 x 8 x 6 stack, jittered, stored top first
    for (int a = 0; a < 8; ++a)
      for (int b = 0; b < 8; ++b)
        p.add(id++, {a * 1.05 * d + u(rng), b * 1.05 * d + u(rng), (6 - c) * 1.05 * d + u(rng)}, {}, {}, r, 2500.0);
  SimSpec sorted = s;
  sorted.run.sort_every = 1;
  s.run.sort_every = 0;
  siloflow::sim::validate(s);
  siloflow::sim::validate(sorted);
  Simulation plain(s, p), resorted(sorted, p);
  for (int k = 0; k < 3000; ++k) {
    plain.step();
    resorted.step();
  }
  const auto& a = plain.particles();
  const auto& b = resorted.particles();
  std::vector<std::size_t> at(b.size());
  for (std::size_t k = 0; k < b.size(); ++k) at[b.id[k]] = k;
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, norm(a.position(i) - b.position(at[a.id[i]])));
  EXPECT_LT(worst, 1e-9 * d) << "largest difference of a grain's position";
  EXPECT_GT(resorted.neighbor_list().builds(), 3) << "the heap must move enough to rebuild";
  EXPECT_NE(b.id, a.id) << "the re-ordered run must have re-ordered";
}

}  // namespace
