#pragma once
// Normal/tangential viscous damping of the Hertz-Mindlin law, as sub-models.
//
// Both models give a damping force  F_d = -eta sqrt(S m*) v   with the contact
// stiffness S = 2 Y* sqrt(R* delta) (normal) or 8 G* sqrt(R* delta) (tangential),
// so the restitution coefficient does not depend on the impact speed. They differ
// only in the dimensionless eta(e):
//
//  "restitution" (default): eta is calibrated so that the restitution coefficient
//      of a normal Hertz impact *equals* the configured e. In the scaled variables
//      delta = L u, t = T s the damped Hertz oscillator is
//          u'' = -u^(3/2) - c u^(1/4) u',   u(0) = 0, u'(0) = 1,   c = sqrt(3/2) eta,
//      whose rebound speed -u'(s_end) is e(c) for every impact speed; c is found by
//      bisection on a fine RK4 integration (Antypov & Elliott, EPL 94, 50004, 2011).
//  "liggghts": the closed form of LIGGGHTS `model hertz` / EDEM (Tsuji-type):
//          eta = -2 sqrt(5/6) beta,  beta = ln e / sqrt(ln^2 e + pi^2).
//      For this law (damping on sqrt(S_n m*), S_n = 2 Y* sqrt(R* delta)) it gives
//      the configured e too: the two models' eta agree within 3e-6 relative
//      (tests/sim/test_physics_impact.cpp). The measured e departs from the
//      configured one only when the damping is put on sqrt(k_n m*) instead
//      (e = 0.8 -> 0.834), a variant found in some codes and not offered here.
//      Kept as a named model for runs side by side with LIGGGHTS; the calibrated
//      one is an independent check of it.
#include <string>
#include <string_view>
#include <vector>

namespace siloflow::sim::contact {

struct DampingModel {
  std::string_view name;
  std::string_view description;
  double (*eta_from_restitution)(double e);  // e in (0, 1] -> eta >= 0
};

// The explicit table of damping sub-models.
const std::vector<DampingModel>& damping_models();
// Throws std::invalid_argument naming the known models when `name` is unknown.
const DampingModel& find_damping_model(std::string_view name);

// Restitution of the scaled damped Hertz oscillator for damping coefficient c
// (see above); exposed for tests.
double hertz_restitution_of_c(double c);

}  // namespace siloflow::sim::contact
