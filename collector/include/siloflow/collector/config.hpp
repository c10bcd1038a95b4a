#pragma once
// The collector's configuration keys: `[collect]` (endpoints, recording, exit
// rules) and `[binning]` (BinningSpec), from TOML and `--set key=value`
// (common/key_table.hpp: unknown keys and wrong types throw naming the key).
#include <string_view>
#include <vector>

#include "siloflow/collector/collector.hpp"
#include "siloflow/common/key_table.hpp"

namespace siloflow::collector {

using CollectorKey = common::ConfigKey<CollectorSpec>;
const std::vector<CollectorKey>& collector_keys();

void apply_toml(CollectorSpec& spec, std::string_view toml_text, std::string_view origin);
void apply_override(CollectorSpec& spec, std::string_view assignment);

// The [binning] keys (BinningSpec); the collector's table holds them, and so do
// `siloflow analyze`'s options for rebuilding fields from a recording
// (common::lift_keys puts them into a table of a larger spec).
using BinningKey = common::ConfigKey<BinningSpec>;
const std::vector<BinningKey>& binning_keys();

}  // namespace siloflow::collector
