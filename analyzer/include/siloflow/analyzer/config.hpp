#pragma once
// The analyzer's configuration keys: `[analyze]` (sockets, outputs, exit rules,
// estimation and convergence: AnalyzerSpec and AnalysisSpec), from TOML and
// `--set key=value` (common/key_table.hpp). `siloflow analyze` adds the
// collector's `[binning]` keys for `--from` (app/analyze_config.hpp).
#include <string_view>
#include <vector>

#include "siloflow/analyzer/service.hpp"
#include "siloflow/common/key_table.hpp"

namespace siloflow::analyzer {

using AnalyzerKey = common::ConfigKey<AnalyzerSpec>;
const std::vector<AnalyzerKey>& analyzer_keys();

void apply_toml(AnalyzerSpec& spec, std::string_view toml_text, std::string_view origin);
void apply_override(AnalyzerSpec& spec, std::string_view assignment);

}  // namespace siloflow::analyzer
