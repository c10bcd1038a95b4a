#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "siloflow/sim/contact/damping.hpp"
#include "siloflow/sim/contact/hertz_mindlin.hpp"

using namespace siloflow::sim;

TEST(Damping, ElasticHasUnitRestitution) { EXPECT_NEAR(contact::hertz_restitution_of_c(0.0), 1.0, 1e-6); }

// HertzMindlin::force on its own, against the closed forms in its header.
namespace {

using contact::ContactGeometry;
using contact::HertzMindlin;

// Two 1 mm glass-like grains of the paper's material (Y* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu))).
HertzMindlin law(double eta_n = 0.0, double eta_t = 0.0, double mu = 0.5) {
  const double E = 7.2e10, nu = 0.2, G = 3.0e10;
  return HertzMindlin{{E / (2 * (1 - nu * nu)), G / (2 * (2 - nu)), eta_n, eta_t, mu}};
}
constexpr double kR = 0.25e-3;                                                               // R* of two 0.5 mm radii
const double kM = 0.5 * 2500.0 * (4.0 / 3.0) * std::numbers::pi * 0.5e-3 * 0.5e-3 * 0.5e-3;  // m* of two such grains

ContactGeometry at(double delta, Vec3 n, Vec3 v_rel = {}) { return {delta, n, v_rel, kR, kM}; }

double close_rel(double a, double b) { return std::fabs(a - b) / std::max(std::fabs(a), std::fabs(b)); }

}  // namespace

TEST(HertzMindlin, ElasticNormalForceIsHertzAndTheGradientOfItsEnergy) {
  const HertzMindlin hm = law();
  const Vec3 n{0, 0, 1};
  for (double delta : {1e-8, 1e-7, 1e-6}) {
    Vec3 xi{};
    const Vec3 F = hm.force(at(delta, n), xi, 1e-7);
    const double hertz = 4.0 / 3.0 * hm.p.Y_eff * std::sqrt(kR) * std::pow(delta, 1.5);
    EXPECT_LT(close_rel(F.z, hertz), 1e-12) << delta;
    EXPECT_EQ(F.x, 0.0);
    EXPECT_EQ(F.y, 0.0);
    // F_n = dU/d delta (central difference of the stored energy)
    const double h = 1e-4 * delta;
    const double dU = (hm.elastic_energy(delta + h, kR) - hm.elastic_energy(delta - h, kR)) / (2 * h);
    EXPECT_LT(close_rel(F.z, dU), 1e-6) << delta;
  }
  // delta^(3/2): doubling the overlap multiplies the force by 2^1.5
  Vec3 a{}, b{};
  EXPECT_LT(close_rel(hm.force(at(2e-7, n), b, 1e-7).z / hm.force(at(1e-7, n), a, 1e-7).z, std::pow(2.0, 1.5)), 1e-12);
}

TEST(HertzMindlin, NormalDampingOpposesTheApproachWithTheStatedCoefficient) {
  const double eta_n = 0.3;
  const HertzMindlin hm = law(eta_n);
  const double delta = 1e-7, v = 0.2;
  const Vec3 n{1, 0, 0};
  Vec3 xi{};
  const double elastic = 4.0 / 3.0 * hm.p.Y_eff * std::sqrt(kR * delta) * delta;
  const double gamma_n = eta_n * std::sqrt(2.0 * hm.p.Y_eff * std::sqrt(kR * delta) * kM);
  const Vec3 approaching = hm.force(at(delta, n, Vec3{-v, 0, 0}), xi, 1e-7);
  const Vec3 separating = hm.force(at(delta, n, Vec3{v, 0, 0}), xi, 1e-7);
  EXPECT_LT(close_rel(approaching.x, elastic + gamma_n * v), 1e-12);
  EXPECT_LT(close_rel(separating.x, elastic - gamma_n * v), 1e-12);
}

TEST(HertzMindlin, StickingContactIsATangentialSpringOnTheAccumulatedSlide) {
  const HertzMindlin hm = law(0.0, 0.0, 0.5);
  const double delta = 1e-6, dt = 1e-7, vt = 1e-3;
  const Vec3 n{0, 0, 1};
  Vec3 xi{};
  Vec3 F{};
  const int steps = 10;
  for (int s = 0; s < steps; ++s) F = hm.force(at(delta, n, Vec3{vt, 0, 0}), xi, dt);
  const double k_t = 8.0 * hm.p.G_eff * std::sqrt(kR * delta);
  EXPECT_LT(close_rel(xi.x, steps * vt * dt), 1e-12);
  EXPECT_LT(close_rel(F.x, -k_t * steps * vt * dt), 1e-12);
  const double F_n = 4.0 / 3.0 * hm.p.Y_eff * std::sqrt(kR * delta) * delta;
  ASSERT_LT(std::fabs(F.x), 0.5 * F_n) << "the test meant a sticking contact";
}

TEST(HertzMindlin, SlidingContactIsCappedAtCoulombAndItsHistoryWithIt) {
  const double mu = 0.5;
  const HertzMindlin hm = law(0.0, 0.2, mu);
  const double delta = 1e-7, dt = 1e-6;
  const Vec3 n{0, 0, 1};
  Vec3 xi{};
  Vec3 F{};
  for (int s = 0; s < 200; ++s) F = hm.force(at(delta, n, Vec3{0, 0.5, 0}), xi, dt);  // slides 0.1 mm
  const double F_n = 4.0 / 3.0 * hm.p.Y_eff * std::sqrt(kR * delta) * delta;
  const double k_t = 8.0 * hm.p.G_eff * std::sqrt(kR * delta);
  EXPECT_LT(close_rel(F.y, -mu * F_n), 1e-12) << "|F_t| = mu F_n, against the sliding";
  EXPECT_LT(close_rel(F.z, F_n), 1e-12);
  EXPECT_LT(close_rel(xi.y, mu * F_n / k_t), 1e-12) << "the history is the spring's stretch at the cap";
  EXPECT_EQ(xi.x, 0.0);
}

TEST(HertzMindlin, ForceOnTheOtherGrainIsEqualAndOpposite) {
  const HertzMindlin hm = law(0.4, 0.3, 0.5);
  const Vec3 n = Vec3{1, 2, 2} * (1.0 / 3.0);
  const Vec3 v{0.1, -0.3, 0.05};
  Vec3 xi_i{2e-9, -1e-9, 0};
  xi_i = xi_i - dot(xi_i, n) * n;  // in the tangent plane
  Vec3 xi_j = -xi_i;
  for (int s = 0; s < 5; ++s) {
    const Vec3 Fi = hm.force(at(2e-7, n, v), xi_i, 1e-7);
    const Vec3 Fj = hm.force(at(2e-7, -n, -v), xi_j, 1e-7);  // seen from j: normal and velocity flipped
    EXPECT_LT(norm(Fi + Fj), 1e-12 * norm(Fi)) << s;
    EXPECT_LT(norm(xi_i + xi_j), 1e-12 * norm(xi_i)) << s;
  }
}

TEST(HertzMindlin, HistoryTurnsWithTheContactKeepingItsLength) {
  const HertzMindlin hm = law(0.0, 0.0, 0.5);
  Vec3 xi{3e-9, 0, 0};  // tangent to n = z
  const double len = norm(xi);
  // the pair rolls: the normal turns by 0.3 rad about y; no sliding this step
  const double a = 0.3;
  const Vec3 n{std::sin(a), 0, std::cos(a)};
  hm.force(at(1e-6, n), xi, 1e-7);
  EXPECT_LT(std::fabs(dot(xi, n)), 1e-12 * len) << "history left the tangent plane";
  EXPECT_LT(close_rel(norm(xi), len), 1e-12);
  EXPECT_GT(xi.x, 0.0);
}
