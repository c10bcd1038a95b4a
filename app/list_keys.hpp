#pragma once
// `--list-keys` of a subcommand: every key of a table with its type, unit, the
// value the command line resolves to (defaults, then --preset/--config, then
// --set) and meaning, one per line.
#include <cstdio>
#include <vector>

#include "siloflow/common/key_table.hpp"

namespace siloflow::app {

template <class Spec> void print_keys(const std::vector<common::ConfigKey<Spec>>& keys, const Spec& values) {
  for (const auto& k : keys)
    std::printf("%-28s %-8s %-5s value %-24s %s\n", k.name.c_str(), k.type.c_str(), ("[" + k.unit + "]").c_str(),
                k.show(values).c_str(), k.doc.c_str());
}

}  // namespace siloflow::app
