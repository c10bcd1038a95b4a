#pragma once
// The collector's configuration keys: `[collect]` (endpoints, recording, exit
// rules) and `[binning]` (BinningSpec), from TOML and `--set key=value`. Unknown
// keys and wrong types throw std::invalid_argument naming the key.
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "siloflow/collector/collector.hpp"

namespace siloflow::collector {

struct CollectorKey {
  std::string name, type, unit, doc;
  std::function<std::string(const CollectorSpec&)> show;  // value as TOML
};
const std::vector<CollectorKey>& collector_keys();

void apply_toml(CollectorSpec& spec, std::string_view toml_text, std::string_view origin);
void apply_override(CollectorSpec& spec, std::string_view assignment);

}  // namespace siloflow::collector
