#include "siloflow/sim/contact/laws.hpp"

#include <stdexcept>
#include <string>

#include "siloflow/sim/contact/find_row.hpp"

namespace siloflow::sim::contact {
namespace {

Law hertz_mindlin(const LawInputs& in) {
  return HertzMindlin{{in.pair.Y_eff, in.pair.G_eff, in.eta_n, in.eta_t, in.pair.friction}};
}

Law hertz_mindlin_rolling(const LawInputs& in) {
  return HertzMindlinRolling{{in.pair.Y_eff, in.pair.G_eff, in.eta_n, in.eta_t, in.pair.friction}, in.pair.rolling};
}

}  // namespace

const std::vector<LawModel>& law_models() {
  static const std::vector<LawModel> table{
      {"hertz_mindlin",
       "Hertz normal spring, Mindlin tangential spring with history, Coulomb cap, viscous damping "
       "(LIGGGHTS model hertz tangential history)",
       &hertz_mindlin},
      {"hertz_mindlin_rolling",
       "hertz_mindlin plus a rolling-resistance torque mu_r R* |F_n| against the relative rolling, held at rest "
       "below it (LIGGGHTS rolling_friction cdt; material.rolling_friction, wall.rolling_friction)",
       &hertz_mindlin_rolling},
  };
  return table;
}

const LawModel& find_law_model(std::string_view name) { return find_row(law_models(), name, "contact.law", "law"); }

}  // namespace siloflow::sim::contact
