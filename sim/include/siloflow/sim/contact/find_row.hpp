#pragma once
// The row of a sub-model table (rows with a `name`: the damping models, the contact
// laws) that a key names; an unknown name throws std::invalid_argument
// "KEY = "NAME": unknown WHAT (known: a, b)".
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace siloflow::sim::contact {

template <class Row>
const Row& find_row(const std::vector<Row>& table, std::string_view name, std::string_view key, std::string_view what) {
  std::string known;
  for (const auto& m : table) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + std::string(m.name);
  }
  throw std::invalid_argument(std::string(key) + " = \"" + std::string(name) + "\": unknown " + std::string(what) +
                              " (known: " + known + ")");
}

}  // namespace siloflow::sim::contact
