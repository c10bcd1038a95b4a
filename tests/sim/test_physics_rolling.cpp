// Sliding-to-rolling transition of a sphere on the floor under gravity, against
// the rigid-body closed form.
//
// A sphere resting on the floor is launched with speed v0 and no spin. While it
// slides, Coulomb friction mu m g decelerates the centre and spins the sphere up:
//   v(t) = v0 - mu g t,   w(t) r = (5/2) mu g t     (I = 2/5 m r^2),
// so the contact point stops sliding (pure rolling, v = w r) at
//   t_roll = 2 v0 / (7 mu g),   v_roll = 5/7 v0,
// after which, with no rolling resistance in the law, it rolls on at 5/7 v0.
// Checked within 1% for a few materials, speeds, friction coefficients, both
// directions and quasi-2D.
//
// With rolling friction mu_r (contact.law hertz_mindlin_rolling, rolling.hpp) a
// sphere rolling at v0 feels the torque mu_r r m g against its spin; rolling
// without slip, m dv/dt = F_t and I dw/dt = -F_t r - mu_r r m g give
//   dv/dt = -5/7 mu_r g,  so it stops after t_stop = 7 v0 / (5 mu_r g)
//   having rolled s_stop = 7 v0^2 / (10 mu_r g),
// and then stays at rest (the torque holds it; no creep, no chatter).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <ostream>
#include <sstream>
#include <string>

#include "siloflow/sim/contact/material.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::GeometryKind;
using siloflow::sim::Particles;
using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;
namespace contact = siloflow::sim::contact;

constexpr double kG = 9.81;  // [m/s^2]

struct RollingCase {
  const char* name;
  double E, nu, rho, r;  // sphere (and floor) material [Pa, -, kg/m^3], radius [m]
  double mu;             // sphere-floor friction
  double v0;             // launch speed along x [m/s]
  int dim;
};

void PrintTo(const RollingCase& c, std::ostream* os) { *os << c.name; }

// A sphere of case c resting on the floor at the static Hertz overlap, settled; sliding
// friction mu, rolling friction mu_r (0: the plain law).
struct SphereOnFloor {
  double m, delta_eq, dt;
  std::unique_ptr<Simulation> sim;
};

SphereOnFloor resting_sphere(const RollingCase& c, double mu, double mu_r) {
  const contact::Material mat{c.E, c.nu, c.rho};
  SphereOnFloor f;
  f.m = c.rho * 4.0 / 3.0 * std::numbers::pi * c.r * c.r * c.r;
  const double Y_eff = contact::mix(mat, mat, 1.0, mu).Y_eff;
  // Hertz contact time of an impact at the launch speed (R* = r, m* = m): the
  // resting contact is softer, so dt = t_c/200 resolves it too.
  const double t_c = 2.868 * std::pow(f.m * f.m / (c.r * Y_eff * Y_eff * std::fabs(c.v0)), 0.2);
  SimSpec s;
  s.geometry.kind = GeometryKind::floor;
  s.geometry.dim = c.dim;
  s.particles.count = 1;
  s.particles.diameter = 2.0 * c.r;
  s.material.particle = mat;
  s.material.wall = mat;
  s.material.wall_restitution = 0.5;  // damps the normal and tangential oscillations
  s.material.wall_friction = mu;
  s.material.wall_rolling_friction = mu_r;
  if (mu_r > 0) s.contact.law = "hertz_mindlin_rolling";
  s.run.gravity = kG;
  s.run.threads = 1;
  s.run.dt = t_c / 200.0;
  siloflow::sim::validate(s);
  f.dt = s.run.dt;
  // rest on the floor at the static Hertz overlap, m g = 4/3 Y* sqrt(r) delta^(3/2)
  f.delta_eq = std::pow(f.m * kG / (4.0 / 3.0 * Y_eff * std::sqrt(c.r)), 2.0 / 3.0);
  Particles p;
  p.add(0, {0, 0, c.r - f.delta_eq}, {}, {}, c.r, c.rho);
  f.sim = std::make_unique<Simulation>(s, std::move(p));
  f.sim->run_steps(static_cast<std::int64_t>(20.0 * t_c / f.dt));
  return f;
}

class RollingOnFloor : public ::testing::TestWithParam<RollingCase> {};

TEST_P(RollingOnFloor, ReachesPureRollingAtFiveSeventhsOfLaunchSpeed) {
  const RollingCase& c = GetParam();
  const double speed = std::fabs(c.v0);
  SphereOnFloor f = resting_sphere(c, c.mu, 0.0);
  Simulation& sim = *f.sim;
  const double dt = f.dt, delta_eq = f.delta_eq;
  auto& q = sim.particles();
  ASSERT_LT(std::fabs(q.vz[0]), 1e-6 * speed) << "did not settle on the floor";
  ASSERT_NEAR(q.z[0], c.r - delta_eq, 1e-3 * delta_eq) << "resting overlap differs from Hertz";
  ASSERT_EQ(q.vx[0], 0.0);

  // launch: v = v0 e_x, no spin
  q.vx[0] = c.v0;
  const double t0 = sim.time();
  const double t_roll = 2.0 * speed / (7.0 * c.mu * kG);
  const double v_roll = 5.0 / 7.0 * c.v0;
  // slip velocity of the contact point (lever arm r - delta/2 as in the law), along v0
  auto slip = [&] {
    const double delta = c.r - q.z[0];
    return (q.vx[0] - q.wy[0] * (c.r - 0.5 * delta)) * (c.v0 > 0 ? 1.0 : -1.0);
  };
  double s_prev = slip(), v_prev = q.vx[0];
  double t_measured = -1.0, v_measured = 0.0;
  while (sim.time() - t0 < 2.0 * t_roll) {
    sim.step();
    const double sl = slip();
    if (sl <= 0.0) {
      const double f = s_prev / (s_prev - sl);  // interpolate the zero of the slip
      t_measured = sim.time() - dt * (1.0 - f) - t0;
      v_measured = v_prev + f * (q.vx[0] - v_prev);
      break;
    }
    s_prev = sl;
    v_prev = q.vx[0];
  }
  ASSERT_GT(t_measured, 0.0) << "never reached rolling within 2 t_roll = " << 2.0 * t_roll << " s";
  EXPECT_NEAR(t_measured / t_roll, 1.0, 0.01) << "rolling from t = " << t_measured << " s, theory " << t_roll;
  EXPECT_NEAR(v_measured / v_roll, 1.0, 0.01) << "rolling at v = " << v_measured << " m/s, theory " << v_roll;

  // and it rolls on at 5/7 v0 (no rolling resistance), not sliding
  sim.run_steps(static_cast<std::int64_t>(0.5 * t_roll / dt));
  EXPECT_NEAR(q.vx[0] / v_roll, 1.0, 0.01) << "after rolling half a t_roll more";
  EXPECT_LT(std::fabs(slip()), 0.01 * speed) << "the contact point slides again";
  if (c.dim == 2) {
    EXPECT_EQ(q.y[0], 0.0);
    EXPECT_EQ(q.wx[0], 0.0);
    EXPECT_EQ(q.wz[0], 0.0);
  }
}

// Launched rolling (v0 = w r) with rolling friction: stops where and when the closed form says.
class RollingResistance : public ::testing::TestWithParam<RollingCase> {};

TEST_P(RollingResistance, DeceleratesAtFiveSeventhsMuRGAndStops) {
  const RollingCase& c = GetParam();  // c.mu is mu_r here; sliding friction 0.5
  SphereOnFloor f = resting_sphere(c, 0.5, c.mu);
  Simulation& sim = *f.sim;
  const double dt = f.dt, delta_eq = f.delta_eq;
  auto& q = sim.particles();
  ASSERT_LT(std::fabs(q.vz[0]), 1e-6 * std::fabs(c.v0)) << "did not settle on the floor";

  q.vx[0] = c.v0;
  q.wy[0] = c.v0 / (c.r - 0.5 * delta_eq);  // rolling: the contact point at rest
  const double t0 = sim.time(), x0 = q.x[0];
  const double t_stop = 7.0 * std::fabs(c.v0) / (5.0 * c.mu * kG);
  const double s_stop = 7.0 * c.v0 * c.v0 / (10.0 * c.mu * kG);
  // halfway in time: v = v0 / 2
  sim.run_steps(static_cast<std::int64_t>(0.5 * t_stop / dt));
  EXPECT_NEAR(q.vx[0] / c.v0, 0.5, 0.01) << "at t_stop / 2 = " << 0.5 * t_stop << " s";
  double t_measured = -1;
  while (sim.time() - t0 < 1.5 * t_stop) {
    sim.step();
    if (q.vx[0] * c.v0 <= 0.0) {
      t_measured = sim.time() - t0;
      break;
    }
  }
  ASSERT_GT(t_measured, 0.0) << "still rolling at 1.5 t_stop = " << 1.5 * t_stop << " s (v = " << q.vx[0] << ")";
  EXPECT_NEAR(t_measured / t_stop, 1.0, 0.01) << "stopped at " << t_measured << " s, theory " << t_stop;
  EXPECT_NEAR(std::fabs(q.x[0] - x0) / s_stop, 1.0, 0.01) << "rolled " << q.x[0] - x0 << " m, theory " << s_stop;
  // held at rest: after as long again it has not moved by more than a thousandth of its path
  const double x_stop = q.x[0];
  sim.run_steps(static_cast<std::int64_t>(t_stop / dt));
  EXPECT_LT(std::fabs(q.x[0] - x_stop), 1e-3 * s_stop) << "crept or chattered after stopping";
  EXPECT_LT(std::fabs(q.wy[0]) * c.r, 1e-3 * std::fabs(c.v0)) << "still spinning after stopping";
}

INSTANTIATE_TEST_SUITE_P(
    CDT, RollingResistance,
    ::testing::Values(RollingCase{"glass_mur01_v02", 4.8e10, 0.2, 2800.0, 0.1, 0.1, 0.2, 3},
                      RollingCase{"soft_mm_grain_mur03_v005_backwards", 7.2e7, 0.2, 2500.0, 0.5e-3, 0.3, -0.05, 3},
                      RollingCase{"glass_mur005_v02_quasi2d", 4.8e10, 0.2, 2800.0, 0.1, 0.05, 0.2, 2}),
    [](const auto& info) { return std::string(info.param.name); });

INSTANTIATE_TEST_SUITE_P(
    SlidingToRolling, RollingOnFloor,
    ::testing::Values(RollingCase{"glass_mu03_v1", 4.8e10, 0.2, 2800.0, 0.1, 0.3, 1.0, 3},
                      RollingCase{"glass_mu05_v05_backwards", 4.8e10, 0.2, 2800.0, 0.1, 0.5, -0.5, 3},
                      RollingCase{"aluminium_mu02_v05", 7.0e10, 0.33, 2700.0, 0.1, 0.2, 0.5, 3},
                      RollingCase{"soft_mm_grain_mu05_v01", 7.2e7, 0.2, 2500.0, 0.5e-3, 0.5, 0.1, 3},
                      RollingCase{"glass_mu03_v1_quasi2d", 4.8e10, 0.2, 2800.0, 0.1, 0.3, 1.0, 2}),
    [](const auto& info) { return std::string(info.param.name); });

}  // namespace
