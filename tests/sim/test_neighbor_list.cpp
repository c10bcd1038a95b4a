// The Verlet neighbour list against a brute-force O(N^2) search, over many
// rebuilds of random polydisperse packings, and the carry-over of contact
// history across rebuilds (directly, and through a Simulation whose list is
// rebuilt every few steps in the middle of a sliding contact).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <ostream>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "siloflow/sim/contact/hertz_mindlin.hpp"
#include "siloflow/sim/contact/material.hpp"
#include "siloflow/sim/forces.hpp"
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

using Pair = std::pair<std::uint32_t, std::uint32_t>;

// Every pair i < j with |x_i - x_j| < r_i + r_j + skin, by brute force (the same
// comparison as the list's, so no pair sits on a rounding boundary).
std::vector<Pair> brute_force_pairs(const Particles& p, double skin) {
  std::vector<Pair> out;
  for (std::uint32_t i = 0; i < p.size(); ++i)
    for (std::uint32_t j = i + 1; j < p.size(); ++j) {
      const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j];
      const double cut = p.radius[i] + p.radius[j] + skin;
      if (dx * dx + dy * dy + dz * dz < cut * cut) out.emplace_back(i, j);
    }
  return out;
}

// The list's pairs, checking its layout on the way: one row per grain, partners
// above the owner, ascending, no duplicates.
std::vector<Pair> listed_pairs(const NeighborList& list, std::size_t n) {
  std::vector<Pair> out;
  EXPECT_EQ(list.owners(), n);
  for (std::uint32_t i = 0; i < list.owners(); ++i) {
    for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) {
      const std::uint32_t j = list.partner(k);
      EXPECT_GT(j, i) << "partner below its owner";
      EXPECT_LT(j, n) << "partner out of range";
      if (k > list.begin(i)) { EXPECT_LT(list.partner(k - 1), j) << "row " << i << " not ascending"; }
      out.emplace_back(i, j);
    }
  }
  EXPECT_EQ(out.size(), list.entries());
  return out;
}

std::string describe_difference(const std::vector<Pair>& listed, const std::vector<Pair>& brute) {
  std::vector<Pair> missing, extra;
  std::set_difference(brute.begin(), brute.end(), listed.begin(), listed.end(), std::back_inserter(missing));
  std::set_difference(listed.begin(), listed.end(), brute.begin(), brute.end(), std::back_inserter(extra));
  std::ostringstream s;
  s << listed.size() << " listed, " << brute.size() << " by brute force; " << missing.size() << " missing, "
    << extra.size() << " extra";
  if (!missing.empty()) s << "; first missing (" << missing[0].first << ", " << missing[0].second << ")";
  if (!extra.empty()) s << "; first extra (" << extra[0].first << ", " << extra[0].second << ")";
  return s.str();
}

struct PackingCase {
  const char* name;
  int n;
  int dim;                // 2: all centres in y = 0
  double box_d;           // side of the cube the centres are drawn in, in mean diameters
  double polydispersity;  // radii uniform in r (1 +- p)
  double skin_d;          // skin in mean diameters
  double step_d;          // largest random displacement per round, in mean diameters
};

// gtest prints the case by name (in test logs and ctest names)
void PrintTo(const PackingCase& c, std::ostream* os) { *os << c.name; }

class NeighborListVsBruteForce : public ::testing::TestWithParam<PackingCase> {};

TEST_P(NeighborListVsBruteForce, FindsExactlyTheBruteForcePairsAfterEveryRebuild) {
  const PackingCase& c = GetParam();
  const double d = 1e-3;
  std::mt19937_64 rng(42 + c.n);
  std::uniform_real_distribution<double> u01(0.0, 1.0), u(-1.0, 1.0);
  Particles p;
  const double L = c.box_d * d;
  for (int i = 0; i < c.n; ++i) {
    const Vec3 x{L * u01(rng), c.dim == 2 ? 0.0 : L * u01(rng), L * u01(rng)};
    p.add(i, x, {}, {}, 0.5 * d * (1.0 + c.polydispersity * u(rng)), 2500.0);
  }
  NeighborList list(c.skin_d * d), on3(c.skin_d * d);  // on3: its rows built on 3 threads
  EXPECT_TRUE(list.needs_rebuild(p)) << "a list never built must ask for a build";
  const int rounds = 30;
  for (int round = 0; round < rounds; ++round) {
    list.build(p);
    on3.build(p, {}, 3);
    EXPECT_FALSE(list.needs_rebuild(p)) << "round " << round << ": nothing moved since the build";
    const auto listed = listed_pairs(list, p.size());
    const auto brute = brute_force_pairs(p, c.skin_d * d);
    ASSERT_EQ(listed, brute) << c.name << ", round " << round << ": " << describe_difference(listed, brute);
    // the same list, entry for entry, its histories carried over alike (each entry's
    // history set to its pair before the next build)
    ASSERT_EQ(listed_pairs(on3, p.size()), listed) << c.name << ", round " << round << ", 3 threads";
    for (std::uint32_t k = 0; k < list.entries(); ++k) {
      ASSERT_EQ(on3.history(k).x, list.history(k).x) << "entry " << k;
      const Vec3 h{1.0 * listed[k].first, 1.0 * listed[k].second, 1.0 * round};
      list.history(k) = h;
      on3.history(k) = h;
    }
    // move every grain at random; now and then one jumps far away (the grid
    // must not grow with it) or two grains land on the same spot
    for (std::size_t i = 0; i < p.size(); ++i) {
      p.x[i] += c.step_d * d * u(rng);
      if (c.dim == 3) p.y[i] += c.step_d * d * u(rng);
      p.z[i] += c.step_d * d * u(rng);
    }
    if (p.size() > 2 && round % 5 == 1) p.x[round % p.size()] += 1e3;
    if (p.size() > 2 && round % 5 == 3) {
      p.x[1] = p.x[0];
      p.y[1] = p.y[0];
      p.z[1] = p.z[0];
    }
  }
  EXPECT_EQ(list.builds(), rounds);
}

INSTANTIATE_TEST_SUITE_P(RandomPackings, NeighborListVsBruteForce,
                         ::testing::Values(PackingCase{"dense_3d", 600, 3, 7.0, 0.3, 0.2, 0.3},
                                           PackingCase{"dilute_3d", 400, 3, 30.0, 0.45, 0.1, 2.0},
                                           PackingCase{"monodisperse_3d", 500, 3, 8.0, 0.0, 0.2, 0.1},
                                           PackingCase{"wide_skin_3d", 300, 3, 8.0, 0.2, 1.5, 0.5},
                                           PackingCase{"quasi2d", 500, 2, 25.0, 0.3, 0.2, 0.3},
                                           PackingCase{"one_grain", 1, 3, 1.0, 0.0, 0.2, 0.3},
                                           PackingCase{"two_grains", 2, 3, 1.0, 0.1, 0.2, 0.3}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(NeighborList, EmptyParticleSet) {
  NeighborList list(1e-4);
  Particles p;
  list.build(p);
  EXPECT_EQ(list.owners(), 0u);
  EXPECT_EQ(list.entries(), 0u);
}

TEST(NeighborList, NeedsRebuildOnlyAfterAMoveOfMoreThanHalfTheSkin) {
  const double skin = 2e-4;
  Particles p;
  p.add(0, {0, 0, 0}, {}, {}, 5e-4, 2500.0);
  p.add(1, {5e-3, 0, 0}, {}, {}, 5e-4, 2500.0);
  NeighborList list(skin);
  list.build(p);
  p.x[1] += 0.49 * skin;
  EXPECT_FALSE(list.needs_rebuild(p));
  p.x[1] += 0.02 * skin;
  EXPECT_TRUE(list.needs_rebuild(p));
}

// ---------------------------------------------------------------------------
// History across rebuilds.

TEST(NeighborListHistory, SurvivesRebuildsForKeptPairsAndIsDroppedForFreshGrains) {
  const double d = 1e-3, skin = 0.2 * d;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u01(0.0, 1.0), u(-1.0, 1.0);
  Particles p;
  for (int i = 0; i < 400; ++i)
    p.add(i, {7 * d * u01(rng), 7 * d * u01(rng), 7 * d * u01(rng)}, {}, {}, 0.5 * d * (1.0 + 0.3 * u(rng)), 2500.0);
  NeighborList list(skin);
  list.build(p);
  auto tag = [](std::uint32_t i, std::uint32_t j) { return Vec3{1.0 + i, 1e-3 * (1.0 + j), -1e-6 * (i + 7.0 * j)}; };

  for (int round = 0; round < 20; ++round) {
    // give every listed pair a history that names it
    std::map<Pair, Vec3> before;
    for (std::uint32_t i = 0; i < list.owners(); ++i)
      for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) {
        list.history(k) = tag(i, list.partner(k));
        before[{i, list.partner(k)}] = list.history(k);
      }
    for (std::size_t i = 0; i < p.size(); ++i) {
      p.x[i] += 0.2 * d * u(rng);
      p.y[i] += 0.2 * d * u(rng);
      p.z[i] += 0.2 * d * u(rng);
    }
    // every third round, a few grains are flagged as re-inserted
    std::vector<std::uint8_t> fresh;
    if (round % 3 == 2) {
      fresh.assign(p.size(), 0);
      for (std::size_t i = round; i < p.size(); i += 37) fresh[i] = 1;
    }
    list.build(p, fresh);
    int kept = 0, new_pairs = 0, dropped = 0;
    for (std::uint32_t i = 0; i < list.owners(); ++i)
      for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) {
        const std::uint32_t j = list.partner(k);
        const Vec3& xi = list.history(k);
        const auto it = before.find({i, j});
        const bool is_fresh = !fresh.empty() && (fresh[i] || fresh[j]);
        if (it == before.end() || is_fresh) {
          EXPECT_EQ(xi.x, 0.0) << "round " << round << ": pair (" << i << ", " << j << ") "
                               << (is_fresh ? "of a re-inserted grain" : "new") << " has a history";
          EXPECT_EQ(xi.y, 0.0);
          EXPECT_EQ(xi.z, 0.0);
          (is_fresh && it != before.end() ? dropped : new_pairs) += 1;
        } else {
          EXPECT_EQ(xi.x, it->second.x) << "round " << round << ": pair (" << i << ", " << j << ") lost its history";
          EXPECT_EQ(xi.y, it->second.y);
          EXPECT_EQ(xi.z, it->second.z);
          ++kept;
        }
      }
    EXPECT_GT(kept, 100) << "round " << round;
    EXPECT_GT(new_pairs, 0) << "round " << round << ": the moves made no new pair";
    if (round % 3 == 2) { EXPECT_GT(dropped, 0) << "round " << round << ": no kept pair of a re-inserted grain"; }
  }
}

// Through the engine: an oblique, sliding collision of two grains, once alone
// (the list is built once) and once with a third, distant grain so fast that the
// list is rebuilt every couple of steps during the contact. The third grain
// touches nothing, so the two runs must agree bit for bit, the history included.
TEST(NeighborListHistory, SlidingContactIsUnchangedByRebuildsDuringIt) {
  const double d = 1e-3, r = 0.5 * d, rho = 2500.0;
  SimSpec s;
  s.geometry.kind = GeometryKind::none;
  s.particles.diameter = d;
  s.material.particle = {7.2e7, 0.2, rho};
  s.material.restitution = 0.7;
  s.material.friction = 0.3;
  s.run.gravity = 0.0;
  s.run.threads = 1;
  const double v = 0.2;  // relative impact speed [m/s]
  const double m = rho * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double Y_eff = contact::mix(s.material.particle, s.material.particle, 1.0, 0.0).Y_eff;
  const double t_c = 2.868 * std::pow((0.25 * m * m) / (0.5 * r * Y_eff * Y_eff * v), 0.2);
  s.run.dt = t_c / 200.0;
  siloflow::sim::validate(s);
  const double skin = s.run.skin_d * d;

  const double th = 60.0 * std::numbers::pi / 180.0;
  // grain 0 comes in along +x (the line of centres) at 60 degrees from it, with
  // spin; grain 1 is at rest at the origin
  auto make = [&](bool with_runner) {
    Particles p;
    p.add(0, {-(d + 2.0 * v * s.run.dt), 0, 0}, {v * std::cos(th), 0, v * std::sin(th)}, {0, 50.0, 0}, r, rho);
    p.add(1, {0, 0, 0}, {}, {}, r, rho);
    if (with_runner) p.add(2, {0, 20 * d, 0}, {0.25 * skin / s.run.dt, 0, 0}, {}, r, rho);
    return p;
  };
  Simulation alone(s, make(false)), rebuilt(s, make(true));
  auto pair_history = [](const Simulation& sim) {
    const auto& list = sim.neighbor_list();
    for (std::uint32_t k = list.begin(0); k < list.end(0); ++k)
      if (list.partner(k) == 1) return list.history(k);
    ADD_FAILURE() << "pair (0, 1) is not in the list";
    return Vec3{};
  };

  int contact_steps = 0;
  std::int64_t builds_in_contact = 0;
  double max_history = 0.0;
  for (int step = 0; step < 600; ++step) {
    const std::int64_t b0 = rebuilt.neighbor_list().builds();
    alone.step();
    rebuilt.step();
    const auto& a = alone.particles();
    const auto& b = rebuilt.particles();
    const bool touching = norm(a.position(0) - a.position(1)) < 2.0 * r;
    if (touching) {
      ++contact_steps;
      builds_in_contact += rebuilt.neighbor_list().builds() - b0;
    }
    const Vec3 xa = pair_history(alone), xb = pair_history(rebuilt);
    max_history = std::max(max_history, norm(xa));
    ASSERT_EQ(xa.x, xb.x) << "step " << step << ": history differs after rebuilds";
    ASSERT_EQ(xa.y, xb.y) << "step " << step;
    ASSERT_EQ(xa.z, xb.z) << "step " << step;
    for (std::size_t i = 0; i < 2; ++i) {
      ASSERT_EQ(a.x[i], b.x[i]) << "step " << step << ", grain " << i;
      ASSERT_EQ(a.z[i], b.z[i]) << "step " << step << ", grain " << i;
      ASSERT_EQ(a.vx[i], b.vx[i]) << "step " << step << ", grain " << i;
      ASSERT_EQ(a.vz[i], b.vz[i]) << "step " << step << ", grain " << i;
      ASSERT_EQ(a.wy[i], b.wy[i]) << "step " << step << ", grain " << i;
    }
  }
  EXPECT_GT(contact_steps, 100) << "the contact must last and be resolved";
  EXPECT_GT(builds_in_contact, contact_steps / 4) << "the list was not rebuilt during the contact";
  EXPECT_GT(max_history, 0.0) << "the contact built no tangential history";
  EXPECT_EQ(alone.neighbor_list().builds(), 1) << "the two grains alone should need a single build";
  // it slid: the tangential velocity of grain 0 changed
  EXPECT_NE(alone.particles().vz[0], v * std::sin(th));
}

// A pair that stops touching loses its history at the next force pass, however the
// history got there: set through the list, carried by a rebuild, a re-order or a
// compaction, or read back from a checkpoint (the pass skips the histories of
// entries marked as holding none, so every path must mark them).
TEST(NeighborListHistory, IsClearedOnceThePairStopsTouchingWhateverPathItCameBy) {
  const double d = 1e-3, r = 0.5 * d, rho = 2500.0, skin = 0.2 * d;
  const contact::HertzMindlin law({5e7, 2e7, 0.1, 0.1, 0.5});
  const Vec3 tag{1e-6, -2e-6, 3e-6};
  // grains 0 and 2 overlap; 1 is far away (a compaction drops it)
  auto make = [&](double gap) {
    Particles p;
    p.add(0, {0, 0, 0}, {}, {}, r, rho);
    p.add(1, {50 * d, 0, 0}, {}, {}, r, rho);
    p.add(2, {d + gap, 0, 0}, {}, {}, r, rho);
    return p;
  };
  auto history_of_pair = [](const NeighborList& list) {
    for (std::uint32_t i = 0; i < list.owners(); ++i)
      for (std::uint32_t k = list.begin(i); k < list.end(i); ++k) return list.history(k);
    ADD_FAILURE() << "the pair is not listed";
    return Vec3{};
  };
  auto forces = [&](Particles& p, NeighborList& list) {
    siloflow::sim::ForceBuffers buffers;
    for (auto* f : {&p.fx, &p.fy, &p.fz, &p.tx, &p.ty, &p.tz}) std::fill(f->begin(), f->end(), 0.0);
    siloflow::sim::add_pair_forces(law, p, list, 1e-7, buffers, 1, [](std::size_t, std::size_t) {});
  };
  for (const std::string path : {"set", "rebuild", "permute", "compact", "restore"}) {
    SCOPED_TRACE(path);
    Particles p = make(-1e-3 * d);  // touching
    NeighborList list(skin);
    list.build(p);
    ASSERT_EQ(list.entries(), 1u);
    list.history(list.begin(0)) = tag;
    if (path == "rebuild") {
      list.build(p);
    } else if (path == "permute") {
      list.permute({2, 0, 1});  // 0 -> 2, 1 -> 0, 2 -> 1: the pair (1, 2), seen from its other grain
      Particles q;
      q.add(1, {50 * d, 0, 0}, {}, {}, r, rho);
      q.add(0, {0, 0, 0}, {}, {}, r, rho);
      q.add(2, {d - 1e-3 * d, 0, 0}, {}, {}, r, rho);
      p = q;
    } else if (path == "compact") {
      list.compact({1, 0, 1});
      Particles q;
      q.add(0, {0, 0, 0}, {}, {}, r, rho);
      q.add(2, {d - 1e-3 * d, 0, 0}, {}, {}, r, rho);
      p = q;
    } else if (path == "restore") {
      NeighborList::State st = list.state();
      list.release(list.begin(0));  // cleared and marked as holding none
      list.restore(st);             // the checkpoint's history must be marked again
    }
    ASSERT_EQ(std::fabs(history_of_pair(std::as_const(list)).x), tag.x) << "the history was not carried";
    // apart by a tenth of the skin: still listed, no longer touching
    const std::size_t last = p.size() - 1;
    p.x[last] = d + 0.1 * skin;
    forces(p, list);
    const Vec3 after = history_of_pair(std::as_const(list));
    EXPECT_EQ(after.x, 0.0);
    EXPECT_EQ(after.y, 0.0);
    EXPECT_EQ(after.z, 0.0);
    EXPECT_EQ(p.fx[0], 0.0) << "apart grains feel no force";
  }
}

}  // namespace
