#pragma once
// A recorded run's fields rebuilt from its recorded snapshots by the collector's
// own accumulator: the fields the live collector published for it, for the same
// binning (`siloflow analyze --from`; the analyzer sees this through its
// RecordedRuns interface, analyzer/recorded_runs.hpp).
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "siloflow/collector/binning_spec.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/field_update.hpp"

namespace siloflow::collector {

// `progress(done, total)` is called after each snapshot; `stop` ends the rebuild
// early, with the fields of the snapshots taken so far.
proto::FieldUpdate rebuild_fields(const RecordingReader& rec, const std::string& run_id, const BinningSpec& binning,
                                  const std::atomic<bool>& stop,
                                  const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});

// The fields the collector recorded for the run, with its RunInfo; nullopt when
// it recorded none.
std::optional<proto::FieldUpdate> stored_fields(const RecordingReader& rec, const std::string& run_id);

}  // namespace siloflow::collector
