#pragma once
// Hertz-Mindlin with rolling resistance: the law of hertz_mindlin.hpp plus a
// constant directional torque (CDT), the model of LIGGGHTS `rolling_friction cdt`
// (Ai et al., Powder Technol. 206 (2011) 269, model A). This header is the primary
// documentation of the rolling part.
//
// Round grains roll without resistance: a disc pressed against a wall rolls down it
// instead of sliding, so the wall carries little friction (a real grain, with
// asperities and flats, resists rolling). The CDT torque on i is
//   w_r = (w_i - w_j) - ((w_i - w_j) . n) n        relative rolling (twist removed)
//   T_r = -mu_r R* |F_n| w_r / |w_r|                 (w_j = 0 for a wall)
// and -T_r acts on j. mu_r [-] is the coefficient of rolling friction (LIGGGHTS'
// coefficientRollingFriction): a grain on a slope starts to roll beyond
// tan(theta) = mu_r (for R* = r). The torque is capped so that it cannot reverse
// w_r within one step, |T_r| <= |w_r| I*/dt with I* = I_i I_j/(I_i + I_j) (I_i for
// a wall): a grain whose rolling the torque can stop is held (static rolling
// friction) instead of chattering about w_r = 0, as the plain CDT model does.
// |F_n| is the whole normal force (LIGGGHTS uses its elastic part k_n delta; they
// differ by the damping force, small in enduring contacts).
//
// Closed form (tests/sim/test_physics_rolling.cpp): a sphere rolling on a floor
// under gravity decelerates at 5/7 mu_r g (I = 2/5 m r^2) and stops.
#include <cmath>

#include "siloflow/sim/contact/hertz_mindlin.hpp"

namespace siloflow::sim::contact {

struct HertzMindlinRolling : HertzMindlin {
  static constexpr bool kRolling = true;
  double mu_r = 0.0;  // coefficient of rolling friction [-]

  HertzMindlinRolling() = default;
  HertzMindlinRolling(const Params& q, double rolling) : HertzMindlin(q), mu_r(rolling) {}

  // Rolling torque on i [N m]; -T_r acts on j. n: unit normal (j -> i); w_rel = w_i - w_j;
  // F_n: the normal component of the contact force [N]; I_eff: I* [kg m^2].
  Vec3 rolling_torque(const Vec3& n, const Vec3& w_rel, double F_n, double R_eff, double I_eff, double dt) const {
    const Vec3 w_r = w_rel - dot(w_rel, n) * n;
    const double w2 = dot(w_r, w_r);
    if (!(w2 > 0.0)) return {};
    const double w = std::sqrt(w2);
    const double T = std::fmin(mu_r * R_eff * std::fabs(F_n), w * I_eff / dt);
    return w_r * (-T / w);
  }
};

}  // namespace siloflow::sim::contact
