#pragma once
// The contact laws a run can select (key `contact.law`), as one explicit table like
// the damping sub-models (damping.hpp). A law is a small stateless value: `Params`,
// a const `force(ContactGeometry, xi, dt)` and `elastic_energy(delta, R*)`; its
// formula is documented in its own header. The pair loop and the wall loop
// (forces.hpp) are templates over the law, written once; Simulation holds the
// selected law as a `Law` (a variant over every law in the table) and dispatches
// once per step, so the loops are compiled for each law with no per-contact cost.
//
// Adding a law: its header, one alternative in `Law`, one row in law_models()
// (sim/src/laws.cpp) that builds it from the spec's mixed material and damping.
// The time-step rule (spec.hpp, safe_time_step) is Hertz's collision time; a law
// with another collision time needs its own rule there.
#include <string_view>
#include <variant>
#include <vector>

#include "siloflow/sim/contact/hertz_mindlin.hpp"
#include "siloflow/sim/contact/material.hpp"
#include "siloflow/sim/contact/rolling.hpp"

namespace siloflow::sim::contact {

using Law = std::variant<HertzMindlin, HertzMindlinRolling>;

// What a law is built from: the pair's mixed material (Y*, G*, e, mu) and the
// damping coefficients the damping sub-model gives for its e.
struct LawInputs {
  PairMaterial pair;
  double eta_n, eta_t;
};

struct LawModel {
  std::string_view name;
  std::string_view description;
  Law (*make)(const LawInputs&);
};

// The explicit table of contact laws.
const std::vector<LawModel>& law_models();
// Throws std::invalid_argument naming the known laws when `name` is unknown.
const LawModel& find_law_model(std::string_view name);

}  // namespace siloflow::sim::contact
