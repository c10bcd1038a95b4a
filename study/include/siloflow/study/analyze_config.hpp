#pragma once
// What `siloflow analyze` is configured with: the analyzer's own spec
// (`[analyze]`, analyzer/config.hpp) and, for `--from`, the collector's binning
// (`[binning]`, collector/config.hpp) with which fields are rebuilt from a
// recording. The two stages know nothing of each other; they meet here, in one
// key table (the same keys and order `analyze --list-keys` always showed), and in
// open_recordings(), the collector's implementation of the analyzer's
// RecordedRuns interface.
#include <spdlog/logger.h>

#include <string_view>
#include <vector>

#include "siloflow/analyzer/recorded_runs.hpp"
#include "siloflow/analyzer/service.hpp"
#include "siloflow/collector/binning_spec.hpp"
#include "siloflow/common/key_table.hpp"

namespace siloflow::study {

struct AnalyzeConfig {
  analyzer::AnalyzerSpec analyzer;
  collector::BinningSpec binning;  // --from: how to rebuild the fields (the collector's defaults)
};

const std::vector<common::ConfigKey<AnalyzeConfig>>& analyze_keys();
void apply_toml(AnalyzeConfig& c, std::string_view text, std::string_view origin);
void apply_override(AnalyzeConfig& c, std::string_view assignment);
void validate(const AnalyzeConfig& c);  // both parts; std::invalid_argument naming the key

// Opens a recording for run_from_recordings, rebuilding fields with `binning`
// (progress in `log` every 10 s of a long rebuild).
analyzer::OpenRecording open_recordings(const collector::BinningSpec& binning, spdlog::logger& log);

}  // namespace siloflow::study
