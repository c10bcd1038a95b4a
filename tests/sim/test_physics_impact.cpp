// Particle-impact benchmarks against closed forms (Chung & Ooi, "Benchmark tests
// for verifying discrete element modelling codes at particle impact level",
// Granular Matter 13:643, 2011), run through the whole engine: Simulation,
// neighbour list, walls, Hertz-Mindlin law, velocity-Verlet integrator.
//
//  1. Elastic normal impact (e = 1, mu = 0, no gravity), sphere-sphere and
//     sphere-floor: contact duration, largest overlap and largest force within
//     2% of Hertz theory.
//  2. Damped normal impact: measured restitution equals the configured e within
//     0.5% from 0.01 to 1 m/s ("restitution" damping); the "liggghts" damping
//     gives a speed-independent e too (equal to the configured one, see below).
//  3. Oblique impact on the floor at constant speed, incidence angle 1..80
//     degrees (Chung & Ooi's oblique tests; Thornton's normalised angles):
//     gross sliding at large angles matches the rigid-body impulse result,
//     sticking at small angles stays below the Coulomb bound, and the boundary
//     lies where theory puts it.
//
// The time step is always a fraction of the Hertz contact time of the impact.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "siloflow/sim/contact/damping.hpp"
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

// Material sets of Chung & Ooi (2011): spheres of radius 0.1 m.
struct Grain {
  const char* name;
  double E;    // Young's modulus [Pa]
  double nu;   // Poisson ratio [-]
  double rho;  // density [kg/m^3]
  double r;    // radius [m]
  contact::Material material() const { return {E, nu, rho}; }
  double mass() const { return rho * 4.0 / 3.0 * std::numbers::pi * r * r * r; }
};
constexpr Grain kGlass{"glass", 4.8e10, 0.20, 2800.0, 0.1};
constexpr Grain kAluminium{"aluminium", 7.0e10, 0.33, 2700.0, 0.1};
constexpr Grain kPaper{"paper_material", 7.2e10, 0.20, 2500.0, 0.1};  // the silo paper's E, nu, rho

enum class Target { sphere, wall };
const char* target_name(Target t) { return t == Target::sphere ? "sphere_sphere" : "sphere_wall"; }

// The wall: the grain's material, `stiffer` times stiffer (1e3: nearly rigid,
// Chung & Ooi's rigid plane).
contact::Material wall_of(const Grain& g, double stiffer = 1.0) { return {stiffer * g.E, g.nu, g.rho}; }

// Effective quantities of the contact: two identical spheres, or a sphere on a
// wall (the wall's E and nu enter Y*, G* through contact::mix).
struct Effective {
  double Y;  // Y* [Pa]
  double G;  // G* [Pa]
  double R;  // R* [m]
  double m;  // m* [kg]
};
Effective effective(const Grain& g, Target t, const contact::Material& wall) {
  if (t == Target::sphere) {
    const auto pm = contact::mix(g.material(), g.material(), 1.0, 0.0);
    return {pm.Y_eff, pm.G_eff, 0.5 * g.r, 0.5 * g.mass()};
  }
  const auto pm = contact::mix(g.material(), wall, 1.0, 0.0);
  return {pm.Y_eff, pm.G_eff, g.r, g.mass()};
}

// Hertz theory for an impact at normal speed v [m/s].
double hertz_contact_time(const Effective& c, double v) {
  return 2.868 * std::pow(c.m * c.m / (c.R * c.Y * c.Y * v), 0.2);
}
double hertz_max_overlap(const Effective& c, double v) {
  return std::pow(15.0 * c.m * v * v / (16.0 * c.Y * std::sqrt(c.R)), 0.4);
}
double hertz_max_force(const Effective& c, double v) {
  const double d = hertz_max_overlap(c, v);
  return 4.0 / 3.0 * c.Y * std::sqrt(c.R) * d * std::sqrt(d);
}

// A spec for one impact: no gravity, one thread, dt = t_c / steps_per_contact.
SimSpec impact_spec(const Grain& g, Target t, double e, double mu, double v_n, const char* damping,
                    double steps_per_contact, const contact::Material& wall) {
  SimSpec s;
  s.geometry.kind = t == Target::sphere ? GeometryKind::none : GeometryKind::floor;
  s.geometry.dim = 3;
  s.particles.count = t == Target::sphere ? 2 : 1;
  s.particles.diameter = 2.0 * g.r;
  s.particles.polydispersity = 0.0;
  s.material.particle = g.material();
  s.material.wall = wall;
  s.material.restitution = s.material.wall_restitution = e;
  s.material.friction = s.material.wall_friction = mu;
  s.material.damping = damping;
  s.run.gravity = 0.0;
  s.run.threads = 1;
  s.run.dt = hertz_contact_time(effective(g, t, wall), v_n) / steps_per_contact;
  siloflow::sim::validate(s);
  return s;
}

// The same impact at the time step production runs take when run.dt = 0: 20 % of the
// Rayleigh time (safe_time_step), far fewer steps per contact than t_c / 200.
SimSpec at_production_step(SimSpec s) {
  s.run.dt = siloflow::sim::safe_time_step(s);
  siloflow::sim::validate(s);
  return s;
}

// One impact, followed step by step. Sphere-sphere: two spheres approach along z
// with relative speed v (each at v/2); sphere-wall: one sphere falls on the
// floor z = 0 at v. `v_t` adds a tangential (x) velocity to the (first) sphere.
struct ImpactRecord {
  double t_contact = 0.0;               // contact duration, interpolated to overlap = 0 [s]
  double delta_max = 0.0;               // largest overlap [m]
  double F_max = 0.0;                   // largest |normal force| [N]
  Vec3 v_before, v_after;               // velocity of (the first) sphere relative to the partner [m/s]
  Vec3 w_after;                         // spin of the (first) sphere after the impact [rad/s]
  double J_n = 0.0;                     // normal impulse on the first sphere [N s] (sum of F_n dt)
  double J_t = 0.0;                     // tangential (x) impulse on the first sphere [N s]
  bool always_at_coulomb_limit = true;  // |F_t| = mu |F_n| at every step of the contact
  int contact_steps = 0;
  double dt = 0.0;
};

ImpactRecord run_impact(const SimSpec& spec, Target t, double v_n, double v_t, double mu) {
  const double r = 0.5 * spec.particles.diameter;
  const double rho = spec.material.particle.density;
  const double dt = spec.run.dt;
  const double gap = 5.0 * v_n * dt;  // contact begins after about five steps
  Particles p;
  if (t == Target::sphere) {
    p.add(0, {0, 0, r + 0.5 * gap}, {v_t, 0, -0.5 * v_n}, {}, r, rho);
    p.add(1, {0, 0, -r - 0.5 * gap}, {0, 0, 0.5 * v_n}, {}, r, rho);
  } else {
    p.add(0, {0, 0, r + gap}, {v_t, 0, -v_n}, {}, r, rho);
  }
  Simulation sim(spec, std::move(p));
  const auto& q = sim.particles();
  auto overlap = [&] { return t == Target::sphere ? 2.0 * r - (q.z[0] - q.z[1]) : r - q.z[0]; };
  auto rel_velocity = [&] { return t == Target::sphere ? q.velocity(0) - q.velocity(1) : q.velocity(0); };

  ImpactRecord rec;
  rec.dt = dt;
  rec.v_before = rel_velocity();
  double delta_prev = overlap();
  double t_start = -1.0;
  for (int step = 0; step < 100'000; ++step) {  // far beyond any contact
    sim.step();
    const double delta = overlap();
    if (delta > 0.0) {
      if (t_start < 0.0) t_start = sim.time() - dt * delta / (delta - delta_prev);
      ++rec.contact_steps;
      rec.delta_max = std::max(rec.delta_max, delta);
      const double F_n = q.fz[0];
      const double F_t = q.fx[0];
      rec.F_max = std::max(rec.F_max, std::fabs(F_n));
      rec.J_n += F_n * dt;
      rec.J_t += F_t * dt;
      if (std::fabs(F_t) < mu * std::fabs(F_n) * (1.0 - 1e-9)) rec.always_at_coulomb_limit = false;
    } else if (t_start >= 0.0) {
      // left contact during this step: interpolate the zero of the overlap
      const double t_end = sim.time() - dt * (-delta) / (delta_prev - delta);
      rec.t_contact = t_end - t_start;
      break;
    }
    delta_prev = delta;
  }
  rec.v_after = rel_velocity();
  rec.w_after = q.omega(0);
  return rec;
}

// ---------------------------------------------------------------------------
// 1. Elastic normal impact against Hertz theory (Chung & Ooi's sphere-sphere and
// sphere-plane elastic impacts; "rigid": a wall 1000 times stiffer).

struct ElasticCase {
  Grain grain;
  Target target;
  double v;             // normal impact speed [m/s]
  double wall_stiffer;  // wall E / grain E
};

void PrintTo(const ElasticCase& c, std::ostream* os) {
  *os << c.grain.name << " " << target_name(c.target) << ", v " << c.v << " m/s, wall E x " << c.wall_stiffer;
}

class ElasticNormalImpact : public ::testing::TestWithParam<ElasticCase> {};

TEST_P(ElasticNormalImpact, DurationOverlapAndForceMatchHertz) {
  const auto& c = GetParam();
  const contact::Material wall = wall_of(c.grain, c.wall_stiffer);
  const Effective eff = effective(c.grain, c.target, wall);
  const SimSpec spec = impact_spec(c.grain, c.target, 1.0, 0.0, c.v, "restitution", 200.0, wall);
  const ImpactRecord rec = run_impact(spec, c.target, c.v, 0.0, 0.0);

  const double t_c = hertz_contact_time(eff, c.v);
  const double delta_max = hertz_max_overlap(eff, c.v);
  const double F_max = hertz_max_force(eff, c.v);
  ASSERT_GT(rec.contact_steps, 100) << "the contact must be resolved (dt = t_c/200)";
  EXPECT_NEAR(rec.t_contact / t_c, 1.0, 0.02) << "contact duration " << rec.t_contact << " s vs Hertz " << t_c;
  EXPECT_NEAR(rec.delta_max / delta_max, 1.0, 0.02)
      << "largest overlap " << rec.delta_max << " m vs Hertz " << delta_max;
  EXPECT_NEAR(rec.F_max / F_max, 1.0, 0.02) << "largest force " << rec.F_max << " N vs Hertz " << F_max;
  // elastic: the normal speed is returned whole
  EXPECT_NEAR(-rec.v_after.z / rec.v_before.z, 1.0, 1e-3);
}

// At the production step (17 to 52 steps per contact at these speeds; measured
// 2026-12-20: duration, overlap and force within 0.25 % of Hertz, the rebound within 5e-4).
TEST_P(ElasticNormalImpact, AtTheProductionTimeStepToo) {
  const auto& c = GetParam();
  const contact::Material wall = wall_of(c.grain, c.wall_stiffer);
  const Effective eff = effective(c.grain, c.target, wall);
  const SimSpec spec = at_production_step(impact_spec(c.grain, c.target, 1.0, 0.0, c.v, "restitution", 200.0, wall));
  const ImpactRecord rec = run_impact(spec, c.target, c.v, 0.0, 0.0);
  const double t_c = hertz_contact_time(eff, c.v);
  ASSERT_GT(rec.contact_steps, 10) << "dt = " << spec.run.dt << " s against t_c = " << t_c << " s";
  EXPECT_NEAR(rec.t_contact / t_c, 1.0, 0.01) << "contact duration " << rec.t_contact << " s vs Hertz " << t_c;
  EXPECT_NEAR(rec.delta_max / hertz_max_overlap(eff, c.v), 1.0, 0.01);
  EXPECT_NEAR(rec.F_max / hertz_max_force(eff, c.v), 1.0, 0.01);
  EXPECT_NEAR(-rec.v_after.z / rec.v_before.z, 1.0, 1e-3);
}

INSTANTIATE_TEST_SUITE_P(
    ChungOoi, ElasticNormalImpact,
    ::testing::Values(ElasticCase{kGlass, Target::sphere, 0.1, 1.0}, ElasticCase{kGlass, Target::sphere, 1.0, 1.0},
                      ElasticCase{kGlass, Target::sphere, 10.0, 1.0}, ElasticCase{kGlass, Target::wall, 0.1, 1.0},
                      ElasticCase{kGlass, Target::wall, 1.0, 1.0}, ElasticCase{kGlass, Target::wall, 10.0, 1.0},
                      ElasticCase{kGlass, Target::wall, 1.0, 1e3}, ElasticCase{kAluminium, Target::sphere, 3.0, 1.0},
                      ElasticCase{kAluminium, Target::wall, 3.0, 1e3}),
    [](const auto& info) {
      std::ostringstream n;
      n << info.param.grain.name << "_" << target_name(info.param.target)
        << (info.param.wall_stiffer > 1.0 ? "_rigid" : "") << "_v" << std::lround(info.param.v * 100) << "cm_s";
      return n.str();
    });

// ---------------------------------------------------------------------------
// 2. Restitution (Chung & Ooi's normal impacts with damping).

struct RestitutionCase {
  Target target;
  double e;
};

void PrintTo(const RestitutionCase& c, std::ostream* os) { *os << target_name(c.target) << ", e " << c.e; }

class CalibratedRestitution : public ::testing::TestWithParam<RestitutionCase> {};

TEST_P(CalibratedRestitution, MeasuredEqualsConfiguredAtEverySpeed) {
  const auto& c = GetParam();
  for (const double v : {0.01, 0.03, 0.1, 0.3, 1.0}) {
    const SimSpec spec = impact_spec(kPaper, c.target, c.e, 0.0, v, "restitution", 200.0, wall_of(kPaper));
    const ImpactRecord rec = run_impact(spec, c.target, v, 0.0, 0.0);
    ASSERT_GT(rec.t_contact, 0.0) << "no complete impact at v = " << v;
    const double e_measured = -rec.v_after.z / rec.v_before.z;
    EXPECT_NEAR(e_measured / c.e, 1.0, 0.005)
        << "v = " << v << " m/s: measured restitution " << e_measured << ", configured " << c.e;
    // no tangential motion without tangential velocity
    EXPECT_EQ(rec.v_after.x, 0.0);
    EXPECT_EQ(rec.v_after.y, 0.0);
  }
}

// At the production step (31 to 95 steps per contact; measured 2026-12-20: e within 0.23 %).
TEST_P(CalibratedRestitution, AtTheProductionTimeStepToo) {
  const auto& c = GetParam();
  for (const double v : {0.01, 0.1, 1.0}) {
    const SimSpec spec =
        at_production_step(impact_spec(kPaper, c.target, c.e, 0.0, v, "restitution", 200.0, wall_of(kPaper)));
    const ImpactRecord rec = run_impact(spec, c.target, v, 0.0, 0.0);
    ASSERT_GT(rec.t_contact, 0.0) << "no complete impact at v = " << v;
    const double e_measured = -rec.v_after.z / rec.v_before.z;
    EXPECT_NEAR(e_measured / c.e, 1.0, 0.005) << "v = " << v << " m/s, dt = " << spec.run.dt
                                              << " s: measured restitution " << e_measured << ", configured " << c.e;
  }
}

INSTANTIATE_TEST_SUITE_P(ChungOoi, CalibratedRestitution,
                         ::testing::Values(RestitutionCase{Target::sphere, 0.5}, RestitutionCase{Target::sphere, 0.8},
                                           RestitutionCase{Target::sphere, 0.95}, RestitutionCase{Target::wall, 0.5},
                                           RestitutionCase{Target::wall, 0.8}, RestitutionCase{Target::wall, 0.95}),
                         [](const auto& info) {
                           std::ostringstream n;
                           n << target_name(info.param.target) << "_e" << std::lround(info.param.e * 100);
                           return n.str();
                         });

// The LIGGGHTS/EDEM damping formula, eta = -2 sqrt(5/6) ln e / sqrt(ln^2 e + pi^2).
// Its restitution is independent of the speed, as for any damping
// gamma_n = eta sqrt(S_n m*). damping.hpp says its measured e differs from the
// configured one (e.g. 0.83 for e = 0.8); but integrating the scaled damped Hertz
// oscillator u'' = -u^(3/2) - sqrt(3/2) eta u^(1/4) u' independently of this code
// (RK4, steps 1e-3 .. 1e-4, converging) gives e(eta_liggghts(e)) = e to better
// than 1e-6 for e = 0.05 .. 0.9: for this law the formula is the calibrated one.
// The test states the physics: speed-independent, and equal to the configured e.
class LiggghtsRestitution : public ::testing::TestWithParam<RestitutionCase> {};

TEST_P(LiggghtsRestitution, SpeedIndependentAndEqualToTheConfiguredValue) {
  const auto& c = GetParam();
  std::vector<double> e_measured;
  const std::vector<double> speeds{0.01, 0.1, 1.0};
  for (const double v : speeds) {
    const SimSpec spec = impact_spec(kPaper, c.target, c.e, 0.0, v, "liggghts", 200.0, wall_of(kPaper));
    const ImpactRecord rec = run_impact(spec, c.target, v, 0.0, 0.0);
    ASSERT_GT(rec.t_contact, 0.0) << "no complete impact at v = " << v;
    e_measured.push_back(-rec.v_after.z / rec.v_before.z);
  }
  const auto [lo, hi] = std::minmax_element(e_measured.begin(), e_measured.end());
  EXPECT_LT(*hi / *lo - 1.0, 0.001) << "liggghts damping: restitution varies with the speed: " << *lo << " .. " << *hi;
  for (std::size_t k = 0; k < speeds.size(); ++k)
    EXPECT_NEAR(e_measured[k] / c.e, 1.0, 0.005)
        << "v = " << speeds[k] << " m/s: liggghts damping gave e = " << e_measured[k] << ", configured " << c.e;
  // the two sub-models give the same eta (the calibrated one to its bisection accuracy)
  const double eta_l = contact::find_damping_model("liggghts").eta_from_restitution(c.e);
  const double eta_r = contact::find_damping_model("restitution").eta_from_restitution(c.e);
  EXPECT_NEAR(eta_l / eta_r, 1.0, 1e-4) << "eta: liggghts " << eta_l << ", restitution (calibrated) " << eta_r;
}

INSTANTIATE_TEST_SUITE_P(Documented, LiggghtsRestitution,
                         ::testing::Values(RestitutionCase{Target::sphere, 0.5}, RestitutionCase{Target::wall, 0.8},
                                           RestitutionCase{Target::wall, 0.95}),
                         [](const auto& info) {
                           std::ostringstream n;
                           n << target_name(info.param.target) << "_e" << std::lround(info.param.e * 100);
                           return n.str();
                         });

// ---------------------------------------------------------------------------
// 3. Oblique impact of a sphere on the floor at constant resultant speed and
// varying angle (Chung & Ooi's oblique sphere-plane test after Thornton; Thornton's
// normalised angles), glass, e = 1, mu = 0.3, 1 m/s.
//
// Rigid-body impulse theory, with K = I/(m r^2) = 2/5 and theta the incidence
// angle from the normal (tan theta = v_t/v_n):
//   gross sliding (J_t = mu J_n):  v_t' = v_t - mu (1+e) v_n,  w' = 5 mu (1+e) v_n / (2 r),
//   which holds while the contact point still slides at the end:
//   tan theta >= (1 + 1/K) mu (1+e) = (7/2) mu (1+e).
// Normalised angles psi1 = tan theta / (mu (1+e)) and psi2 = v_ct' / (mu (1+e) v_n)
// with v_ct' the contact-point tangential velocity after the impact: the sliding
// line is psi2 = psi1 - 7/2.
//
// Elastic shift of the boundary, for this law (F_t = k_t(delta) xi, k_t = kappa S_n,
// kappa = S_t/S_n = 4 G*/Y*, and F_n/k_t = 2 delta/(3 kappa)): at the Coulomb limit,
// slip goes on while v_ct > (2 mu/(3 kappa)) d(delta)/dt; with v_ct falling by
// (7/2) mu times the normal impulse per mass, the last moment to check is the end of
// the contact (d(delta)/dt = -v_n for e = 1), so gross sliding throughout holds for
//   tan theta >= mu (1+e) (7/2 - 1/(3 kappa))   (e = 1),
// a little below the rigid limit.

constexpr double kObliqueSpeed = 1.0;  // [m/s]
constexpr double kObliqueMu = 0.3;
constexpr double kObliqueE = 1.0;

struct ObliqueResult {
  double theta_deg;
  double psi1, psi2;
  double J_ratio;  // |J_t| / (mu J_n)
  bool gross_sliding;
  ImpactRecord rec;
};

ObliqueResult oblique_impact(double theta_deg) {
  const double th = theta_deg * std::numbers::pi / 180.0;
  const double v_n = kObliqueSpeed * std::cos(th), v_t = kObliqueSpeed * std::sin(th);
  const SimSpec spec =
      impact_spec(kGlass, Target::wall, kObliqueE, kObliqueMu, v_n, "restitution", 400.0, wall_of(kGlass));
  ObliqueResult o;
  o.theta_deg = theta_deg;
  o.rec = run_impact(spec, Target::wall, v_n, v_t, kObliqueMu);
  const double r = kGlass.r;
  // contact point at -r e_z: its x velocity is v_x + (w x (-r e_z))_x = v_x - r w_y
  const double v_ct = o.rec.v_after.x - r * o.rec.w_after.y;
  o.psi1 = std::tan(th) / (kObliqueMu * (1.0 + kObliqueE));
  o.psi2 = v_ct / (kObliqueMu * (1.0 + kObliqueE) * v_n);
  o.J_ratio = std::fabs(o.rec.J_t) / (kObliqueMu * o.rec.J_n);
  o.gross_sliding = o.rec.always_at_coulomb_limit;
  return o;
}

double kappa_glass_on_glass() {
  const Effective eff = effective(kGlass, Target::wall, wall_of(kGlass));
  return 4.0 * eff.G / eff.Y;
}

class ObliqueGrossSliding : public ::testing::TestWithParam<double> {};

TEST_P(ObliqueGrossSliding, ReboundAndSpinMatchRigidImpulseTheory) {
  const ObliqueResult o = oblique_impact(GetParam());
  const double th = o.theta_deg * std::numbers::pi / 180.0;
  const double v_n = kObliqueSpeed * std::cos(th), v_t = kObliqueSpeed * std::sin(th);
  const double v_t_after = v_t - kObliqueMu * (1.0 + kObliqueE) * v_n;
  const double w_after = 5.0 * kObliqueMu * (1.0 + kObliqueE) * v_n / (2.0 * kGlass.r);
  ASSERT_TRUE(o.gross_sliding) << "theta = " << o.theta_deg << " deg should slide throughout (psi1 = " << o.psi1 << ")";
  EXPECT_NEAR(o.rec.v_after.x / v_t_after, 1.0, 0.01)
      << "rebound tangential velocity " << o.rec.v_after.x << " vs rigid-body " << v_t_after;
  EXPECT_NEAR(o.rec.w_after.y / w_after, 1.0, 0.01)
      << "rebound spin " << o.rec.w_after.y << " vs rigid-body " << w_after;
  EXPECT_NEAR(o.rec.v_after.z / v_n, 1.0, 1e-3) << "normal rebound of an elastic impact";
  EXPECT_NEAR(o.J_ratio, 1.0, 1e-3) << "|J_t| / (mu J_n)";
  EXPECT_NEAR(o.psi2, o.psi1 - 3.5, 0.01 * o.psi1) << "on the sliding line psi2 = psi1 - 7/2";
}

// At the production step (39 to 46 steps per contact; measured 2026-12-20: rebound and
// spin within 0.05 % of the rigid-body values).
TEST_P(ObliqueGrossSliding, AtTheProductionTimeStepToo) {
  const double th = GetParam() * std::numbers::pi / 180.0;
  const double v_n = kObliqueSpeed * std::cos(th), v_t = kObliqueSpeed * std::sin(th);
  const SimSpec spec = at_production_step(
      impact_spec(kGlass, Target::wall, kObliqueE, kObliqueMu, v_n, "restitution", 400.0, wall_of(kGlass)));
  const ImpactRecord rec = run_impact(spec, Target::wall, v_n, v_t, kObliqueMu);
  const double v_t_after = v_t - kObliqueMu * (1.0 + kObliqueE) * v_n;
  const double w_after = 5.0 * kObliqueMu * (1.0 + kObliqueE) * v_n / (2.0 * kGlass.r);
  EXPECT_NEAR(rec.v_after.x / v_t_after, 1.0, 0.005) << "rebound tangential velocity, dt = " << spec.run.dt;
  EXPECT_NEAR(rec.w_after.y / w_after, 1.0, 0.005) << "rebound spin, dt = " << spec.run.dt;
  EXPECT_NEAR(rec.v_after.z / v_n, 1.0, 1e-3) << "normal rebound of an elastic impact";
}

INSTANTIATE_TEST_SUITE_P(LargeAngles, ObliqueGrossSliding, ::testing::Values(68.0, 72.0, 76.0, 80.0),
                         [](const auto& info) { return "theta" + std::to_string(std::lround(info.param)) + "deg"; });

class ObliqueSticking : public ::testing::TestWithParam<double> {};

TEST_P(ObliqueSticking, BelowCoulombBoundAndOffTheSlidingLine) {
  const ObliqueResult o = oblique_impact(GetParam());
  EXPECT_FALSE(o.gross_sliding) << "theta = " << o.theta_deg << " deg should stick for part of the contact";
  EXPECT_LT(o.J_ratio, 0.99) << "|J_t| / (mu J_n) = " << o.J_ratio << " at theta = " << o.theta_deg << " deg";
  // off the sliding line, by much more than the 1% band used above
  EXPECT_GT(o.psi2 - (o.psi1 - 3.5), 0.2) << "theta = " << o.theta_deg << " deg: psi1 = " << o.psi1
                                          << ", psi2 = " << o.psi2 << " (sliding line " << o.psi1 - 3.5 << ")";
  EXPECT_NEAR(o.rec.v_after.z / (kObliqueSpeed * std::cos(o.theta_deg * std::numbers::pi / 180.0)), 1.0, 1e-3);
}

INSTANTIATE_TEST_SUITE_P(SmallAngles, ObliqueSticking, ::testing::Values(1.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0),
                         [](const auto& info) { return "theta" + std::to_string(std::lround(info.param)) + "deg"; });

TEST(ObliqueImpact, RegimeBoundaryWhereTheoryPutsIt) {
  // smallest angle of gross sliding, by bisection on [30, 80] deg (sticking at 30,
  // sliding at 80, as the two tests above check)
  double lo = 30.0, hi = 80.0;
  ASSERT_FALSE(oblique_impact(lo).gross_sliding);
  ASSERT_TRUE(oblique_impact(hi).gross_sliding);
  while (hi - lo > 0.05) {
    const double mid = 0.5 * (lo + hi);
    (oblique_impact(mid).gross_sliding ? hi : lo) = mid;
  }
  const double tan_measured = std::tan(0.5 * (lo + hi) * std::numbers::pi / 180.0);
  const double scale = kObliqueMu * (1.0 + kObliqueE);
  const double tan_rigid = 3.5 * scale;
  const double tan_elastic = (3.5 - 1.0 / (3.0 * kappa_glass_on_glass())) * scale;
  const double deg = 180.0 / std::numbers::pi;
  EXPECT_LT(tan_measured, tan_rigid * 1.005)
      << "gross sliding starts at " << std::atan(tan_measured) * deg << " deg, beyond the rigid-body limit "
      << std::atan(tan_rigid) * deg << " deg";
  EXPECT_GT(tan_measured, tan_rigid * 0.8) << "gross sliding starts at " << std::atan(tan_measured) * deg
                                           << " deg, far below the rigid-body limit " << std::atan(tan_rigid) * deg;
  EXPECT_NEAR(tan_measured / tan_elastic, 1.0, 0.02)
      << "gross sliding starts at " << std::atan(tan_measured) * deg << " deg; elastic theory for this law "
      << std::atan(tan_elastic) * deg << " deg, rigid limit " << std::atan(tan_rigid) * deg << " deg";
}

}  // namespace
