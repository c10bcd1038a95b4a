// check_initial_state: a state given as a run's start is refused, naming the grain, when it
// cannot be this geometry's (outside the walls, out of the 2D plane, overlapping) and
// accepted when it is a plausible packing (soft overlaps, grains leaving below the plate).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "siloflow/sim/init_check.hpp"
#include "siloflow/sim/spec.hpp"

using namespace siloflow::sim;

namespace {

constexpr double d = 1e-3, r = 0.5e-3, rho = 2500;

SimSpec silo(int dim) {
  SimSpec s;
  s.geometry.dim = dim;
  s.geometry.silo_radius_d = 10;     // H = 10 mm
  s.geometry.aperture_radius_d = 3;  // R = 3 mm
  validate(s);
  return s;
}

std::string refusal(const SimSpec& s, const Particles& p, bool open = true) {
  try {
    check_initial_state(s, p, "io.init_file g.csv", open);
  } catch (const std::invalid_argument& e) { return e.what(); }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// a small square lattice of touching grains resting on the plate, in the plane y = 0
Particles lattice(double overlap = 0) {
  Particles p;
  std::int64_t id = 0;
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 4; ++k)
      p.add(id++, Vec3{(-2.5 + i) * (d - overlap * d), 0, r - overlap * d / 2 + k * (d - overlap * d)}, Vec3{}, Vec3{},
            r, rho);
  return p;
}

}  // namespace

TEST(InitCheck, APlausiblePackingPasses) {
  EXPECT_EQ(refusal(silo(2), lattice()), "");
  EXPECT_EQ(refusal(silo(2), lattice(0.01)), "") << "soft grains overlap by ~1 %";
  Particles p = lattice();
  p.add(100, Vec3{0.5e-3, 0, -2e-3}, Vec3{0, 0, -0.3}, Vec3{}, r, rho);  // falling through the aperture
  p.add(101, Vec3{6e-3, 0, -4e-3}, Vec3{0, 0, -0.5}, Vec3{}, r, rho);    // spread out below the plate
  EXPECT_EQ(refusal(silo(2), p), "");
  EXPECT_EQ(refusal(silo(3), lattice()), "");
}

TEST(InitCheck, NoGrainsIsRefused) {
  EXPECT_TRUE(contains(refusal(silo(3), Particles{}), "io.init_file g.csv: holds no grains"));
}

TEST(InitCheck, AGrainOutOfThe2DPlaneIsRefusedNamingIt) {
  Particles p = lattice();
  p.y[7] = 0.2e-3;
  const auto e = refusal(silo(2), p);
  EXPECT_TRUE(contains(e, "grain id 7 (row 8")) << e;
  EXPECT_TRUE(contains(e, "y = 0")) << e;
  EXPECT_EQ(refusal(silo(3), p), "") << "3D: any y";
}

TEST(InitCheck, AGrainBeyondAWallOrInThePlateIsRefused) {
  Particles p = lattice();
  p.add(50, Vec3{10.2e-3, 0, 5e-3}, Vec3{}, Vec3{}, r, rho);  // centre beyond the wall at x = 10 mm
  auto e = refusal(silo(2), p);
  EXPECT_TRUE(contains(e, "grain id 50")) << e;
  EXPECT_TRUE(contains(e, "side wall")) << e;
  EXPECT_TRUE(contains(e, "io.init_max_overlap")) << e;
  Particles q = lattice();
  q.add(51, Vec3{5e-3, 0, 0.1e-3}, Vec3{}, Vec3{}, r, rho);  // sunk into the plate beside the aperture
  e = refusal(silo(2), q);
  EXPECT_TRUE(contains(e, "grain id 51")) << e;
  EXPECT_TRUE(contains(e, "bottom")) << e;
  // in the aperture's plane: inside the plate when it is closed, free when open
  Particles a = lattice();
  a.add(52, Vec3{0, 0, 0}, Vec3{}, Vec3{}, r, rho);
  a.x[0] = a.x[1] = -8e-3;  // (out of its way)
  EXPECT_TRUE(contains(refusal(silo(2), a, false), "grain id 52"));
}

TEST(InitCheck, OverlappingGrainsAreRefusedNamingBoth) {
  Particles p = lattice();
  p.x[5] = p.x[1] + 0.8 * d;  // 20 % overlap with grain 1 (same column k = 1)
  p.z[5] = p.z[1];
  const auto e = refusal(silo(3), p);
  EXPECT_TRUE(contains(e, "grain id 1 ")) << e;
  EXPECT_TRUE(contains(e, "grain id 5 ")) << e;
  EXPECT_TRUE(contains(e, "overlap by 0.2 of the smaller diameter")) << e;
  SimSpec lax = silo(3);
  lax.io.init_max_overlap = 0.25;
  EXPECT_EQ(refusal(lax, p), "") << "the key allows more";
  // two grains at the same place (a file written twice over, say)
  Particles twice = lattice();
  twice.add(99, Vec3{twice.x[10], 0, twice.z[10]}, Vec3{}, Vec3{}, r, rho);
  EXPECT_TRUE(contains(refusal(silo(2), twice), "grain id 99"));
}

// Numbers no state can hold: a grain far above (z = 1e300 ran to completion), entirely
// beyond the side wall (it touches no wall, so the wall test passed it), or with a
// position or velocity that is not finite.
TEST(InitCheck, AGrainOutOfBoundsOrNotFiniteIsRefused) {
  auto with = [](const Vec3& x, const Vec3& v) {
    Particles p = lattice();
    p.add(200, x, v, Vec3{}, r, rho);
    return p;
  };
  const std::string high = refusal(silo(2), with(Vec3{0, 0, 1e300}, Vec3{}));
  EXPECT_TRUE(contains(high, "grain id 200") && contains(high, "its height must be within")) << high;
  const std::string out = refusal(silo(3), with(Vec3{0, 0.02, 5e-3}, Vec3{}));
  EXPECT_TRUE(contains(out, "outside the silo (its centre 0.02 m from the axis")) << out;
  const std::string nan = refusal(silo(2), with(Vec3{0, 0, 5e-3}, Vec3{0, 0, std::nan("")}));
  EXPECT_TRUE(contains(nan, "grain id 200") && contains(nan, "not a finite number")) << nan;
  EXPECT_EQ(refusal(silo(2), with(Vec3{0, 0, 50e-3}, Vec3{0, 0, -1})), "") << "high in the silo, falling: fine";
  // one that left a flowing silo, 5 d below the plate (LIGGGHTS's box): re-inserted, fine
  EXPECT_EQ(refusal(silo(2), with(Vec3{0, 0, -5e-3}, Vec3{0, 0, -1})), "");
  const std::string low = refusal(silo(2), with(Vec3{0, 0, -1e300}, Vec3{}));
  EXPECT_TRUE(contains(low, "grain id 200") && contains(low, "its height must be within")) << low;
}
