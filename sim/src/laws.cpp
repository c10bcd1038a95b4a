#include "siloflow/sim/contact/laws.hpp"

#include <stdexcept>
#include <string>

namespace siloflow::sim::contact {
namespace {

Law hertz_mindlin(const LawInputs& in) {
  return HertzMindlin{{in.pair.Y_eff, in.pair.G_eff, in.eta_n, in.eta_t, in.pair.friction}};
}

}  // namespace

const std::vector<LawModel>& law_models() {
  static const std::vector<LawModel> table{
      {"hertz_mindlin",
       "Hertz normal spring, Mindlin tangential spring with history, Coulomb cap, viscous damping "
       "(LIGGGHTS model hertz tangential history)",
       &hertz_mindlin},
  };
  return table;
}

const LawModel& find_law_model(std::string_view name) {
  std::string known;
  for (const auto& m : law_models()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + std::string(m.name);
  }
  throw std::invalid_argument("contact.law = \"" + std::string(name) + "\": unknown law (known: " + known + ")");
}

}  // namespace siloflow::sim::contact
